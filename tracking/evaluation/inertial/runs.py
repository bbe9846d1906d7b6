"""Running the tracker variants of the inertial evaluation over one session, online, sample
by sample, and their errors against the truth at every published state."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from tracking.compensation import CycleVerdict
from tracking.evaluation import metrics as M
from tracking.evaluation.inertial.sessions import SessionSpec, open_session
from tracking.hal import RobotSample

SENSITIVITY = {  # section 4.3.3 variant name -> description
    "sensor_to_elbow+7.5cm": "sensor-to-elbow distance assumed 7.5 cm too long",
    "upper_arm+2.5cm": "upper-arm length assumed 2.5 cm too long",
    "upper_arm-2.5cm": "upper-arm length assumed 2.5 cm too short",
    "cutoff+1Hz": "angular-rate cutoff 3.5 Hz instead of 2.5 Hz",
    "cutoff-1Hz": "angular-rate cutoff 1.5 Hz instead of 2.5 Hz",
}
MOTION_START_M = 0.05  # the wrist cuff this far from its first position: the motion has started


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


@dataclass(frozen=True)
class HeadingRun:
    """The heading offset of a tracker with diagnostics, per published state, rad: the
    applied ``estimate``, the ``true`` offset between the tracker's own 6-D frame and R, and
    the absolute ``error``; t_converged: time (s) of the first state with status OK (NaN if
    none)."""

    estimate: np.ndarray
    true: np.ndarray
    error: np.ndarray
    t_converged: float


@dataclass(frozen=True)
class VariantRun:
    """One tracker variant over one session, per published state (N,): times t (s), ok
    (status OK with a shoulder), shoulder_err and displacement_err (m, ``_displacement_error``),
    elbow_err (rad); its cycle verdicts (``CycleJudge`` on its states), heading (None without diagnostics) and t_run:
    seconds it took; displacement, true_displacement (m): the estimated shoulder's distance
    from its nominal position and the true shoulder's from the true one (the compensation
    measure the verdicts are made of)."""

    t: np.ndarray
    ok: np.ndarray
    shoulder_err: np.ndarray
    displacement_err: np.ndarray
    elbow_err: np.ndarray
    verdicts: tuple[CycleVerdict, ...]
    heading: HeadingRun | None
    t_run: float
    displacement: np.ndarray
    true_displacement: np.ndarray


@dataclass(frozen=True)
class SubjectResult:
    """Every variant over one session. subject: the subject's name; t_open: seconds to
    produce the samples; cycles: the truth's cycle table (index, t_start, t_end, label, ...);
    motion_start: s, the first robot sample with the wrist cuff ``MOTION_START_M`` from its
    start."""

    subject: str
    t_open: float
    cycles: tuple
    motion_start: float
    variants: dict[str, VariantRun]


def evaluate_subject(spec: SessionSpec) -> SubjectResult:
    """Run every variant over one session's samples (``open_session``: a simulated subject
    by default)."""
    from tracking.compensation import CycleJudge, CompensationThresholds

    session = open_session(spec)
    samples, truth = session.samples, session.truth
    rob = [s for s in samples if isinstance(s, RobotSample)]
    w = np.array([s.wrist_cuff for s in rob])
    tw = np.array([s.t for s in rob])
    moved = np.flatnonzero(np.linalg.norm(w - w[0], axis=1) > MOTION_START_M)
    variants = {}
    for name, tracker in _variant_trackers(session.info, spec.sensitivity).items():
        if spec.variants is not None and name not in spec.variants:
            continue
        t1 = time.perf_counter()
        push = tracker.push
        states = [st for s in samples if (st := push(s)) is not None]
        t_run = time.perf_counter() - t1
        if session.path is None:
            verdicts = judge_truth_cycles(states, truth.cycles, CompensationThresholds())
        else:
            judge = CycleJudge(CompensationThresholds(), session.path)
            verdicts = tuple(v for st in states if (v := judge.push(st)) is not None)
        variants[name] = _variant_run(states, tracker, truth, verdicts, t_run)
    return SubjectResult(subject=session.subject, t_open=session.t_open, cycles=tuple(truth.cycles),
                         motion_start=float(tw[moved[0]]) if len(moved) else float(tw[0]), variants=variants)


def judge_truth_cycles(states, cycles, thresholds) -> tuple[CycleVerdict, ...]:
    """The therapist's rule on each of the truth's cycles (a recorded motion's repetitions:
    no exercise path to segment them), over the states inside it; no usable estimate counts
    as unseen (the rule leaves the cycle unjudged below ``thresholds.min_usable``)."""
    from tracking.compensation import judge_cycle

    t = np.array([s.t for s in states])
    disp = np.array([d if s.usable and (d := s.shoulder_displacement) is not None else np.nan for s in states],
                    dtype=float)
    out = []
    for c in cycles:
        sel = (t >= c.t_start) & (t < c.t_end)
        if sel.any():
            out.append(judge_cycle(t[sel], disp[sel], thresholds, True, c.index, c.t_start, c.t_end))
    return tuple(out)


def _variant_run(states, tracker, truth, verdicts: tuple[CycleVerdict, ...], t_run: float) -> VariantRun:
    t = np.array([s.t for s in states])
    nan3 = np.full(3, np.nan)
    sh = np.array([s.shoulder if s.shoulder is not None else nan3 for s in states])
    ea = np.array([s.elbow_angle if s.elbow_angle is not None else np.nan for s in states], dtype=float)
    ok = np.array([s.status == "ok" and s.shoulder is not None for s in states])
    sh_true = truth.interpolate(t, "shoulder")
    heading = None
    diag = tracker.diagnostics()
    if diag is not None:
        d = diag.arrays()
        true_delta = M.true_heading_offset(truth.interpolate(d["t"], "sensor_quat"), d["quat"])
        first_ok = np.flatnonzero(ok)
        heading = HeadingRun(estimate=d["offset"], true=true_delta, error=M.angle_error(d["offset"], true_delta),
                             t_converged=float(t[first_ok[0]]) if len(first_ok) else float("nan"))
    return VariantRun(
        t=t, ok=ok,
        shoulder_err=M.position_error(sh, sh_true),
        displacement_err=_displacement_error(t, sh, sh_true, ok),
        elbow_err=M.angle_error(ea, truth.interpolate(t, "elbow_angle")),
        verdicts=verdicts, heading=heading, t_run=t_run,
        displacement=np.array([d if (d := s.shoulder_displacement) is not None else np.nan for s in states], dtype=float),
        true_displacement=np.linalg.norm(sh_true - np.asarray(truth.nominal_shoulder, dtype=float), axis=-1))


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


def run_specs(specs: list[SessionSpec], jobs: int = 2, quiet: bool = False) -> list[SubjectResult]:
    """evaluate_subject over specs (in their order), in parallel processes when jobs > 1,
    with a progress bar of the subjects done on stderr unless quiet."""
    from tqdm import tqdm

    with tqdm(total=len(specs), desc="evaluate inertial", unit="subject", disable=quiet, leave=False) as bar:
        results = []
        if jobs > 1 and len(specs) > 1:
            import multiprocessing as mp

            with mp.get_context("fork").Pool(min(jobs, len(specs))) as pool:
                for r in pool.imap(evaluate_subject, specs):
                    results.append(r)
                    bar.update()
            return results
        for s in specs:
            results.append(evaluate_subject(s))
            bar.update()
        return results
