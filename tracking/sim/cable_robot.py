"""The cable robot (like Diego, Tyromotion): two ropes to forearm cuffs, 25 Hz readings.

Two retractable ropes run from fixed outlets above the workspace to a cuff at the wrist
and a cuff close to the elbow (Passon et al. 2020, section 4.1). The drives measure each
rope's length, a spherical shell at each outlet measures the rope's two deflection angles;
together they give the rope end points (the cuff positions p_W, p_P), and the elbow follows
by extrapolating the line between the cuffs (Eq. 13).

Geometry (robot frame R, x right, y forward, z up, m; the device's measurement geometry,
outlets, deflection angles and Eq. 13, is ``tracking.rope_geometry``): outlets at
``nominal shoulder + RobotConfig.outlet_*_m`` (x mirrored for a left arm). The rope
attachment points lie on the forearm axis (elbow centre to wrist centre): p_P at l_p =
``cuff_to_elbow_m`` from the elbow, p_W ``wrist_cuff_to_wrist_m`` before the wrist centre,
so Eq. 13 is exact without faults.

Faults (``sensor_config.RobotConfig``), all realised in the raw lengths and angles: white
length and angle noise; a decaying swing of the rope end after each sudden change of the
hand's direction of motion (peaks of its jerk, e.g. the rectangle's corners);
occasional slack bursts (excess paid-out length).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

from tracking.rope_geometry import (PROXIMAL, WRIST, elbow_from_cuffs, ends_from_ropes, normalize, outlet_positions,
                                    rope_measurements)
from tracking.sim.kinematics import BodyKinematics, PatientMotion
from tracking.sim.sensor_config import RobotConfig, fault_rng

def cuff_attachment_points(kin: BodyKinematics, cfg: RobotConfig) -> np.ndarray:
    """True rope attachment points (N, 2, 3) (wrist cuff, proximal cuff) on the forearm axis."""
    axis = normalize(kin.wrist - kin.elbow)
    wrist_cuff = kin.wrist - cfg.wrist_cuff_to_wrist_m * axis
    proximal = kin.elbow + cfg.cuff_to_elbow_m * axis
    return np.stack([wrist_cuff, proximal], 1)


# ----------------------------------------------------------------------------- faults


def direction_change_times(t: np.ndarray, hand: np.ndarray, trigger_jerk: float, max_speed: float,
                           min_interval: float) -> np.ndarray:
    """Times (K,) s of sudden changes of direction: peaks of the hand's jerk magnitude
    (from positions hand (N, 3) at times t (N,), by repeated central differences) above
    trigger_jerk m/s^3 where the hand is nearly still (speed below max_speed m/s: a turn,
    not the middle of a stroke), at least min_interval s apart (none within 3 samples of
    either end, where the differences are one-sided)."""
    if len(t) < 7:
        return np.zeros(0)
    vel = np.gradient(hand, t, axis=0)
    jerk = np.gradient(np.gradient(vel, t, axis=0), t, axis=0)
    dt = float(np.median(np.diff(t)))
    peaks, _ = find_peaks(np.linalg.norm(jerk, axis=1), height=trigger_jerk,
                          distance=max(1, int(round(min_interval / dt))))
    peaks = peaks[(peaks >= 3) & (peaks < len(t) - 3)]
    peaks = peaks[np.linalg.norm(vel[peaks], axis=1) < max_speed]
    return t[peaks]


@dataclass(frozen=True)
class RopeSwing:
    """One rope's swing after a change of direction: from sample index i0 to i1 (exclusive)
    of the session's robot times, started at t0 s, c exp(-(t-t0)/tau) sin(2 pi f (t-t0)) e
    with amplitude c m, frequency f Hz and direction e (3,) perpendicular to the rope."""

    t0: float
    i0: int
    i1: int
    rope: int
    amplitude: float
    freq: float
    direction: np.ndarray


def draw_swings(t: np.ndarray, events: np.ndarray, rope_dirs_at, cfg, rng) -> list[RopeSwing]:
    """The rope swings started at ``events`` (K,) s over the session's robot times t (N,)
    s: per event and rope a random unit vector perpendicular to the rope direction at the
    event's first sample (``rope_dirs_at(indices)`` gives them, (len, 2, 3)), f ~ freq_hz
    * U(0.9, 1.1), c = A exp(1 / (4 f tau)) so that the first swing peaks at about A ~
    amplitude_m * U(0.7, 1.3). Drawn in event order, events without samples skipped."""
    span = 6.0 * cfg.decay_s
    bounds = [tuple(int(i) for i in np.searchsorted(t, [t0, t0 + span])) for t0 in events]
    kept = [(t0, i0, i1) for t0, (i0, i1) in zip(events, bounds) if i1 > i0]
    dirs = rope_dirs_at(np.array([i0 for _, i0, _ in kept], dtype=int)) if kept else np.zeros((0, 2, 3))
    out: list[RopeSwing] = []
    for (t0, i0, i1), d in zip(kept, dirs):
        for rope in (WRIST, PROXIMAL):
            u = d[rope]
            e = rng.normal(size=3)
            e -= u * (e @ u)
            e /= np.linalg.norm(e)
            f = cfg.freq_hz * rng.uniform(0.9, 1.1)
            # scaled so that the first (largest) swing peaks at about A
            amp = cfg.amplitude_m * rng.uniform(0.7, 1.3) * np.exp(1.0 / (4.0 * f * cfg.decay_s))
            out.append(RopeSwing(float(t0), i0, i1, rope, float(amp), float(f), e))
    return out


def oscillation_offsets(t: np.ndarray, first: int, swings: list[RopeSwing], decay_s: float) -> np.ndarray:
    """Apparent rope-end displacements (N, 2, 3) m of the swings at the robot times t (N,)
    s, the session's samples first .. first + N - 1 (a block of the session, or all of it):
    the sum of the swings in their order. Loops over swings only."""
    out = np.zeros((len(t), 2, 3))
    for sw in swings:
        lo, hi = max(sw.i0, first), min(sw.i1, first + len(t))
        if hi <= lo:
            continue
        s = t[lo - first:hi - first] - sw.t0
        out[lo - first:hi - first, sw.rope] += (sw.amplitude * np.exp(-s / decay_s)
                                                * np.sin(2 * np.pi * sw.freq * s))[:, None] * sw.direction
    return out


def slack_bursts(duration: float, cfg, rng) -> list[tuple[float, int]]:
    """Slack bursts (start time s, rope index) of one session: a Poisson process at
    rate_per_min, drawn in time order (exponential gaps), so a shorter session holds
    exactly the first bursts of a longer one with the same seed."""
    rate = cfg.rate_per_min / 60.0
    out: list[tuple[float, int]] = []
    t0 = 0.0
    while rate > 0:
        t0 += float(rng.exponential(1.0 / rate))
        if t0 > duration - cfg.duration_s:
            break
        out.append((t0, int(rng.integers(0, 2))))
    return out


def slack_excess(t: np.ndarray, bursts: list[tuple[float, int]], cfg) -> np.ndarray:
    """Excess measured rope length (N, 2) m of slack bursts: a raised cosine of peak
    amplitude_m over duration_s from each burst's start. t: sorted."""
    out = np.zeros((len(t), 2))
    if not len(t):
        return out
    first, last = float(t[0]), float(t[-1])
    for t0, rope in bursts:
        # a burst before or after t touches none of it (what searchsorted would find): the
        # live patient asks for 0.03-0.1 s at a time of a session's ~80 bursts
        if t0 > last or t0 + cfg.duration_s <= first:
            continue
        i0, i1 = np.searchsorted(t, [t0, t0 + cfg.duration_s])
        s = (t[i0:i1] - t0) / cfg.duration_s
        out[i0:i1, rope] += cfg.amplitude_m * 0.5 * (1.0 - np.cos(2 * np.pi * s))
    return out


