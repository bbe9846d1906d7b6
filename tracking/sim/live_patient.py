"""The virtual patient driven live: the mouse moves the hand target, a held key makes the
trunk and shoulder girdle carry the hand (compensation), so a person can play without
hardware and watch the biofeedback.

``LiveMotion`` is the scripted virtual patient (``tracking.sim.patient.ScriptedPatient``,
profile ``proper``) whose hand target and compensation level come from the game's input
instead of a script. The input (a target point on the table, a lean switch) arrives once
per game step; the hand follows it as an arm would (``tracking.sim.hand_follower``: a
critically damped follower with a short lag and bounded speed, acceleration and jerk)
and the motion is interpolated by a quintic spline over the last seconds, so it is C2
and the sensor models may differentiate it.

``LivePatientSource`` is a SensorSource: it turns the motion into IMU (100 Hz) and cable
robot (25 Hz) readings with the foundation's sensor models, a short chunk at a time
(``LiveChunk``): each input is followed by the chunks that take the readings past its time
(what a consumer at that time holds back), so the readings depend on the input sequence
only, not on when they are read; the same source serves in a worker process
(``tracking.sim.live_patient_worker``) with the same readings. Beyond the newest input the
target is held. Its ``truth``
(``LiveTruth``) grows with the readings: the true shoulder at the IMU times and the true
nominal shoulder; there is no scripted cycle table (the player decides the laps), so a
consumer labels the cycles it finds from the true displacement (``tracking.truth.cycles.
rule_cycle``). The IMU has every default fault except soft-tissue
motion (its envelope is a spline over the whole trajectory: too slow per chunk).

What the set-up reports (``info.nominal_shoulder``, ``params["upper_arm_length_m"]``) is
measured with the calibration errors of ``SensorConfig.calibration``, drawn exactly as
``tracking.sim.source.SimulatedSource`` draws them (``tracking.sim.setup_measurement.measured_setup``): the tracker
never gets the true shoulder or the true upper-arm length.

Robot frame R, metres, seconds.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from dataclasses import replace as dc_replace
from typing import Iterator

import numpy as np
from scipy.interpolate import make_interp_spline

from tracking.hal import ImuSample, RobotSample, SourceInfo, merge_in_time_order
from tracking.sim.hand_follower import LAG_S, FollowerParams, at_rest, follow
from tracking.sim.setup_measurement import configured_imu_position, measured_setup
from tracking.sim.patient import ScriptedPatient
from tracking.sim.profiles import get_profile

# s, the hand's ramp-following lag behind the mouse (the default of --hand-smoothing); the
# displayed hand trails the mouse by about this plus the robot's and display's delays
TAU_S = LAG_S
LEAN_TAU_S = 0.4  # s, the same for the compensation level
SPLINE_S = 3.0  # s of input history in the interpolating spline
CHUNK_S = 0.1  # s of sensor readings computed at a time (at most)
HOLD_S = 0.06  # s past the newest input the spline extrapolates
MIN_CHUNK_S = 0.05  # s, the shortest chunk (per-chunk costs of the sensor models)
LONG = 7200.0  # s, the motion's nominal duration (the session ends when the game says so)


class LiveMotion(ScriptedPatient):
    """subject: ``Subject``; level: ``Level``. Inputs by ``push_input``."""

    def __init__(self, subject, level, seed: int = 0, smoothing_s: float = TAU_S):
        self.smoothing_s = float(smoothing_s)
        self.follower = FollowerParams(lag_s=self.smoothing_s)
        self._ready = False  # the scripted time laws serve while the parent builds itself
        super().__init__(subject, get_profile("proper"), level, seed, duration=LONG)
        start = self.path.point_at(0.0)
        self._t_in = [0.0]
        self._states = [np.concatenate([at_rest(start), np.zeros(3)])]  # hand follower (9), 3 lean lags
        self._target = start.copy()
        self._lean = 0.0
        self._spline = None
        self._spline_end = -np.inf
        self._ready = True

    def push_input(self, t: float, target: np.ndarray | None, lean: bool) -> None:
        """The game's input at time t s: hand target (3,) m in R (None: keep) and lean."""
        if target is not None:
            self._target = np.asarray(target, dtype=float)
        self._lean = 1.0 if lean else 0.0
        t_last = self._t_in[-1]
        dt = t - t_last
        if dt <= 0:
            return
        x = self._states[-1].copy()
        # the hand's speed, acceleration and jerk are bounded: the mouse's corners and jumps
        # must not fling the arm, which no upper-arm IMU tracker could follow
        x[0:9] = follow(x[0:9], self._target, dt, self.follower)
        a = min(1.0, dt / LEAN_TAU_S)
        x[9] += (self._lean - x[9]) * a
        x[10] += (x[9] - x[10]) * a
        x[11] += (x[10] - x[11]) * a
        self._t_in.append(t)
        self._states.append(x)
        keep = int(SPLINE_S / max(dt, 1e-3)) + 8
        if len(self._t_in) > 4 * keep:
            del self._t_in[:-keep], self._states[:-keep]

    def _ensure_spline(self) -> None:
        if self._spline_end == self._t_in[-1]:
            return
        t = np.asarray(self._t_in[-int(SPLINE_S * 100) - 8:])
        x = np.asarray(self._states[-len(t):])
        if len(t) < 6:  # too short for a quintic: hold
            t = np.concatenate([t[0] - 0.05 * np.arange(6 - len(t), 0, -1), t])
            x = np.vstack([np.repeat(x[:1], 6 - len(x), axis=0), x])
        self._spline = make_interp_spline(t, x, k=5)
        self._spline_range = (t[0], t[-1])
        self._spline_end = self._t_in[-1]

    def _live(self, t: np.ndarray) -> np.ndarray:
        """Smoothed input at times t; up to HOLD_S past the newest input the spline is
        extrapolated (smooth), beyond that held."""
        self._ensure_spline()
        lo, hi = self._spline_range
        return self._spline(np.clip(t, lo, hi + HOLD_S))

    @property
    def t_input(self) -> float:
        return self._t_in[-1]

    # the scripted patient's time laws, replaced by the live input
    def _phase(self, t: np.ndarray) -> np.ndarray:
        if not self._ready:
            return super()._phase(t)
        return np.asarray(t, dtype=float)  # the "phase" handed to _hand_target is the time

    def _hand_target(self, phase: np.ndarray) -> np.ndarray:
        if not self._ready:
            return super()._hand_target(phase)
        return self._live(phase)[:, 0:3]

    def displacement_target(self, t: np.ndarray, hand: np.ndarray, lam: np.ndarray) -> np.ndarray:
        if not self._ready:
            return super().displacement_target(t, hand, lam)
        lean = np.clip(self._live(t)[:, 11], 0.0, 1.0)
        return super().displacement_target(t, hand, lean)

    def evaluate(self, t):
        kin = super().evaluate(t)
        kin.phase = np.full(len(kin.t), np.nan)  # no scripted cycles
        return kin

    def cycles(self):
        return []


