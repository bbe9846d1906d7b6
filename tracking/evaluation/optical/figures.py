"""The optical evaluation's plots: Fig. 13 (error box plots per dataset, paper vs improved
pipeline) and Figs. 14-17 (marker-drift sensitivity per dataset)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tracking.evaluation.optical.runs import DatasetRun
from tracking.evaluation.optical.sensitivity import DriftSensitivity

FIGURE_NUMBER = {"SAbAd": 14, "SFE": 15, "SIR": 16, "COMB": 17}


def write_figures(out: Path, results: dict[str, DatasetRun], sens: dict[str, dict[str, DriftSensitivity]]) -> None:
    """fig13_boxplots.png and fig14_SAbAd.png .. fig17_COMB.png in ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(16, 4))
    specs = [(lambda e: e.e_m0, 1000, "m0 position error (mm)"), (lambda e: e.e_m1, 1000, "m1 position error (mm)"),
             (lambda e: e.e_pos, 1000, "arm position error (mm)"),
             (lambda e: e.e_ori, 180 / np.pi, "arm orientation error (deg)")]
    for ax, (errors, scale, label) in zip(axes, specs):
        data, labels = [], []
        for name, r in results.items():
            for p in ("paper", "improved"):
                data.append(np.asarray(errors(r.pipelines[p]), float) * scale)
                labels.append(f"{name}\n{p}")
        ax.boxplot(data, showfliers=False)
        ax.set_xticks(range(1, len(labels) + 1), labels, rotation=90, fontsize=7)
        ax.set_title(label, fontsize=9)
    fig.suptitle("Fig. 13: estimation errors per dataset (paper vs improved pipeline)")
    fig.tight_layout()
    fig.savefig(out / "fig13_boxplots.png", dpi=100)
    plt.close(fig)
    for name, s in sens.items():
        fig, axes = plt.subplots(2, 2, figsize=(10, 8))
        for qn, d in s.items():
            q = d.q_m * 1000
            axes[0, 0].plot(q, d.e_pos_m * 1000, label=qn)
            axes[0, 1].plot(q, np.degrees(d.e_ori_rad), label=qn)
            axes[1, 0].plot(q, d.s_pos, label=qn)
            axes[1, 1].plot(q, d.s_ori, label=qn)
        for ax, yl in zip(axes.flat, ("(a) arm position error (mm)", "(b) arm orientation error (deg)",
                                      "(c) S position", "(d) S orientation")):
            ax.set_xlabel("marker translation q (mm)")
            ax.set_ylabel(yl)
            ax.legend(fontsize=7)
        fig.suptitle(f"Fig. {FIGURE_NUMBER[name]}: sensitivity, {name}")
        fig.tight_layout()
        fig.savefig(out / f"fig{FIGURE_NUMBER[name]}_{name}.png", dpi=90)
        plt.close(fig)