# ----------------------------------------------------------------------------- the robot


@dataclass
class RobotData:
    """Simulated cable-robot readings of one session at times t (N,), s; robot frame, m.

    lengths (N, 2) m, deflection (N, 2, 2) rad: raw measurements with faults (wrist rope,
    proximal rope). wrist, proximal: (N, 3) cuff positions computed from them; elbow: (N, 3)
    by Eq. 13. true_cuffs: (N, 2, 3) the true attachment points. outlets: (2, 3).
    oscillation_events: (K,) s; slack: [(t0, rope)]: the fault realisation (truth).
    """

    t: np.ndarray
    lengths: np.ndarray
    deflection: np.ndarray
    wrist: np.ndarray
    proximal: np.ndarray
    elbow: np.ndarray
    true_cuffs: np.ndarray
    outlets: np.ndarray
    oscillation_events: np.ndarray
    slack: list


def robot_outlets(motion: PatientMotion, cfg: RobotConfig, arm_side: str) -> np.ndarray:
    """The two rope outlets (2, 3) m, R (wrist rope, proximal rope)."""
    return outlet_positions(cfg.outlet_wrist_m, cfg.outlet_proximal_m, motion.nominal_shoulder, arm_side)


def rope_directions(kin: BodyKinematics, cfg: RobotConfig, outlets: np.ndarray) -> np.ndarray:
    """Unit rope directions (N, 2, 3) from the outlets (2, 3) to the true cuffs at the times of kin."""
    return normalize(cuff_attachment_points(kin, cfg) - outlets)


