"""The self-calibrating tracker's acceptance matrix (issue 12): ``python main.py evaluate acceptance``.

    python main.py evaluate acceptance --groups tape,placement,bias,profiles,default \\
        --subjects S1,S2,S3,S4,S5 --seeds 0,1,2 --json FILE [--jobs N]

Each case is a sensor-file overlay (written to a temporary TOML), a behaviour profile and a
level; every (case, subject, seed) runs the default tracker only (``evaluate_subject`` of
``tracking.evaluation.inertial.runs`` with ``variants=("default",)``). Per run it reports the
shoulder and heading medians over the OK states of proper and of compensatory cycles (cm,
deg), the heading median over all OK states, the first convergence after the motion starts
(s), the cycles judged right / judged / unjudged, and per case the worst subject and the
pooled shoulder and heading medians. The goals of issue 12 are beside them (``GOALS``).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tracking.evaluation import metrics as M
from tracking.evaluation.inertial.runs import run_specs
from tracking.evaluation.inertial.sessions import SessionSpec
from tracking.evaluation.inertial.summary import LABELS, _confusion

LEVELS = ("rectangle", "circle", "figure8", "reaching")
PROFILES = ("proper", "compensatory", "transition", "static-lean", "paper")


def _placement(d: float, lat: float) -> dict:
    """The IMU strapped ``d`` m from the elbow and ``lat`` m lateral, configured at 15 / 4 cm."""
    return {"imu": {"imu_to_elbow_m": d, "lateral_offset_m": lat},
            "calibration": {"imu_to_elbow_error_m": round(0.15 - d, 6),
                            "imu_lateral_offset_error_m": round(0.04 - lat, 6)}}


# group -> case name -> (sensor overlay, profile, level)
CASES: dict[str, dict[str, tuple[dict, str, str]]] = {
    "default": {"default": ({}, "paper", "rectangle")},
    "tape": {"upper_arm+3cm": ({"calibration": {"upper_arm_length_error_m": 0.03}}, "paper", "rectangle"),
             "upper_arm-3cm": ({"calibration": {"upper_arm_length_error_m": -0.03}}, "paper", "rectangle")},
    "placement": {f"imu_{round(d * 100)}cm_lat{round(lat * 100)}cm": (_placement(d, lat), "paper", "rectangle")
                  for d in (0.05, 0.25) for lat in (0.0, 0.06)},
    "bias": {"gyro_bias_0.8-1.0": ({"imu": {"gyro_bias": {"min_dps": 0.8, "max_dps": 1.0}}}, "paper", "rectangle")},
    "profiles": {f"{prof}/{level}": ({}, prof, level) for prof in PROFILES for level in LEVELS},
}
GOALS = {"shoulder_cm": 2.0, "shoulder_pooled_default_tape_cm": 1.5, "heading_proper_deg": 2.0,
         "heading_compensatory_deg": 2.5, "convergence_s": 30.0}


def _toml(overlay: dict, prefix: str = "") -> str:
    """The overlay as TOML (nested tables, numbers only)."""
    flat = [f"{k} = {v!r}" for k, v in overlay.items() if not isinstance(v, dict)]
    out = ([f"[{prefix}]"] if prefix and flat else []) + flat
    for k, v in overlay.items():
        if isinstance(v, dict):
            out.append(_toml(v, f"{prefix}.{k}" if prefix else k))
    return "\n".join(out)


def run_figures(r) -> dict:
    """One run's figures (default tracker; r: a ``SubjectResult``): cm, deg, s, cycle counts."""
    v = r.variants["default"]
    lab = M.labels_at(v.t, r.cycles)
    out = {"subject": r.subject}
    for l in LABELS:
        m = v.ok & (lab == l)
        out[f"shoulder_{l}_cm"] = M.cm(M.nanmedian(v.shoulder_err[m])) if m.any() else None
        out[f"heading_{l}_deg"] = M.deg(M.nanmedian(v.heading.error[m])) if m.any() else None
    out["heading_all_deg"] = M.deg(M.nanmedian(v.heading.error[v.ok])) if v.ok.any() else None
    out["heading_p95_deg"] = M.deg(M.nanpercentile(v.heading.error[v.ok], 95)) if v.ok.any() else None
    out["convergence_s"] = round(v.heading.t_converged - r.motion_start, 2)
    conf, unjudged = _confusion(r, "default")
    judged = sum(conf[a][b] for a in LABELS for b in LABELS)
    out["cycles_right"] = sum(conf[l][l] for l in LABELS)
    out["cycles_judged"], out["cycles_unjudged"] = judged, unjudged
    return out


