"""The report's scores over the cycles: each cycle of a short session, blocks of cycles of
a long one (game.report_scores), against numbers computed here from the cycle arrays."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from game.report_scores import MAX_CYCLE_BARS, block_size, cycle_blocks, plot_scores  # noqa: E402

VERDICTS = ("proper", "compensatory", "unjudged")


def synthetic_cycles(n: int, seed: int = 0) -> list[dict]:
    """n cycles (session.json records) with verdicts that drift (more compensatory later, as
    a patient tires), points, and 0..1 scores; unjudged cycles and some scores without a
    value (None)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        p_comp = 0.1 + 0.4 * i / n
        v = rng.choice(VERDICTS, p=[0.95 - p_comp, p_comp, 0.05])
        judged = v != "unjudged"
        score = lambda: None if not judged or rng.random() < 0.03 else float(rng.uniform(0.2, 1.0))  # noqa: E731
        out.append({"index": i + 1, "t_start": 4.6 * i, "t_end": 4.6 * (i + 1), "verdict": str(v),
                    "points": 0 if not judged else int(rng.integers(10, 101)),
                    "accuracy": score(), "pace": score(), "smoothness": score()})
    return out


def test_block_size_is_round_and_keeps_the_blocks_few():
    assert [block_size(n) for n in (1, 50, 51, 120, 2000, 2346, 9000)] == [1, 1, 2, 5, 50, 50, 200]
    for n in (101, 777, 2346, 100_000):
        assert -(-n // block_size(n)) <= 50


def test_blocks_of_a_long_session_aggregate_its_cycles():
    cyc = synthetic_cycles(2013)
    size = block_size(len(cyc))
    b = cycle_blocks(cyc, size)
    # the same numbers from arrays over the cycles: block k holds the cycles k*size .. (k+1)*size - 1
    idx = np.array([c["index"] for c in cyc])
    verdict = np.array([c["verdict"] for c in cyc])
    points = np.array([c["points"] for c in cyc], float)
    block = np.arange(len(cyc)) // size
    assert size == 50 and len(b.n) == 41 and b.n[-1] == 13 and b.n.sum() == len(cyc)
    for k in range(41):
        sel = block == k
        assert b.first[k] == idx[sel].min() and b.last[k] == idx[sel].max()
        for v in VERDICTS:
            assert b.counts[v][k] == np.count_nonzero(verdict[sel] == v)
        assert np.allclose(b.quartiles["points"][k], np.percentile(points[sel], [25, 50, 75]))
        for key in ("accuracy", "pace", "smoothness"):
            x = np.array([np.nan if c[key] is None else c[key] for c in cyc], float)
            ok = sel & (verdict != "unjudged") & np.isfinite(x)
            assert np.allclose(b.quartiles[key][k], np.percentile(x[ok], [25, 50, 75]))
    # the drift is visible in the blocks: more compensatory cycles in the last ten than the first ten
    assert b.counts["compensatory"][-11:-1].sum() > 2 * b.counts["compensatory"][:10].sum()


def test_a_block_without_a_judged_score_has_none():
    cyc = [{"index": i, "verdict": "unjudged", "points": 0, "accuracy": None} for i in range(1, 6)]
    b = cycle_blocks(cyc, 5)
    assert np.isnan(b.quartiles["accuracy"]).all() and b.counts["unjudged"].tolist() == [5]


def _draw(cycles):
    fig, (a, q) = plt.subplots(2, 1, sharex=True)
    plot_scores(a, q, {"cycles": cycles})
    return fig, a, q


def test_a_long_session_is_drawn_in_blocks():
    cyc = synthetic_cycles(2346, seed=1)
    fig, a, q = _draw(cyc)
    b = cycle_blocks(cyc, 50)
    try:
        assert len(a.patches) == 3 * len(b.n)  # a stacked bar per verdict and block, not a bar per cycle
        heights = np.array([p.get_height() for p in a.patches]).reshape(3, -1)
        assert np.allclose(heights.sum(axis=0), 100.0)  # the shares of each block add up to all its cycles
        median = [line for line in a.lines if line.get_label() == "points, median"][0]
        assert np.allclose(median.get_ydata(), b.quartiles["points"][:, 1])
        assert len(q.lines) == 3 and all(len(line.get_xdata()) == len(b.n) for line in q.lines)
        assert "50" in a.get_title()
    finally:
        plt.close(fig)


@pytest.mark.parametrize("n", [3, MAX_CYCLE_BARS])
def test_a_short_session_draws_every_cycle(n):
    cyc = synthetic_cycles(n, seed=2)
    fig, a, q = _draw(cyc)
    try:
        assert len(a.patches) == n  # a bar per cycle, its height the cycle's points
        bars = sorted(a.patches, key=lambda p: p.get_x())
        assert [round(p.get_height()) for p in bars] == [c["points"] for c in cyc]
        assert all(len(line.get_xdata()) == n for line in q.lines)
    finally:
        plt.close(fig)
