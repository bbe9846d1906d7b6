"""The virtual patient driven live: the mouse moves the hand target, a held key makes the
trunk and shoulder girdle carry the hand (compensation), so a person can play without
hardware and watch the biofeedback.

``LiveMotion`` is the scripted virtual patient (``tracking.sim.patient.ScriptedPatient``,
profile ``proper``) whose hand target and compensation level come from the game's input
instead of a script. The input (a target point on the table, a lean switch) arrives once
per game step; the hand follows it as an arm would (``tracking.sim.hand_follower``: a
critically damped follower with a short lag and bounded speed, acceleration and jerk).
Between two consecutive inputs the motion is the quintic Hermite segment through the
follower's position, velocity and acceleration at both (``hermite_nodes``), so it is C2
(the sensor models may differentiate it) and an input fixes the motion up to its time
for good: a later input never changes what was already defined, and nothing is made past
the newest input (an earlier version refitted a spline over the last seconds and
extrapolated 50 ms past the newest input, so the truth of already-emitted times moved
with each input and turned at chunk boundaries by rotations the gyroscope never measured).

``LivePatientSource`` is a SensorSource: it turns the motion into IMU (100 Hz) and cable
robot (25 Hz) readings with the foundation's sensor models, a short chunk at a time
(``LiveChunk``): each input is followed by the chunks of the readings it made final (up
to its time less the IMU's differentiation step), so the readings are final when made
and depend on the input sequence only, not on when they are read; the same source serves
in a worker process (``tracking.sim.live_patient_worker``) with the same readings; one
IMU and one robot noise stream run through the session. Iterated past the inputs, it
holds the last input (``__iter__``). Its ``truth``
(``LiveTruth``) grows with the readings: the true shoulder at the IMU times and the true
nominal shoulder; there is no scripted cycle table (the player decides the laps), so a
consumer labels the cycles it finds from the true displacement (``tracking.truth.cycles.
rule_cycle``). The IMU has every default fault except soft-tissue
motion (its envelope is a spline over the whole trajectory: too slow per chunk), the cable
robot every one except the rope swings (their events come from the whole session's hand
path, unknown ahead).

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

from tracking.hal import ImuSample, RobotSample, SourceInfo, merge_in_time_order
from tracking.sim.hand_follower import LAG_S, FollowerParams, at_rest, follow
from tracking.sim.setup_measurement import configured_imu_position, measured_setup
from tracking.sim.patient import ScriptedPatient
from tracking.sim.profiles import get_profile

# s, the hand's ramp-following lag behind the mouse (the default of --hand-smoothing); the
# displayed hand trails the mouse by about this plus the robot's and display's delays
TAU_S = LAG_S
LEAN_TAU_S = 0.4  # s, the same for the compensation level
KEEP_NODES = 256  # inputs kept (the readings ask for the motion since the input before the last)
CHUNK_S = 0.1  # s of sensor readings computed at a time (at most), and the step of a held input
# s, the shortest chunk: a chunk's cost is mostly per call (~2 ms, whatever its length), so
# the readings wait for this much input; they trail the newest input by up to this plus a
# game step, the hand's lag behind the mouse (TAU_S) comes on top: 0.14 s at most by default
MIN_CHUNK_S = 0.03
LONG = 7200.0  # s, the motion's nominal duration (the session ends when the game says so)


class LiveMotion(ScriptedPatient):
    """subject: ``Subject``; level: ``Level``. Inputs by ``push_input``; the motion is
    defined up to the newest input (``t_input``) and final there (held beyond it)."""

    def __init__(self, subject, level, seed: int = 0, smoothing_s: float = TAU_S):
        self.smoothing_s = float(smoothing_s)
        self.follower = FollowerParams(lag_s=self.smoothing_s)
        self._ready = False  # the scripted time laws serve while the parent builds itself
        super().__init__(subject, get_profile("proper"), level, seed, duration=LONG)
        start = self.path.point_at(0.0)
        self._t_in = [0.0]
        self._states = [np.concatenate([at_rest(start), np.zeros(3)])]  # hand follower (9), 3 lean lags
        self._nodes = None  # (times (K,), values, first and second derivatives (K, 4)): cache of the lists
        self._target = start.copy()
        self._lean = 0.0
        self._ready = True

    def push_input(self, t: float, target: np.ndarray | None, lean: bool) -> None:
        """The game's input at time t s: hand target (3,) m in R (None: keep) and lean.
        It fixes the motion over (previous input, t]; inputs not after the newest are ignored."""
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
        self._nodes = None
        if len(self._t_in) > 2 * KEEP_NODES:  # the readings only ever ask for the newest span
            del self._t_in[:-KEEP_NODES], self._states[:-KEEP_NODES]

    @property
    def leaning(self) -> bool:
        """Whether the newest input asked for the lean."""
        return self._lean > 0.5

    def _node_table(self) -> tuple:
        if self._nodes is None:
            x = np.asarray(self._states)
            # hand: position, velocity, acceleration of the follower; lean: the last lag
            # of the cascade and its derivatives, dx_k/dt = (x_{k-1} - x_k) / LEAN_TAU_S
            d1_lean = (x[:, 10] - x[:, 11]) / LEAN_TAU_S
            d2_lean = ((x[:, 9] - x[:, 10]) / LEAN_TAU_S - d1_lean) / LEAN_TAU_S
            self._nodes = (np.asarray(self._t_in), np.column_stack([x[:, 0:3], x[:, 11]]),
                           np.column_stack([x[:, 3:6], d1_lean]), np.column_stack([x[:, 6:9], d2_lean]))
        return self._nodes

    def _live(self, t: np.ndarray) -> np.ndarray:
        """Hand target (N, 3) m and lean (N,) at times t (N,) s as columns (N, 4): between
        consecutive inputs the quintic Hermite segment through both inputs' values and
        first two derivatives (C2, fixed once the later input is in); held before the first
        and after the newest input."""
        return hermite_nodes(*self._node_table(), np.asarray(t, dtype=float))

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
        lean = np.clip(self._live(t)[:, 3], 0.0, 1.0)
        return super().displacement_target(t, hand, lean)

    def evaluate(self, t):
        kin = super().evaluate(t)
        kin.phase = np.full(len(kin.t), np.nan)  # no scripted cycles
        return kin

    def cycles(self):
        return []


def hermite_nodes(t_nodes: np.ndarray, x: np.ndarray, dx: np.ndarray, ddx: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The C2 piecewise quintic through nodes at times t_nodes (K,) s with values x (K, D),
    first derivatives dx (K, D) /s and second derivatives ddx (K, D) /s^2, at times t (N,):
    on [t_k, t_k+1] the quintic Hermite polynomial of both ends' values and derivatives
    (so a segment depends on its two nodes only), held at the end values outside."""
    if len(t_nodes) < 2:
        return np.repeat(x[-1:], len(t), axis=0)
    k = np.clip(np.searchsorted(t_nodes, t, side="right") - 1, 0, len(t_nodes) - 2)
    h = (t_nodes[k + 1] - t_nodes[k])[:, None]
    s = np.clip((t - t_nodes[k])[:, None] / h, 0.0, 1.0)
    s2, s3 = s * s, s * s * s
    s4, s5 = s3 * s, s3 * s2
    h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5  # the quintic Hermite basis on [0, 1]
    h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5
    h2 = 0.5 * (s2 - 3.0 * s3 + 3.0 * s4 - s5)
    h3 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5
    h4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5
    h5 = 0.5 * (s3 - 2.0 * s4 + s5)
    return (h0 * x[k] + h1 * h * dx[k] + h2 * h * h * ddx[k]
            + h3 * x[k + 1] + h4 * h * dx[k + 1] + h5 * h * h * ddx[k + 1])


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
        from tracking.sim.cable_robot import RobotStream
        from tracking.sim.imu import ImuStream, SensorTrajectory, draw_imu_realisation

        side = self.motion.arm_side
        # one sensor stream each for the whole session, fed chunk after chunk: the white
        # noise runs on (a stream restarted per chunk would repeat its first draws, a bias)
        real = draw_imu_realisation(self.cfg.imu, side, self.sensor_seed)
        self._imu = ImuStream(SensorTrajectory(self.motion, real, self.cfg.imu, None), self.sensor_seed)
        # the robot's session-wide faults need the session's robot times: only its length
        # (LONG) is known ahead, which draws the slack bursts; the rope swings come from the
        # hand's path over the whole session, so the live patient goes without them
        rob_cfg = dc_replace(self.cfg.robot, oscillation=dc_replace(self.cfg.robot.oscillation, enabled=False))
        self._robot = RobotStream(self.motion, np.array([LONG]), np.zeros((1, 3)), None, rob_cfg, side,
                                  self.sensor_seed)
        self._closed = False
        self._k_imu, self._k_rob = 1, 1  # the next chunk's first reading numbers
        self._t_done = 0.0  # s, the readings are made up to this time
        self._pending: deque[LiveChunk] = deque()  # computed, not yet taken

    @property
    def path(self):
        return self.motion.path

    def push_input(self, t: float, target: np.ndarray | None, lean: bool) -> None:
        """The game's input at source time t s (``LiveMotion.push_input``), then the chunks
        of the readings it made final: those up to t less the IMU's differentiation step
        (its readings differentiate the motion around their times)."""
        self.motion.push_input(t, target, lean)
        t_end = self.motion.t_input - self.cfg.imu.diff_step_s
        while not self._closed:
            chunk = self._next_chunk(t_end)
            if chunk is None:
                break
            self._pending.append(chunk)

    def take_chunks(self) -> list[LiveChunk]:
        """The chunks computed since the last call (in order)."""
        out = list(self._pending)
        self._pending.clear()
        return out

    def _next_chunk(self, t_end: float) -> LiveChunk | None:
        """The readings after the last chunk's up to t_end s (at most CHUNK_S of them), or
        None when none is due."""
        fi, fr = self.cfg.imu.rate_hz, self.cfg.robot.rate_hz
        if t_end < self._t_done + MIN_CHUNK_S - 1e-9:
            return None
        t1 = min(t_end, self._t_done + CHUNK_S)
        ti = np.arange(self._k_imu, int(np.floor(t1 * fi + 1e-9)) + 1) / fi
        tr = np.arange(self._k_rob, int(np.floor(t1 * fr + 1e-9)) + 1) / fr
        self._t_done = t1
        if not len(ti) and not len(tr):
            return None
        self._k_imu += len(ti)
        self._k_rob += len(tr)
        gyr = acc = shoulder = np.empty((0, 3))
        kin = None
        if len(ti):
            h, n = self.cfg.imu.diff_step_s, len(ti)
            k3 = self.motion.evaluate(np.concatenate([ti, ti - h, ti + h]))  # one evaluation: its cost is per call
            k0 = k3.select(slice(0, n))
            imu = self._imu.readings(ti, k0, around=k3.select(slice(n, 3 * n)))
            self.truth.extend(ti, k0.shoulder)
            gyr, acc, shoulder = imu.gyr, imu.acc, k0.shoulder
            idx = np.clip(np.searchsorted(ti, tr - 1e-9), 0, len(ti) - 1)
            if len(tr) and np.allclose(ti[idx], tr, atol=1e-9):  # robot times are IMU times: reuse the motion there
                kin = k0.select(idx)
        if len(tr):
            rob = self._robot.readings(tr, self.motion.evaluate(tr) if kin is None else kin)
            robot = (rob.wrist, rob.proximal, rob.elbow, rob.lengths, rob.deflection)
        else:
            robot = (np.empty((0, 3)),) * 3 + (np.empty((0, 2)), np.empty((0, 2, 2)))
        return LiveChunk(ti, gyr, acc, shoulder, tr, *robot)

    def __iter__(self) -> Iterator:
        """The readings; past the inputs (nothing pending) the last input is held for
        CHUNK_S more (an input like the game's: later inputs must come after it)."""
        while not self._closed:
            if not self._pending:
                self.push_input(self.motion.t_input + CHUNK_S, None, self.motion.leaning)
                continue
            yield from chunk_samples(self._pending.popleft())

    def close(self) -> None:
        self._closed = True
