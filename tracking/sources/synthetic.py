"""A synthetic sensor source: deterministic samples of every sample type, no simulator.

For tests, benchmarks and the recorder/LSL plumbing where the values only need to be
distinct and reproducible (not physically meaningful). Streams: imu (100 Hz), optionally robot
(25 Hz), exo (50 Hz) and cameras (small frames, 10 Hz).
"""
from __future__ import annotations

from typing import Iterator

import numpy as np

from tracking.hal import (CameraFrame, ExoSample, ImuSample, RobotSample, Sample, SourceInfo,
                          merge_in_time_order)

EXO_JOINTS = ("shoulder_abd", "shoulder_flex", "slide", "elbow")


def synthetic_info(robot_kind: str = "end-effector", cameras: tuple[str, ...] = (),
                   exo: bool = False, arm_side: str = "right", robot: bool = True) -> SourceInfo:
    rates = {"imu": 100.0}
    if robot:
        rates["robot"] = 25.0
    if exo:
        rates["exo"] = 50.0
    if cameras:
        rates["camera"] = 10.0
    return SourceInfo(robot_kind, arm_side, rates, name="synthetic",
                      exo_joints=EXO_JOINTS if exo else (), cameras=tuple(cameras),
                      params={"cuff_to_elbow_m": 0.07}, nominal_shoulder=(0.0, -0.3, 1.1))


class SyntheticSource:
    """Samples at the nominal rates of ``info`` over [0, duration) s; values are smooth
    functions of time with irrational-looking decimals (so float round trips are
    meaningful). ``frame_shape``: (H, W) of camera frames. No truth (``truth`` None)."""

    truth = None

    def __init__(self, duration: float, info: SourceInfo | None = None, seed: int = 0,
                 frame_shape: tuple[int, int] = (12, 16), start: float = 0.0):
        self.info = info or synthetic_info()
        self.duration = float(duration)
        self.start = float(start)
        self.frame_shape = frame_shape
        self._rng = np.random.default_rng(seed)
        self._phase = self._rng.uniform(0, 2 * np.pi, 16)

    def _times(self, rate: float) -> np.ndarray:
        return self.start + np.arange(int(np.ceil(self.duration * rate - 1e-9))) / rate

    def _imu(self) -> Iterator[Sample]:
        t = self._times(self.info.rates["imu"])
        w = np.sin(2.1 * t[:, None] + self._phase[:6])
        for k in range(len(t)):
            yield ImuSample(float(t[k]), w[k, :3] * 0.7, w[k, 3:] + np.array([0.0, 0.0, 9.81]))

    def _robot(self) -> Iterator[Sample]:
        t = self._times(self.info.rates["robot"])
        p = 0.3 * np.sin(1.3 * t[:, None] + self._phase[:9]) + np.array([0, 0.4, 0.9] * 3)
        for k in range(len(t)):
            x = p[k].reshape(3, 3)
            rope = np.array([1.0 + 0.1 * np.sin(t[k]), 0.9 + 0.1 * np.cos(t[k])])
            defl = np.array([[0.1, 0.2], [0.3, -0.1]]) * np.cos(t[k] + self._phase[:4]).reshape(2, 2)
            has_ropes = k % 7 != 3  # now and then a sample without rope data
            yield RobotSample(float(t[k]), x[0], x[1], x[2],
                              rope if has_ropes else None, defl if has_ropes else None)

    def _exo(self) -> Iterator[Sample]:
        t = self._times(self.info.rates["exo"])
        q = np.sin(0.9 * t[:, None] + self._phase[: len(self.info.exo_joints)])
        for k in range(len(t)):
            yield ExoSample(float(t[k]), q[k])

    def _camera(self, cam: str, index: int) -> Iterator[Sample]:
        t = self._times(self.info.rates["camera"])
        h, w = self.frame_shape
        rng = np.random.default_rng(index + 1)
        for k in range(len(t)):
            rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
            depth = rng.uniform(0.3, 1.5, (h, w)).astype(np.float32)
            depth[0, 0] = 0.0  # no reading
            yield CameraFrame(float(t[k]), cam, rgb, depth)

    def __iter__(self) -> Iterator[Sample]:
        streams = [self._imu()]
        if "robot" in self.info.rates:
            streams.append(self._robot())
        if "exo" in self.info.rates:
            streams.append(self._exo())
        streams += [self._camera(cam, i) for i, cam in enumerate(self.info.cameras)]
        return merge_in_time_order(*streams)

    def close(self) -> None:
        pass
