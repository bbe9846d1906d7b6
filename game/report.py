"""Session report: PNG figures and a one-page summary, built from the session files only.

Figures (into ``<session>/report/``):

- ``shoulder_top_view.png``: the estimated shoulder path seen from above relative to the
  nominal position (cm), the tolerance circle, samples coloured by their cycle's verdict
  (and the true shoulder in simulation);
- ``displacement.png``: shoulder displacement over time with the tolerance, each cycle
  shaded by its verdict (truth label marked in simulation);
- ``scores.png``: points, path accuracy, pace and smoothness over the cycles;
- ``summary.png``: one A4 page: the key numbers as tables (verdict counts, scores, and in
  simulation the verdicts against the truth labels), then the three plots;
- ``report.pdf``: the summary page as PDF;
- ``cycles.csv``: one row per cycle (the per-cycle records of session.json), for a
  spreadsheet; the summary page does not list cycles one by one.

Every file is written atomically (``tracking.io.atomic``): a crash leaves the old file or the new one.

``python main.py report DIR`` rebuilds them from ``session.json`` and ``tracking.csv``.
"""
from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Iterable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tracking.io.atomic import atomic_path, write_text_atomic  # noqa: E402
from game.session import CSV_NAME, read_session, read_tracking_csv  # noqa: E402

VERDICT_COLOURS = {"proper": "#28a745", "compensatory": "#ff8c00", "unjudged": "#9e9e9e", None: "#888888"}
TRUTH_COLOURS = {"proper": "#28a745", "compensatory": "#ff8c00", "transition": "#6f42c1"}
FIGURES = ("shoulder_top_view.png", "displacement.png", "scores.png", "summary.png")
PDF_NAME = "report.pdf"
CYCLES_CSV = "cycles.csv"
CYCLE_COLUMNS = ("index", "t_start", "t_end", "verdict", "reason", "time_outside_s", "fraction_outside",
                 "max_displacement_m", "mean_path_distance_m", "accuracy", "pace", "normalized_jerk", "sparc", "smoothness",
                 "points", "longest_outside_s", "truth_label", "truth_fraction_outside", "truth_max_displacement_m")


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
                           None: "estimate, calibration / lead-in"}[v])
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
    labelled = [c for c in data["cycles"] if c.get("truth_label")]
    for c in labelled:  # the truth label of each cycle: a strip along the top edge
        ax.axvspan(c["t_start"], c["t_end"], ymin=0.95, ymax=1.0, color=TRUTH_COLOURS.get(c["truth_label"], "#888"),
                   lw=0)
    ax.plot(cols["t"], 100 * cols["displacement"], lw=0.8, color="#1f4fbf", label="estimated")
    if "truth_displacement" in cols and np.isfinite(cols["truth_displacement"]).any():
        ax.plot(cols["t"], 100 * cols["truth_displacement"], lw=0.6, color="#555", alpha=0.7, label="true (simulation)")
    ax.axhline(tol, color="#d00", ls="--", lw=1, label=f"tolerance {tol:.0f} cm")
    top = np.nanmax(100 * cols["displacement"]) if np.isfinite(cols["displacement"]).any() else tol
    ax.set_ylim(0, 1.15 * max(top, tol))  # head room for the truth strip
    ax.set_xlabel("time [s]")
    ax.set_ylabel("displacement [cm]")
    ax.set_title("Shoulder displacement over time")
    ax.legend(handles=displacement_legend_handles(ax, data), loc="upper left", bbox_to_anchor=(1.01, 1.0),
              fontsize=7, frameon=False, borderaxespad=0.0)