class LiveTruth:
    """The live patient's ground truth so far (``tracking.hal.SourceTruth``): t (N,) s, the
    IMU times computed up to now; shoulder (N, 3) m, the true shoulder (GH centre) in R at
    t; nominal_shoulder (3,) m, the true upright shoulder; cycles: [] (no script)."""

    def __init__(self, nominal_shoulder: np.ndarray):
        self.nominal_shoulder = np.asarray(nominal_shoulder, dtype=float)
        self.cycles: list = []
        self._t = np.empty(0)
        self._shoulder = np.empty((0, 3))
        self._n = 0

    @property
    def t(self) -> np.ndarray:
        return self._t[:self._n]

    @property
    def shoulder(self) -> np.ndarray:
        return self._shoulder[:self._n]

    def extend(self, t: np.ndarray, shoulder: np.ndarray) -> None:
        """Append readings at times t (M,) s (after the last) with the true shoulder (M, 3) m."""
        n = self._n + len(t)
        if n > len(self._t):  # grow geometrically: appending stays O(1) per reading
            size = max(n, 2 * len(self._t), 1024)
            self._t = np.concatenate([self._t[:self._n], np.empty(size - self._n)])
            self._shoulder = np.concatenate([self._shoulder[:self._n], np.empty((size - self._n, 3))])
        self._t[self._n:n] = t
        self._shoulder[self._n:n] = shoulder
        self._n = n


@dataclass(frozen=True)
class LiveChunk:
    """The readings of one chunk, as arrays: IMU times t_imu (N,) s with gyr (N, 3) rad/s,
    acc (N, 3) m/s^2 (sensor frame) and the true shoulder (N, 3) m in R; robot times t_robot
    (M,) s with wrist, proximal, elbow (M, 3) m in R, lengths (M, 2) m, deflection (M, 2, 2) rad."""

    t_imu: np.ndarray
    gyr: np.ndarray
    acc: np.ndarray
    shoulder: np.ndarray
    t_robot: np.ndarray
    wrist: np.ndarray
    proximal: np.ndarray
    elbow: np.ndarray
    lengths: np.ndarray
    deflection: np.ndarray

    @property
    def t_last(self) -> float:
        """s, the time of its last reading (-inf when it has none)."""
        return max(self.t_imu[-1] if len(self.t_imu) else -np.inf, self.t_robot[-1] if len(self.t_robot) else -np.inf)


def chunk_samples(chunk: LiveChunk) -> list:
    """The chunk's readings as samples, in time order (IMU before robot at equal times)."""
    imu = [ImuSample(t, g, a) for t, g, a in zip(chunk.t_imu.tolist(), chunk.gyr, chunk.acc)]
    rob = [RobotSample(t, w, p, e, L, d) for t, w, p, e, L, d in
           zip(chunk.t_robot.tolist(), chunk.wrist, chunk.proximal, chunk.elbow, chunk.lengths, chunk.deflection)]
    return list(merge_in_time_order(imu, rob))


