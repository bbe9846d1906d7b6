"""The stream guard: the one place that decides whether a sample may reach a tracker.

Every tracker owns one ``StreamGuard`` (made by ``StreamGuard(info, config)`` in its
constructor, the only construction) and passes every sample through ``admit`` before it
uses it; what the guard refuses never reaches the estimator. Per stream (``hal.stream_key``:
"imu", "robot", "exo", "camera_r0", ...) it checks, in this order:

1. **Device identity.** The first ``DeviceIdentity`` a live stream announces
   (``StreamStatus.identity``, given to ``observe``) is pinned; while the stream's current
   outlet differs from the pinned one (``DeviceIdentity.differences``) its samples are refused
   (flag ``foreign_device``, detail "imu: source_id: ..."); they are accepted again when
   the pinned device returns. Identities are applied at their event's time, so a sample
   stamped before a reconnect still counts as the old outlet's.
2. **Plausibility.** Shapes and ranges of the stream format (the ``*_MAX`` constants below,
   each with why): gyroscope, accelerometer, robot positions, rope lengths and deflections,
   encoder values, depth. NaN and inf fail every range. Refused: ``invalid_sample``, with a
   detail naming the stream, the field and the value.
3. **Time.** Non-finite stamps are refused (``invalid_sample``). A stamp not after its
   stream's newest is refused (duplicate, out of order: ``time_jump``). A stamp more than
   ``TrackerConfig.time_jump_s`` (5 s) ahead of the session's newest accepted sample (any
   stream), or that far behind its own stream's, is a jump: refused as a stray until the
   jumped clock has lasted 0.5 s of its own consistent time (``JumpConfirmation``), then
   accepted as the new clock: admission ``RESTART`` (the tracker forgets its time-dependent
   state), the guard's clocks restart there and, unless the jump is a forward gap of at
   most ``MAX_OUTAGE_S`` (120 s: it may be an outage, time that passed), ``clock_shift``
   grows by it (the new clock's first stamp minus the old clock's newest: time on the
   shifted clock goes on where it was). A paced replay re-bases on it, so a jumped
   recording never stalls the others, and the game re-times the states by it, so play
   time goes on. With a local
   clock (``use_clock``: a live source's time now), a stamp more than ``time_jump_s`` from
   it either way is refused too, and never confirmed as a jump; a stamp that fits it is
   never a jump, whatever the gap before it (a live outage).

Loss is judged on the accepted samples only: ``silent(stream, t)`` is True when the stream
has had no accepted sample for more than ``TrackerConfig.lost_timeout_s`` (0.3 s) at time t
(``*_lost`` flags, ``LOSS_FLAGS``). Refusals set their flag for ``TrackerConfig.flag_hold_s``
(1 s) on the session clock; ``flags(t)`` / ``details(flags)`` are what a tracker publishes in
``TrackingState.flags`` / ``flag_details``; ``refused`` counts refusals per (stream, flag).

Cheap by design (every sample of every stream passes): plain float comparisons on
``ndarray.tolist()`` values for the small samples; numpy only on camera depth images.
The flag names are ``tracking.state.FLAG_MESSAGES`` keys (the vocabulary lives there).
"""
from __future__ import annotations

import math
from enum import IntEnum
from typing import Callable

import numpy as np

from tracking.hal import (CameraFrame, DeviceIdentity, ExoSample, ImuSample, RobotSample, Sample, SourceInfo,
                          StreamStatus, stream_key)
from tracking.tracker_config import TrackerConfig

