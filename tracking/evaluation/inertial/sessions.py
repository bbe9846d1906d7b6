"""Opening one session of the inertial evaluation: a simulated subject, a recording or live
streams, with the truth to compare with and the exercise path that segments its cycles."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from tracking.hal import SourceInfo


@dataclass(frozen=True)
class SessionSpec:
    """What one evaluated session is. source: a ``--source`` spec ("sim", "replay DIR" as
    ("replay", DIR), "lsl"); faults: fault file (``tracking.sources.faults``); truth: truth
    folder to compare with (live sources). For sim: subject (shipped name) or subject_file,
    sensor_file, seed, duration (s, None: the whole profile; other sources: cut to it), level,
    profile. lsl_*: the stream to resolve, how long to wait for it and (lsl_max_outage, s)
    for a lost device before the session ends for that fault (an error: no figures from a
    cut session). sensitivity: also run the section 4.3.3 variants;
    variants: run only these trackers (None: all; the acceptance matrix runs the default).
    motion: recorded-motion marker files of one arm instead of the scripted patient
    (docs/real-motion.md), with motion_static, motion_map, arm, and lean_m (m) of added
    trunk lean on the lean_trials."""

    source: tuple[str, ...] = ("sim",)
    subject: str = "S1"
    subject_file: str | None = None
    sensor_file: str | None = None
    seed: int = 0
    duration: float | None = None
    level: str = "rectangle"
    faults: str | None = None
    truth: str | None = None
    lsl_name: str | None = None
    lsl_source_id: str | None = None
    lsl_timeout: float | None = None
    lsl_max_outage: float | None = None
    sensitivity: bool = True
    motion: tuple[str, ...] = ()
    motion_static: str | None = None
    motion_map: str | None = None
    arm: str | None = None
    lean_m: float = 0.0
    lean_trials: str = "odd"
    profile: str = "paper"
    variants: tuple[str, ...] | None = None


# s a lost live device may take to come back before an evaluation ends for that fault: nobody
# swaps a battery during an evaluation, and its figures need the whole session (the game waits 120 s)
EVALUATE_MAX_OUTAGE_S = 10.0

NO_PATH = object()  # a session without an exercise path: its cycles are the truth's (recorded motion)


@dataclass(frozen=True)
class Session:
    """One opened session: the source's info, all its samples (time order), the truth, the
    exercise path (robot frame; None for recorded motion, whose cycles are the truth's
    repetitions), the subject's name and the seconds it took to produce them."""

    info: SourceInfo
    samples: list
    truth: object
    path: object
    subject: str
    t_open: float


def truth_exercise_path(truth, info):
    """The exercise path of a recorded session, as the simulation placed it: the level and
    subject named in the truth's meta (``tracking.truth.end_effector``)."""
    from tracking.level import load_level

    meta = truth.meta or {}
    if meta.get("level") == "custom":  # a ready motion (recorded human motion): no exercise path
        return NO_PATH
    if "level" not in meta:
        raise ValueError("evaluate inertial: the truth names no level (meta 'level'), so cycles cannot be segmented")
    level = load_level(meta["level"])
    try:
        from tracking.body.subject import load_subject

        return level.place(load_subject(meta["subject"], meta.get("arm_side"))).path
    except (KeyError, FileNotFoundError, ValueError):  # a subject this installation does not have
        side = -1.0 if info.arm_side == "left" else 1.0
        return level.path_from_shoulder(truth.nominal_shoulder, side)


def _open_source(spec: SessionSpec, kind: str, path: str | None):
    """The sensor source of a recording or of live streams."""
    if kind == "replay":
        from tracking.sources.replay import ReplaySource

        return ReplaySource(path)
    from tracking.sources.lsl import LslSource

    return LslSource(name=spec.lsl_name, source_id=spec.lsl_source_id, timeout=spec.lsl_timeout or 10.0,
                     max_outage=spec.lsl_max_outage or EVALUATE_MAX_OUTAGE_S)


def open_session(spec: SessionSpec) -> Session:
    """The samples, truth and exercise path of one session (``SessionSpec``)."""
    from tracking.sources.select import parse_source_spec

    t0 = time.perf_counter()
    kind, path = parse_source_spec(spec.source)
    from tracking.sources.registry import open_simulated

    if kind == "sim" and spec.motion:
        from tracking.sources.registry import motion_options

        src = open_simulated("end-effector-motion", files=list(spec.motion), static=spec.motion_static,
                             marker_map=spec.motion_map, arm_side=spec.arm, seed=spec.seed, sensors=spec.sensor_file,
                             options=motion_options(lean_m=spec.lean_m, lean_trials=spec.lean_trials))
        name = f"{motion_name(spec.motion)} {src.info.arm_side}"
        motion_path = NO_PATH
    elif kind == "sim":
        subject = spec.subject_file or spec.subject
        src = open_simulated("end-effector", subject, spec.profile, level=spec.level, seed=spec.seed,
                             sensors=spec.sensor_file, duration=spec.duration)
        name = src.truth.meta["subject"]  # the subject's own name, as its sensor seed
        motion_path = src.motion.path  # the scripted patient of a subject walks the level's path
    else:
        src = _open_source(spec, kind, path)
        motion_path = None
    truth = src.truth
    if spec.truth:
        from tracking.truth.end_effector import read_truth

        truth = read_truth(spec.truth)
    if truth is None:
        raise ValueError(f"evaluate inertial --source {' '.join(spec.source)}: no truth to compare with "
                         "(a recording holds it in DIR/truth/; for live streams give --truth DIR)")
    opened = src  # the live source itself, which says why it ended (faults wrap it)
    if spec.faults:
        from tracking.sources.faults import FaultySource, load_faults

        faults, seed = load_faults(spec.faults)
        src = FaultySource(src, faults, seed)
    try:
        samples = list(src)
        fault = _fault_end(opened)
        if kind != "sim" and spec.duration is not None and samples:
            samples = [s for s in samples if s.t - samples[0].t <= spec.duration]
    finally:
        src.close()
    if fault is not None:
        raise ValueError(f"evaluate inertial --source {' '.join(spec.source)}: the live session ended for a fault "
                         f"after {len(samples)} samples, no figures: {fault}")
    if not samples:
        raise ValueError(f"evaluate inertial: the source gave no samples ({list(spec.source)})")
    if motion_path is None:
        motion_path = truth_exercise_path(truth, src.info)
        name = str((truth.meta or {}).get("subject", path or kind))
    return Session(src.info, samples, truth, None if motion_path is NO_PATH else motion_path, name,
                   time.perf_counter() - t0)


def _fault_end(src) -> str | None:
    """Why a live source ended for a fault (``LiveSource.end_reason``), None for any other
    end and for sources that are not live (a recording, a simulation, faults injected)."""
    from tracking.hal import live_source

    live = live_source(src)
    return None if live is None else live.end_reason


def motion_name(files) -> str:
    """A session name from its marker files: their names' common start (``ADL001`` of
    ADL001FR1.csv, ADL001AR2.csv, ...), else the first file's folder."""
    import os

    stems = [Path(f).stem for f in files]
    common = os.path.commonprefix(stems).rstrip("_-") if len(stems) > 1 else stems[0]
    return common or Path(files[0]).parent.name or "motion"
