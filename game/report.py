"""Session report: PNG figures and a one-page summary, built from the session files only.

Figures (into ``<session>/report/``):

- ``shoulder_top_view.png``: the estimated shoulder path seen from above relative to the
  nominal position (cm), the tolerance circle, samples coloured by their cycle's verdict
  (and the true shoulder in simulation);
- ``displacement.png``: shoulder displacement over time with the tolerance, each cycle
  shaded by its verdict (truth label marked in simulation);
- ``scores.png``: points, path accuracy, pace and smoothness over the cycles;
- ``summary.png``: one page with the key numbers and the three plots.

``python main.py report DIR`` rebuilds them from ``session.json`` and ``tracking.csv``.
"""
from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from game.session import CSV_NAME, read_session, read_tracking_csv  # noqa: E402

VERDICT_COLOURS = {"proper": "#28a745", "compensatory": "#ff8c00", None: "#888888"}
FIGURES = ("shoulder_top_view.png", "displacement.png", "scores.png", "summary.png")


def _cycle_of_samples(t: np.ndarray, cycles: list[dict]) -> list[str | None]:
    verdict = np.full(t.shape, None, dtype=object)
    for c in cycles:
        verdict[(t >= c["t_start"]) & (t < c["t_end"])] = c["verdict"]
    return verdict


