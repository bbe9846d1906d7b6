"""The optical evaluation's tables (table5.md, table6.md with the calibration and the
rendered drift check) and sensitivity.csv."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tracking.evaluation import reference as ref
from tracking.evaluation.optical.errors import rms
from tracking.evaluation.optical.runs import PIPELINES, CalibrationReport, DatasetRun
from tracking.evaluation.optical.sensitivity import DriftCheck, DriftSensitivity
from tracking.evaluation.tables import Table


def _stats(x, scale) -> tuple[float, float]:
    """RMS and SD of ``x`` * ``scale`` (NaN when empty)."""
    x = np.asarray(x, float) * scale
    return (rms(x), float(np.std(x))) if x.size else (float("nan"), float("nan"))


def _rms_sd(x, scale) -> str:
    a, s = _stats(x, scale)
    return f"{a:.2f} ({s:.2f})"


def table5(results: dict[str, DatasetRun]) -> str:
    """Table 5: marker position RMS (SD) per dataset and pipeline, beside the article's."""
    rows = []
    for name, r in results.items():
        cells = [_rms_sd(e, 1000) for p in ("paper", "improved", "rgb_only")
                 for e in (r.pipelines[p].e_m0, r.pipelines[p].e_m1)]
        article = ref.OPTICAL_MARKER_RMS_MM[name]
        rows.append([name] + cells + [f"{article.m0:.2f} / {article.m1:.2f}"])
    table = Table(["dataset", "paper m0", "paper m1", "improved m0", "improved m1", "RGB-only m0", "RGB-only m1",
                   "paper (article) m0 / m1"], rows)
    return "# Table 5: marker position RMS (SD) in E, mm\n\n" + table.markdown()


def table6(results: dict[str, DatasetRun], ideal: dict, calibration: CalibrationReport,
           drift: dict[str, DriftCheck], sens_sfe: dict[str, DriftSensitivity]) -> str:
    """Table 6: the arm pose error per dataset and pipeline, the paper's pipeline with ideal
    cameras (``ideal``: its ``PipelineErrors`` per dataset), the article's figures, the
    calibration, and the rendered 20 mm drift of SFE (``drift``) against its transform-error
    version (``sens_sfe``)."""
    rows = []
    for name, r in results.items():
        for p in PIPELINES + ("improved_gh_calibrated",):
            e = r.pipelines[p]
            gh = ", ".join(f"{v:.2f}" for v in e.gh_rms_deg or [])
            rows.append([name, p, _rms_sd(e.e_pos, 1000), _rms_sd(np.degrees(e.e_ori), 1), gh,
                         f"{100 * e.valid_fraction:.1f} %"])
    for name, e in ideal.items():
        m0, _ = _stats(e.e_m0, 1000)
        m1, _ = _stats(e.e_m1, 1000)
        rows.append([name, "paper, ideal cameras (check)", _rms_sd(e.e_pos, 1000), _rms_sd(np.degrees(e.e_ori), 1),
                     f"markers m0 {m0:.2f} / m1 {m1:.2f} mm", f"{100 * e.valid_fraction:.1f} %"])
    pose = Table(["dataset", "pipeline", "position mm", "orientation deg", "GH angles RMS (alpha, beta, gamma) deg",
                  "frames with pose"], rows)
    rendered = Table(["q", "rendered: position mm", "rendered: orientation deg", "transform error: position mm",
                      "transform error: orientation deg", "rendered frames (failures)"],
                     [[qn, f"{d.e_pos_mm:.2f}", f"{d.e_ori_deg:.2f}", f"{1000 * sens_sfe[qn].e_pos_m[-1]:.2f}",
                       f"{np.degrees(sens_sfe[qn].e_ori_rad[-1]):.2f}", f"{d.frames} ({', '.join(d.failures) or '-'})"]
                      for qn, d in drift.items()])
    return ("# Table 6: upper-arm pose error in the m0 frame, RMS (SD)\n\n" + pose.markdown()
            + f"\nArticle (mean of datasets): position {ref.OPTICAL_ARM_POSITION_RMS_MM:.2f} mm, orientation "
              f"{ref.OPTICAL_ARM_ORIENTATION_RMS_DEG:.2f} deg.\n\n"
            + "Calibration: " + ", ".join(f"{k} = {v:.3g}" for k, v in calibration.as_dict().items()) + "\n"
            + "\nDrift of 20 mm with the marker moved in the rendered scene (SFE, improved pipeline) "
              "vs the equivalent transform error used for Figs. 14-17:\n\n" + rendered.markdown()
            + "\nA marker moved 20 mm along +Z of the GH CS (q3) or -X / -Z of the elbow CS (q4, q6) sinks "
              "into the simulated body and is not seen: only the transform-error version exists for those.\n")


def write_sensitivity_csv(path: Path, sens: dict[str, dict[str, DriftSensitivity]]) -> None:
    """Figs. 14-17 as numbers: per dataset, q_j and level, the arm errors (mm, deg) and S."""
    with open(path, "w") as f:
        f.write("dataset,q,q_mm,e_pos_mm,e_ori_deg,S_pos,S_ori\n")
        for name, s in sens.items():
            for qn, d in s.items():
                for i, q in enumerate(d.q_m):
                    f.write(f"{name},{qn},{1000 * q:.0f},{1000 * d.e_pos_m[i]:.4f},"
                            f"{np.degrees(d.e_ori_rad[i]):.4f},{d.s_pos[i]:.4f},{d.s_ori[i]:.4f}\n")
