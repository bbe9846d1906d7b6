"""The simulated sensor source: the virtual patient on the cable robot with an upper-arm IMU.

``SimulatedSource`` implements ``tracking.hal.SensorSource``. On construction it builds the
patient's motion (``tracking.sim.patient.make_patient_motion``) and makes one pass over the
session for what is global to it (the true shoulder, the arm's speed for the soft-tissue
envelope, the hand's path for the rope swings; compact arrays); iterating then simulates
the sensors block by block (``BLOCK_S`` s at a time, vectorised: ``tracking.sim.imu.ImuStream``,
``tracking.sim.cable_robot.RobotStream``) and yields ``ImuSample`` (100 Hz) and
``RobotSample`` (25 Hz) merged in time order, so memory does not grow with the session's
length. The blocks join bit for bit into the whole-session simulation (``arrays()``,
``imu_data``, ``robot_data``, computed on request); the same arguments (seed included) give
identical samples.

Ground truth travels beside the samples in ``source.truth``
(``tracking.truth.end_effector.StreamedTruth``: the true shoulder at the IMU times kept, the
other fields computed again block by block when asked for), never inside them. ``info.nominal_shoulder`` is what the robot measured at calibration (the
true nominal shoulder plus the calibration error of ``SensorConfig.calibration``), and
``info.params`` holds what the set-up knows: ``cuff_to_elbow_m`` (l_p of Eq. 13),
``imu_to_elbow_m`` (the configured sensor-to-elbow distance along the humerus),
``imu_lateral_offset_m`` (the configured sensor origin lateral of the humerus axis; both the
true placement plus the placement errors of ``SensorConfig.calibration``),
``upper_arm_length_m`` (l_A of Eq. 12, as the therapist measured it: the true length plus
the tape error of ``SensorConfig.calibration``), ``imu_rate_hz``, ``robot_rate_hz``, and the set-up geometry of ``setup_geometry``:
``path_centre_x_m``, ``path_centre_y_m``, ``path_centre_z_m`` (where the robot places the
exercise path, R, m) and ``cuff_to_palm_m`` (wrist cuff to palm centre, m). The calibration
errors are drawn by ``tracking.sim.setup_measurement.measured_setup`` (shared with the live patient).
"""
from __future__ import annotations

import dataclasses
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from tracking.hal import ImuSample, RobotSample, Sample, SourceInfo, merge_in_time_order
from tracking.sim.setup_measurement import configured_imu_position, measured_setup
from tracking.sim.cable_robot import RobotData, RobotStream, robot_outlets, rope_directions, simulate_robot
from tracking.sim.imu import ImuData, ImuStream, segment_speed, sensor_trajectory, simulate_imu
from tracking.sim.kinematics import PatientMotion
from tracking.sim.sensor_config import SensorConfig, load_sensor_config
from tracking.sim.truth import truth_from_kinematics
from tracking.truth.end_effector import StreamedTruth, Truth


@dataclass(frozen=True)
class SimArrays:
    """The raw sensor arrays of a session (read-only), for fast vectorised evaluation.

    t_imu (N,) s; gyr (N, 3) rad/s; acc (N, 3) m/s^2 (sensor frame).
    t_robot (M,) s; wrist, proximal, elbow (M, 3) m (robot frame); rope_length (M, 2) m;
    deflection (M, 2, 2) rad."""

    t_imu: np.ndarray
    gyr: np.ndarray
    acc: np.ndarray
    t_robot: np.ndarray
    wrist: np.ndarray
    proximal: np.ndarray
    elbow: np.ndarray
    rope_length: np.ndarray
    deflection: np.ndarray


def sample_times(duration: float, rate: float, margin: float) -> np.ndarray:
    """Sample times k / rate, k = 1, 2, ..., keeping t - margin >= 0 and t + margin <= duration."""
    k_max = int(np.floor((duration - margin) * rate + 1e-9))
    t = np.arange(1, k_max + 1, dtype=float) / rate
    return t[t - margin >= 0.0]


def session_sensor_seed(seed: int, subject_name: str) -> int:
    """The sensors' seed of a session without ``SensorConfig.seed``: derived from the session
    seed and the subject's name, so that the subjects of one seed wear sensors with different
    fault realisations (gyroscope bias, misalignment, ...), as the patient's variation differs."""
    ss = np.random.SeedSequence([int(seed), zlib.crc32(str(subject_name).encode("utf-8"))])
    return int(ss.generate_state(1, np.uint32)[0])


