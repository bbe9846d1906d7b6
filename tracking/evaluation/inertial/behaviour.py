"""The default inertial tracker and the cycle judge on patient behaviour beyond proper laps:
a rest with the hand parked, laps the wrong way, fidgeting on the spot (issue 15).

    python -m tracking.evaluation.inertial.behaviour [--profiles rest,rest:300,fidget,reverse]
        [--subjects S1,...] [--seeds 0-4] [--json FILE] [--jobs N]

Per session (a scripted virtual patient, ``tracking.sim.profiles``) the samples go online
through the default tracker and ``tracking.compensation.CycleJudge``; the figures, against
the simulation's truth:

- verdicts: judged cycles, proper laps (truth) judged compensatory, unjudged cycles;
- ``after_err_cm``: median shoulder position error (OK states) over the laps after the
  still stretch (rest / fidget), and the same for the profile without it (``rest:0``,
  the same time after the first proper minute);
- ``still_heading_err_deg``: largest heading error during the still stretch;
  ``at_rest_heading_err_deg``: the same over its states the tracker flags ``at_rest``;
- ``still_disp_err_cm``: the shown displacement |S - S_nom| against the true one during
  the still stretch (95th percentile and largest);
- ``sigma_coverage``: the share of the converged states (status ok) whose heading error is
  within the claimed uncertainty (``Diagnostics.sigma``), in motion and at rest (an honest
  1-sigma covers about 68 %);
- ``verdicts``, ``matched`` (truth cycles with a verdict the middle of whose moving time,
  the still stretch left out, falls in them: a rest next to a boundary belongs to either
  lap within the judge's ~0.3 s of boundary timing, the judge's lap and the truth's lap
  with the rest in it are the same cycle),
  ``extra`` (verdicts in no truth cycle: the lead-in from wherever the hand started, a
  partial lap) and ``truth_cycles`` (``reverse``: eight expected).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np

from tracking.evaluation import metrics as M

SUBJECTS = ("S1", "S2", "S3", "S4", "S5")


def _still_stretch(profile) -> tuple[float, float] | None:
    """(start, end) s of the profile's first segment with the hand parked (pace 0)."""
    t = 0.0
    for s in profile.segments:
        if s.pace == 0.0 and s.duration > 30.0:
            return t, t + s.duration
        t += s.duration
    return None


def moving_middle(t_start: float, t_end: float, still: tuple[float, float] | None) -> float:
    """The middle (s) of [t_start, t_end] s with the still stretch (start, end) s left out."""
    if still is None:
        return 0.5 * (t_start + t_end)
    first = max(0.0, min(t_end, still[0]) - t_start)  # moving before the still stretch
    second_from = max(t_start, still[1])
    half = 0.5 * (first + max(0.0, t_end - second_from))
    return t_start + half if half <= first else second_from + (half - first)