def plot_top_view(ax, data: dict, cols: dict) -> None:
    tol = 100 * data["settings"]["tolerance_m"]
    nominal = np.column_stack([cols[f"nominal_{a}"] for a in "xy"])
    shoulder = np.column_stack([cols[f"shoulder_{a}"] for a in "xy"])
    d = 100 * (shoulder - nominal)
    verdict = _cycle_of_samples(cols["t"], data["cycles"])
    if "truth_shoulder_x" in cols and np.isfinite(cols["truth_shoulder_x"]).any():
        truth = 100 * (np.column_stack([cols["truth_shoulder_x"], cols["truth_shoulder_y"]]) - nominal)
        ax.plot(truth[:, 0], truth[:, 1], color="#555555", lw=0.6, alpha=0.6, label="true shoulder (simulation)")
    for v in ("proper", "compensatory", None):
        m = np.array([x == v for x in verdict])
        if m.any():
            ax.plot(d[m, 0], d[m, 1], ".", ms=1.5, color=VERDICT_COLOURS[v],
                    label={"proper": "estimate, proper cycles", "compensatory": "estimate, compensatory cycles",
                           None: "estimate, outside cycles"}[v])
    ax.add_patch(plt.Circle((0, 0), tol, color="#999999", alpha=0.35, label=f"tolerance {tol:.0f} cm"))
    ax.plot([0], [0], "+", color="green", ms=14, mew=2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (right) [cm]")
    ax.set_ylabel("y (forward) [cm]")
    ax.set_title("Shoulder seen from above, relative to nominal")
    ax.legend(loc="upper right", fontsize=7, markerscale=6)


def plot_displacement(ax, data: dict, cols: dict) -> None:
    tol = 100 * data["settings"]["tolerance_m"]
    for c in data["cycles"]:
        ax.axvspan(c["t_start"], c["t_end"], color=VERDICT_COLOURS.get(c["verdict"], "#888"), alpha=0.18, lw=0)
        if c.get("truth_label"):
            ax.text(0.5 * (c["t_start"] + c["t_end"]), 1.0, c["truth_label"][0].upper(), ha="center", va="bottom",
                    fontsize=6, transform=ax.get_xaxis_transform(), color="#333")
    ax.plot(cols["t"], 100 * cols["displacement"], lw=0.8, color="#1f4fbf", label="estimated")
    if "truth_displacement" in cols and np.isfinite(cols["truth_displacement"]).any():
        ax.plot(cols["t"], 100 * cols["truth_displacement"], lw=0.6, color="#555", alpha=0.7, label="true (simulation)")
    ax.axhline(tol, color="#d00", ls="--", lw=1, label=f"tolerance {tol:.0f} cm")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("shoulder displacement [cm]")
    ax.set_title("Displacement over time (green: proper cycle, orange: compensatory; letters: truth)")
    ax.legend(loc="upper left", fontsize=7)


def plot_scores(ax, data: dict) -> None:
    cyc = data["cycles"]
    if not cyc:
        ax.text(0.5, 0.5, "no completed cycles", ha="center", transform=ax.transAxes)
        return
    idx = [c["index"] for c in cyc]
    ax.bar(idx, [c["points"] for c in cyc], color=[VERDICT_COLOURS.get(c["verdict"]) for c in cyc], alpha=0.8,
           label="points")
    ax2 = ax.twinx()
    for key, style in (("accuracy", "-o"), ("pace", "-s"), ("smoothness", "-^")):
        ax2.plot(idx, [c.get(key) for c in cyc], style, ms=3, lw=1, label=key)
    ax2.set_ylim(0, 1.05)
    ax2.set_ylabel("score 0..1")
    ax.set_ylim(0, 105)
    ax.set_xlabel("cycle")
    ax.set_ylabel("points")
    ax.set_title("Scores over cycles (bars: points, coloured by verdict)")
    ax2.legend(loc="lower right", fontsize=7)


def summary_lines(data: dict) -> list[str]:
    c = data["counts"]
    s = data["settings"]
    lines = [
        f"Patient: {s.get('name', '?')}    Exercise: {data.get('level', {}).get('name', '?')}    "
        f"Date: {data.get('created', '?')}",
        f"Duration {data.get('duration_s', 0):.0f} s    cycles {c['cycles']}    proper {c['proper']}    "
        f"compensatory {c['compensatory']}    score {data.get('score', 0)}",
        f"Thresholds: tolerance {100 * s['tolerance_m']:.0f} cm, {100 * s['fraction_outside']:.0f} % of a cycle, "
        f"{s['time_outside_s']:.1f} s (non-cyclic)    difficulty {data.get('difficulty', {}).get('before', '?')}"
        f" -> {data.get('difficulty', {}).get('after', '?')}",
    ]
    if "agreement" in c:
        a = c["agreement"]
        lines.append(f"Simulation truth: {c['truth']}; verdict = truth in {a['correct']} of "
                     f"{a['judged_against_truth']} proper/compensatory cycles; transition cycles judged proper "
                     f"{a['transition_proper']}, compensatory {a['transition_compensatory']}")
    return lines


def build_report(folder: str | os.PathLike) -> list[Path]:
    """Write the report figures of a session folder; returns their paths."""
    folder = Path(folder)
    data = read_session(folder)
    csv_path = folder / CSV_NAME
    if not csv_path.exists():
        raise FileNotFoundError(f"{csv_path}: missing tracking-state CSV")
    cols = read_tracking_csv(csv_path)
    out = folder / "report"
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fn, size in (("shoulder_top_view.png", lambda ax: plot_top_view(ax, data, cols), (6, 6)),
                           ("displacement.png", lambda ax: plot_displacement(ax, data, cols), (10, 4)),
                           ("scores.png", lambda ax: plot_scores(ax, data), (10, 4))):
        fig, ax = plt.subplots(figsize=size, dpi=110)
        fn(ax)
        fig.tight_layout()
        fig.savefig(out / name)
        plt.close(fig)
        paths.append(out / name)
    # one page (A4 portrait)
    fig = plt.figure(figsize=(8.27, 11.69), dpi=100)
    fig.text(0.05, 0.975, "Training session report", fontsize=18, weight="bold", va="top")
    import textwrap

    wrapped = [w for line in summary_lines(data) for w in textwrap.wrap(line, 105)]
    for i, line in enumerate(wrapped[:7]):
        fig.text(0.05, 0.948 - 0.0145 * i, line, fontsize=8, va="top")
    ax1 = fig.add_axes([0.08, 0.50, 0.5, 0.33])
    plot_top_view(ax1, data, cols)
    ax_txt = fig.add_axes([0.62, 0.50, 0.35, 0.33])
    ax_txt.axis("off")
    rows = [f"{c['index']:>3} {c['verdict'][:4]:>5} {100 * (c.get('fraction_outside') or 0):4.0f}% "
            f"{100 * (c.get('max_displacement_m') or 0):4.1f}cm {c['points']:>3}"
            + (f" ({c['truth_label'][:4]})" if c.get("truth_label") else "") for c in data["cycles"][:40]]
    ax_txt.text(0, 1, "cyc verdict  out  max  pts\n" + "\n".join(rows), family="monospace", fontsize=6.5, va="top")
    ax2 = fig.add_axes([0.08, 0.275, 0.86, 0.17])
    plot_displacement(ax2, data, cols)
    ax3 = fig.add_axes([0.08, 0.045, 0.80, 0.16])
    plot_scores(ax3, data)
    fig.savefig(out / "summary.png")
    plt.close(fig)
    paths.append(out / "summary.png")
    return paths