# -- plausibility ranges (SI units; a value outside cannot be a measurement of an arm) ----
# The largest full-scale range of MEMS gyroscopes in wearable IMUs is +-4000 deg/s (most are
# +-2000); a human arm peaks near 1500 deg/s (throwing). Beyond it a reading is corrupt.
GYRO_MAX_RAD_S = math.radians(4000.0)
# The largest full-scale range of wearable IMU accelerometers is +-32 g (most +-16 g); an arm
# moved in a rehabilitation exercise stays within a few g.
ACC_MAX_M_S2 = 32.0 * 9.80665
# No rehabilitation robot or motion-capture volume spans more than 10 m from its frame's
# origin; a value beyond is a corrupt reading or wrong units (mm taken for m: 300 mm -> 300 m).
POSITION_MAX_M = 10.0
# A cable robot's ropes are shorter than its workspace; a negative length is not a length.
ROPE_LENGTH_MAX_M = POSITION_MAX_M
# Rope deflection angles are tilts from straight down: within +-pi by definition.
DEFLECTION_MAX_RAD = math.pi
# Exoskeleton encoders: revolute joints within one turn either way (+-2 pi rad), prismatic
# ones (m) far inside that; a value beyond is an encoder fault or a counter wrap.
ENCODER_MAX = 2.0 * math.pi
# RGB-D depth sensors read up to about 10 m; 0 or NaN means "no reading" (``hal``), negative
# or infinite values are not depths.
DEPTH_MAX_M = 10.0

# s: the longest device outage a session waits through (the live default; a wireless IMU's
# battery swap takes 10-60 s). A recording's forward gap up to this long may be an outage,
# time that passed; a longer one, or any backward jump, can only be a clock that jumped.
MAX_OUTAGE_S = 120.0

LOSS_FLAGS = {"imu": "imu_lost", "robot": "robot_lost", "exo": "exo_lost", "camera": "camera_lost"}


def loss_flag(stream: str) -> str:
    """The flag of a silent stream: "imu_lost", "robot_lost", "exo_lost", "camera_lost"
    (every camera stream "camera_<id>"); "<stream>_lost" for any other."""
    return LOSS_FLAGS.get(stream.split("_")[0], f"{stream}_lost")


def _vec_problem(stream: str, name: str, v, n: int, limit: float, unit: str, lo: float | None = None) -> str | None:
    """None when ``v`` is an (n,) ndarray of values in [-limit, limit] (or [lo, limit]),
    else what is wrong, naming stream and field."""
    if not isinstance(v, np.ndarray) or v.shape != (n,):
        return f"{stream}: {name} has shape {np.shape(v)}, expected ({n},)"
    low = -limit if lo is None else lo
    for x in v.tolist():
        if not low <= x <= limit:  # False for NaN as for inf
            return f"{stream}: {name} = {x!r} {unit}, expected {low:g}..{limit:g}"
    return None


def _ok3(v, limit: float) -> bool:
    """``v`` is a (3,) ndarray with every value in [-limit, limit] (the fast path: plain
    float comparisons, False for NaN and inf)."""
    if type(v) is not np.ndarray or v.shape != (3,):
        return False
    x, y, z = v.tolist()
    return abs(x) <= limit and abs(y) <= limit and abs(z) <= limit


def _ok_within(v, shapes: tuple[tuple[int, ...], ...], lo: float, hi: float) -> bool:
    """``v`` is an ndarray of one of ``shapes`` with every value in [lo, hi] (the fast path
    of the rope lengths and deflections: plain float comparisons, False for NaN and inf)."""
    if type(v) is not np.ndarray or v.shape not in shapes:
        return False
    for x in v.ravel().tolist():
        if not lo <= x <= hi:
            return False
    return True


