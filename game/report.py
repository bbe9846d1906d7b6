"""Session report: PNG figures and a one-page summary, built from the session files only.

Figures (into ``<session>/report/``):

- ``shoulder_top_view.png``: the estimated shoulder path seen from above relative to the
  nominal position (cm), the tolerance circle, samples coloured by their cycle's verdict
  (and the true shoulder in simulation);
- ``displacement.png``: shoulder displacement over time with the tolerance, each cycle
  shaded by its verdict (truth label marked in simulation);
- ``scores.png``: points, path accuracy, pace and smoothness over the cycles (a long
  session's in blocks of cycles: ``game.report_scores``);
- ``summary.png``: one A4 page: the key numbers as tables (verdict counts, scores, and in
  simulation the verdicts against the truth labels), then the three plots;
- ``report.pdf``: the summary page as PDF;
- ``cycles.csv``: one row per cycle (the per-cycle records of session.json), for a
  spreadsheet; the summary page does not list cycles one by one.

Every file is written atomically (``tracking.io.atomic``): a crash leaves the old file or the new one.
Figures and the PDF are rendered in memory and then written in one step, so that a kill
while the report is built leaves no temporary image behind (and the temporaries of an
older killed build are removed when the report is built again).

``python main.py report DIR`` rebuilds them from ``session.json`` and ``tracking.csv``.
"""
from __future__ import annotations

import csv
import io
import math
import os
import textwrap
from pathlib import Path
from typing import Iterable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tracking.io.atomic import remove_stale_temporaries, write_bytes_atomic, write_text_atomic  # noqa: E402
from game.feedback import warning_delay_text  # noqa: E402
from game.i18n import _, number  # noqa: E402
from game.report_scores import plot_scores  # noqa: E402
from game.report_style import (TRUTH_COLOURS, TRUTH_WORDS, LEGEND_PT, VERDICT_COLOURS, VERDICT_HATCH,  # noqa: E402
                               VERDICT_MARKERS, VERDICT_WORDS)
from game.session import CSV_NAME, no_cycles_reason, read_session, read_tracking_csv  # noqa: E402

FIGURES = ("shoulder_top_view.png", "displacement.png", "scores.png", "summary.png")
PDF_NAME = "report.pdf"
CYCLES_CSV = "cycles.csv"
CYCLE_COLUMNS = ("index", "t_start", "t_end", "verdict", "reason", "time_outside_s", "fraction_outside",
                 "max_displacement_m", "mean_path_distance_m", "accuracy", "pace", "normalized_jerk", "sparc", "smoothness",
                 "points", "longest_outside_s", "idle_s", "truth_label", "truth_fraction_outside", "truth_max_displacement_m")


# the tracking.csv columns the report reads (status: why a session without cycles has none)
REPORT_COLUMNS = ("t", "status", "shoulder_x", "shoulder_y", "nominal_x", "nominal_y", "displacement",
                  "truth_shoulder_x", "truth_shoulder_y", "truth_displacement")