class RobotStream:
    """The cable robot of one session simulated block by block in time order: ``readings``
    of consecutive blocks of the session's robot times give, joined, exactly (bit for bit)
    the readings of the whole session at once. What is global to the session is fixed up
    front from the hand's path over the whole session (``hand`` (N, 3) m at all robot times
    t (N,) s): the outlets, the direction changes and their rope swings (``rope_dirs_at``:
    the rope directions (len, 2, 3) at given sample indices), the slack bursts; the white
    noise comes from one generator per quantity, drawn on block after block."""

    def __init__(self, motion: PatientMotion, t: np.ndarray, hand: np.ndarray, rope_dirs_at, cfg: RobotConfig,
                 arm_side: str, seed: int):
        self.cfg = cfg
        self.outlets = robot_outlets(motion, cfg, arm_side)
        self.events, self.swings = np.zeros(0), []
        if cfg.oscillation.enabled:
            oc = cfg.oscillation
            self.events = direction_change_times(t, hand, oc.trigger_jerk_m_s3, oc.trigger_max_speed_m_s,
                                                 oc.min_interval_s)
            self.swings = draw_swings(t, self.events, rope_dirs_at, oc, fault_rng(seed, "robot.oscillation"))
        self.bursts: list = []
        if cfg.slack.enabled:
            duration = float(t[-1]) if len(t) else 0.0
            self.bursts = slack_bursts(duration, cfg.slack, fault_rng(seed, "robot.slack"))
        self._seed = seed
        self._start()

    def _start(self) -> None:
        # one stream per quantity: a shorter session's noise is the prefix of a longer one's
        on = self.cfg.noise.enabled
        self._length_rng = fault_rng(self._seed, "robot.noise.length") if on else None
        self._deflection_rng = fault_rng(self._seed, "robot.noise.deflection") if on else None
        self._next = 0

    def restarted(self) -> "RobotStream":
        """The same session's stream from its first sample again (fresh noise generators)."""
        again = copy.copy(self)
        again._start()
        return again

    def readings(self, t: np.ndarray, kin: BodyKinematics) -> RobotData:
        """The readings at the next block of the session's robot times t (N,) s (right after
        the previous block's), with ``kin`` the motion evaluated at t."""
        cfg, n, first = self.cfg, len(t), self._next
        self._next += n
        cuffs = cuff_attachment_points(kin, cfg)
        ends = cuffs
        if cfg.oscillation.enabled:
            ends = ends + oscillation_offsets(t, first, self.swings, cfg.oscillation.decay_s)
        lengths, deflection = rope_measurements(self.outlets, ends)
        if cfg.slack.enabled:
            lengths = lengths + slack_excess(t, self.bursts, cfg.slack)
        if cfg.noise.enabled:
            lengths = lengths + self._length_rng.normal(0.0, cfg.noise.length_std_m, (n, 2))
            deflection = deflection + self._deflection_rng.normal(0.0, np.deg2rad(cfg.noise.deflection_std_deg),
                                                                  (n, 2, 2))
        measured = ends_from_ropes(self.outlets, lengths, deflection)
        wrist, proximal = measured[:, WRIST], measured[:, PROXIMAL]
        elbow = elbow_from_cuffs(wrist, proximal, cfg.cuff_to_elbow_m)
        return RobotData(t, lengths, deflection, wrist, proximal, elbow, cuffs, self.outlets, self.events, self.bursts)


def simulate_robot(motion: PatientMotion, t: np.ndarray, cfg: RobotConfig, arm_side: str, seed: int,
                   kin: BodyKinematics | None = None) -> RobotData:
    """Readings of the cable robot at times t (N,) s, the whole session at once (kin: the
    motion at t, if already evaluated); ``RobotStream`` gives the same block by block."""
    t = np.asarray(t, dtype=float)
    if kin is None:
        kin = motion.evaluate(t)
    dirs = rope_directions(kin, cfg, robot_outlets(motion, cfg, arm_side))
    stream = RobotStream(motion, t, kin.hand, lambda idx: dirs[idx], cfg, arm_side, seed)
    return stream.readings(t, kin)