def sample_problem(sample: Sample, stream: str, n_joints: int | None = None) -> str | None:
    """None when the sample's values are plausible for its stream format, else a text naming
    the stream, the field, the value and the range. n_joints: ExoSample.joints length
    (the source's ``exo_joints``), None for any."""
    if isinstance(sample, ImuSample):
        g, a = sample.gyr, sample.acc
        if type(g) is np.ndarray and type(a) is np.ndarray and g.shape == a.shape == (3,):
            (gx, gy, gz), (ax, ay, az) = g.tolist(), a.tolist()  # the fast path, inline: every IMU sample
            if (abs(gx) <= GYRO_MAX_RAD_S and abs(gy) <= GYRO_MAX_RAD_S and abs(gz) <= GYRO_MAX_RAD_S
                    and abs(ax) <= ACC_MAX_M_S2 and abs(ay) <= ACC_MAX_M_S2 and abs(az) <= ACC_MAX_M_S2):
                return None
        return (_vec_problem(stream, "gyr", sample.gyr, 3, GYRO_MAX_RAD_S, "rad/s")
                or _vec_problem(stream, "acc", sample.acc, 3, ACC_MAX_M_S2, "m/s^2"))
    if isinstance(sample, RobotSample):
        rope, defl = sample.rope_length, sample.deflection
        if (_ok3(sample.wrist_cuff, POSITION_MAX_M) and _ok3(sample.proximal_cuff, POSITION_MAX_M)
                and _ok3(sample.elbow, POSITION_MAX_M)
                and (rope is None or _ok_within(rope, ((2,),), 0.0, ROPE_LENGTH_MAX_M))
                and (defl is None or _ok_within(defl, ((2, 2), (4,)), -DEFLECTION_MAX_RAD, DEFLECTION_MAX_RAD))):
            return None
        p = (_vec_problem(stream, "wrist_cuff", sample.wrist_cuff, 3, POSITION_MAX_M, "m")
             or _vec_problem(stream, "proximal_cuff", sample.proximal_cuff, 3, POSITION_MAX_M, "m")
             or _vec_problem(stream, "elbow", sample.elbow, 3, POSITION_MAX_M, "m"))
        if p is None and sample.rope_length is not None:
            p = _vec_problem(stream, "rope_length", sample.rope_length, 2, ROPE_LENGTH_MAX_M, "m", lo=0.0)
        if p is None and sample.deflection is not None:
            d = sample.deflection
            p = _vec_problem(stream, "deflection", d.reshape(-1) if isinstance(d, np.ndarray) and d.shape == (2, 2)
                             else d, 4, DEFLECTION_MAX_RAD, "rad")
        return p
    if isinstance(sample, ExoSample):
        q = sample.joints
        n = n_joints if n_joints else (q.shape[0] if isinstance(q, np.ndarray) and q.ndim == 1 else -1)
        return _vec_problem(stream, "joints", q, n, ENCODER_MAX, "rad or m")
    if isinstance(sample, CameraFrame):
        rgb, depth = sample.rgb, sample.depth
        if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            return f"{stream}: rgb has shape {np.shape(rgb)}, expected (H, W, 3) uint8"
        if not isinstance(depth, np.ndarray) or depth.shape != rgb.shape[:2]:
            return f"{stream}: depth has shape {np.shape(depth)}, expected {rgb.shape[:2]}"
        bad = (depth < 0.0) | (depth > DEPTH_MAX_M)  # NaN (no reading) passes both
        if bad.any():
            return f"{stream}: depth = {float(depth[bad].flat[0])!r} m, expected 0..{DEPTH_MAX_M:g} or NaN"
        return None
    return f"{stream}: unknown sample type {type(sample).__name__}"


# -- time ------------------------------------------------------------------------------------