# samples a line is drawn with at most: a figure is ~1100 px wide, so a longer session's
# line (3 h: 270 000 states) is drawn as its envelope, which looks the same at a fraction of
# the memory and time; sessions up to ~13 min (25 states/s) are drawn sample for sample
MAX_LINE_POINTS = 20000


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_LINE_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) as they are when at most ``max_points`` long, else the samples a line drawn
    through them shows: of each of ``max_points // 2`` consecutive runs of equal length, its
    lowest and its highest sample in time order (the run's first sample as NaN where the
    whole run is NaN: a gap stays a gap). A subset of the samples, never a new value."""
    n = len(y)
    if n <= max_points:
        return t, y
    runs = max_points // 2
    k = -(-n // runs)  # samples a run (the last one shorter)
    padded = np.full(runs * k, np.nan)
    padded[:n] = y
    block = padded.reshape(runs, k)
    gap = np.isnan(block)
    lo = np.where(gap, np.inf, block).argmin(axis=1)
    hi = np.where(gap, -np.inf, block).argmax(axis=1)
    start = np.arange(runs) * k
    keep = np.column_stack([start + np.minimum(lo, hi), start + np.maximum(lo, hi)])
    keep = np.unique(keep[keep < n])  # in time order; a run of one sample or a flat run: once
    return t[keep], y[keep]


def _thinned(xy: np.ndarray, max_points: int = MAX_LINE_POINTS) -> np.ndarray:
    """Every k-th point of a path (N, 2) so that at most ``max_points`` are drawn."""
    return xy[::max(1, -(-len(xy) // max_points))]


def _cycle_of_samples(t: np.ndarray, cycles: list[dict]) -> list[str | None]:
    verdict = np.full(t.shape, None, dtype=object)
    for c in cycles:
        verdict[(t >= c["t_start"]) & (t < c["t_end"])] = c["verdict"]
    return verdict


def plot_top_view(ax, data: dict, cols: dict, legend_below: bool = True) -> None:
    """The shoulder from above relative to the nominal position, cm: proper cycles as
    green dots, compensatory as orange crosses (shape and colour), the tolerance circle.
    The legend goes below the plot (legend_below) or to its right, never over the data."""
    tol = 100 * data["settings"]["tolerance_m"]
    nominal = np.column_stack([cols[f"nominal_{a}"] for a in "xy"])
    shoulder = np.column_stack([cols[f"shoulder_{a}"] for a in "xy"])
    d = 100 * (shoulder - nominal)
    verdict = _cycle_of_samples(cols["t"], data["cycles"])
    if "truth_shoulder_x" in cols and np.isfinite(cols["truth_shoulder_x"]).any():
        truth = 100 * (np.column_stack([cols["truth_shoulder_x"], cols["truth_shoulder_y"]]) - nominal)
        truth = _thinned(truth)
        ax.plot(truth[:, 0], truth[:, 1], color="#555555", lw=0.6, alpha=0.6, label=_("true shoulder (simulation)"))
    labels = {"proper": _("estimate, proper cycles (dots)"),
              "compensatory": _("estimate, compensatory cycles (crosses)"),
              None: _("estimate, calibration / lead-in")}
    for v in (None, "proper", "compensatory"):
        m = np.array([x == v for x in verdict])
        if m.any():
            step = max(1, int(m.sum()) // 1500)  # a marker every few samples: the shapes stay apart
            ax.plot(d[m, 0][::step], d[m, 1][::step], VERDICT_MARKERS[v], ms=2.5 if v != "compensatory" else 3.5,
                    mew=0.8, color=VERDICT_COLOURS[v], label=labels[v], ls="none")
    ax.add_patch(plt.Circle((0, 0), tol, facecolor="#999999", edgecolor="#444444", ls="--", alpha=0.35,
                            label=_("tolerance {value} cm").format(value=number(tol, 0))))
    ax.plot([0], [0], "+", color="black", ms=14, mew=2)
    ax.set_aspect("equal")
    ax.set_xlabel(_("x (right) [cm]"))
    ax.set_ylabel(_("y (forward) [cm]"))
    ax.set_title(_("Shoulder seen from above, relative to nominal"))
    if legend_below:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=LEGEND_PT, markerscale=3, ncol=1,
                  frameon=False)
    else:
        ax.legend(loc="upper left", bbox_to_anchor=(1.04, 1.0), fontsize=LEGEND_PT - 1, markerscale=3, frameon=False)


def plot_displacement(ax, data: dict, cols: dict) -> None:
    tol = 100 * data["settings"]["tolerance_m"]
    for c in data["cycles"]:
        ax.axvspan(c["t_start"], c["t_end"], facecolor=VERDICT_COLOURS.get(c["verdict"], "#888"), alpha=0.22, lw=0,
                   hatch=VERDICT_HATCH.get(c["verdict"], ""), edgecolor="#00000040")
    labelled = [c for c in data["cycles"] if c.get("truth_label")]
    for c in labelled:  # the truth label of each cycle: a strip along the top edge
        ax.axvspan(c["t_start"], c["t_end"], ymin=0.95, ymax=1.0, color=TRUTH_COLOURS.get(c["truth_label"], "#888"),
                   lw=0)
    ax.plot(*envelope(cols["t"], 100 * cols["displacement"]), lw=0.8, color="#1f4fbf", label=_("estimated"))
    if "truth_displacement" in cols and np.isfinite(cols["truth_displacement"]).any():
        ax.plot(*envelope(cols["t"], 100 * cols["truth_displacement"]), lw=0.6, color="#555", alpha=0.7,
                label=_("true (simulation)"))
    ax.axhline(tol, color="#d00", ls="--", lw=1, label=_("tolerance {value} cm").format(value=number(tol, 0)))
    top = np.nanmax(100 * cols["displacement"]) if np.isfinite(cols["displacement"]).any() else tol
    ax.set_ylim(0, 1.15 * max(top, tol))  # head room for the truth strip
    ax.set_xlabel(_("time [s]"))
    ax.set_ylabel(_("displacement [cm]"))
    ax.set_title(_("Shoulder displacement over time"))
    handles = displacement_legend_handles(ax, data)
    # the page's right margin is ~36 characters away: longer labels wrap
    ax.legend(handles=handles, labels=[textwrap.fill(h.get_label(), 36) for h in handles], loc="upper left",
              bbox_to_anchor=(1.01, 1.0), fontsize=LEGEND_PT - 1, frameon=False, borderaxespad=0.0)


def _verdict_patch(v: str, label: str, alpha: float) -> plt.Rectangle:
    return plt.Rectangle((0, 0), 1, 1, facecolor=VERDICT_COLOURS[v], alpha=alpha, hatch=VERDICT_HATCH[v],
                         edgecolor="#333333", label=label)


def displacement_legend_handles(ax, data: dict) -> list:
    """The displacement plot's legend entries: its lines, the cycle shading per verdict
    (colour and hatching), and the truth strip's colour per truth label present."""
    cyc = data["cycles"]
    handles, _labels = ax.get_legend_handles_labels()
    handles += [_verdict_patch(v, _("{verdict} cycle (shading)").format(verdict=_(VERDICT_WORDS[v])), 0.35)
                for v in ("proper", "compensatory", "unjudged") if any(c["verdict"] == v for c in cyc)]
    handles += [plt.Rectangle((0, 0), 1, 1, color=TRUTH_COLOURS[lab],
                              label=_("truth: {label} (top strip)").format(label=_(TRUTH_WORDS[lab])))
                for lab in TRUTH_COLOURS if any(c.get("truth_label") == lab for c in cyc)]
    return handles


