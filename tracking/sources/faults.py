"""Fault injection: a source wrapper that makes any sensor source misbehave like real
sensors do, for tests and for the device emulator (``publish --faults FILE``).

``FaultySource(source, faults, seed)`` yields the wrapped source's samples with the faults
applied; ``timed()`` yields (true time, sample) pairs, the true time being when the sample
is to be sent (the emulator paces by it, so a timestamp jump does not stall it).
``injected`` logs every fault applied: (true time, stream key, kind).

Fault kinds (each ``Fault`` acts on samples of one stream key, or "*" for all, whose true
time lies in [start, end)):

- ``drop``: samples dropped with ``probability`` (1 = a burst of consecutive drops);
- ``nan`` / ``inf``: values replaced by NaN / +inf with ``probability`` (IMU: gyr and acc;
  robot: cuff and elbow positions; exo: joints; camera: depth);
- ``absurd``: the same values replaced by the finite ``value`` with ``probability`` (1e300:
  a gyro reading no sensor gives, but that no finiteness check catches);
- ``bad_time``: the sample time replaced by ``value`` with ``probability`` (inf, -inf,
  nan or any absurd time; the sending time stays the true one);
- ``duplicate``: the sample is sent twice (same time stamp, same values);
- ``out_of_order``: the sample is sent after the next sample of its stream;
- ``time_jump``: sample times shifted by ``value`` s (end = inf: the clock stays jumped);
- ``stall``: the stream is silent over the window; with ``backlog`` the held samples
  are all sent when it ends (their old time stamps), else they are lost;
- ``rope_slack``: robot rope ``rope`` (0 wrist, 1 proximal, -1 both) pays out ``value``
  m of excess length: the rope length grows and the cuff computed from it moves along the
  rope direction (the deflection angles, ``tracking.rope_geometry``), the elbow with it;
- ``marker_unseen``: camera frames blanked (rgb black, depth 0): no marker is visible.

A fault file (TOML) lists them::

    seed = 1
    [[fault]]
    kind = "stall"
    stream = "imu"
    start = 20.0
    duration = 5.0      # or: end = 25.0
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, replace
from enum import StrEnum
from pathlib import Path
from typing import Callable, Iterable, Iterator

import numpy as np

from tracking.hal import (CameraFrame, ExoSample, HasTruth, ImuSample, RobotSample, Sample, SourceTruth,
                          stream_key)
from tracking.io.toml import check_flag, check_number, field_error, read_toml


class FaultKind(StrEnum):
    """The faults a ``Fault`` can inject (the values are the fault files' ``kind``)."""

    DROP = "drop"
    NAN = "nan"
    INF = "inf"
    ABSURD = "absurd"
    BAD_TIME = "bad_time"
    DUPLICATE = "duplicate"
    OUT_OF_ORDER = "out_of_order"
    TIME_JUMP = "time_jump"
    STALL = "stall"
    ROPE_SLACK = "rope_slack"
    MARKER_UNSEEN = "marker_unseen"


_ONLY = {FaultKind.ROPE_SLACK: RobotSample, FaultKind.MARKER_UNSEEN: CameraFrame}
# the streams a fault may name: a sample's ``stream`` (every camera) or its stream key
# (``tracking.hal.stream_key``: one camera, ``camera_<id>``), or "*" for all
STREAM_NAMES = ("*", "imu", "robot", "exo", "camera")
_STREAMS_OF = {FaultKind.ROPE_SLACK: ("*", "robot"), FaultKind.MARKER_UNSEEN: ("*", "camera")}
MAX_SLACK_M = 1.0  # excess rope length of a rope_slack fault, m: more is no slack but a cut rope


def stream_names_text() -> str:
    """The stream names a fault may give, for error messages."""
    return ", ".join(repr(n) for n in STREAM_NAMES) + ", 'camera_<id>' (one camera, e.g. 'camera_r0')"


def _valid_stream(name: object) -> bool:
    return isinstance(name, str) and (name in STREAM_NAMES or (name.startswith("camera_") and len(name) > 7))


@dataclass(frozen=True)
class Fault:
    """One fault over the true-time window [start, end) s of stream ``stream``.

    probability: share of the window's samples hit (drop, nan, inf, absurd, bad_time,
    duplicate, out_of_order). value: the time_jump offset (s), the rope_slack excess length
    (m), the absurd value (the stream's unit) or the bad_time sample time (s).
    backlog: stall only: send the held samples when the stall ends. rope: rope_slack only."""

    kind: FaultKind
    stream: str = "*"
    start: float = 0.0
    end: float = math.inf
    probability: float = 1.0
    value: float = 0.0
    backlog: bool = False
    rope: int = -1

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "kind", FaultKind(self.kind))
        except ValueError:
            raise ValueError(f"Fault.kind: expected one of {tuple(k.value for k in FaultKind)}, "
                             f"got {self.kind!r}") from None
        # a misspelt stream or a NaN/negative number would inject nothing, silently
        where = f"Fault({self.kind})"
        if not _valid_stream(self.stream):
            raise field_error(where, "stream", f"one of {stream_names_text()}", self.stream)
        allowed = _STREAMS_OF.get(self.kind)
        if allowed is not None and not (self.stream in allowed or self.stream.startswith(f"{allowed[1]}_")):
            raise field_error(where, "stream", f"{allowed[1]!r} or '*' (a {self.kind} fault acts on "
                              f"{allowed[1]} samples only)", self.stream)
        check_number(where, "start", self.start, 0.0, unit="s")
        if not (isinstance(self.end, (int, float)) and not isinstance(self.end, bool) and self.end > self.start):
            raise ValueError(f"{where}: expected end > start, got [{self.start}, {self.end})")
        check_number(where, "probability", self.probability, 0.0, 1.0)
        if not (isinstance(self.rope, int) and not isinstance(self.rope, bool) and self.rope in (-1, 0, 1)):
            raise ValueError(f"{where}.rope: expected -1 (both), 0 (wrist) or 1 (proximal), got {self.rope}")
        check_flag(where, "backlog", self.backlog)
        if self.kind is FaultKind.TIME_JUMP and not math.isfinite(self.value):
            raise ValueError(f"Fault(time_jump).value: expected a finite offset in s, got {self.value}")
        if self.kind is FaultKind.ROPE_SLACK:
            check_number(where, "value", self.value, 0.0, MAX_SLACK_M, unit="m")
        elif self.kind is FaultKind.BAD_TIME:
            # the bad time itself: inf, -inf and nan are what this fault is for
            if not isinstance(self.value, (int, float)) or isinstance(self.value, bool):
                raise field_error(where, "value", "a time in s (inf, -inf or nan too)", self.value)
        else:
            check_number(where, "value", self.value)  # absurd too: finite (nan and inf are their own kinds)

    def applies(self, key: str, sample: Sample, t_true: float) -> bool:
        if self.stream not in ("*", key, sample.stream):
            return False
        only = _ONLY.get(self.kind)
        return (only is None or isinstance(sample, only)) and self.start <= t_true < self.end