def setup_geometry(motion: PatientMotion, cfg: SensorConfig) -> dict[str, float]:
    """The set-up geometry the robot knows (not patient truth), as ``SourceInfo.params``:
    ``path_centre_{x,y,z}_m`` where the robot places the exercise path (R, m) and
    ``cuff_to_palm_m`` from the wrist cuff to the palm centre along the forearm (the cuff's
    offset before the wrist centre, ``RobotConfig.wrist_cuff_to_wrist_m``, plus the subject's
    hand length, wrist to palm centre), m. A motion without a path or subject (a test's
    ``AnalyticMotion``) gives none of them."""
    out: dict[str, float] = {}
    path = getattr(motion, "path", None)
    if path is not None and getattr(path, "centre", None) is not None:
        out.update({f"path_centre_{a}_m": float(v) for a, v in zip("xyz", np.asarray(path.centre, dtype=float))})
    hand = getattr(getattr(motion, "subject", None), "hand_length", None)
    if hand is not None and np.isfinite(hand):
        out["cuff_to_palm_m"] = float(cfg.robot.wrist_cuff_to_wrist_m + hand)
    return out


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a


BLOCK_S = 60.0  # s of samples simulated at once: bounds the memory of a long session


def blocks(n: int, size: int) -> Iterator[tuple[int, int]]:
    """Consecutive index ranges [i0, i1) of size ``size`` (the last shorter) over n items."""
    return ((i, min(i + size, n)) for i in range(0, n, size))


