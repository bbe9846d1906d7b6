"""The inertial-robotic paper's evaluation on the virtual patient (Passon et al. 2020, section 4.3).

    python main.py evaluate inertial --out DIR [--json FILE] [--subject-file F --sensor-file F]
                                     [--seed N] [--duration S] [--no-sensitivity] [--jobs N]
    python main.py evaluate inertial --source replay REC_DIR --out DIR [--faults FILE] ...
    python main.py evaluate inertial --source lsl --truth EMULATOR_DIR --out DIR ...

``--source sim`` (default) simulates the subjects; ``--source replay DIR`` evaluates one
recorded session (``simulate``, ``record`` or ``play --record``) against the truth stored
with it (``DIR/truth/``), to the same figures as the live run it recorded; ``--source lsl``
evaluates live streams (e.g. ``publish --out DIR``) against ``--truth DIR``. ``--faults
FILE`` injects sensor faults into any of them (``tracking.sources.faults``).

Runs the subjects S1..S5 through the ``paper`` profile (>= 2 min proper, a transition,
>= 2 min compensatory) with the default sensor models, feeds every sample online to the
default (improved) tracker, the published variant and the conventional baseline, and
compares them with the simulation's truth:

- Table 1: shoulder position error (Euclidean, cm), medians over all subjects' samples,
  proper and compensatory cycles (the transition is excluded, as in the paper);
- Table 2: elbow-angle error (deg), the same way;
- Table 3: confusion of the compensation detection per subject (truth label, verdict of
  ``tracking.compensation.CycleJudge`` on the default tracker's online states);
- Figure 12: cycle-based medians over time of the estimated vs the true heading offset and
  of the shoulder errors (hybrid vs conventional), with violin plots; long-time stability
  (trend of the cycle medians);
- section 4.3.3: sensitivity to the sensor-to-elbow distance (+7.5 cm), the upper-arm length
  (+-2.5 cm) and the angular-rate cutoff (+-1 Hz), for the default tracker.

Hybrid errors count the states with status OK (heading converged); the conventional method
counts every state. Heading errors: the applied offset against the true offset between
the tracker's own 6-D frame and R. Outputs in DIR: ``*.md`` tables, ``*.csv``, ``fig12.png``,
``heading.png``, ``summary.json``; ``--json FILE`` writes the headline figures only.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tracking.evaluation import metrics as M

SUBJECTS = ("S1", "S2", "S3", "S4", "S5")
LABELS = ("proper", "compensatory")
SENSITIVITY = {  # name -> description
    "sensor_to_elbow+7.5cm": "sensor-to-elbow distance assumed 7.5 cm too long",
    "upper_arm+2.5cm": "upper-arm length assumed 2.5 cm too long",
    "upper_arm-2.5cm": "upper-arm length assumed 2.5 cm too short",
    "cutoff+1Hz": "angular-rate cutoff 3.5 Hz instead of 2.5 Hz",
    "cutoff-1Hz": "angular-rate cutoff 1.5 Hz instead of 2.5 Hz",
}


# ----------------------------------------------------------------------------- one subject

def _variant_trackers(info, sensitivity: bool) -> dict:
    from dataclasses import replace

    from tracking.inertial.conventional import make_conventional_tracker
    from tracking.inertial.heading import DEFAULT
    from tracking.inertial.tracker import InertialParams, make_inertial_tracker, make_published_tracker
    from tracking.tracker_config import TrackerConfig

    config = TrackerConfig.from_source(info)
    trackers = {
        "default": make_inertial_tracker(info, config, diagnostics=True),
        "published": make_published_tracker(info, config, diagnostics=True),
        "conventional": make_conventional_tracker(info, config),
    }
    if sensitivity:
        l_a, d_e = config.upper_arm_length_m, config.sensor_to_elbow_m
        for name, changes in (("sensor_to_elbow+7.5cm", dict(sensor_to_elbow_m=d_e + 0.075)),
                              ("upper_arm+2.5cm", dict(upper_arm_length_m=l_a + 0.025)),
                              ("upper_arm-2.5cm", dict(upper_arm_length_m=l_a - 0.025))):
            trackers[name] = make_inertial_tracker(info, replace(config, **changes), diagnostics=True)
        for name, step in (("cutoff+1Hz", 1), ("cutoff-1Hz", -1)):
            params = InertialParams(heading=DEFAULT.with_(gyr_cutoff_hz=DEFAULT.gyr_cutoff_hz + step))
            trackers[name] = make_inertial_tracker(info, config, params=params, diagnostics=True)
    return trackers


def _session_path(truth, info):
    """The exercise path of a recorded session, as the simulation placed it: the level and
    subject named in the truth's meta (``tracking.truth.end_effector``)."""
    from tracking.level import load_level

    meta = truth.meta or {}
    if "level" not in meta:
        raise ValueError("evaluate inertial: the truth names no level (meta 'level'), so cycles cannot be segmented")
    level = load_level(meta["level"])
    try:
        from tracking.sim.subject import load_subject

        return level.place(load_subject(meta["subject"], meta.get("arm_side"))).path
    except (KeyError, FileNotFoundError, ValueError):  # a subject this installation does not have
        side = -1.0 if info.arm_side == "left" else 1.0
        return level.path_from_shoulder(truth.nominal_shoulder, side)