def load_faults(path: str | Path) -> tuple[list[Fault], int]:
    """Faults and seed from a TOML fault file; errors name the file and the entry."""
    path = Path(path)
    data = read_toml(path, "fault")
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or seed < 0:
        raise ValueError(f"{path}: seed: expected a non-negative integer, got {seed!r}")
    unknown = set(data) - {"seed", "fault"}
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)}; expected 'seed' and [[fault]] tables")
    faults = []
    fields = {"kind", "stream", "start", "end", "duration", "probability", "value", "backlog", "rope"}
    for i, entry in enumerate(data.get("fault", [])):
        where = f"{path}: fault[{i}]"
        if not isinstance(entry, dict):
            raise ValueError(f"{where}: expected a [[fault]] table")
        bad = set(entry) - fields
        if bad:
            raise ValueError(f"{where}: unknown keys {sorted(bad)}; expected some of {sorted(fields)}")
        kw = dict(entry)
        if "duration" in kw:
            if "end" in kw:
                raise ValueError(f"{where}: give 'end' or 'duration', not both")
            duration = check_number(where, "duration", kw.pop("duration"), 0.0, lo_open=True, unit="s")
            kw["end"] = check_number(where, "start", kw.get("start", 0.0), 0.0, unit="s") + duration
        try:
            faults.append(Fault(**kw))
        except (TypeError, ValueError) as e:
            raise ValueError(f"{where}: {e}") from None
    return faults, seed