class SimulatedSource:
    """The virtual patient's sensors as a SensorSource (robot kind "end-effector").

    subject: a shipped subject name ("S1".."S5"), a subject TOML path or a ``Subject``.
    profile: behaviour profile ("proper", "compensatory", "transition", "static-lean",
    "paper"). level: a level name or file (default "rectangle"). seed: the session seed
    (patient variation and, unless ``sensors.seed`` is set, the sensor faults, drawn from
    the seed and the subject's name: ``session_sensor_seed``).
    sensors: a ``SensorConfig``, a sensor TOML path, or None (defaults).
    duration: s (default: the profile's); a shorter one ends the same session early. arm_side: "right"/"left" (default: the subject's).
    motion: a ready ``PatientMotion`` to use instead of building one (tests: AnalyticMotion).
    block_s: s of samples simulated at once (memory against per-block overhead; the
    samples do not depend on it).
    """

    def __init__(self, subject: Any = "S1", profile: str = "paper", level: Any = "rectangle", seed: int = 0,
                 sensors: SensorConfig | str | Path | None = None, duration: float | None = None,
                 arm_side: str | None = None, motion: PatientMotion | None = None, block_s: float = BLOCK_S):
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"SimulatedSource: seed: expected a non-negative integer, got {seed!r}")
        if arm_side is not None and arm_side not in ("right", "left"):
            raise ValueError(f"SimulatedSource: arm_side: expected 'right' or 'left', got {arm_side!r}")
        if duration is not None and not (isinstance(duration, (int, float)) and duration > 0.1):
            raise ValueError(f"SimulatedSource: duration: expected a number of seconds > 0.1, got {duration!r}")
        if not (isinstance(block_s, (int, float)) and block_s > 0):
            raise ValueError(f"SimulatedSource: block_s: expected a positive number of seconds, got {block_s!r}")
        if isinstance(sensors, SensorConfig):
            cfg = sensors.validate("SimulatedSource: sensors")
        else:
            cfg = load_sensor_config(sensors)
        self.config = cfg
        self.seed = int(seed)
        subject_name = getattr(subject, "name", str(subject))
        level_name = str(getattr(level, "name", level))
        profile_name = str(getattr(profile, "name", profile))
        if motion is not None:  # a ready motion: name it by its type, not by the unused arguments
            subject_name, profile_name, level_name = type(motion).__name__, "custom", "custom"
        else:
            from tracking.sim.patient import make_patient_motion
            from tracking.body.subject import Subject, load_subject

            subj = subject if isinstance(subject, Subject) else load_subject(subject, arm_side)
            if arm_side is not None and subj.arm_side != arm_side:
                subj = subj.with_side(arm_side)
            subject_name = subj.name  # the seed follows the subject, not the path it was given by
            motion = make_patient_motion(subj, profile, level, self.seed, duration)
        self.motion = motion
        self.sensor_seed = int(cfg.seed) if cfg.seed is not None else session_sensor_seed(self.seed, subject_name)
        side = motion.arm_side
        total = float(motion.duration if duration is None else min(duration, motion.duration))
        h = cfg.imu.diff_step_s
        t_imu = sample_times(total, cfg.imu.rate_hz, h)
        t_robot = sample_times(total, cfg.robot.rate_hz, h)
        if len(t_imu) < 2 or len(t_robot) < 2:
            raise ValueError(f"SimulatedSource: duration {total} s is too short for any samples")
        self._t_imu, self._t_robot = _readonly(t_imu), _readonly(t_robot)
        self._block = max(2, int(round(block_s * cfg.imu.rate_hz)))  # IMU samples a block

        shoulder, arm_length, arm_speed, hand_r = self._survey()
        self._trajectory = sensor_trajectory(motion, t_imu, arm_speed, cfg.imu, side, self.sensor_seed)
        outlets = robot_outlets(motion, cfg.robot, side)
        self._robot_plan = RobotStream(
            motion, t_robot, hand_r, lambda idx: rope_directions(motion.evaluate(t_robot[idx]), cfg.robot, outlets),
            cfg.robot, side, self.sensor_seed)
        self._whole: tuple[ImuData, RobotData] | None = None

        true_nominal = np.asarray(motion.nominal_shoulder, dtype=float)
        # the true l_A (the gleno-humeral joint is spherical: |elbow - shoulder| is constant)
        l_a_true = float(np.median(arm_length))
        nominal, l_a = measured_setup(true_nominal, l_a_true, cfg.calibration, self.sensor_seed)
        params = {
            "cuff_to_elbow_m": cfg.robot.cuff_to_elbow_m,
            **configured_imu_position(cfg),
            "upper_arm_length_m": l_a,
            "imu_rate_hz": cfg.imu.rate_hz,
            "robot_rate_hz": cfg.robot.rate_hz,
            **setup_geometry(motion, cfg),
        }
        self.info = SourceInfo(
            robot_kind="end-effector", arm_side=side,
            rates={"imu": float(cfg.imu.rate_hz), "robot": float(cfg.robot.rate_hz)},
            name=f"simulated {subject_name}/{profile_name}/{level_name} seed {self.seed}",
            params=params, nominal_shoulder=tuple(float(v) for v in nominal),
        )
        robot = self._robot_plan
        meta = {
            "subject": subject_name, "profile": profile_name, "level": level_name,
            "seed": self.seed, "sensor_seed": self.sensor_seed, "arm_side": side, "duration": total,
            "calibrated_nominal_shoulder": nominal.tolist(),
            "imu": self._trajectory.real.to_dict(),
            "robot": {"outlets_m": robot.outlets.tolist(),
                      "oscillation_events_s": robot.events.tolist(),
                      "slack_bursts": [[t0, rope] for t0, rope in robot.bursts]},
            "sensor_config": dataclasses.asdict(cfg),
        }
        self.truth = StreamedTruth(self._t_imu, _readonly(shoulder), motion.cycles(), true_nominal, meta,
                                   self._truth_blocks)
        self._closed = False

    def _survey(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One pass over the session, block by block, for what is global to it: at the IMU
        times the true shoulder (N, 3) m, |elbow - shoulder| (N,) m and the upper arm's
        angular speed (N,) rad/s (``segment_speed``, each block with one neighbour sample
        either side, so the speeds are those of the whole session); at the robot times the
        hand (M, 3) m."""
        t, t_r, motion = self._t_imu, self._t_robot, self.motion
        n = len(t)
        shoulder, arm_length, speed, hand_r = np.empty((n, 3)), np.empty(n), np.empty(n), np.empty((len(t_r), 3))
        idx = np.clip(np.searchsorted(t, t_r), 0, n - 1)
        subset = bool(np.array_equal(t[idx], t_r))  # robot times among the IMU times: reuse the motion there
        for i0, i1 in blocks(n, self._block):
            e0, e1 = max(i0 - 1, 0), min(i1 + 1, n)
            kin = motion.evaluate(t[e0:e1])
            speed[i0:i1] = segment_speed(t[e0:e1], kin.upper_arm_rot)[i0 - e0:i1 - e0]
            inner = kin.select(slice(i0 - e0, i1 - e0))
            shoulder[i0:i1] = inner.shoulder
            arm_length[i0:i1] = np.linalg.norm(inner.elbow - inner.shoulder, axis=1)
            if subset:
                j0, j1 = np.searchsorted(idx, [i0, i1])
                hand_r[j0:j1] = inner.hand[idx[j0:j1] - i0]
        if not subset:
            for j0, j1 in blocks(len(t_r), self._block):
                hand_r[j0:j1] = motion.evaluate(t_r[j0:j1]).hand
        return shoulder, arm_length, speed, hand_r

    def _truth_blocks(self) -> Iterator[Truth]:
        """The session's truth block by block (``tracking.sim.truth.truth_from_kinematics``)."""
        state = None
        traj, side = self._trajectory, self.motion.arm_side
        for i0, i1 in blocks(len(self._t_imu), self._block):
            kin = self.motion.evaluate(self._t_imu[i0:i1])
            block, state = truth_from_kinematics(kin, traj.pose_from_kin(kin)[0], [], self.truth.nominal_shoulder,
                                                 arm_side=side, before=state)
            yield block

    # -- the whole session at once (tests, tools) -------------------------------------------
    def _whole_session(self) -> tuple[ImuData, RobotData]:
        if self._whole is None:
            cfg, side = self.config, self.motion.arm_side
            imu = simulate_imu(self.motion, self._t_imu, cfg.imu, side, self.sensor_seed)
            idx = np.clip(np.searchsorted(self._t_imu, self._t_robot), 0, len(self._t_imu) - 1)
            kin_r = imu.kin.select(idx) if np.array_equal(self._t_imu[idx], self._t_robot) else None
            self._whole = imu, simulate_robot(self.motion, self._t_robot, cfg.robot, side, self.sensor_seed, kin=kin_r)
        return self._whole

    def arrays(self) -> SimArrays:
        """The session's raw sensor arrays, the whole session at once (read-only; memory
        grows with the session: tests and short sessions)."""
        imu, robot = self._whole_session()
        return SimArrays(
            self._t_imu, _readonly(imu.gyr), _readonly(imu.acc), self._t_robot,
            _readonly(robot.wrist), _readonly(robot.proximal), _readonly(robot.elbow),
            _readonly(robot.lengths), _readonly(robot.deflection))

    @property
    def imu_data(self) -> ImuData:
        """The IMU simulation of the whole session with its truth (ideal readings, sensor
        pose, realised faults)."""
        return self._whole_session()[0]

    @property
    def robot_data(self) -> RobotData:
        """The cable-robot simulation of the whole session with its truth (true cuffs,
        outlets, fault events)."""
        return self._whole_session()[1]

    # -- the stream ----------------------------------------------------------------------------
    def imu_samples(self) -> Iterator[ImuSample]:
        stream = ImuStream(self._trajectory, self.sensor_seed)
        for i0, i1 in blocks(len(self._t_imu), self._block):
            t = self._t_imu[i0:i1]
            r = stream.readings(t, self.motion.evaluate(t))
            yield from (ImuSample(ti, g, f) for ti, g, f in zip(t.tolist(), r.gyr, r.acc))

    def robot_samples(self) -> Iterator[RobotSample]:
        stream = self._robot_plan.restarted()
        size = max(2, int(round(self._block * self.config.robot.rate_hz / self.config.imu.rate_hz)))
        for j0, j1 in blocks(len(self._t_robot), size):
            t = self._t_robot[j0:j1]
            r = stream.readings(t, self.motion.evaluate(t))
            yield from (RobotSample(ti, w, p, e, L, d) for ti, w, p, e, L, d in
                        zip(t.tolist(), r.wrist, r.proximal, r.elbow, r.lengths, r.deflection))

    def __iter__(self) -> Iterator[Sample]:
        if self._closed:
            raise ValueError("SimulatedSource: iterated after close()")
        return merge_in_time_order(self.imu_samples(), self.robot_samples())

    def close(self) -> None:
        self._closed = True