class JumpConfirmation:
    """Telling a sensor clock that jumped from a few stray time stamps.

    A sample far (more than ``jump_s``, 5 s) from where the clock should be is either a stray
    (a corrupt stamp, a short glitch: refuse it and carry on) or the first of a clock that
    jumped for good (a device restarted: start again from the new clock). ``jumped(t)`` for
    such a sample: True when the jump is confirmed (its samples have spanned ``confirm_s``,
    0.5 s, of their own consistent time; ``t_jumped`` is then the first stamp of the new
    clock, s), False to refuse it. ``normal()`` for every other sample; ``forget_after``
    normal samples in between forget a pending jump."""

    def __init__(self, jump_s: float = 5.0, confirm_s: float = 0.5, forget_after: int = 25):
        self.jump_s = float(jump_s)
        self.confirm_s = float(confirm_s)
        self.forget_after = int(forget_after)
        self.t_jumped: float | None = None  # the first stamp of the last confirmed clock, s
        self.reset()

    def reset(self) -> None:
        self._t_first: float | None = None  # first stamp of the pending jumped clock
        self._t_newest: float | None = None
        self._normal = 0

    @property
    def pending(self) -> bool:
        return self._t_first is not None

    def jumped(self, t: float) -> bool:
        if self._t_first is None or abs(t - self._t_newest) > self.jump_s:
            self._t_first = self._t_newest = t  # a new candidate clock
        else:
            self._t_newest = max(self._t_newest, t)
        self._normal = 0
        if self._t_newest - self._t_first >= self.confirm_s:
            self.t_jumped = self._t_first
            self.reset()
            return True
        return False

    def normal(self) -> None:
        if self._t_first is not None:
            self._normal += 1
            if self._normal >= self.forget_after:
                self.reset()


class Admission(IntEnum):
    """What ``StreamGuard.admit`` decided: use the sample, refuse it, or use it as the first
    sample of a clock that jumped for good (forget everything time-dependent first)."""

    ACCEPT = 0
    REFUSE = 1
    RESTART = 2


# -- the guard --------------------------------------------------------------------------------