def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    return json.dumps(str(v))  # a TOML basic string (JSON's escapes are TOML's)


def dump_faults(faults: Iterable[Fault], seed: int = 0) -> str:
    """The fault file (TOML) that ``load_faults`` reads back to ``faults`` and ``seed``:
    every field of each fault, an open end omitted."""
    lines = [f"seed = {int(seed)}"]
    for f in faults:
        lines.append("[[fault]]")
        for name, v in asdict(f).items():
            if name == "end" and v == math.inf:
                continue
            lines.append(f"{name} = {_toml_value(str(v) if name == 'kind' else v)}")
    return "\n".join(lines) + "\n"


def non_finite(sample: Sample, value: float) -> Sample:
    """The sample with its measured values replaced by ``value`` (NaN, inf, or an absurd
    finite value)."""
    if isinstance(sample, ImuSample):
        return replace(sample, gyr=np.full(3, value), acc=np.full(3, value))
    if isinstance(sample, RobotSample):
        return replace(sample, wrist_cuff=np.full(3, value), proximal_cuff=np.full(3, value),
                       elbow=np.full(3, value))
    if isinstance(sample, ExoSample):
        return replace(sample, joints=np.full(np.shape(sample.joints), value))
    return replace(sample, depth=np.full(np.shape(sample.depth), value, dtype=np.float32))


def rope_slack(sample: RobotSample, excess: float, rope: int, cuff_to_elbow: float | None) -> RobotSample:
    """A robot sample with ``excess`` m of slack on rope ``rope`` (-1 both): the measured
    length grows and the cuff computed from it moves by ``excess`` along the rope's
    direction (from its deflection angles; straight down when the sample has none); the
    elbow follows Eq. 13 with ``cuff_to_elbow`` (l_p, m), or moves with the proximal cuff."""
    from tracking.rope_geometry import direction_from_tilt, elbow_from_cuffs

    ropes = (0, 1) if rope == -1 else (rope,)
    cuffs = [np.array(sample.wrist_cuff, float), np.array(sample.proximal_cuff, float)]
    lengths = None if sample.rope_length is None else np.array(sample.rope_length, float)
    for r in ropes:
        u = np.array([0.0, 0.0, -1.0]) if sample.deflection is None else \
            direction_from_tilt(np.asarray(sample.deflection, float)[r])
        cuffs[r] = cuffs[r] + excess * u
        if lengths is not None:
            lengths[r] += excess
    if cuff_to_elbow is not None:
        elbow = elbow_from_cuffs(cuffs[0], cuffs[1], cuff_to_elbow)  # Eq. 13
    else:
        elbow = np.asarray(sample.elbow, float) + (cuffs[1] - sample.proximal_cuff)
    return replace(sample, wrist_cuff=cuffs[0], proximal_cuff=cuffs[1], elbow=elbow, rope_length=lengths)


def blank_frame(frame: CameraFrame) -> CameraFrame:
    """The frame of a camera that sees nothing: black rgb, depth 0 (no reading)."""
    return replace(frame, rgb=np.zeros_like(frame.rgb), depth=np.zeros_like(frame.depth))


@dataclass
class _Injection:
    """What one pass of ``FaultySource.timed`` carries from sample to sample: the samples
    each backlogged stall holds (by fault index), the sample of each stream key waiting
    to go after the next one, and l_p (m, Eq. 13) for rope slack."""

    cuff_to_elbow: float | None
    held: dict[int, list[tuple[float, Sample]]] = field(default_factory=dict)
    swapped: dict[str, Sample] = field(default_factory=dict)
    copies: int = 1  # of the current sample


# One function per fault kind: (pass state, fault index, fault, stream key, true time,
# sample so far) -> the sample as sent (None: not sent now).
_Apply = Callable[[_Injection, int, Fault, str, float, Sample], Sample | None]


def _drop(run: _Injection, i: int, f: Fault, key: str, t_true: float, s: Sample) -> Sample | None:
    return None


def _stall(run: _Injection, i: int, f: Fault, key: str, t_true: float, s: Sample) -> Sample | None:
    if f.backlog:
        run.held.setdefault(i, []).append((t_true, s))
    return None