def run_session(spec: dict) -> dict:
    """One session (``profile``, ``subject``, ``seed``) through the default tracker and the
    judge: the figures of the module docstring (cm, deg)."""
    from tracking.compensation import COMPENSATORY, CompensationThresholds, CycleJudge
    from tracking.inertial.tracker import make_inertial_tracker
    from tracking.sources.registry import open_simulated

    src = open_simulated("end-effector", spec["subject"], spec["profile"], seed=spec["seed"])
    profile = src.motion.profile  # the scripted patient's behaviour profile (its segments)
    truth = src.truth
    tracker = make_inertial_tracker(src.info, diagnostics=True)
    judge = CycleJudge(CompensationThresholds(), src.motion.path)
    states = []
    for s in src:
        st = tracker.push(s)
        if st is not None:
            states.append(st)
            judge.push(st)
    src.close()
    t = np.array([s.t for s in states])
    nan3 = np.full(3, np.nan)
    sh = np.array([s.shoulder if s.shoulder is not None else nan3 for s in states])
    ok = np.array([s.status == "ok" and s.shoulder is not None for s in states])
    sh_true = truth.interpolate(t, "shoulder")
    err = M.position_error(sh, sh_true)
    nominal = np.asarray(states[0].nominal_shoulder)
    d = tracker.diagnostics().arrays()
    head_err = np.rad2deg(np.abs(M.angle_error(d["offset"], M.true_heading_offset(
        truth.interpolate(d["t"], "sensor_quat"), d["quat"]))))
    still = _still_stretch(profile)
    out = {"profile": spec["profile"], "subject": spec["subject"], "seed": spec["seed"]}
    covered = head_err <= np.rad2deg(d["sigma"])  # NaN sigma: not covered, and not counted below
    out["sigma_coverage"] = {k: float(np.mean(covered[m])) if m.any() else math.nan
                             for k, m in (("motion", ok & ~d["rest"]), ("rest", ok & d["rest"]))}
    after_from = still[1] if still else (60.0 if spec["profile"].startswith("rest") else None)
    if after_from is not None:
        sel = ok & (t >= after_from)
        out["after_err_cm"] = 100 * float(np.median(err[sel])) if sel.any() else math.nan
    if still:
        sel = (t >= still[0]) & (t < still[1])
        in_still = (d["t"] >= still[0]) & (d["t"] < still[1])
        out["still_heading_err_deg"] = float(np.nanmax(head_err[in_still]))
        # from the tracker's rest detection on (the first ~2 s of the stretch carry the
        # heading's error in motion, before the rest is seen)
        out["at_rest_heading_err_deg"] = float(np.nanmax(head_err[in_still & d["rest"]])) if (in_still & d["rest"]).any() else math.nan
        shown = np.linalg.norm(sh[sel] - nominal, axis=1)
        true = np.linalg.norm(sh_true[sel] - truth.nominal_shoulder, axis=1)
        diff = np.abs(shown - true)
        out["still_disp_err_cm"] = [100 * float(np.nanpercentile(diff, 95)), 100 * float(np.nanmax(diff))]
        out["still_unusable"] = float(np.mean(~np.array([states[i].usable for i in np.flatnonzero(sel)])))
    cycles = truth.cycles
    mid = np.array([moving_middle(v.t_start, v.t_end, still) for v in judge.verdicts])
    labels = M.labels_at(mid, cycles)
    index = M.cycle_index_at(mid, cycles)
    out["verdicts"] = len(judge.verdicts)
    out["matched"] = len(set(index[index >= 0].tolist()))
    out["extra"] = int(np.sum(index < 0))
    out["truth_cycles"] = len(cycles)
    out["proper_judged_comp"] = int(sum(lab == "proper" and v.verdict == COMPENSATORY
                                        for lab, v in zip(labels, judge.verdicts)))
    out["unjudged"] = int(sum(v.verdict == "unjudged" for v in judge.verdicts))
    return out


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tracking.evaluation.inertial.behaviour", description=__doc__.split("\n")[0])
    p.add_argument("--profiles", default="rest:0,rest,rest:300,fidget,reverse")
    p.add_argument("--subjects", default=",".join(SUBJECTS))
    p.add_argument("--seeds", default="0-4")
    p.add_argument("--json", metavar="FILE")
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    a = p.parse_args(argv)
    specs = [dict(profile=prof, subject=s, seed=seed) for prof in a.profiles.split(",")
             for s in a.subjects.split(",") for seed in _seeds(a.seeds)]
    if a.jobs > 1:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(a.jobs) as pool:
            rows = pool.map(run_session, specs)
    else:
        rows = [run_session(s) for s in specs]
    summary = {}
    for prof in a.profiles.split(","):
        r = [x for x in rows if x["profile"] == prof]
        agg = {"sessions": len(r), "proper_judged_comp": sum(x["proper_judged_comp"] for x in r),
               "unjudged": sum(x["unjudged"] for x in r),
               "all_truth_cycles_matched": sum(x["matched"] == x["truth_cycles"] for x in r),
               "extra": sum(x["extra"] for x in r)}
        for key in ("after_err_cm", "still_heading_err_deg", "at_rest_heading_err_deg"):
            if key in r[0]:
                v = np.array([x[key] for x in r])
                agg[key] = {"median": float(np.nanmedian(v)), "max": float(np.nanmax(v))}
        agg["sigma_coverage_median"] = {k: float(np.nanmedian([x["sigma_coverage"][k] for x in r]))
                                        for k in ("motion", "rest")}
        if "still_disp_err_cm" in r[0]:
            agg["still_disp_err_cm_p95_max"] = float(max(x["still_disp_err_cm"][0] for x in r))
            agg["still_disp_err_cm_max"] = float(max(x["still_disp_err_cm"][1] for x in r))
        summary[prof] = agg
    text = json.dumps({"summary": summary, "sessions": rows}, indent=1)
    if a.json:
        with open(a.json, "w") as f:
            f.write(text + "\n")
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