def open_session(spec: dict):
    """(SourceInfo, samples, truth, exercise path, subject name, seconds to produce them)
    for one session. spec: ``source`` (a ``--source`` spec; default sim), ``faults`` (fault
    file), ``truth`` (truth folder, for live sources), and for sim: subject, subject_file,
    sensor_file, seed, duration, level; ``lsl_*`` options for lsl."""
    from tracking.sources.select import parse_source_spec

    t0 = time.perf_counter()
    kind, path = parse_source_spec(spec.get("source") or "sim")
    if kind == "sim":
        from tracking.sources.simulated import SimulatedSource

        subject = spec.get("subject_file") or spec.get("subject", "S1")
        src = SimulatedSource(subject, "paper", level=spec.get("level", "rectangle"), seed=spec.get("seed", 0),
                              sensors=spec.get("sensor_file"), duration=spec.get("duration"))
        name = Path(str(subject)).stem
        motion_path = src.motion.path  # the scripted patient of a subject walks the level's path
    else:
        from tracking.sources.select import open_source

        src = open_source(spec["source"], argparse.Namespace(**{k: v for k, v in spec.items() if k != "faults"}))
        motion_path = None
    truth = src.truth
    if spec.get("truth"):
        from tracking.truth.end_effector import read_truth

        truth = read_truth(spec["truth"])
    if truth is None:
        raise ValueError(f"evaluate inertial --source {' '.join(spec['source'])}: no truth to compare with "
                         "(a recording holds it in DIR/truth/; for live streams give --truth DIR)")
    if spec.get("faults"):
        from tracking.sources.faults import FaultySource, load_faults

        faults, seed = load_faults(spec["faults"])
        src = FaultySource(src, faults, seed)
    try:
        samples = list(src)
        if kind != "sim" and spec.get("duration") is not None and samples:
            samples = [s for s in samples if s.t - samples[0].t <= spec["duration"]]
    finally:
        src.close()
    if not samples:
        raise ValueError(f"evaluate inertial: the source gave no samples ({spec.get('source')})")
    if motion_path is None:
        motion_path = _session_path(truth, src.info)
        name = str((truth.meta or {}).get("subject", path or kind))
    return src.info, samples, truth, motion_path, name, time.perf_counter() - t0


def evaluate_subject(spec: dict) -> dict:
    """Run every variant over one session's samples (``open_session``: a simulated subject
    by default). Returns plain arrays."""
    from tracking.compensation import CycleJudge, CompensationThresholds

    info, samples, truth, path, name, t_sim = open_session(spec)
    cycles = [c for c in truth.cycles]
    trackers = _variant_trackers(info, spec.get("sensitivity", True))
    out = {"subject": name, "name": info.name, "t_sim": t_sim,
           "cycles": [dict(index=c.index, t_start=c.t_start, t_end=c.t_end, label=c.label,
                           fraction_outside=c.fraction_outside, max_displacement=c.max_displacement) for c in cycles],
           "duration": float(samples[-1].t), "variants": {}}
    rob = [s for s in samples if type(s).__name__ == "RobotSample"]
    w = np.array([s.wrist_cuff for s in rob])
    tw = np.array([s.t for s in rob])
    moved = np.flatnonzero(np.linalg.norm(w - w[0], axis=1) > 0.05)
    out["motion_start"] = float(tw[moved[0]]) if len(moved) else float(tw[0])
    for name, tracker in trackers.items():
        t1 = time.perf_counter()
        push = tracker.push
        states = [st for s in samples if (st := push(s)) is not None]
        t_run = time.perf_counter() - t1
        judge = CycleJudge(CompensationThresholds(), path)
        verdicts = [v for st in states if (v := judge.push(st)) is not None]
        out["variants"][name] = _variant_result(states, tracker, truth, verdicts, t_run)
    return out