def _nan(run: _Injection, i: int, f: Fault, key: str, t_true: float, s: Sample) -> Sample | None:
    return non_finite(s, math.nan)


def _inf(run: _Injection, i: int, f: Fault, key: str, t_true: float, s: Sample) -> Sample | None:
    return non_finite(s, math.inf)


def _absurd(run: _Injection, i: int, f: Fault, key: str, t_true: float, s: Sample) -> Sample | None:
    return non_finite(s, f.value)


def _bad_time(run: _Injection, i: int, f: Fault, key: str, t_true: float, s: Sample) -> Sample | None:
    return replace(s, t=f.value)


def _duplicate(run: _Injection, i: int, f: Fault, key: str, t_true: float, s: Sample) -> Sample | None:
    run.copies = 2
    return s


def _time_jump(run: _Injection, i: int, f: Fault, key: str, t_true: float, s: Sample) -> Sample | None:
    return replace(s, t=s.t + f.value)


def _rope_slack(run: _Injection, i: int, f: Fault, key: str, t_true: float, s: Sample) -> Sample | None:
    return rope_slack(s, f.value, f.rope, run.cuff_to_elbow)


def _marker_unseen(run: _Injection, i: int, f: Fault, key: str, t_true: float, s: Sample) -> Sample | None:
    return blank_frame(s)


def _out_of_order(run: _Injection, i: int, f: Fault, key: str, t_true: float, s: Sample) -> Sample | None:
    if key in run.swapped:  # one swap at a time per stream
        return s
    run.swapped[key] = s
    return None


APPLY: dict[FaultKind, _Apply] = {
    FaultKind.DROP: _drop, FaultKind.STALL: _stall, FaultKind.NAN: _nan, FaultKind.INF: _inf,
    FaultKind.DUPLICATE: _duplicate, FaultKind.TIME_JUMP: _time_jump, FaultKind.ROPE_SLACK: _rope_slack,
    FaultKind.MARKER_UNSEEN: _marker_unseen, FaultKind.OUT_OF_ORDER: _out_of_order,
    FaultKind.ABSURD: _absurd, FaultKind.BAD_TIME: _bad_time,
}


class FaultySource:
    """``source`` with ``faults`` injected (deterministic for a seed): a source of its own
    (``tracking.hal.HasTruth``) with the wrapped source's ``info`` and ``truth``. It is
    never live: polling would bypass the faults, so a live source with faults is iterated."""

    def __init__(self, source: HasTruth, faults: Iterable[Fault], seed: int = 0):
        self.source = source
        self.info = source.info
        self.faults = list(faults)
        self.seed = seed
        self.injected: list[tuple[float, str, FaultKind]] = []

    @property
    def truth(self) -> SourceTruth | None:
        """The wrapped source's truth: the faults act on the sensors, not on the body."""
        return self.source.truth

    def timed(self) -> Iterator[tuple[float, Sample]]:
        """(true time, sample) in the order the faulty device would send them."""
        rng = np.random.default_rng(self.seed)
        run = _Injection(self.info.params.get("cuff_to_elbow_m"))
        held, swapped = run.held, run.swapped
        log = self.injected
        t_true = 0.0
        for sample in self.source:
            t_true = float(sample.t)
            # stalls that ended: their backlog goes out now
            for i in [i for i in held if t_true >= self.faults[i].end]:
                for item in held.pop(i):
                    yield t_true, item[1]
            key = stream_key(sample)
            out: Sample | None = sample
            run.copies = 1
            for i, f in enumerate(self.faults):
                if out is None or not f.applies(key, sample, t_true):
                    continue
                hit = f.probability >= 1.0 or rng.random() < f.probability
                if not hit:
                    continue
                log.append((t_true, key, f.kind))
                out = APPLY[f.kind](run, i, f, key, t_true, out)
            if out is None:
                continue
            for _ in range(run.copies):
                yield t_true, out
            if key in swapped and swapped[key] is not out:
                yield t_true, swapped.pop(key)
        for items in held.values():  # the source ended during a stall or a swap
            for _, s in items:
                yield t_true, s
        for s in swapped.values():
            yield t_true, s

    def __iter__(self) -> Iterator[Sample]:
        return (s for _, s in self.timed())

    def close(self) -> None:
        self.source.close()
