"""One chaos run's plan, drawn from the chaos seed and the run's index alone, so that run k
replays by itself (``--only K``) exactly as it ran among the others.

A run is ``sim`` (the headless game on the scripted virtual patient, as fast as it goes)
or ``lsl`` (the headless game on live LSL streams over loopback from the device emulator,
``python main.py publish``, a separate process; real time, so a minority: every
``lsl_every``-th run). Its schedule holds sensor faults (``tracking.sources.faults``: every
``FaultKind`` but ``marker_unseen``, which needs a camera; absurd values and times
included: gyro 1e300, t = inf or nan, time jumps of 1e9 s) and, for an lsl run, device
events (``DeviceEventKind``): the emulator killed and restarted, stopped (SIGSTOP) and
continued, or killed with a foreign device publishing in its place before it returns.

Times: a fault's window is in the source's session time (s from the session's time 0, the
calibration first, about 20 s, then play); a device event's ``t`` is in the first
emulator's session time. The first item of every run cycles through the kinds (sensor
faults for sim runs, device events for lsl runs), so any N of at least the pool's size
draws every kind.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from tracking.sources.faults import Fault, FaultKind, dump_faults

RUN_KINDS = ("sim", "lsl")
CALIBRATION_S = 20.0  # the inertial tracker's calibration before play (hold 3 s, move 17 s)
LEVELS = ("circle", "rectangle", "figure8", "reaching")
SUBJECTS = ("S1", "S2", "S3", "S4", "S5")
# profiles whose cycles in the first minute are labelled (the labels the verdicts are checked against)
SIM_PROFILES = ("proper", "compensatory", "transition", "demo", "static-lean", "stop-and-go")
# lsl runs: one label all session long, so that a cycle's truth does not depend on how a
# restarted device's clock lines up with the first one's
LSL_PROFILES = ("proper", "compensatory")
OPPOSITE = {"proper": "compensatory", "compensatory": "proper"}
# sensor faults: the kinds of --faults an end-effector session can meet (marker_unseen needs a camera)
SENSOR_KINDS = tuple(k for k in FaultKind if k is not FaultKind.MARKER_UNSEEN)
STREAMS = ("imu", "robot", "*")
ABSURD_VALUES = (1e300, -1e300, 1e30, 1e9)          # in the stream's unit (rad/s, m/s^2, m)
ABSURD_TIMES = (math.inf, -math.inf, math.nan, 1e300, -1e9)  # s
ABSURD_JUMPS = (1e9, -1e9)                          # s
BROKEN_CLOCK_S = 1e6  # a stream clock jumped this far for good is broken: the session may end for it
# one stream's clock stepped by more than this for good, the others' not: the IMU and the
# robot are out of sync for the rest of the session and can no longer be paired sample by
# sample (the heading estimation compares their accelerations), so the session may end for it
STREAM_SKEW_S = 0.1


class DeviceEventKind(StrEnum):
    """What happens to the emulator process of an lsl run."""

    RESTART = "restart"   # SIGKILL (no session-end marker), off for `duration` s, started again
    STALL = "stall"       # SIGSTOP for `duration` s, then SIGCONT: silence, then a burst of late samples
    FOREIGN = "foreign"   # SIGKILL, a foreign device (other source id and session, other patient and
    #                       behaviour) publishes for `duration` s, killed, then the device restarts


@dataclass(frozen=True)
class DeviceEvent:
    """One device event at ``t`` s of the first emulator's session time; ``duration`` s:
    how long the device is off (restart), stopped (stall) or replaced (foreign)."""

    kind: DeviceEventKind
    t: float
    duration: float

    def describe(self) -> str:
        return f"{self.kind}({self.t:.1f}+{self.duration:.1f}s)"


@dataclass(frozen=True)
class RunPlan:
    """Everything run ``index`` of chaos seed ``seed`` does: the session (kind, level,
    subject, profile, the patient's seed, play_s s of play after the calibration) and its
    schedule (sensor faults with their seed; device events, lsl runs only)."""

    seed: int
    index: int
    kind: str
    level: str
    subject: str
    profile: str
    patient_seed: int
    play_s: float
    faults: tuple[Fault, ...] = ()
    fault_seed: int = 0
    device_events: tuple[DeviceEvent, ...] = field(default_factory=tuple)

    @property
    def session_s(self) -> float:
        """About how long the session lasts on its own clock, s (calibration and play)."""
        return CALIBRATION_S + self.play_s

    def fault_file(self) -> str:
        """The schedule's sensor faults as a fault file (``--faults``)."""
        return dump_faults(self.faults, self.fault_seed)

    def lasting_faults(self) -> tuple[str, ...]:
        """The faults that break the device for good, the only ones a session may end for: a
        clock jumped by more than ``BROKEN_CLOCK_S`` and never back, or one stream's clock
        stepped by more than ``STREAM_SKEW_S`` for good (the streams out of sync from then on).
        A step of every stream's clock together ("*": a clock synchronised anew) is one a
        session outlasts."""
        return tuple(describe_fault(f) for f in self.faults if f.kind is FaultKind.TIME_JUMP and math.isinf(f.end)
                     and (abs(f.value) >= BROKEN_CLOCK_S or (f.stream != "*" and abs(f.value) > STREAM_SKEW_S)))

    def describe(self) -> str:
        """The schedule in one short line: "stall(imu 31.2+4.0s) restart(25.0+6.0s)"."""
        items = [describe_fault(f) for f in self.faults] + [e.describe() for e in self.device_events]
        return " ".join(items) or "no faults"


def describe_fault(f: Fault) -> str:
    """A fault in a few characters: kind(stream start+length [p=..] [value])."""
    length = "+inf" if math.isinf(f.end) else f"+{f.end - f.start:.1f}"
    extra = "" if f.probability >= 1.0 else f" p={f.probability:.2g}"
    if f.kind in (FaultKind.ABSURD, FaultKind.BAD_TIME, FaultKind.TIME_JUMP, FaultKind.ROPE_SLACK):
        extra += f" {f.value:.3g}"
    if f.kind is FaultKind.STALL and f.backlog:
        extra += " backlog"
    return f"{f.kind}({f.stream} {f.start:.1f}{length}s{extra})"


def run_kind(index: int, lsl_every: int) -> str:
    """Run ``index``'s kind: lsl for every ``lsl_every``-th run from run 0 (0: none)."""
    return "lsl" if lsl_every > 0 and index % lsl_every == 0 else "sim"


def kind_ordinal(index: int, lsl_every: int) -> int:
    """The number of runs of run ``index``'s kind before it."""
    if lsl_every <= 0:
        return index
    n_lsl_upto = index // lsl_every + 1  # lsl runs among 0..index
    return index // lsl_every if index % lsl_every == 0 else index - n_lsl_upto


def _window(rng: np.random.Generator, horizon_s: float, lo: float, hi: float) -> tuple[float, float]:
    start = float(rng.uniform(0.0, horizon_s))
    return round(start, 2), round(start + float(rng.uniform(lo, hi)), 2)


def _hit(rng: np.random.Generator, burst: tuple[float, float], spread: tuple[float, float],
         p_range: tuple[float, float]) -> tuple[tuple[float, float], float]:
    """A burst (every sample over a short window) or a spread (some samples over a long one):
    (window length range, probability)."""
    if rng.random() < 0.5:
        return burst, 1.0
    return spread, round(float(rng.uniform(*p_range)), 3)


def draw_fault(rng: np.random.Generator, kind: FaultKind, horizon_s: float) -> Fault:
    """One sensor fault of ``kind`` somewhere in [0, horizon_s) s of session time."""
    stream = str(rng.choice(STREAMS))
    if kind in (FaultKind.DROP, FaultKind.NAN, FaultKind.INF, FaultKind.ABSURD):
        length, p = _hit(rng, (0.05, 6.0), (2.0, 20.0), (0.01, 0.5))
        start, end = _window(rng, horizon_s, *length)
        value = float(rng.choice(ABSURD_VALUES)) if kind is FaultKind.ABSURD else 0.0
        return Fault(kind, stream, start, end, probability=p, value=value)
    if kind is FaultKind.BAD_TIME:
        length, p = _hit(rng, (0.01, 0.1), (2.0, 20.0), (0.005, 0.05))
        start, end = _window(rng, horizon_s, *length)
        return Fault(kind, stream, start, end, probability=p, value=float(rng.choice(ABSURD_TIMES)))
    if kind in (FaultKind.DUPLICATE, FaultKind.OUT_OF_ORDER):
        start, end = _window(rng, horizon_s, 1.0, 15.0)
        return Fault(kind, stream, start, end, probability=round(float(rng.uniform(0.05, 0.5)), 3))
    if kind is FaultKind.TIME_JUMP:
        value = float(rng.choice(ABSURD_JUMPS)) if rng.random() < 0.5 else round(float(rng.uniform(-2.0, 2.0)), 3)
        start, end = _window(rng, horizon_s, 0.05, 5.0)
        return Fault(kind, stream, start, math.inf if rng.random() < 0.3 else end, value=value)
    if kind is FaultKind.STALL:
        start, end = _window(rng, horizon_s, 0.5, 12.0)
        return Fault(kind, stream, start, end, backlog=bool(rng.random() < 0.5))
    if kind is FaultKind.ROPE_SLACK:
        start, end = _window(rng, horizon_s, 2.0, 15.0)
        return Fault(kind, "robot", start, end, value=round(float(rng.uniform(0.03, 0.25)), 3),
                     rope=int(rng.choice((-1, 0, 1))))
    raise ValueError(f"chaos: no way to draw a fault of kind {kind!r} for an end-effector session")


def draw_device_event(rng: np.random.Generator, kind: DeviceEventKind, horizon_s: float) -> DeviceEvent:
    """One device event of ``kind`` at 5 s .. ``horizon_s`` s of the emulator's session; a
    foreign device comes in play (after the calibration), where its data would be judged."""
    lo = CALIBRATION_S + 2.0 if kind is DeviceEventKind.FOREIGN else 5.0
    t = round(float(rng.uniform(lo, max(horizon_s, lo + 1.0))), 2)
    lo, hi = {DeviceEventKind.RESTART: (1.0, 12.0), DeviceEventKind.STALL: (1.0, 12.0),
              DeviceEventKind.FOREIGN: (6.0, 15.0)}[kind]
    return DeviceEvent(kind, t, round(float(rng.uniform(lo, hi)), 2))


def draw_plan(seed: int, index: int, lsl_every: int = 8, calm: bool = False) -> RunPlan:
    """Run ``index``'s plan for chaos seed ``seed`` (the same whatever else runs). calm: no
    faults and no device events (the baseline the schedules are judged against)."""
    if seed < 0 or index < 0:
        raise ValueError(f"chaos: seed and run index must be non-negative, got seed {seed}, run {index}")
    rng = np.random.default_rng([seed, index])
    kind = run_kind(index, lsl_every)
    ordinal = kind_ordinal(index, lsl_every)
    level = str(rng.choice(LEVELS))
    subject = str(rng.choice(SUBJECTS))
    profile = str(rng.choice(LSL_PROFILES if kind == "lsl" else SIM_PROFILES))
    patient_seed = int(rng.integers(0, 10_000))
    play_s = round(float(rng.uniform(15.0, 20.0) if kind == "lsl" else rng.uniform(20.0, 35.0)), 1)
    fault_seed = int(rng.integers(0, 10_000))
    horizon = CALIBRATION_S + play_s
    faults: list[Fault] = []
    events: list[DeviceEvent] = []
    if not calm:
        if kind == "lsl":
            device_kinds = tuple(DeviceEventKind)
            events.append(draw_device_event(rng, device_kinds[ordinal % len(device_kinds)], horizon))
            if rng.random() < 0.3:
                events.append(draw_device_event(rng, DeviceEventKind(rng.choice(device_kinds)), horizon))
            n_faults = int(rng.integers(0, 3))
        else:
            faults.append(draw_fault(rng, SENSOR_KINDS[ordinal % len(SENSOR_KINDS)], horizon))
            n_faults = int(rng.integers(0, 4))
        faults += [draw_fault(rng, FaultKind(rng.choice(SENSOR_KINDS)), horizon) for _ in range(n_faults)]
    events.sort(key=lambda e: e.t)
    return RunPlan(seed=seed, index=index, kind=kind, level=level, subject=subject, profile=profile,
                   patient_seed=patient_seed, play_s=play_s, faults=tuple(faults), fault_seed=fault_seed,
                   device_events=tuple(events))