class StreamGuard:
    """Per-stream admission of samples; see the module docstring.

    info: the source (its ``exo_joints`` fix the encoder sample's length). config: the
    session's TrackerConfig (``lost_timeout_s``, ``time_jump_s``, ``flag_hold_s``).
    now: the local clock on the samples' time axis (s; a live source's), or None (a
    replay, a simulation: no clock but the samples'); set with ``use_clock``."""

    def __init__(self, info: SourceInfo, config: TrackerConfig, now: Callable[[], float] | None = None):
        self.now = now
        self.lost_timeout_s = config.lost_timeout_s
        self.time_jump_s = config.time_jump_s
        self.flag_hold_s = config.flag_hold_s
        self.n_joints = len(info.exo_joints) or None
        self.clock_shift = 0.0  # s: the sum of the confirmed clock jumps (new clock - old)
        self.refused: dict[tuple[str, str], int] = {}  # (stream, flag) -> samples refused
        self._jump = JumpConfirmation(config.time_jump_s)
        self._last: dict[str, float] = {}  # stream -> newest accepted time, s
        self._t_ref: float | None = None  # newest accepted time of any stream, s
        self._flag_until: dict[str, float] = {}  # flag -> session time until which it is on
        self._on_until = -math.inf  # the latest of those times: no flag is on after it
        self._detail: dict[str, str] = {}  # flag -> what its latest occurrence was
        self._pinned: dict[str, DeviceIdentity] = {}
        self._pending: dict[str, list[tuple[float, DeviceIdentity]]] = {}  # identities not yet in force
        self._foreign: dict[str, str] = {}  # stream -> "imu: source_id: ..." while refused
        self._refusing: dict[str, str] = {}  # stream -> why its newest sample was refused (until one is accepted)

    def use_clock(self, now: Callable[[], float] | None) -> None:
        """Check stamps against this local clock from now on (a live source's time now on
        the samples' clock, s: ``LiveSource.now``, given by the game's ``LiveFeed``): a
        sample more than ``time_jump_s`` ahead of it or behind it is refused
        (``time_jump``) and never taken for a new clock. Behind includes a sample the
        consumer takes more than ``time_jump_s`` after it arrived: a game that far
        behind real time judges nothing on stale samples (the recording keeps them)."""
        self.now = now

    # -- identity -------------------------------------------------------------------------
    def observe(self, event: StreamStatus) -> tuple[str, ...]:
        """A live stream's status change (``LiveSource.events``, in order): an identity
        comes into force for the stream's samples from ``event.t`` on. Returns the guard's
        decision about it: how the announced outlet differs from the stream's pinned device
        (``DeviceIdentity.differences``), empty for the pinned device (the first identity
        of a stream is pinned here) and for an event without identity. The game words its
        notices from this (``game.feeds.LiveFeed``): one pinning rule."""
        if event.identity is None:
            return ()
        self._pending.setdefault(event.stream, []).append((event.t, event.identity))
        return self._pinned.setdefault(event.stream, event.identity).differences(event.identity)

    def _apply_identities(self, stream: str, t: float) -> None:
        pending = self._pending[stream]
        while pending and not pending[0][0] > t:
            identity = pending.pop(0)[1]
            diff = self._pinned[stream].differences(identity)  # pinned by ``observe``
            if diff:
                self._foreign[stream] = f"{stream}: " + "; ".join(diff)
            else:
                self._foreign.pop(stream, None)
        if not pending:
            del self._pending[stream]

    # -- admission ------------------------------------------------------------------------
    def admit(self, sample: Sample) -> Admission:
        """Decide about one sample (call once per sample, in arrival order)."""
        key = sample.stream if type(sample) is not CameraFrame else stream_key(sample)
        t = sample.t
        if key in self._pending and t == t:
            self._apply_identities(key, t)
        if key in self._foreign:
            return self._refuse(key, "foreign_device", self._foreign[key], t)
        problem = sample_problem(sample, key, self.n_joints)
        if problem is not None:
            return self._refuse(key, "invalid_sample", problem, t)
        if not math.isfinite(t):
            return self._refuse(key, "invalid_sample", f"{key}: time stamp {t!r}", t)
        own = self._last.get(key)
        ref = self._t_ref
        if self.now is not None:
            # the local clock is the truth: a stamp far from it is refused, never a new clock; one
            # that fits it is no jump, however long the gap before it (an outage: time passed)
            ahead = t - self.now()
            if abs(ahead) > self.time_jump_s:
                return self._refuse(key, "time_jump", f"{key}: time {t:.3f} s, {ahead:+.3f} s from the local clock", t)
        elif ref is not None:
            if t - ref > self.time_jump_s or (own is not None and own - t > self.time_jump_s):
                if not self._jump.jumped(t):
                    return self._refuse(key, "time_jump", f"{key}: time {t:.3f} s, the session clock at {ref:.3f} s", t)
                self._restart(key, t, ref)
                return Admission.RESTART
            self._jump.normal()
        if own is not None and t <= own:
            return self._refuse(key, "time_jump", f"{key}: time {t:.3f} s not after {own:.3f} s", t)
        self._last[key] = t
        if ref is None or t > ref:
            self._t_ref = t
        if key in self._refusing:
            del self._refusing[key]
        return Admission.ACCEPT

    def time_plausible(self, sample: Sample) -> bool:
        """Whether the sample's stamp fits the clocks (finite, not a jump), without
        deciding anything: a paced replay holds back only such samples, so a stray
        stamp never holds back the rest."""
        t = sample.t
        if not math.isfinite(t):
            return False
        ref = self._t_ref
        if ref is None:
            return True
        own = self._last.get(stream_key(sample))
        return not (t - ref > self.time_jump_s or (own is not None and own - t > self.time_jump_s))

    def _refuse(self, stream: str, flag: str, detail: str, t: float) -> Admission:
        ref = self._t_ref
        # held from the session clock, not from a stale or absurd stamp
        at = ref if ref is not None else 0.0
        if flag != "time_jump" and math.isfinite(t) and t > at and (ref is None or t - ref <= self.time_jump_s):
            at = t
        self._hold_until(flag, at + self.flag_hold_s)
        self._detail[flag] = detail
        self._refusing[stream] = detail
        k = (stream, flag)
        self.refused[k] = self.refused.get(k, 0) + 1
        return Admission.REFUSE

    def _restart(self, stream: str, t: float, ref: float) -> None:
        # the jump happened between the old clock's newest stamp and the new clock's first: the
        # new clock's first stamp is taken to follow the old newest at once, so that the time
        # the confirmation took (0.5 s of refused samples) stays time on the shifted clock. A
        # forward gap no longer than an outage may be one (the device out, time passed): the
        # clock stays, the tracker still starts again
        jump = self._jump.t_jumped - ref
        if not 0.0 < jump <= MAX_OUTAGE_S:
            self.clock_shift += jump
        self._last = {stream: t}
        self._t_ref = t
        self._refusing.pop(stream, None)
        self._flag_until = {}
        self._on_until = -math.inf
        self._hold_until("time_jump", t + self.flag_hold_s)
        self._detail = {"time_jump": f"{stream}: the clock jumped by {jump:+.3f} s (confirmed)"}

    # -- what a tracker publishes -----------------------------------------------------------
    def hold(self, flag: str, t: float, detail: str | None = None) -> None:
        """Set a tracker's own flag (e.g. ``rope_slack``) for ``flag_hold_s`` from t: one
        hold rule for every flag."""
        self._hold_until(flag, t + self.flag_hold_s)
        if detail is not None:
            self._detail[flag] = detail

    def _hold_until(self, flag: str, until: float) -> None:
        self._flag_until[flag] = until
        if until > self._on_until:
            self._on_until = until

    def last(self, stream: str) -> float | None:
        """The newest accepted time of ``stream``, s (None before its first)."""
        return self._last.get(stream)

    def silent(self, stream: str, t: float) -> bool:
        """The stream has had no accepted sample for more than ``lost_timeout_s`` at t (or
        none at all)."""
        last = self._last.get(stream)
        return last is None or t - last > self.lost_timeout_s

    def refusing(self, t: float) -> dict[str, str]:
        """The streams silent at t (``silent``) whose newest sample was refused: stream ->
        why ("imu: time 9.1 s, +60.0 s from the local clock"). A tracker publishes nothing
        when all its streams are such, so the game says so (``game.runner``: the
        ``stream_refused`` state) instead of showing the last state as if it were now."""
        return {k: why for k, why in self._refusing.items() if self.silent(k, t)}

    def flags(self, t: float) -> list[str]:
        """The guard's flags on at session time t: refusals of the last ``flag_hold_s``, and
        ``foreign_device`` while a stream's outlet is not the pinned device."""
        if t > self._on_until and not self._foreign:
            return []  # every state between refusals and holds: no flag to look up
        out = [name for name, until in self._flag_until.items() if t <= until]
        out += [f for f, _ in self.identity_flags() if f not in out]
        return out

    def identity_flags(self) -> tuple[tuple[str, str], ...]:
        """(flag, detail) of the device identity: ``foreign_device`` with "imu: source_id:
        'dev-1' != ..." while a stream's outlet is not the pinned device, else none. Also
        what a state carries while every stream is refused (``game.feeds.refused_state``)."""
        return (("foreign_device", "; ".join(self._foreign.values())),) if self._foreign else ()

    def details(self, flags) -> tuple[tuple[str, str], ...]:
        """(flag, detail) for those of ``flags`` the guard set: what was refused, on which
        stream ("imu: gyr = 1e+300 rad/s, expected ..."; "imu: source_id: 'dev-1' != ...")."""
        if not flags:
            return ()
        identity = dict(self.identity_flags())
        return tuple((f, identity[f] if f in identity else self._detail[f]) for f in flags
                     if f in identity or f in self._detail)

    def summary(self) -> dict:
        """What the guard refused and pinned, for the session record: refused
        {stream: {flag: n}}, pinned {stream: identity fields}, foreign {stream: detail}."""
        refused: dict[str, dict[str, int]] = {}
        for (stream, flag), n in sorted(self.refused.items()):
            refused.setdefault(stream, {})[flag] = n
        return {"refused": refused,
                "pinned": {k: {"name": v.name, "source_id": v.source_id, "hostname": v.hostname,
                               "device_session": v.device_session} for k, v in sorted(self._pinned.items())},
                "foreign": dict(self._foreign), "clock_shift_s": self.clock_shift}