def displacement_legend_handles(ax, data: dict) -> list:
    """The displacement plot's legend entries: its lines, the cycle shading per verdict,
    and the truth strip's colour per truth label present (transition included)."""
    cyc = data["cycles"]
    handles, _ = ax.get_legend_handles_labels()
    handles += [plt.Rectangle((0, 0), 1, 1, color=VERDICT_COLOURS[v], alpha=0.35, label=f"{v} cycle (shading)")
                for v in ("proper", "compensatory", "unjudged") if any(c["verdict"] == v for c in cyc)]
    handles += [plt.Rectangle((0, 0), 1, 1, color=TRUTH_COLOURS[lab], label=f"truth: {lab} (top strip)")
                for lab in TRUTH_COLOURS if any(c.get("truth_label") == lab for c in cyc)]
    return handles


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
        ax2.plot(idx, [_num(c.get(key)) for c in cyc], style, ms=3, lw=1, label=key)
    ax2.set_ylim(0, 1.05)
    ax2.set_ylabel("score 0..1")
    ax.set_ylim(0, 105)
    ax.set_xlabel("cycle")
    ax.set_ylabel("points")
    ax.set_title("Scores per cycle (bars: points, coloured by verdict)")
    bars = [plt.Rectangle((0, 0), 1, 1, color=VERDICT_COLOURS[v], alpha=0.8, label=f"points, {v}")
            for v in ("proper", "compensatory", "unjudged") if any(c["verdict"] == v for c in cyc)]
    lines, _ = ax2.get_legend_handles_labels()
    ax2.legend(handles=bars + lines, loc="upper left", bbox_to_anchor=(1.15, 1.0), fontsize=7, frameon=False,
               borderaxespad=0.0)


def _num(v) -> float:
    return math.nan if v is None else float(v)


def _mean(values) -> float | None:
    v = np.array([_num(x) for x in values], dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if len(v) else None


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f} %"


def summary_lines(data: dict) -> list[str]:
    """The header lines of the summary page (patient, exercise, date; counts; thresholds)."""
    c = data["counts"]
    s = data["settings"]
    diff = data.get("difficulty", {})
    return [
        f"Patient: {s.get('name', '?')}    Exercise: {data.get('level', {}).get('name', '?')}    "
        f"Date: {str(data.get('created', '?')).replace('T', ' ')[:16]}",
        f"Duration {data.get('duration_s', 0):.0f} s    cycles {c['cycles']}    proper {c['proper']}    "
        f"compensatory {c['compensatory']}    unjudged {c.get('unjudged', 0)}    score {data.get('score', 0)}",
        f"Thresholds: tolerance {100 * s['tolerance_m']:.0f} cm, outside at most {100 * s['fraction_outside']:.0f} % "
        f"of a cycle ({s['time_outside_s']:.1f} s per reach)    difficulty {diff.get('before', '?')} -> "
        f"{diff.get('after', '?')}",
    ]


def results_table(data: dict) -> list[list[str]]:
    """Rows (label, value) of the session's key numbers."""
    cyc = data["cycles"]
    c = data["counts"]
    judged = [x for x in cyc if x["verdict"] != "unjudged"]
    rows = [["cycles judged", f"{len(judged)} of {c['cycles']}"],
            ["proper", f"{c['proper']}  ({_pct(c['proper'] / len(judged) if judged else None)})"],
            ["compensatory", f"{c['compensatory']}"],
            ["not judged (tracking)", f"{c.get('unjudged', 0)}"],
            ["score (points)", f"{data.get('score', 0)}"],
            ["success rate", _pct(data.get("success_rate"))],
            ["path accuracy (mean)", _pct(_mean(x.get("accuracy") for x in judged))],
            ["pace (mean)", _pct(_mean(x.get("pace") for x in judged))],
            ["smoothness (mean)", _pct(_mean(x.get("smoothness") for x in judged))]]
    dmax = _mean(x.get("max_displacement_m") for x in judged)
    rows.append(["max displacement (cycle mean)", "-" if dmax is None else f"{100 * dmax:.1f} cm"])
    lost = [e for e in data.get("stream_events", []) if e.get("status") == "lost"]
    if data.get("stream_events") is not None and data.get("source", {}).get("kind") == "lsl":
        rows.append(["sensor streams lost", f"{len(lost)} time(s)"])
    return rows


def truth_table(data: dict) -> tuple[list[str], list[list[str]]] | None:
    """(column labels, rows): the verdicts (columns) of the cycles of each truth label
    (rows), in simulation; None without truth labels."""
    labelled = [x for x in data["cycles"] if x.get("truth_label")]
    if not labelled:
        return None
    verdicts = ["proper", "compensatory", "unjudged"]
    heads = ["proper", "compens.", "not judged"]
    rows = []
    for label in ("proper", "compensatory", "transition"):
        of = [x for x in labelled if x["truth_label"] == label]
        if of:
            rows.append([label] + [str(sum(x["verdict"] == v for x in of)) for v in verdicts] + [str(len(of))])
    return ["truth \\ verdict"] + heads + ["all"], rows