class LivePatientSource:
    """The live virtual patient's sensors (robot kind "end-effector")."""

    def __init__(self, subject="S1", level="rectangle", seed: int = 0, arm_side: str | None = None,
                 smoothing_s: float = TAU_S):
        from tracking.level import load_level
        from tracking.sim.sensor_config import load_sensor_config
        from tracking.body.subject import Subject, load_subject

        subj = subject if isinstance(subject, Subject) else load_subject(subject, arm_side)
        lvl = load_level(level) if isinstance(level, str) else level
        self.motion = LiveMotion(subj, lvl, seed, smoothing_s)
        cfg = load_sensor_config(None)
        # the soft-tissue envelope needs a spline over the whole trajectory; a few ms per
        # chunk live, so the live patient's IMU goes without it (all other faults stay)
        self.cfg = dc_replace(cfg, imu=dc_replace(cfg.imu, soft_tissue=dc_replace(cfg.imu.soft_tissue, enabled=False)))
        self.seed = int(seed)
        self.truth = LiveTruth(self.motion.nominal_shoulder)
        from tracking.sim.source import session_sensor_seed, setup_geometry

        self.sensor_seed = int(cfg.seed) if cfg.seed is not None else session_sensor_seed(self.seed, subj.name)
        # the set-up's measurements (with their errors), never the truth
        nominal, l_a = measured_setup(self.motion.nominal_shoulder, float(subj.upper_arm_length), cfg.calibration,
                                      self.sensor_seed)
        self.info = SourceInfo(
            robot_kind="end-effector", arm_side=subj.arm_side,
            rates={"imu": float(self.cfg.imu.rate_hz), "robot": float(self.cfg.robot.rate_hz)},
            name=f"live virtual patient {subj.name}",
            params={"cuff_to_elbow_m": self.cfg.robot.cuff_to_elbow_m, **configured_imu_position(self.cfg),
                    "upper_arm_length_m": l_a, "imu_rate_hz": self.cfg.imu.rate_hz,
                    "robot_rate_hz": self.cfg.robot.rate_hz,
                    # the set-up geometry the robot knows: path centre, cuff-to-palm offset
                    **setup_geometry(self.motion, self.cfg)},
            nominal_shoulder=tuple(float(v) for v in nominal))
        self._closed = False
        self._t0, self._k_imu, self._k_rob = 0.0, 1, 1  # the next chunk's start (s) and first reading numbers
        self._t_last = -np.inf  # s, the newest reading computed
        self._pending: deque[LiveChunk] = deque()  # computed, not yet taken

    @property
    def path(self):
        return self.motion.path

    def push_input(self, t: float, target: np.ndarray | None, lean: bool) -> None:
        """The game's input at source time t s (``LiveMotion.push_input``), then the chunks
        that take the readings past t."""
        self.motion.push_input(t, target, lean)
        while self._t_last <= t and not self._closed:
            self._pending.append(self._next_chunk())

    def take_chunks(self) -> list[LiveChunk]:
        """The chunks computed since the last call (in order)."""
        out = list(self._pending)
        self._pending.clear()
        return out

    def _next_chunk(self) -> LiveChunk:
        from tracking.sim.cable_robot import simulate_robot
        from tracking.sim.imu import simulate_imu

        cfg = self.cfg
        side = self.motion.arm_side
        fi, fr = cfg.imu.rate_hz, cfg.robot.rate_hz
        t0 = self._t0
        # up to the newest input, but at least MIN_CHUNK_S (the spline extrapolates that far)
        t1 = min(t0 + CHUNK_S, max(self.motion.t_input, t0 + MIN_CHUNK_S))
        ti = np.arange(self._k_imu, int(np.floor(t1 * fi + 1e-9)) + 1) / fi
        tr = np.arange(self._k_rob, int(np.floor(t1 * fr + 1e-9)) + 1) / fr
        self._k_imu += len(ti)
        self._k_rob += len(tr)
        self._t0 = t1
        gyr = acc = shoulder = np.empty((0, 3))
        kin = None
        if len(ti):
            imu = simulate_imu(self.motion, ti, cfg.imu, side, self.sensor_seed)
            self.truth.extend(ti, imu.kin.shoulder)
            gyr, acc, shoulder = imu.gyr, imu.acc, imu.kin.shoulder
            idx = np.clip(np.searchsorted(ti, tr - 1e-9), 0, len(ti) - 1)
            if len(tr) and np.allclose(ti[idx], tr, atol=1e-9):  # robot times are IMU times: reuse the motion there
                kin = imu.kin.select(idx)
        if len(tr):
            rob = simulate_robot(self.motion, tr, cfg.robot, side, self.sensor_seed, kin=kin)
            robot = (rob.wrist, rob.proximal, rob.elbow, rob.lengths, rob.deflection)
        else:
            robot = (np.empty((0, 3)),) * 3 + (np.empty((0, 2)), np.empty((0, 2, 2)))
        chunk = LiveChunk(ti, gyr, acc, shoulder, tr, *robot)
        self._t_last = max(self._t_last, chunk.t_last)
        return chunk

    def __iter__(self) -> Iterator:
        while not self._closed:
            if not self._pending:  # read past the inputs: the next chunk now (the target held)
                self._pending.append(self._next_chunk())
            yield from chunk_samples(self._pending.popleft())

    def close(self) -> None:
        self._closed = True