def _variant_result(states, tracker, truth, verdicts, t_run: float) -> dict:
    t = np.array([s.t for s in states])
    nan3 = np.full(3, np.nan)
    sh = np.array([s.shoulder if s.shoulder is not None else nan3 for s in states])
    ea = np.array([s.elbow_angle if s.elbow_angle is not None else np.nan for s in states], dtype=float)
    ok = np.array([s.status == "ok" and s.shoulder is not None for s in states])
    sh_true = truth.interpolate(t, "shoulder")
    res = {
        "t": t, "ok": ok, "t_run": t_run,
        "shoulder_err": M.position_error(sh, sh_true),
        "displacement_err": _displacement_error(t, sh, sh_true, ok),
        "elbow_err": M.angle_error(ea, truth.interpolate(t, "elbow_angle")),
        "displacement": np.linalg.norm(sh - np.asarray(states[0].nominal_shoulder), axis=1)
        if states and states[0].nominal_shoulder is not None else np.full(len(t), np.nan),
        "verdicts": [v.to_dict() for v in verdicts],
    }
    diag = tracker.diagnostics()
    if diag is not None:
        d = diag.arrays()
        true_delta = M.true_heading_offset(truth.interpolate(d["t"], "sensor_quat"), d["quat"])
        res["heading_est"] = d["offset"]
        res["heading_true"] = true_delta
        res["heading_err"] = M.angle_error(d["offset"], true_delta)
        first_ok = np.flatnonzero(ok)
        res["t_converged"] = float(t[first_ok[0]]) if len(first_ok) else float("nan")
        res["windows"] = {}
        for wr in tracker.windows:
            res["windows"][wr.verdict] = res["windows"].get(wr.verdict, 0) + 1
    return res


def _displacement_error(t, est, true, ok, first_s: float = 30.0) -> np.ndarray:
    """The paper's shoulder error (section 4.3.3): the difference between the estimated and
    the true displacement from each one's own nominal position, m. The estimate's nominal
    position is its median over the first ``first_s`` of usable states (the calibration
    posture, measured with the same parameters); the true one the true shoulder's median
    over the same samples."""
    idx = np.flatnonzero(ok)
    if not len(idx):
        return np.full(len(t), np.nan)
    first = idx[t[idx] <= t[idx[0]] + first_s]
    nom_est = np.median(est[first], axis=0)
    nom_true = np.median(true[first], axis=0)
    return M.position_error(est - nom_est, true - nom_true)


# ----------------------------------------------------------------------------- aggregation

@dataclass
class Pooled:
    """Samples of one variant pooled over subjects, split by the truth label."""

    shoulder: dict
    elbow: dict
    heading: dict
    displacement: dict


def _pool(results: list[dict], variant: str, hybrid: bool) -> Pooled:
    sh = {l: [] for l in LABELS}
    el = {l: [] for l in LABELS}
    hd = {l: [] for l in LABELS}
    dp = {l: [] for l in LABELS}
    for r in results:
        v = r["variants"][variant]
        lab = M.labels_at(v["t"], _cycles(r))
        use = v["ok"] if hybrid else np.isfinite(v["shoulder_err"])
        for l in LABELS:
            m = use & (lab == l)
            sh[l].append(v["shoulder_err"][m])
            el[l].append(v["elbow_err"][m])
            dp[l].append(v["displacement_err"][m])
            if "heading_err" in v:
                hd[l].append(v["heading_err"][m])
    cat = lambda d: {k: np.concatenate(x) if x else np.zeros(0) for k, x in d.items()}
    return Pooled(cat(sh), cat(el), cat(hd), cat(dp))


@dataclass
class _C:
    index: int
    t_start: float
    t_end: float
    label: str


def _cycles(r: dict) -> list[_C]:
    return [_C(c["index"], c["t_start"], c["t_end"], c["label"]) for c in r["cycles"]]


def _confusion(r: dict, variant: str) -> tuple[dict, int, int]:
    """Confusion of one subject; also the labelled cycles without a verdict (unjudged)."""
    truth = [c for c in _cycles(r) if c.label in LABELS]
    verdicts = r["variants"][variant]["verdicts"]
    judged = [_C(v["index"], v["t_start"], v["t_end"], v["verdict"]) for v in verdicts]
    pairs = M.match_cycles(judged, truth)
    conf = M.confusion((truth[i].label, judged[k].label) for i, k in pairs)
    n_judged = sum(sum(row.values()) for row in conf.values())
    return conf, n_judged, len(truth) - n_judged