def agreement_line(data: dict) -> str | None:
    a = data["counts"].get("agreement")
    if a is None:
        return None
    n = a["judged_against_truth"]
    share = f" ({100 * a['correct'] / n:.0f} %)" if n else ""
    return (f"Verdict = truth label in {a['correct']} of {n} judged proper/compensatory cycles{share}; "
            f"transition cycles are judged either way.")


def write_cycles_csv(path: str | os.PathLike, cycles: list[dict]) -> Path:
    """One row per cycle (CYCLE_COLUMNS; times s, distances m, shares 0..1), atomically."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CYCLE_COLUMNS)
    for c in cycles:
        w.writerow(["" if c.get(k) is None else c.get(k) for k in CYCLE_COLUMNS])
    return write_text_atomic(path, buf.getvalue())


def _table(ax, rows, col_labels=None, col_widths=None, fontsize=10, header_colour="#e8e8e8"):
    ax.axis("off")
    t = ax.table(cellText=rows, colLabels=col_labels, bbox=[0, 0, 1, 1], cellLoc="left", colWidths=col_widths,
                 edges="horizontal")
    t.auto_set_font_size(False)
    t.set_fontsize(fontsize)
    if col_labels is not None:
        for j in range(len(col_labels)):
            t[0, j].set_facecolor(header_colour)
            t[0, j].set_text_props(weight="bold")
    return t


def save_figure(fig, path: Path, close: bool = True) -> None:
    """Write ``fig`` to ``path`` (format from its ending) atomically; close it unless told not to."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip("."))
    if close:
        plt.close(fig)


def write_pdf(path: Path, figures: Iterable, title: str) -> Path:
    """One PDF page per figure of ``figures`` (each closed once written), atomically;
    returns the path."""
    from matplotlib.backends.backend_pdf import PdfPages

    with atomic_path(path) as tmp, PdfPages(tmp) as pdf:
        for fig in figures:
            pdf.savefig(fig)
            plt.close(fig)
        info = pdf.infodict()
        info["Title"] = title
    return Path(path)


def build_report(folder: str | os.PathLike) -> list[Path]:
    """Write the report figures (and cycles.csv) of a session folder; returns the figures' paths."""
    folder = Path(folder)
    data = read_session(folder)
    csv_path = folder / CSV_NAME
    if not csv_path.exists():
        raise FileNotFoundError(f"{csv_path}: missing tracking-state CSV")
    cols = read_tracking_csv(csv_path)
    out = folder / "report"
    out.mkdir(parents=True, exist_ok=True)
    write_cycles_csv(out / CYCLES_CSV, data["cycles"])
    paths = []
    reason = no_cycles_reason(data, cols)
    for name, fn, size in (("shoulder_top_view.png", lambda ax: plot_top_view(ax, data, cols), (6, 6)),
                           ("displacement.png", lambda ax: plot_displacement(ax, data, cols), (10, 4)),
                           ("scores.png", lambda ax: plot_scores(ax, data), (10, 4))):
        fig, ax = plt.subplots(figsize=size, dpi=110)
        if reason is None:
            fn(ax)
        else:
            ax.axis("off")
            ax.text(0.5, 0.5, "\n".join(__import__("textwrap").wrap(reason, 60)), ha="center", va="center",
                    transform=ax.transAxes, fontsize=12)
        fig.tight_layout()
        save_figure(fig, out / name)
        paths.append(out / name)
    page = summary_page(data, cols)
    save_figure(page, out / "summary.png", close=False)
    paths.append(out / "summary.png")
    paths.append(write_pdf(out / PDF_NAME, [page], title=f"Training session report - {data['settings']['name']}"))
    return paths