def _pooled(results: list) -> dict:
    """Shoulder and heading medians over every run's OK samples, per label."""
    out = {}
    for l in LABELS:
        sh, hd = [], []
        for r in results:
            v = r.variants["default"]
            m = v.ok & (M.labels_at(v.t, r.cycles) == l)
            sh.append(v.shoulder_err[m])
            hd.append(v.heading.error[m])
        sh, hd = np.concatenate(sh), np.concatenate(hd)
        out[f"shoulder_{l}_cm"] = M.cm(M.nanmedian(sh)) if len(sh) else None
        out[f"heading_{l}_deg"] = M.deg(M.nanmedian(hd)) if len(hd) else None
    return out


def _worst(rows: list[dict]) -> dict:
    def mx(key):
        vals = [x[key] for x in rows if x.get(key) is not None]
        return max(vals) if vals else None

    keys = [f"{q}_{l}_{u}" for q, u in (("shoulder", "cm"), ("heading", "deg")) for l in LABELS]
    return {k: mx(k) for k in keys + ["convergence_s"]} | {
        "cycles_wrong": sum(x["cycles_judged"] - x["cycles_right"] for x in rows),
        "cycles_unjudged": sum(x["cycles_unjudged"] for x in rows)}


def evaluate_case(name: str, overlay: dict, profile: str, level: str, subjects, seeds, jobs: int,
                  tmp: Path) -> dict:
    sensor_file = None
    if overlay:
        sensor_file = tmp / f"{name.replace('/', '_')}.toml"
        sensor_file.write_text(_toml(overlay) + "\n")
    out = {"profile": profile, "level": level, "sensor_overlay": overlay, "seeds": {}}
    for seed in seeds:
        specs = [SessionSpec(subject=s, profile=profile, level=level, seed=seed,
                             sensor_file=None if sensor_file is None else str(sensor_file),
                             sensitivity=False, variants=("default",)) for s in subjects]
        results = run_specs(specs, jobs, quiet=True)
        rows = [run_figures(r) for r in results]
        out["seeds"][str(seed)] = {"per_subject": {x.pop("subject"): x for x in rows}, "pooled": _pooled(results),
                                   "worst": _worst(rows)}
    return out


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--groups", default="default,tape,placement,bias",
                   help=f"comma-separated case groups, of {sorted(CASES)} (default: default,tape,placement,bias)")
    p.add_argument("--cases", default=None, help="comma-separated case names within the groups (default: all)")
    p.add_argument("--subjects", default="S1,S2,S3,S4,S5", help="comma-separated subjects (default S1..S5)")
    p.add_argument("--seeds", default="0", help="comma-separated session seeds (default 0)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--json", metavar="FILE", required=True, help="where the figures go")


def run(args: argparse.Namespace) -> int:
    groups = [g.strip() for g in args.groups.split(",") if g.strip()]
    for g in groups:
        if g not in CASES:
            raise ValueError(f"evaluate acceptance --groups: unknown group {g!r}, expected some of {sorted(CASES)}")
    wanted = None if args.cases is None else {c.strip() for c in args.cases.split(",")}
    subjects = [s.strip() for s in args.subjects.split(",") if s.strip()]
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    report = {"goals": GOALS, "subjects": subjects, "cases": {}}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for g in groups:
            for name, (overlay, profile, level) in CASES[g].items():
                if wanted is not None and name not in wanted:
                    continue
                report["cases"][name] = evaluate_case(name, overlay, profile, level, subjects, seeds, args.jobs,
                                                      Path(tmp))
                w = report["cases"][name]["seeds"]
                print(f"{name}: " + "; ".join(f"seed {s}: worst {x['worst']}, pooled {x['pooled']}"
                                              for s, x in w.items()), file=sys.stderr)
                Path(args.json).parent.mkdir(parents=True, exist_ok=True)
                Path(args.json).write_text(M.to_json(report) + "\n")  # after each case: partial results survive
    print(f"evaluate acceptance: {len(report['cases'])} cases in {time.perf_counter() - t0:.0f} s -> {args.json}",
          file=sys.stderr)
    return 0