def summarise(results: list[dict]) -> dict:
    """All figures of the evaluation (nested dict, SI units converted to cm/deg)."""
    hyb = _pool(results, "default", True)
    pub = _pool(results, "published", True)
    con = _pool(results, "conventional", False)

    def block(pool_h, pool_c, key, unit):
        f = (lambda x: M.cm(M.nanmedian(x))) if unit == "cm" else (lambda x: M.deg(M.nanmedian(x)))
        return {l: {"hybrid": f(getattr(pool_h, key)[l]), "conventional": f(getattr(pool_c, key)[l])} for l in LABELS}

    heading = lambda p: {l: M.deg(M.nanmedian(p.heading[l])) for l in LABELS}
    conf_total = {a: {b: 0 for b in LABELS} for a in LABELS}
    per_subject = {}
    unjudged = 0
    for r in results:
        conf, n, un = _confusion(r, "default")
        unjudged += un
        for a in LABELS:
            for b in LABELS:
                conf_total[a][b] += conf[a][b]
        conf_p, _, un_p = _confusion(r, "published")
        conf_c, _, _ = _confusion(r, "conventional")
        per_subject[r["subject"]] = _subject_figures(r, conf, un, conf_p, un_p, conf_c)
    conv_times = [r["variants"]["default"]["t_converged"] - r["motion_start"] for r in results]
    conv_times_pub = [r["variants"]["published"]["t_converged"] - r["motion_start"] for r in results]
    headline = {
        "shoulder_error_cm": block(hyb, con, "shoulder", "cm"),
        "elbow_error_deg": block(hyb, con, "elbow", "deg"),
        "heading_error_deg": heading(hyb),
        "published": {
            "shoulder_error_cm": block(pub, con, "shoulder", "cm"),
            "elbow_error_deg": block(pub, con, "elbow", "deg"),
            "heading_error_deg": heading(pub),
        },
        "confusion": conf_total,
        "first_convergence_s": round(M.nanmax(conv_times), 2),
        "cycles": int(sum(sum(row.values()) for row in conf_total.values())),
    }
    details = {
        # the paper's definition (section 4.3.3): error of the displacement from each one's own
        # nominal position, which a wrong upper-arm length shifts only indirectly
        "displacement_error_cm": {name: {l: M.cm(M.nanmedian(p.displacement[l])) for l in LABELS}
                                  for name, p in (("default", hyb), ("published", pub), ("conventional", con))},
        "per_subject": per_subject,
        "unjudged_cycles": unjudged,
        "first_convergence_s_published": round(M.nanmax(conv_times_pub), 2),
        "percentiles": {
            name: {l: {"shoulder_p95_cm": M.cm(M.nanpercentile(p.shoulder[l], 95)),
                       "elbow_p95_deg": M.deg(M.nanpercentile(p.elbow[l], 95)),
                       "heading_p95_deg": M.deg(M.nanpercentile(p.heading[l], 95)) if len(p.heading[l]) else None}
                   for l in LABELS}
            for name, p in (("default", hyb), ("published", pub), ("conventional", con))},
        "stability": _stability(results),
        "sensitivity": _sensitivity(results),
        "speed": {r["subject"]: {k: round(v["t_run"], 2) for k, v in r["variants"].items()} | {"simulate": round(r["t_sim"], 2)}
                  for r in results},
    }
    return {"headline": headline, "details": details}


def _subject_figures(r, conf, unjudged, conf_p, unjudged_p, conf_c) -> dict:
    out = {"confusion": conf, "unjudged": unjudged, "confusion_published": conf_p, "unjudged_published": unjudged_p,
           "confusion_conventional": conf_c,
           "convergence_s": round(r["variants"]["default"]["t_converged"] - r["motion_start"], 2),
           "convergence_s_published": round(r["variants"]["published"]["t_converged"] - r["motion_start"], 2)}
    cyc = _cycles(r)
    for name in ("default", "published", "conventional"):
        v = r["variants"][name]
        lab = M.labels_at(v["t"], cyc)
        use = v["ok"] if name != "conventional" else np.isfinite(v["shoulder_err"])
        for l in LABELS:
            m = use & (lab == l)
            out[f"{name}.{l}.shoulder_cm"] = M.cm(M.nanmedian(v["shoulder_err"][m]))
            out[f"{name}.{l}.elbow_deg"] = M.deg(M.nanmedian(v["elbow_err"][m]))
            if "heading_err" in v:
                out[f"{name}.{l}.heading_deg"] = M.deg(M.nanmedian(v["heading_err"][m]))
    return out


def _unwrap(x: np.ndarray) -> np.ndarray:
    """np.unwrap over the finite values, NaN kept."""
    x = np.asarray(x, dtype=float)
    out = np.full_like(x, np.nan)
    m = np.isfinite(x)
    out[m] = np.unwrap(x[m])
    return out


