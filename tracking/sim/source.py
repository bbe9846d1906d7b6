"""The simulated sensor source: the virtual patient on the cable robot with an upper-arm IMU.

``SimulatedSource`` implements ``tracking.hal.SensorSource``. On construction it builds the
patient's motion (``tracking.sim.patient.make_patient_motion``) and computes every sensor
reading of the session at once, vectorised (``tracking.sim.imu``, ``tracking.sim.cable_robot``);
iterating then yields ``ImuSample`` (100 Hz) and ``RobotSample`` (25 Hz) merged in time
order. The same arguments (seed included) give identical samples.

Ground truth travels beside the samples in ``source.truth`` (``tracking.truth.end_effector.Truth``),
never inside them. ``info.nominal_shoulder`` is what the robot measured at calibration (the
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
from tracking.sim.cable_robot import RobotData, simulate_robot
from tracking.sim.imu import ImuData, simulate_imu
from tracking.sim.kinematics import PatientMotion
from tracking.sim.sensor_config import SensorConfig, load_sensor_config
from tracking.sim.truth import truth_from_kinematics
from tracking.truth.end_effector import Truth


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
    """

    def __init__(self, subject: Any = "S1", profile: str = "paper", level: Any = "rectangle", seed: int = 0,
                 sensors: SensorConfig | str | Path | None = None, duration: float | None = None,
                 arm_side: str | None = None, motion: PatientMotion | None = None):
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"SimulatedSource: seed: expected a non-negative integer, got {seed!r}")
        if arm_side is not None and arm_side not in ("right", "left"):
            raise ValueError(f"SimulatedSource: arm_side: expected 'right' or 'left', got {arm_side!r}")
        if duration is not None and not (isinstance(duration, (int, float)) and duration > 0.1):
            raise ValueError(f"SimulatedSource: duration: expected a number of seconds > 0.1, got {duration!r}")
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

        imu: ImuData = simulate_imu(motion, t_imu, cfg.imu, side, self.sensor_seed)
        # Robot times are usually a subset of the IMU times: reuse the evaluated motion there.
        idx = np.searchsorted(t_imu, t_robot)
        idx = np.clip(idx, 0, len(t_imu) - 1)
        if np.array_equal(t_imu[idx], t_robot):
            kin_r = imu.kin.select(idx)
        else:
            kin_r = motion.evaluate(t_robot)
        robot: RobotData = simulate_robot(motion, t_robot, cfg.robot, side, self.sensor_seed, kin=kin_r)
        self._imu, self._robot = imu, robot

        true_nominal = np.asarray(motion.nominal_shoulder, dtype=float)
        # the true l_A (the gleno-humeral joint is spherical: |elbow - shoulder| is constant)
        l_a_true = float(np.median(np.linalg.norm(imu.kin.elbow - imu.kin.shoulder, axis=1)))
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
        meta = {
            "subject": subject_name, "profile": profile_name, "level": level_name,
            "seed": self.seed, "sensor_seed": self.sensor_seed, "arm_side": side, "duration": total,
            "calibrated_nominal_shoulder": nominal.tolist(),
            "imu": imu.realisation.to_dict(),
            "robot": {"outlets_m": robot.outlets.tolist(),
                      "oscillation_events_s": robot.oscillation_events.tolist(),
                      "slack_bursts": [[t0, rope] for t0, rope in robot.slack]},
            "sensor_config": dataclasses.asdict(cfg),
        }
        self.truth: Truth = truth_from_kinematics(imu.kin, imu.sensor_rot, motion.cycles(), true_nominal, meta,
                                                         arm_side=motion.arm_side)
        self._arrays = SimArrays(
            _readonly(t_imu), _readonly(imu.gyr), _readonly(imu.acc), _readonly(t_robot),
            _readonly(robot.wrist), _readonly(robot.proximal), _readonly(robot.elbow),
            _readonly(robot.lengths), _readonly(robot.deflection))
        self._closed = False

    # -- access ---------------------------------------------------------------------------
    def arrays(self) -> SimArrays:
        """The session's raw sensor arrays (read-only views; no per-sample objects)."""
        return self._arrays

    @property
    def imu_data(self) -> ImuData:
        """The IMU simulation with its truth (ideal readings, sensor pose, realised faults)."""
        return self._imu

    @property
    def robot_data(self) -> RobotData:
        """The cable-robot simulation with its truth (true cuffs, outlets, fault events)."""
        return self._robot

    def imu_samples(self) -> Iterator[ImuSample]:
        a = self._arrays
        return (ImuSample(t, g, f) for t, g, f in zip(a.t_imu.tolist(), a.gyr, a.acc))

    def robot_samples(self) -> Iterator[RobotSample]:
        a = self._arrays
        return (RobotSample(t, w, p, e, L, d) for t, w, p, e, L, d in
                zip(a.t_robot.tolist(), a.wrist, a.proximal, a.elbow, a.rope_length, a.deflection))

    def __iter__(self) -> Iterator[Sample]:
        if self._closed:
            raise ValueError("SimulatedSource: iterated after close()")
        return merge_in_time_order(self.imu_samples(), self.robot_samples())

    def close(self) -> None:
        self._closed = True
