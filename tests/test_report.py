"""The session report, rebuilt from the files (python main.py report DIR)."""
import pytest

import main
from game.runner import SessionRunner
from game.settings import PatientSettings
from test_game_fakes import scripted


@pytest.fixture(scope="module")
def session_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("session")
    source, tracker, level, _ = scripted(displacements=(0.03, 0.15, 0.03))
    r = SessionRunner(source, PatientSettings(name="Eve"), level, out_dir=out, tracker=tracker, hold_s=0.5)
    t = 0.0
    while not r.finished:
        t += 0.02
        r.advance_to(t)
    r.close()
    return out


@pytest.mark.slow
def test_report_command_writes_the_figures(session_dir, capsys):
    assert main.main(["report", str(session_dir)]) == 0
    for name in ("shoulder_top_view.png", "displacement.png", "scores.png", "summary.png"):
        p = session_dir / "report" / name
        assert p.exists() and p.stat().st_size > 10_000
    assert (session_dir / "report" / "report.pdf").read_bytes().startswith(b"%PDF")
    import matplotlib.image as mpimg

    page = mpimg.imread(session_dir / "report" / "summary.png")
    assert page.shape[0] > page.shape[1]  # one portrait page
    # the compensatory cycle is shaded orange in the displacement plot
    img = mpimg.imread(session_dir / "report" / "displacement.png")[..., :3]
    orange = (img[..., 0] > 0.9) & (img[..., 1] > 0.75) & (img[..., 1] < 0.95) & (img[..., 2] < 0.85)
    assert orange.sum() > 500


def test_report_of_a_folder_without_session_fails_clearly(tmp_path, capsys):
    assert main.main(["report", str(tmp_path)]) == 2
    assert "session.json" in capsys.readouterr().err


def test_summary_lines_name_counts(session_dir):
    from game.report import summary_lines
    from game.session import read_session

    lines = summary_lines(read_session(session_dir))
    assert "cycles 3" in lines[1] and "compensatory 1" in lines[1]
    assert "Eve" in lines[0]


def _fits_page(fig) -> list[str]:
    """What of a drawn page does not fit: texts outside the page, table texts wider than
    their cell, page texts and legends overlapping each other."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    page = fig.bbox
    bad, boxes = [], []
    for t in fig.texts:
        if t.get_text().strip():
            boxes.append((t.get_text()[:30], t.get_window_extent(r)))
    for ax in fig.axes:
        if ax.get_legend() is not None:
            boxes.append((f"legend of {ax.get_title()!r}", ax.get_legend().get_window_extent(r)))
        for table in ax.tables:
            for cell in table.get_celld().values():
                text, box = cell.get_text(), cell.get_window_extent(r)
                if text.get_text() and text.get_window_extent(r).x1 > box.x1 + 1:
                    bad.append(f"table text {text.get_text()!r} wider than its cell")
    for name, box in boxes:
        if box.x0 < page.x0 - 1 or box.x1 > page.x1 + 1:
            bad.append(f"{name!r} runs off the page")
    for i, (a, ba) in enumerate(boxes):
        for b, bb in boxes[i + 1:]:
            if ba.overlaps(bb):
                bad.append(f"{a!r} overlaps {b!r}")
    return bad


@pytest.mark.parametrize("lang, n_cycles", [("en", None), ("de", None), ("de", 150)])
def test_the_summary_page_fits_in_both_languages(session_dir, lang, n_cycles):
    """The German words are longer: the truth table's columns, the agreement note, the
    header's groups and the displacement legend must still fit the page without overlap;
    so must the scores in blocks of a long session's cycles (``n_cycles``: the session's
    cycles repeated)."""
    import matplotlib.pyplot as plt

    from game import i18n
    from game.report import summary_page
    from game.session import CSV_NAME, read_session, read_tracking_csv

    data = read_session(session_dir)
    labels = ["proper", "compensatory", "transition"]
    data["cycles"] = [{**c, "truth_label": labels[i % 3]} for i, c in enumerate(data["cycles"])]
    data["counts"] = {**data["counts"], "agreement": {"judged_against_truth": 2, "correct": 2}}
    data["difficulty"] = {"before": 5, "after": 4}
    if n_cycles:
        cyc = data["cycles"]
        data["cycles"] = [{**cyc[i % len(cyc)], "index": i + 1} for i in range(n_cycles)]
    i18n.set_language(lang)
    try:
        fig = summary_page(data, read_tracking_csv(session_dir / CSV_NAME))
        assert _fits_page(fig) == []
        plt.close(fig)
    finally:
        i18n.set_language("en")


def test_a_long_line_is_drawn_as_its_envelope_a_short_one_as_it_is():
    import numpy as np

    from game.report import envelope

    t = np.arange(50.0)
    y = np.sin(t)
    assert envelope(t, y, max_points=50)[0] is t  # short enough: every sample
    rng = np.random.default_rng(1)
    t = np.arange(100003) * 0.04
    y = rng.normal(size=t.size)
    y[5000:9000] = np.nan  # a gap longer than a run
    y[777] = 40.0  # a spike
    te, ye = envelope(t, y, max_points=1000)
    assert len(te) <= 1000 and np.all(np.diff(te) > 0)  # fewer, in time order
    idx = np.searchsorted(t, te)
    assert np.array_equal(t[idx], te) and np.array_equal(y[idx], ye, equal_nan=True)  # samples, never new values
    assert 40.0 in ye and np.nanmin(y) in ye  # the extremes shown
    k = -(-t.size // 500)
    for run in range(0, t.size, k):  # every run's lowest and highest sample kept
        part = y[run:run + k]
        if np.isfinite(part).any():
            assert np.nanmin(part) in ye[(te >= t[run]) & (te <= t[min(run + k, t.size) - 1])]
            assert np.nanmax(part) in ye[(te >= t[run]) & (te <= t[min(run + k, t.size) - 1])]
    inside_gap = (te > t[5000 + k]) & (te < t[9000 - k])
    assert inside_gap.any() and np.isnan(ye[inside_gap]).all()  # the gap stays a gap


def test_the_report_reads_only_named_columns_and_refuses_unknown_ones(session_dir):
    import numpy as np

    from game.report import REPORT_COLUMNS
    from game.session import CSV_NAME, read_tracking_csv

    everything = read_tracking_csv(session_dir / CSV_NAME)
    some = read_tracking_csv(session_dir / CSV_NAME, REPORT_COLUMNS)
    assert tuple(some) == REPORT_COLUMNS
    for k in REPORT_COLUMNS:
        same = some[k] == everything[k] if k == "status" else np.array_equal(some[k], everything[k], equal_nan=True)
        assert np.all(same), k
    with pytest.raises(ValueError, match="no column.*'elbow_w'"):
        read_tracking_csv(session_dir / CSV_NAME, ("t", "elbow_w"))