def _cycle_table(r: dict) -> list[dict]:
    """Per truth cycle: label and the cycle medians of Fig. 12 (cm, deg)."""
    cyc = _cycles(r)
    d, c, p = r["variants"]["default"], r["variants"]["conventional"], r["variants"]["published"]
    dm = np.where(d["ok"], d["shoulder_err"], np.nan)
    pm = np.where(p["ok"], p["shoulder_err"], np.nan)
    cols = {
        "hybrid_shoulder_cm": M.per_cycle_medians(d["t"], dm, cyc) * 100,
        "published_shoulder_cm": M.per_cycle_medians(p["t"], pm, cyc) * 100,
        "conventional_shoulder_cm": M.per_cycle_medians(c["t"], c["shoulder_err"], cyc) * 100,
        "heading_est_deg": np.degrees(M.per_cycle_medians(d["t"], _unwrap(d["heading_est"]), cyc)),
        "heading_true_deg": np.degrees(M.per_cycle_medians(d["t"], np.unwrap(d["heading_true"]), cyc)),
        "heading_abs_err_deg": np.degrees(M.per_cycle_medians(d["t"], np.where(d["ok"], d["heading_err"], np.nan), cyc)),
        "published_heading_abs_err_deg": np.degrees(
            M.per_cycle_medians(p["t"], np.where(p["ok"], p["heading_err"], np.nan), cyc)),
    }
    rows = []
    for k, cy in enumerate(cyc):
        row = {"subject": r["subject"], "cycle": cy.index, "t_start": round(cy.t_start, 2), "t_end": round(cy.t_end, 2),
               "label": cy.label}
        row.update({name: (round(float(v[k]), 3) if math.isfinite(v[k]) else "") for name, v in cols.items()})
        rows.append(row)
    return rows


def _stability(results: list[dict]) -> dict:
    """Long-time stability (section 4.3.4): per subject the linear trend of the hybrid's
    cycle-median shoulder error (cm/min), share of cycles below 5 cm, share of cycles with
    heading error below 5 deg."""
    out = {}
    for r in results:
        rows = [x for x in _cycle_table(r) if x["label"] != "transition"]
        t = np.array([x["t_start"] for x in rows if x["hybrid_shoulder_cm"] != ""])
        e = np.array([x["hybrid_shoulder_cm"] for x in rows if x["hybrid_shoulder_cm"] != ""], dtype=float)
        h = np.array([x["heading_abs_err_deg"] for x in rows if x["heading_abs_err_deg"] != ""], dtype=float)
        out[r["subject"]] = {
            "trend_cm_per_min": round(float(np.polyfit(t / 60, e, 1)[0]), 3) if len(t) > 2 else None,
            "cycles_below_5cm": round(float(np.mean(e < 5.0)), 3) if len(e) else None,
            "cycles_heading_below_5deg": round(float(np.mean(h < 5.0)), 3) if len(h) else None,
            "cycle_median_p95_cm": round(float(np.percentile(e, 95)), 2) if len(e) else None,
        }
    return out


def _sensitivity(results: list[dict]) -> dict:
    """Section 4.3.3: change of the median and 95th-percentile errors against the default
    tracker, averaged over subjects (cm, deg), both movement types pooled."""
    out = {}
    for name in SENSITIVITY:
        if name not in results[0]["variants"]:
            continue
        ch = {"median_shoulder_cm": [], "p95_shoulder_cm": [], "median_elbow_deg": [], "p95_elbow_deg": [],
              "median_displacement_cm": [], "p95_displacement_cm": []}
        for r in results:
            base, var = r["variants"]["default"], r["variants"][name]
            lab_b, lab_v = M.labels_at(base["t"], _cycles(r)), M.labels_at(var["t"], _cycles(r))
            mb = base["ok"] & np.isin(lab_b, LABELS)
            mv = var["ok"] & np.isin(lab_v, LABELS)
            for key, field, scale in (("shoulder_cm", "shoulder_err", 100.0), ("elbow_deg", "elbow_err", 180 / math.pi),
                                      ("displacement_cm", "displacement_err", 100.0)):
                ch["median_" + key].append((M.nanmedian(var[field][mv]) - M.nanmedian(base[field][mb])) * scale)
                ch["p95_" + key].append((M.nanpercentile(var[field][mv], 95) - M.nanpercentile(base[field][mb], 95)) * scale)
        out[name] = {k: round(float(np.mean(v)), 3) for k, v in ch.items()}
        out[name]["what"] = SENSITIVITY[name]
    return out


# ----------------------------------------------------------------------------- outputs