def no_cycles_reason(data: dict, cols: dict) -> str | None:
    """Why a session has no cycles to show ("calibration not completed: ..."), or None when
    it has cycles."""
    if data["cycles"]:
        return None
    cal = data.get("calibration") or {}
    n = len(cols.get("t", ()))
    span = float(cols["t"][-1] - cols["t"][0]) if n > 1 else 0.0
    if data.get("calibration_s") is None:
        if n == 0 and not cal.get("states"):
            why = "the tracker published no state at all (no sensor data reached the game)"
        elif cal.get("step") == "hold" and not data.get("nominal_shoulder"):
            why = (f"step 1 (sit upright, hold still) did not finish: {cal.get('hold_s', span):.1f} s of the hold, "
                   "no shoulder estimate to set the nominal position")
        else:
            status = cal.get("last_status") or (str(cols["status"][-1]) if n and "status" in cols else "?")
            why = (f"step 2 (keep moving) did not finish: tracking never reported OK in "
                   f"{cal.get('move_s', span):.1f} s (last status '{status}', progress "
                   f"{100 * float(cal.get('progress', 0.0)):.0f} %)")
        return f"No cycles: calibration not completed - {why}."
    return (f"No cycles: calibration completed after {data['calibration_s']:.1f} s, but the session ended after "
            f"{data.get('duration_s', 0.0):.1f} s of play, before the first complete cycle.")


def no_cycles_page(data: dict, reason: str):
    """The summary page of a session without cycles: the header and the reason."""
    import textwrap

    fig = plt.figure(figsize=(8.27, 11.69), dpi=100)
    fig.text(0.05, 0.975, "Training session report", fontsize=18, weight="bold", va="top")
    for i, line in enumerate(summary_lines(data)):
        fig.text(0.05, 0.945 - 0.017 * i, line, fontsize=9, va="top")
    fig.text(0.05, 0.84, "\n".join(textwrap.wrap(reason, 70)), fontsize=13, weight="bold", va="top",
             color="#b35900")
    fig.text(0.05, 0.72, "Nothing was judged or scored. Check the sensors and repeat the calibration\n"
             "(step 1: sit upright and hold still; step 2: keep moving the hand along the path).",
             fontsize=10, va="top")
    return fig


def summary_page(data: dict, cols: dict):
    """The one-page summary (A4 portrait): header, tables of the key numbers, three plots
    (a session without cycles: ``no_cycles_page``)."""
    reason = no_cycles_reason(data, cols)
    if reason is not None:
        return no_cycles_page(data, reason)
    fig = plt.figure(figsize=(8.27, 11.69), dpi=100)
    fig.text(0.05, 0.975, "Training session report", fontsize=18, weight="bold", va="top")
    for i, line in enumerate(summary_lines(data)):
        fig.text(0.05, 0.945 - 0.017 * i, line, fontsize=9, va="top")
    ax_res = fig.add_axes([0.05, 0.645, 0.42, 0.245])
    _table(ax_res, results_table(data), ["Result", "Value"], [0.66, 0.34], fontsize=9)
    truth = truth_table(data)
    x_r = 0.53
    if truth is not None:
        fig.text(x_r, 0.885, "Simulation: verdicts per truth label", fontsize=10, weight="bold", va="top")
        labels, rows = truth
        ax_tr = fig.add_axes([x_r, 0.86 - 0.026 * (len(rows) + 1), 0.43, 0.026 * (len(rows) + 1)])
        _table(ax_tr, rows, labels, [0.29, 0.15, 0.18, 0.24, 0.14], fontsize=8.5)
        line = agreement_line(data)
        if line:
            import textwrap

            fig.text(x_r, 0.84 - 0.026 * (len(rows) + 1), "\n".join(textwrap.wrap(line, 58)), fontsize=8.5,
                     va="top")
    fig.text(x_r, 0.66, f"Per-cycle records: report/{CYCLES_CSV}\nand session.json", fontsize=8.5, va="bottom",
             color="#444")
    ax1 = fig.add_axes([0.10, 0.375, 0.40, 0.225])
    plot_top_view(ax1, data, cols)
    ax1.set_title("Shoulder from above (relative to nominal)", fontsize=10)
    ax1.legend(loc="upper left", bbox_to_anchor=(1.04, 1.0), fontsize=8, markerscale=6, frameon=False)
    ax2 = fig.add_axes([0.08, 0.205, 0.64, 0.115])
    plot_displacement(ax2, data, cols)
    ax3 = fig.add_axes([0.08, 0.04, 0.58, 0.105])
    plot_scores(ax3, data)
    return fig