def _num(v) -> float:
    return math.nan if v is None else float(v)


def _mean(values) -> float | None:
    v = np.array([_num(x) for x in values], dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if len(v) else None


def _pct(x: float | None) -> str:
    return "-" if x is None else _("{value} %").format(value=number(100 * x, 0))


def threshold_text(data: dict) -> str:
    """The therapist's rule in force, with the warning delay the screen showed (one number)."""
    s = data["settings"]
    cyclic = data.get("level", {}).get("kind") != "reaching"
    rule = (_("tolerance {tol} cm, outside at most {frac} % of a cycle") if cyclic
            else _("tolerance {tol} cm, outside at most {time} s a reach")).format(
        tol=number(100 * s["tolerance_m"], 0), frac=number(100 * s["fraction_outside"], 0),
        time=number(s["time_outside_s"], 1))
    delay = data.get("warning_delay_s")
    return rule if delay is None else f"{rule}, {warning_delay_text(delay)}"


def summary_lines(data: dict) -> list[str]:
    """The header lines of the summary page (patient, exercise, date; counts; thresholds)."""
    c = data["counts"]
    s = data["settings"]
    diff = data.get("difficulty", {})
    level = data.get("level", {})
    return [
        _("Patient: {name}    Exercise: {level}    Date: {date}").format(
            name=s.get("name", "?"), level=_(level.get("title") or level.get("name", "?")),
            date=str(data.get("created", "?")).replace("T", " ")[:16]),
        _("Duration {t} s    cycles {cycles}    proper {proper}    compensatory {compensatory}    "
          "not judged {unjudged}    score {score}").format(
            t=number(data.get("duration_s", 0), 0), cycles=c["cycles"], proper=c["proper"],
            compensatory=c["compensatory"], unjudged=c.get("unjudged", 0), score=data.get("score", 0)),
        _("Thresholds: {rule}    difficulty {before} -> {after}").format(
            rule=threshold_text(data), before=diff.get("before", "?"), after=diff.get("after", "?")),
    ]


def results_table(data: dict) -> list[list[str]]:
    """Rows (label, value) of the session's key numbers."""
    cyc = data["cycles"]
    c = data["counts"]
    judged = [x for x in cyc if x["verdict"] != "unjudged"]
    rows = [[_("cycles judged"), _("{n} of {of}").format(n=len(judged), of=c["cycles"])],
            [_("proper"), f"{c['proper']}  ({_pct(c['proper'] / len(judged) if judged else None)})"],
            [_("compensatory"), f"{c['compensatory']}"],
            [_("not judged (tracking)"), f"{c.get('unjudged', 0)}"],
            [_("score (points)"), f"{data.get('score', 0)}"],
            [_("success rate"), _pct(data.get("success_rate"))],
            [_("path accuracy (mean)"), _pct(_mean(x.get("accuracy") for x in judged))],
            [_("pace (mean)"), _pct(_mean(x.get("pace") for x in judged))],
            [_("smoothness (mean)"), _pct(_mean(x.get("smoothness") for x in judged))]]
    dmax = _mean(x.get("max_displacement_m") for x in judged)
    rows.append([_("max displacement (cycle mean)"),
                 "-" if dmax is None else _("{value} cm").format(value=number(100 * dmax, 1))])
    lost = [e for e in data.get("stream_events", []) if e.get("status") == "lost"]
    if data.get("stream_events") is not None and data.get("source", {}).get("kind") == "lsl":
        rows.append([_("sensor streams lost"), _("{n} time(s)").format(n=len(lost))])
    return rows


def truth_table(data: dict) -> tuple[list[str], list[list[str]]] | None:
    """(column labels, rows): the verdicts (columns) of the cycles of each truth label
    (rows), in simulation; None without truth labels."""
    labelled = [x for x in data["cycles"] if x.get("truth_label")]
    if not labelled:
        return None
    verdicts = ["proper", "compensatory", "unjudged"]
    heads = [_("proper"), _("compens."), _("not judged")]
    rows = []
    for label in ("proper", "compensatory", "transition"):
        of = [x for x in labelled if x["truth_label"] == label]
        if of:
            rows.append([_(TRUTH_WORDS[label])] + [str(sum(x["verdict"] == v for x in of)) for v in verdicts]
                        + [str(len(of))])
    return [_("truth \\ verdict")] + heads + [_("all")], rows


def agreement_line(data: dict) -> str | None:
    a = data["counts"].get("agreement")
    if a is None:
        return None
    n = a["judged_against_truth"]
    share = f" ({_pct(a['correct'] / n)})" if n else ""
    return _("Verdict = truth label in {correct} of {n} judged proper/compensatory cycles{share}; "
             "transition cycles are judged either way.").format(correct=a["correct"], n=n, share=share)


def write_cycles_csv(path: str | os.PathLike, cycles: list[dict]) -> Path:
    """One row per cycle (CYCLE_COLUMNS; times s, distances m, shares 0..1), atomically."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CYCLE_COLUMNS)
    for c in cycles:
        w.writerow(["" if c.get(k) is None else c.get(k) for k in CYCLE_COLUMNS])
    return write_text_atomic(path, buf.getvalue())


def _table(ax, rows, col_labels=None, col_widths=None, fontsize=10, header_colour="#e8e8e8"):
    """A table filling ``ax``; col_widths: shares of its width, None: each column as wide as
    its longest text needs (the German words are longer), scaled together to the width."""
    ax.axis("off")
    t = ax.table(cellText=rows, colLabels=col_labels, bbox=[0, 0, 1, 1], cellLoc="left", colWidths=col_widths,
                 edges="horizontal")
    t.auto_set_font_size(False)
    t.set_fontsize(fontsize)
    if col_widths is None:
        t.auto_set_column_width(list(range(len(rows[0]))))
    if col_labels is not None:
        for j in range(len(col_labels)):
            t[0, j].set_facecolor(header_colour)
            t[0, j].set_text_props(weight="bold")
    return t


def save_figure(fig, path: Path, close: bool = True) -> None:
    """Write ``fig`` to ``path`` (format from its ending): rendered in memory, then written
    atomically; close it unless told not to."""
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip("."))
    write_bytes_atomic(path, buf.getvalue())
    if close:
        plt.close(fig)


def write_pdf(path: Path, figures: Iterable, title: str) -> Path:
    """One PDF page per figure of ``figures`` (each closed once written), atomically;
    returns the path."""
    from matplotlib.backends.backend_pdf import PdfPages

    buf = io.BytesIO()
    with PdfPages(buf) as pdf:  # rendered in memory, written in one step
        for fig in figures:
            pdf.savefig(fig)
            plt.close(fig)
        info = pdf.infodict()
        info["Title"] = title
    return write_bytes_atomic(path, buf.getvalue())


def _figure(size: tuple[float, float], draw, reason: str | None, panels: int = 1):
    """A figure of one plot (``panels`` stacked axes passed to ``draw``), or the reason why
    there is nothing to plot."""
    fig, axes = plt.subplots(panels, 1, figsize=size, dpi=110, sharex=panels > 1, squeeze=False,
                             layout="constrained")
    axes = list(axes[:, 0])
    if reason is None:
        draw(*axes)
    else:
        for ax in axes:
            ax.axis("off")
        axes[0].text(0.5, 0.5, "\n".join(textwrap.wrap(reason, 60)), ha="center", va="center",
                     transform=axes[0].transAxes, fontsize=12)
    return fig


def build_report(folder: str | os.PathLike) -> list[Path]:
    """Write the report figures (and cycles.csv) of a session folder in the current
    language (``game.i18n``); returns the figures' paths."""
    folder = Path(folder)
    data = read_session(folder)
    csv_path = folder / CSV_NAME
    if not csv_path.exists():
        raise FileNotFoundError(f"{csv_path}: missing tracking-state CSV")
    cols = read_tracking_csv(csv_path, REPORT_COLUMNS)  # what it draws: a 3-h session's states are 270 000
    out = folder / "report"
    out.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(out)  # what a build killed mid-write left
    write_cycles_csv(out / CYCLES_CSV, data["cycles"])
    paths = []
    reason = no_cycles_reason(data, cols)
    for name, fig in (("shoulder_top_view.png", _figure((6, 7.4), lambda ax: plot_top_view(ax, data, cols), reason)),
                      ("displacement.png", _figure((10, 4), lambda ax: plot_displacement(ax, data, cols), reason)),
                      ("scores.png", _figure((10, 5), lambda a, b: plot_scores(a, b, data), reason, panels=2))):
        save_figure(fig, out / name)
        paths.append(out / name)
    page = summary_page(data, cols)
    save_figure(page, out / "summary.png", close=False)
    paths.append(out / "summary.png")
    paths.append(write_pdf(out / PDF_NAME, [page], title=_("Training session report - {name}").format(
        name=data["settings"]["name"])))
    return paths




NBSP = "\u00a0"  # a space textwrap does not break at


def _page_header(fig, data: dict) -> None:
    """Title and the summary lines (wrapped to the page width, at most four lines)."""
    fig.text(0.05, 0.975, _("Training session report"), fontsize=18, weight="bold", va="top")
    # wrapped only between the line's groups (four spaces apart), never inside one ("difficulty 5 -> 4")
    lines = [w.replace(NBSP, " ") for line in summary_lines(data)
             for w in textwrap.wrap("    ".join(g.replace(" ", NBSP) for g in line.split("    ")), 112)][:4]
    for i, line in enumerate(lines):
        fig.text(0.05, 0.947 - 0.016 * i, line, fontsize=9, va="top")


def no_cycles_page(data: dict, reason: str):
    """The summary page of a session without cycles: the header and the reason."""
    fig = plt.figure(figsize=(8.27, 11.69), dpi=100)
    _page_header(fig, data)
    fig.text(0.05, 0.84, "\n".join(textwrap.wrap(reason, 70)), fontsize=13, weight="bold", va="top",
             color="#b35900")
    fig.text(0.05, 0.72, "\n".join(textwrap.wrap(_(
        "Nothing was judged or scored. Check the sensors and repeat the calibration (step 1: sit upright and hold "
        "still; step 2: keep moving the hand along the path)."), 90)), fontsize=10, va="top")
    return fig


def summary_page(data: dict, cols: dict):
    """The one-page summary (A4 portrait): header, tables of the key numbers, three plots
    (a session without cycles: ``no_cycles_page``)."""
    reason = no_cycles_reason(data, cols)
    if reason is not None:
        return no_cycles_page(data, reason)
    fig = plt.figure(figsize=(8.27, 11.69), dpi=100)
    _page_header(fig, data)
    ax_res = fig.add_axes([0.05, 0.655, 0.42, 0.22])
    _table(ax_res, results_table(data), [_("Result"), _("Value")], fontsize=9.5)
    truth = truth_table(data)
    x_r, y_text, notes = 0.53, 0.875, []
    if truth is not None:
        fig.text(x_r, 0.875, _("Simulation: verdicts per truth label"), fontsize=10, weight="bold", va="top")
        labels, rows = truth
        ax_tr = fig.add_axes([x_r - 0.02, 0.85 - 0.026 * (len(rows) + 1), 0.47, 0.026 * (len(rows) + 1)])
        _table(ax_tr, rows, labels, fontsize=8.5)
        y_text = 0.83 - 0.026 * (len(rows) + 1)
        line = agreement_line(data)
        notes = textwrap.wrap(line, 52) + [""] if line else []
    # one text, so that the lines stack however many the language wraps the agreement into
    notes += textwrap.wrap(_("Per-cycle records: report/{csv} and session.json").format(csv=CYCLES_CSV), 52)
    fig.text(x_r, y_text, "\n".join(notes), fontsize=9, va="top", color="#222")
    ax1 = fig.add_axes([0.10, 0.40, 0.36, 0.215])
    plot_top_view(ax1, data, cols, legend_below=False)
    ax1.set_title(_("Shoulder from above (relative to nominal)"), fontsize=10)
    ax2 = fig.add_axes([0.08, 0.225, 0.56, 0.11])
    plot_displacement(ax2, data, cols)
    ax3 = fig.add_axes([0.08, 0.105, 0.56, 0.065])
    ax4 = fig.add_axes([0.08, 0.035, 0.56, 0.06], sharex=ax3)
    plot_scores(ax3, ax4, data)
    return fig