def _md_table(header: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(x) for x in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _csv(path: Path, header: list[str], rows: list[list]) -> None:
    import csv

    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def write_outputs(out: Path, results: list[dict], summary: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    h, d = summary["headline"], summary["details"]
    paper = {"shoulder_error_cm": {"proper": (3.9, 3.7), "compensatory": (20.1, 4.1)},
             "elbow_error_deg": {"proper": (9.3, 2.3), "compensatory": (16.3, 3.6)}}
    md = ["# Inertial-robotic tracking on the virtual patient (paper profile)\n",
          f"Subjects: {', '.join(r['subject'] for r in results)}; samples with status OK for the hybrid "
          "trackers, all samples for the conventional method; medians over all subjects' samples.\n"]
    for key, title, unit in (("shoulder_error_cm", "Table 1: shoulder position error", "cm"),
                             ("elbow_error_deg", "Table 2: elbow-angle error", "deg")):
        rows = []
        for l in LABELS:
            pc, ph = paper[key][l]
            rows.append([l, "conventional", h[key][l]["conventional"], pc])
            rows.append([l, "hybrid (default)", h[key][l]["hybrid"], ph])
            rows.append([l, "hybrid (published)", h["published"][key][l]["hybrid"], ph])
        md.append(f"## {title} (median, {unit})\n")
        md.append(_md_table(["movement", "method", f"median {unit}", f"paper {unit}"], rows))
        _csv(out / f"table{1 if 'shoulder' in key else 2}.csv", ["movement", "method", "median", "paper"], rows)
    rows = [[l] + [d["displacement_error_cm"][name][l] for name in ("conventional", "default", "published")]
            + [paper["shoulder_error_cm"][l][0], paper["shoulder_error_cm"][l][1]] for l in LABELS]
    md.append("## Table 1 with the paper's error definition: shoulder displacement error (median, cm)\n")
    md.append("Each method's displacement from its own nominal position against the true one's (the "
              "hybrid's nominal: its median over the first 30 s of converged states); unlike the absolute "
              "error above, the tape error of the upper-arm length cancels mostly.\n\n")
    md.append(_md_table(["movement", "conventional", "hybrid (default)", "hybrid (published)", "paper conv.",
                         "paper hyb."], rows))
    md.append("## Heading-offset error (median absolute, deg)\n")
    rows = [[l, h["heading_error_deg"][l], h["published"]["heading_error_deg"][l], {"proper": 1.4, "compensatory": 2.7}[l]]
            for l in LABELS]
    md.append(_md_table(["movement", "default", "published", "paper"], rows))
    _csv(out / "heading.csv", ["movement", "default", "published", "paper"], rows)

    md.append("## Table 3: compensation detection, confusion per subject (default tracker)\n")
    rows = []
    for s, f in d["per_subject"].items():
        c = f["confusion"]
        rows.append([s, "proper", c["proper"]["proper"], c["proper"]["compensatory"], f["unjudged"]])
        rows.append([s, "compensatory", c["compensatory"]["proper"], c["compensatory"]["compensatory"], ""])
    md.append(_md_table(["subject", "actual", "predicted proper", "predicted compensatory", "unjudged"], rows))
    _csv(out / "table3.csv", ["subject", "actual", "predicted_proper", "predicted_compensatory", "unjudged"], rows)
    md.append(f"\nCycles judged: {h['cycles']}; labelled cycles without a verdict (before the first heading "
              f"estimate): {d['unjudged_cycles']}.\n")
    rows = []
    for s, f in d["per_subject"].items():
        for name, key in (("published", "confusion_published"), ("conventional", "confusion_conventional")):
            c = f[key]
            rows.append([s, name, c["proper"]["proper"], c["proper"]["compensatory"], c["compensatory"]["proper"],
                         c["compensatory"]["compensatory"]])
    md.append("\nThe same rule on the published variant and on the conventional method:\n\n")
    md.append(_md_table(["subject", "method", "prop->prop", "prop->comp", "comp->prop", "comp->comp"], rows))

    md.append("\n## Convergence (s of motion before the first converged heading)\n")
    rows = [[s, f["convergence_s"], f["convergence_s_published"]] for s, f in d["per_subject"].items()]
    md.append(_md_table(["subject", "default", "published"], rows))

    md.append("\n## Per subject (medians; cm, deg)\n")
    keys = [k for k in next(iter(d["per_subject"].values())) if "." in k]
    rows = [[s] + [f[k] for k in keys] for s, f in d["per_subject"].items()]
    md.append(_md_table(["subject"] + keys, rows))
    _csv(out / "per_subject.csv", ["subject"] + keys, rows)

    md.append("\n## Section 4.3.3: sensitivity (default tracker; change against the nominal parameters, "
              "mean over subjects)\n")
    rows = [[k, v["what"], v["median_shoulder_cm"], v["p95_shoulder_cm"], v["median_displacement_cm"],
             v["p95_displacement_cm"], v["median_elbow_deg"], v["p95_elbow_deg"]]
            for k, v in d["sensitivity"].items()]
    md.append(_md_table(["variant", "what", "d median shoulder cm", "d p95 shoulder cm", "d median displ. cm",
                         "d p95 displ. cm", "d median elbow deg", "d p95 elbow deg"], rows))
    _csv(out / "sensitivity.csv", ["variant", "what", "d_median_shoulder_cm", "d_p95_shoulder_cm",
                                    "d_median_displacement_cm", "d_p95_displacement_cm", "d_median_elbow_deg",
                                    "d_p95_elbow_deg"], rows)
    md.append("\n'shoulder': the absolute position error, which a wrong upper-arm length shifts directly; "
              "'displ.': the paper's definition, the error of the displacement from each one's own nominal "
              "position (the estimate's: its median over the first 30 s of converged states).\n")

    md.append("\n## Section 4.3.4: long-time stability (hybrid, cycle medians, proper and compensatory)\n")
    rows = [[s, v["trend_cm_per_min"], v["cycles_below_5cm"], v["cycle_median_p95_cm"], v["cycles_heading_below_5deg"]]
            for s, v in d["stability"].items()]
    md.append(_md_table(["subject", "trend cm/min", "share of cycles < 5 cm", "p95 of cycle medians cm",
                         "share of cycles heading < 5 deg"], rows))
    md.append("\n## Percentiles (95th)\n")
    rows = [[name, l, v[l]["shoulder_p95_cm"], v[l]["elbow_p95_deg"], v[l]["heading_p95_deg"]]
            for name, v in d["percentiles"].items() for l in LABELS]
    md.append(_md_table(["method", "movement", "shoulder p95 cm", "elbow p95 deg", "heading p95 deg"], rows))
    (out / "tables.md").write_text("\n".join(md))

    cyc_rows = [row for r in results for row in _cycle_table(r)]
    if cyc_rows:
        _csv(out / "cycles.csv", list(cyc_rows[0]), [list(x.values()) for x in cyc_rows])
    _figures(out, results, cyc_rows)
    (out / "summary.json").write_text(M.to_json(summary) + "\n")


def _figures(out: Path, results: list[dict], cyc_rows: list[dict]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"proper": "tab:blue", "compensatory": "tab:red", "transition": "tab:gray"}
    fig, ax = plt.subplots(2, 2, figsize=(13, 8), gridspec_kw={"width_ratios": [3, 1]})
    x0 = 0
    for r in results:
        rows = [x for x in cyc_rows if x["subject"] == r["subject"]]
        idx = np.arange(len(rows)) + x0
        f = lambda k: np.array([x[k] if x[k] != "" else np.nan for x in rows], dtype=float)
        est, tru = f("heading_est_deg"), f("heading_true_deg")
        ax[0, 0].plot(idx, tru, "k-", lw=1)
        ax[1, 0].plot(idx, f("conventional_shoulder_cm"), "-", color="tab:orange", lw=1)
        for l, c in colours.items():
            m = np.array([x["label"] == l for x in rows], dtype=bool)
            ax[0, 0].plot(idx[m], est[m], ".", color=c, ms=4)
            ax[1, 0].plot(idx[m], f("hybrid_shoulder_cm")[m], ".", color=c, ms=4)
        ax[0, 0].axvline(x0 - 0.5, color="0.8")
        ax[1, 0].axvline(x0 - 0.5, color="0.8")
        # the subject's name above the panel (inside it the curves would run over it)
        ax[0, 0].text(x0 + 0.5 * max(len(rows) - 1, 0), 1.01, r["subject"], transform=ax[0, 0].get_xaxis_transform(),
                      ha="center", va="bottom", fontsize=9)
        x0 += len(rows)
    ax[0, 0].set_ylabel("heading offset (deg)\nline: true, dots: estimate")
    ax[1, 0].set_ylabel("shoulder error (cm)\ndots: hybrid, line: conventional")
    ax[1, 0].set_xlabel("cycle (all subjects, in order)")
    ax[0, 0].set_title("Figure 12: cycle medians, dots coloured by the cycle's true label", pad=16)
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], ls="", marker=".", ms=8, color=colours[l], label=l)
               for l in ("proper", "transition", "compensatory")]
    handles += [Line2D([], [], color="k", lw=1, label="true heading offset"),
                Line2D([], [], color="tab:orange", lw=1, label="conventional shoulder error")]
    fig.legend(handles=handles, loc="upper center", ncol=len(handles), fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, 1.0))
    sel = [x for x in cyc_rows if x["label"] in LABELS]
    g = lambda k, l: np.array([x[k] for x in sel if x["label"] == l and x[k] != ""], dtype=float)
    data = [g("heading_abs_err_deg", l) for l in LABELS] + [g("published_heading_abs_err_deg", l) for l in LABELS]
    ax[0, 1].violinplot([x if len(x) else [np.nan] for x in data], showmedians=True)
    ax[0, 1].set_xticks([1, 2, 3, 4], ["def.\nprop", "def.\ncomp", "pub.\nprop", "pub.\ncomp"])
    ax[0, 1].set_ylabel("|heading error| (deg)")
    data = [g("hybrid_shoulder_cm", l) for l in LABELS] + [g("conventional_shoulder_cm", l) for l in LABELS]
    ax[1, 1].violinplot([x if len(x) else [np.nan] for x in data], showmedians=True)
    ax[1, 1].set_xticks([1, 2, 3, 4], ["hyb.\nprop", "hyb.\ncomp", "conv.\nprop", "conv.\ncomp"])
    ax[1, 1].set_ylabel("shoulder error (cm)")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.96))
    fig.savefig(out / "fig12.png", dpi=110)
    plt.close(fig)

    # heading offset over time, one subject per row
    fig, ax = plt.subplots(len(results), 1, figsize=(11, 1.2 + 2.2 * len(results)), squeeze=False)
    for a, r in zip(ax[:, 0], results):
        for name, c in (("default", "tab:green"), ("published", "tab:purple")):
            # each variant's own 6-D frame (their filter settings differ): its estimate and its truth
            v = r["variants"][name]
            a.plot(v["t"], np.degrees(_unwrap(v["heading_est"])), color=c, lw=1, label=f"{name} estimate")
            a.plot(v["t"], np.degrees(np.unwrap(v["heading_true"])), "--", color="k" if name == "default" else "0.5",
                   lw=0.8, label=f"{name} true")
        a.set_ylabel(f"{r['subject']} offset (deg)")
        a.legend(loc="upper left", fontsize=7, ncol=4)
    ax[-1, 0].set_xlabel("time (s)")
    ax[0, 0].set_title("Heading offset over time, each variant against its own truth\n"
                       "default and published run their 6-D filters with different settings (accelerometer\n"
                       "time constant, initial gyroscope-bias uncertainty): each has its own 6-D frame I, so their\n"
                       "true offsets (\"default true\", \"published true\") differ as the two frames drift apart",
                       fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "heading.png", dpi=100)
    plt.close(fig)


