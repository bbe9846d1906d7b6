"""The inertial evaluation's plots: Fig. 12 (cycle medians of the heading offset and of the
shoulder errors, with violin plots), the heading offset over time per subject, and the true
and estimated shoulder displacement over time per subject."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tracking.evaluation import metrics as M
from tracking.evaluation.inertial.runs import SubjectResult
from tracking.evaluation.inertial.summary import LABELS, CycleMedians, cycle_medians

COLOURS = {"proper": "tab:blue", "compensatory": "tab:red", "transition": "tab:gray"}


def write_figures(out: Path, results: list[SubjectResult]) -> None:
    """fig12.png, heading.png and shoulder.png in ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _fig12(plt, out / "fig12.png", results)
    _heading(plt, out / "heading.png", results)
    _shoulder(plt, out / "shoulder.png", results)


def _fig12(plt, path: Path, results: list[SubjectResult]) -> None:
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(2, 2, figsize=(13, 8), gridspec_kw={"width_ratios": [3, 1]})
    x0 = 0
    every: list[CycleMedians] = []
    for r in results:
        rows = cycle_medians(r)
        every += rows
        idx = np.arange(len(rows)) + x0
        est = np.array([x.heading_est_deg for x in rows])
        ax[0, 0].plot(idx, [x.heading_true_deg for x in rows], "k-", lw=1)
        ax[1, 0].plot(idx, [x.conventional_shoulder_cm for x in rows], "-", color="tab:orange", lw=1)
        hybrid = np.array([x.hybrid_shoulder_cm for x in rows])
        for l, c in COLOURS.items():
            m = np.array([x.label == l for x in rows], dtype=bool)
            ax[0, 0].plot(idx[m], est[m], ".", color=c, ms=4)
            ax[1, 0].plot(idx[m], hybrid[m], ".", color=c, ms=4)
        ax[0, 0].axvline(x0 - 0.5, color="0.8")
        ax[1, 0].axvline(x0 - 0.5, color="0.8")
        # the subject's name above the panel (inside it the curves would run over it)
        ax[0, 0].text(x0 + 0.5 * max(len(rows) - 1, 0), 1.01, r.subject, transform=ax[0, 0].get_xaxis_transform(),
                      ha="center", va="bottom", fontsize=9)
        x0 += len(rows)
    ax[0, 0].set_ylabel("heading offset (deg)\nline: true, dots: estimate")
    ax[1, 0].set_ylabel("shoulder error (cm)\ndots: hybrid, line: conventional")
    ax[1, 0].set_xlabel("cycle (all subjects, in order)")
    ax[0, 0].set_title("Figure 12: cycle medians, dots coloured by the cycle's true label", pad=16)
    handles = [Line2D([], [], ls="", marker=".", ms=8, color=COLOURS[l], label=l)
               for l in ("proper", "transition", "compensatory")]
    handles += [Line2D([], [], color="k", lw=1, label="true heading offset"),
                Line2D([], [], color="tab:orange", lw=1, label="conventional shoulder error")]
    fig.legend(handles=handles, loc="upper center", ncol=len(handles), fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, 1.0))

    def finite(column, label: str) -> np.ndarray:
        x = np.array([column(c) for c in every if c.label == label], dtype=float)
        return x[np.isfinite(x)]

    def violins(a, data: list[np.ndarray], ticks: list[str], ylabel: str) -> None:
        a.violinplot([x if len(x) else [np.nan] for x in data], showmedians=True)
        a.set_xticks([1, 2, 3, 4], ticks)
        a.set_ylabel(ylabel)

    violins(ax[0, 1], [finite(lambda c: c.heading_abs_err_deg, l) for l in LABELS]
            + [finite(lambda c: c.published_heading_abs_err_deg, l) for l in LABELS],
            ["def.\nprop", "def.\ncomp", "pub.\nprop", "pub.\ncomp"], "|heading error| (deg)")
    violins(ax[1, 1], [finite(lambda c: c.hybrid_shoulder_cm, l) for l in LABELS]
            + [finite(lambda c: c.conventional_shoulder_cm, l) for l in LABELS],
            ["hyb.\nprop", "hyb.\ncomp", "conv.\nprop", "conv.\ncomp"], "shoulder error (cm)")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _heading(plt, path: Path, results: list[SubjectResult]) -> None:
    """The heading offset over time, one subject per row."""
    fig, ax = plt.subplots(len(results), 1, figsize=(11, 1.2 + 2.2 * len(results)), squeeze=False)
    for a, r in zip(ax[:, 0], results):
        for name, c in (("default", "tab:green"), ("published", "tab:purple")):
            # each variant's own 6-D frame (their filter settings differ): its estimate and its truth
            v = r.variants[name]
            a.plot(v.t, np.degrees(M.unwrap_finite(v.heading.estimate)), color=c, lw=1, label=f"{name} estimate")
            a.plot(v.t, np.degrees(np.unwrap(v.heading.true)), "--", color="k" if name == "default" else "0.5",
                   lw=0.8, label=f"{name} true")
        a.set_ylabel(f"{r.subject} offset (deg)")
        a.legend(loc="upper left", fontsize=7, ncol=4)
    ax[-1, 0].set_xlabel("time (s)")
    ax[0, 0].set_title("Heading offset over time, each variant against its own truth\n"
                       "default and published run their 6-D filters with different settings (accelerometer\n"
                       "time constant, initial gyroscope-bias uncertainty): each has its own 6-D frame I, so their\n"
                       "true offsets (\"default true\", \"published true\") differ as the two frames drift apart",
                       fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _shoulder(plt, path: Path, results: list[SubjectResult]) -> None:
    """The shoulder's displacement from its nominal position over time, one subject per
    row: the truth, the default tracker (converged states) and the conventional method,
    with the 10 cm tolerance and the cycles shaded by their truth label."""
    fig, ax = plt.subplots(len(results), 1, figsize=(11, 1.2 + 2.2 * len(results)), squeeze=False)
    for a, r in zip(ax[:, 0], results):
        for c in r.cycles:
            a.axvspan(c.t_start, c.t_end, color=COLOURS.get(c.label, "tab:gray"), alpha=0.08, lw=0)
        d, conv = r.variants["default"], r.variants["conventional"]
        a.plot(d.t, 100 * d.true_displacement, color="k", lw=1.2, label="true")
        a.plot(d.t, 100 * np.where(d.ok, d.displacement, np.nan), color="tab:green", lw=1, label="default (hybrid)")
        a.plot(conv.t, 100 * conv.displacement, ":", color="tab:orange", lw=1, label="conventional")
        a.axhline(10.0, color="tab:red", lw=0.8, ls="--", label="tolerance 10 cm")
        a.set_ylabel(f"{r.subject}\ndisplacement (cm)")
        a.legend(loc="upper left", fontsize=8, ncol=4)
    ax[-1, 0].set_xlabel("time (s)")
    ax[0, 0].set_title("Shoulder displacement from the nominal position: truth and estimates "
                       "(cycles shaded blue proper, red compensatory)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
