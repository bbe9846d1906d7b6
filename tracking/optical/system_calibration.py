"""Calibration of the optical-exoskeleton system (section 3.3.2 and Appendix A 3(a)iv, 3(b)iii).

- Camera-to-link transforms T_r^l: the camera sees a calibration object held by a fixture
  at a known pose T_obj^l on its link; T_r^l = T_obj^l (T_obj^r)^-1, averaged over frames
  (``camera_to_link``).
- GH centre in the m0 frame (the translation of T_G^m0): a functional joint-centre fit.
  During a short calibration movement the GH centre is fixed both in m0 and in m1, so for
  the relative poses T_m1^m0(t) = (R_t, p_t): R_t c1 + p_t = c0 for all t; the stacked
  linear least-squares problem [R_t, -I] [c1; c0] = -p_t gives c0 (m0 frame) and c1 (m1
  frame) (``functional_joint_centre``, the "pivot" or SCoRE-type fit).

``OpticalCalibration`` holds every transform the pose chain needs, flattens to and from
``SourceInfo.params`` and a JSON file.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tracking.geometry.se3 import inv_T, make_T, nearest_rotation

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


def average_transforms(Ts: np.ndarray) -> np.ndarray:
    """Mean of rigid transforms (n, 4, 4): mean translation, chordal mean rotation."""
    Ts = np.asarray(Ts, float)
    return make_T(nearest_rotation(Ts[:, :3, :3].mean(0)), Ts[:, :3, 3].mean(0))


def camera_to_link(T_obj_cam: np.ndarray, T_obj_link: np.ndarray) -> np.ndarray:
    """T_r^l = T_obj^l (T_obj^r)^-1 from detections T_obj^r (n, 4, 4) of the calibration
    object at its known pose T_obj^l (4, 4) (section 3.3.2)."""
    return T_obj_link @ inv_T(average_transforms(T_obj_cam))


def functional_joint_centre(T_m1_m0: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Joint centre common to two segments from their relative poses T_m1^m0 (n, 4, 4):
    (c0 in the m0 frame (3,), c1 in the m1 frame (3,), RMS residual m). Needs rotation
    about at least two axes (raises otherwise)."""
    T = np.asarray(T_m1_m0, float)
    n = len(T)
    A = np.zeros((n, 3, 6))
    A[:, :, :3] = T[:, :3, :3]
    A[:, :, 3:] = -np.eye(3)
    b = -T[:, :3, 3]
    A2, b2 = A.reshape(-1, 6), b.reshape(-1)
    sv = np.linalg.svd(A2, compute_uv=False)
    if n < 3 or sv[-1] < 1e-3 * sv[0]:
        raise ValueError("functional_joint_centre: the calibration movement does not rotate m1 about "
                         "enough axes relative to m0 (ill-conditioned fit)")
    x, *_ = np.linalg.lstsq(A2, b2, rcond=None)
    res = (A2 @ x - b2).reshape(n, 3)
    return x[3:], x[:3], float(np.sqrt(np.mean(np.sum(res ** 2, -1))))