# ----------------------------------------------------------------------------- command

def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the tables and figures")
    p.add_argument("--json", metavar="FILE", help="also write the headline figures as JSON")
    p.add_argument("--subject-file", metavar="FILE", help="one custom subject (TOML) instead of S1..S5")
    p.add_argument("--sensor-file", metavar="FILE", help="sensor models (TOML) instead of the defaults")
    p.add_argument("--subjects", default=",".join(SUBJECTS), help="comma-separated shipped subjects (default S1..S5)")
    p.add_argument("--seed", type=int, default=0, help="session seed (default 0)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="cut each session (default: whole profile)")
    p.add_argument("--no-sensitivity", action="store_true", help="skip the section 4.3.3 variants")
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes (default 2)")
    from tracking.sources.select import add_source_arguments

    add_source_arguments(p, default="sim", record_option=False)
    p.add_argument("--truth", metavar="DIR", default=None,
                   help="truth folder to compare with (DIR/truth/, as publish --out DIR writes it); default: the "
                        "recording's own (--source replay) or the simulation's (--source sim)")


def run(args: argparse.Namespace) -> int:
    if args.subject_file and not Path(args.subject_file).is_file():
        raise FileNotFoundError(f"subject file {args.subject_file}: no such file")
    if args.sensor_file and not Path(args.sensor_file).is_file():
        raise FileNotFoundError(f"sensor file {args.sensor_file}: no such file")
    from tracking.sources.select import parse_source_spec

    kind, _ = parse_source_spec(args.source)
    base = dict(sensor_file=args.sensor_file, seed=args.seed, duration=args.duration,
                sensitivity=not args.no_sensitivity, faults=args.faults, truth=args.truth)
    if args.faults and not Path(args.faults).is_file():
        raise FileNotFoundError(f"fault file {args.faults}: no such file")
    if kind != "sim":
        specs = [dict(base, source=list(args.source), lsl_name=args.lsl_name, lsl_source_id=args.lsl_source_id,
                      lsl_timeout=args.lsl_timeout)]
    elif args.subject_file:
        specs = [dict(base, subject_file=args.subject_file)]
    else:
        names = [s.strip() for s in args.subjects.split(",") if s.strip()]
        specs = [dict(base, subject=s) for s in names]
    t0 = time.perf_counter()
    results = run_specs(specs, args.jobs)
    summary = summarise(results)
    out = Path(args.out)
    write_outputs(out, results, summary)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(M.to_json(summary["headline"]) + "\n")
    print(M.to_json(summary["headline"]))
    print(f"evaluate inertial: {len(results)} subject{'' if len(results) == 1 else 's'} in {time.perf_counter() - t0:.0f} s; tables in {out}/tables.md",
          file=sys.stderr)
    return 0


def run_specs(specs: list[dict], jobs: int = 2) -> list[dict]:
    """evaluate_subject over specs, in parallel processes when jobs > 1."""
    if jobs > 1 and len(specs) > 1:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(min(jobs, len(specs))) as pool:
            return pool.map(evaluate_subject, specs)
    return [evaluate_subject(s) for s in specs]
