"""The optical-exoskeleton set-up's calibration as one record: camera mounts, marker
fixations, fitting-posture transforms, exoskeleton base, forearm length.

The simulated device reports its design values in ``SourceInfo.params`` and the tracker
reads them back (``to_params`` / ``from_params``), a calibrated set-up is kept as a JSON
file (``save`` / ``load``): the record is the seam between the device and the tracker, so
it sits below both. The fits that produce calibrated values (camera-to-link, GH centre)
are the tracker side's, ``tracking.optical.system_calibration``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

_MATRICES = ("T_G_m0", "T_elw_m1", "T_arm_m1", "T_arm_l5", "T_G_E_rest", "T_m0_E_rest")


@dataclass
class OpticalCalibration:
    """All transforms (4, 4), metres. T_cam_link: {"r0": T_r0^l0, "r1": T_r1^l5}.
    T_G_m0: GH CS in m0 (Eq. 8). T_elw_m1: elbow CS in m1 (Eq. 9). T_arm_m1: arm frame P
    in m1 (its rotation fixes the arm's roll, section 3.3.4 4c).
    For the exoskeleton-angle baseline: T_arm_l5 (arm frame in the upper-arm link at the
    fitting posture), T_G_E_rest and T_m0_E_rest (GH CS and m0 at the fitting posture).
    exo_base: (3,) exoskeleton base position in E = R. forearm_length: the patient's elbow
    to wrist centre, m, measured at set-up (the tracker's wrist estimate; None: the
    exoskeleton handle's wrist joint)."""

    T_cam_link: dict
    T_G_m0: np.ndarray
    T_elw_m1: np.ndarray
    T_arm_m1: np.ndarray
    T_arm_l5: np.ndarray
    T_G_E_rest: np.ndarray
    T_m0_E_rest: np.ndarray
    exo_base: np.ndarray = field(default_factory=lambda: np.zeros(3))
    forearm_length: float | None = None

    def to_params(self) -> dict[str, float]:
        out: dict[str, float] = {}
        for cam, T in self.T_cam_link.items():
            out.update(_flat(f"T_{cam}_link", T))
        for name in _MATRICES:
            out.update(_flat(name, getattr(self, name)))
        out.update({f"exo_base_{a}": float(v) for a, v in zip("xyz", self.exo_base)})
        if self.forearm_length is not None:
            out["forearm_length_m"] = float(self.forearm_length)
        return out

    @classmethod
    def from_params(cls, params: dict, cameras=("r0", "r1"), where: str = "SourceInfo.params") -> "OpticalCalibration":
        try:
            return cls(T_cam_link={c: _unflat(params, f"T_{c}_link") for c in cameras},
                       **{n: _unflat(params, n) for n in _MATRICES},
                       exo_base=np.array([params[f"exo_base_{a}"] for a in "xyz"], float),
                       forearm_length=_optional_length(params, "forearm_length_m", where))
        except KeyError as e:
            raise ValueError(f"{where}: missing optical calibration value {e.args[0]!r} "
                             f"(an exoskeleton source must report its design calibration)") from None

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_params(), indent=1))

    @classmethod
    def load(cls, path: str | Path) -> "OpticalCalibration":
        p = Path(path)
        try:
            return cls.from_params(json.loads(p.read_text()), where=str(p))
        except json.JSONDecodeError as e:
            raise ValueError(f"{p}: not a JSON calibration file ({e})") from None

    def with_(self, **kw) -> "OpticalCalibration":
        return replace(self, **kw)


def _optional_length(params: dict, key: str, where: str) -> float | None:
    if key not in params:
        return None
    v = float(params[key])
    if not 0.1 <= v <= 0.5:
        raise ValueError(f"{where}: {key!r}: expected a forearm length in [0.1, 0.5] m, got {v}")
    return v


def _flat(name: str, T: np.ndarray) -> dict[str, float]:
    T = np.asarray(T, float)
    return {f"{name}_{i}{j}": float(T[i, j]) for i in range(3) for j in range(4)}


def _unflat(params: dict, name: str) -> np.ndarray:
    T = np.eye(4)
    for i in range(3):
        for j in range(4):
            T[i, j] = float(params[f"{name}_{i}{j}"])
    return T
