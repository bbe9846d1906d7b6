"""The report's scores over the cycles (``scores.png`` and the summary page's two bottom
panels): points, path accuracy, pace and smoothness.

Up to ``MAX_CYCLE_BARS`` cycles every cycle is drawn (a bar of points per cycle, the three
scores as lines). A longer session (a 3-h session has ~2300 cycles: bars a fraction of a
pixel wide) is drawn in blocks of consecutive cycles (``cycle_blocks``; at most
``MAX_BLOCKS`` blocks of a round size, 2, 5, 10, 20, 50, ... cycles): per block the share of
its cycles of each verdict as stacked bars, the median of the points with its interquartile
range as a band over them (both on the 0..100 axis), and below, the median path accuracy,
pace and smoothness of the block's judged cycles with their interquartile ranges.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from game.i18n import N_, _
from game.report_style import LEGEND_PT, VERDICT_COLOURS, VERDICT_HATCH, VERDICT_WORDS, VERDICTS

# a cycle a bar up to here: on the summary page's 4.6-in panel (100 dpi) a bar is >= 4 px
MAX_CYCLE_BARS = 100
MAX_BLOCKS = 50
QUALITY = (("accuracy", N_("path accuracy"), "-o"), ("pace", N_("pace"), "--s"), ("smoothness", N_("smoothness"), ":^"))


def block_size(n_cycles: int, max_blocks: int = MAX_BLOCKS) -> int:
    """The smallest round number of cycles a block (1, 2, 5, 10, 20, 50, ...) that makes at
    most ``max_blocks`` blocks of ``n_cycles``."""
    need = max(1, math.ceil(n_cycles / max_blocks))
    decade = 1
    while True:
        for m in (1, 2, 5):
            if m * decade >= need:
                return m * decade
        decade *= 10


@dataclass(frozen=True)
class CycleBlocks:
    """Consecutive cycles in blocks of ``size`` (the last one may be shorter), arrays over
    blocks: ``first`` / ``last`` cycle index, ``centre`` (cycle index), ``n`` cycles,
    ``counts[verdict]`` cycles of that verdict, ``quartiles[key]`` (B, 3): 25th, 50th and
    75th percentile of the points (all cycles) or of a 0..1 score (judged cycles with a
    value; NaN where a block has none)."""

    size: int
    first: np.ndarray
    last: np.ndarray
    centre: np.ndarray
    n: np.ndarray
    counts: dict
    quartiles: dict


def _quartiles(values: list) -> np.ndarray:
    v = np.array([math.nan if x is None else float(x) for x in values], dtype=float)
    v = v[np.isfinite(v)]
    return np.percentile(v, [25, 50, 75]) if len(v) else np.full(3, np.nan)


def cycle_blocks(cycles: list[dict], size: int) -> CycleBlocks:
    """The cycles (session.json records, in order) in blocks of ``size`` consecutive ones."""
    groups = [cycles[i:i + size] for i in range(0, len(cycles), size)]
    first = np.array([g[0]["index"] for g in groups])
    last = np.array([g[-1]["index"] for g in groups])
    counts = {v: np.array([sum(c["verdict"] == v for c in g) for g in groups]) for v in VERDICTS}
    quartiles = {"points": np.array([_quartiles([c["points"] for c in g]) for g in groups])}
    for key, _label, _style in QUALITY:
        quartiles[key] = np.array([_quartiles([c.get(key) for c in g if c["verdict"] != "unjudged"])
                                   for g in groups])
    return CycleBlocks(size, first, last, (first + last) / 2.0, np.array([len(g) for g in groups]), counts,
                       quartiles)


def _legend(ax) -> None:
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=LEGEND_PT - 1, frameon=False, borderaxespad=0.0)


def plot_scores(ax_points, ax_quality, data: dict) -> None:
    """Two panels over the cycles, sharing the cycle axis (see the module): each cycle, or
    above ``MAX_CYCLE_BARS`` cycles the blocks of ``cycle_blocks``. Legends sit to the right."""
    cyc = data["cycles"]
    if not cyc:
        for ax in (ax_points, ax_quality):
            ax.axis("off")
        ax_points.text(0.5, 0.5, _("no completed cycles"), ha="center", transform=ax_points.transAxes)
        return
    if len(cyc) > MAX_CYCLE_BARS:
        _plot_blocks(ax_points, ax_quality, cycle_blocks(cyc, block_size(len(cyc))))
        return
    idx = [c["index"] for c in cyc]
    for v in VERDICTS:
        of = [c for c in cyc if c["verdict"] == v]
        if of:
            ax_points.bar([c["index"] for c in of], [c["points"] for c in of], color=VERDICT_COLOURS[v], alpha=0.85,
                          hatch=VERDICT_HATCH[v], edgecolor="#333333", lw=0.5,
                          label=_("points, {verdict}").format(verdict=_(VERDICT_WORDS[v])))
    comp = [c["index"] for c in cyc if c["verdict"] == "compensatory"]
    if comp:
        ax_points.plot(comp, [3] * len(comp), "x", color="black", ms=5, mew=1.2)
    ax_points.set_ylim(0, 105)
    ax_points.set_xlim(min(idx) - 0.6, max(idx) + 0.6)
    ax_points.set_ylabel(_("points"))
    ax_points.set_title(_("Scores per cycle"))
    ax_points.tick_params(labelbottom=False)
    _legend(ax_points)
    for key, label, style in QUALITY:
        ax_quality.plot(idx, [math.nan if c.get(key) is None else float(c[key]) for c in cyc], style, ms=4, lw=1.2,
                        label=_(label))
    ax_quality.set_ylim(0, 1.05)
    ax_quality.set_xlim(min(idx) - 0.6, max(idx) + 0.6)
    ax_quality.set_ylabel(_("score 0..1"))
    ax_quality.set_xlabel(_("cycle"))
    ax_quality.xaxis.set_major_locator(MaxNLocator(integer=True))  # cycles are counted: no "2.5"
    _legend(ax_quality)


def _plot_blocks(ax_points, ax_quality, b: CycleBlocks) -> None:
    width = 0.9 * b.size
    left = b.first - 0.5 + 0.05 * b.size  # a block's bar spans its cycles, a small gap between blocks
    bottom = np.zeros(len(b.n))
    for v in VERDICTS:
        share = 100.0 * b.counts[v] / b.n
        if share.any():
            ax_points.bar(left, share, width=width * b.n / b.size, bottom=bottom, align="edge",
                          color=VERDICT_COLOURS[v], alpha=0.45, hatch=VERDICT_HATCH[v], edgecolor="#333333", lw=0.4,
                          label=_("{verdict} (%)").format(verdict=_(VERDICT_WORDS[v])))
            bottom = bottom + share
    q = b.quartiles["points"]
    ax_points.fill_between(b.centre, q[:, 0], q[:, 2], color="#1f4fbf", alpha=0.25, lw=0)  # the title says
    ax_points.plot(b.centre, q[:, 1], "-", color="#1f4fbf", lw=1.6, label=_("points, median"))
    span = (b.first[0] - 0.5, b.last[-1] + 0.5)
    ax_points.set_ylim(0, 105)
    ax_points.set_xlim(*span)
    ax_points.set_ylabel(_("points / %"))
    ax_points.set_title(_("Scores per block of {n} cycles (line: median, band: middle half)").format(n=b.size))
    ax_points.tick_params(labelbottom=False)
    _legend(ax_points)
    for (key, label, style), colour in zip(QUALITY, plt.rcParams["axes.prop_cycle"].by_key()["color"]):
        q = b.quartiles[key]
        ax_quality.fill_between(b.centre, q[:, 0], q[:, 2], color=colour, alpha=0.15, lw=0)
        ax_quality.plot(b.centre, q[:, 1], style, color=colour, ms=3, lw=1.2,
                        label=_(label))
    ax_quality.set_ylim(0, 1.05)
    ax_quality.set_xlim(*span)
    ax_quality.set_ylabel(_("score 0..1"))
    ax_quality.set_xlabel(_("cycle"))
    ax_quality.xaxis.set_major_locator(MaxNLocator(integer=True))
    _legend(ax_quality)
