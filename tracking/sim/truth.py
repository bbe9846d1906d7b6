"""Ground truth of a simulated session, kept beside the sensor samples (never inside them).

``Truth`` holds, at the IMU sample times, the true positions (shoulder, elbow, wrist, hand;
robot frame R, m), the upper-arm segment orientation and the true IMU sensor orientation
(quaternions [w, x, y, z], segment/sensor axes in R), the elbow angle, the gleno-humeral
angles, trunk and girdle angles and the behaviour's compensation level; plus the cycle
table (``kinematics.Cycle``) and the patient's nominal shoulder.

On disk (``write_truth`` / ``read_truth``), in ``DIR/truth/``:

- ``samples.csv``: header line of column names (``TRUTH_COLUMNS``), then one line per IMU
  sample time; floats written with ``repr`` (exact round trip).
- ``cycles.csv``: index, t_start, t_end, label, fraction_outside, max_displacement.
- ``header.json``: format name/version, nominal shoulder, arm side, session parameters and
  the realised sensor faults (gyroscope bias, misalignment, ...), for evaluation only.

Gleno-humeral angles: the same quantity the optical-exoskeleton tracker publishes
(``tracking.geometry.arm_frames``: intrinsic Y-X'-Z'' Euler angles of the humerus frame P in
the acromion frame G, Cortes et al. section 3.3.4), with G and P built from the scapula frame
and the segment frame A, decomposed by scipy, not by the tracker's code; see ``gh_angles_yxz``.
"""
from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from tracking.geometry.arm_frames import paper_rot_from_segment
from tracking.geometry.rotations import quat_from_matrix
from tracking.sim.kinematics import BodyKinematics, Cycle
from tracking.sim.optical_movements import C_GS

TRUTH_FORMAT = "rehab-truth"
TRUTH_VERSION = 1
TRUTH_DIR = "truth"

# (field, column suffixes) of samples.csv, in order.
_LAYOUT: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("t", ("",)),
    ("shoulder", ("_x", "_y", "_z")),
    ("elbow", ("_x", "_y", "_z")),
    ("wrist", ("_x", "_y", "_z")),
    ("hand", ("_x", "_y", "_z")),
    ("upper_arm_quat", ("_w", "_x", "_y", "_z")),
    ("sensor_quat", ("_w", "_x", "_y", "_z")),
    ("elbow_angle", ("",)),
    ("gh_angles", ("_y", "_x", "_z")),
    ("trunk_angles", ("_flexion", "_lateral", "_axial")),
    ("girdle_angles", ("_elevation", "_protraction")),
    ("compensation", ("",)),
    ("phase", ("",)),
)
TRUTH_COLUMNS: tuple[str, ...] = tuple(name + s for name, suf in _LAYOUT for s in suf)
CYCLE_COLUMNS = ("index", "t_start", "t_end", "label", "fraction_outside", "max_displacement")


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) [w, x, y, z] of rotation matrices (N, 3, 3), sign made continuous
    along time (w >= 0 at the first sample)."""
    q = quat_from_matrix(R)
    if len(q):
        flip = np.einsum("ij,ij->i", q[1:], q[:-1]) < 0
        sign = np.concatenate([[1.0 if q[0, 0] >= 0 else -1.0], np.where(flip, -1.0, 1.0)])
        q = q * np.cumprod(sign)[:, None]
    return q


# A left body is the mirror of a right one: scapula M S M, segment M A diag(1, 1, -1)
# (docs/virtual-patient.md); these maps give a left arm the angles of its mirror image.
_MIRROR_X = np.diag([-1.0, 1.0, 1.0])
_MIRROR_Z = np.diag([1.0, 1.0, -1.0])


def gh_angles_yxz(scapula_rot: np.ndarray, upper_arm_rot: np.ndarray, arm_side: str = "right") -> np.ndarray:
    """Gleno-humeral angles (N, 3) rad (alpha flexion, beta horizontal adduction, gamma
    internal rotation; ``tracking.geometry.arm_frames``) of the segment frames A (N, 3, 3)
    relative to the scapula frames S (N, 3, 3), both in R. Mirrored arms get equal angles.

    G = S C_GS (``optical_movements.C_GS``), P from A by the axis renaming; the angles are
    scipy's intrinsic 'YXZ' Euler angles of R_P^G = R_G^T R_P (beta in [-pi/2, pi/2]; at
    gimbal lock scipy sets gamma to 0), computed independently of the tracker's
    decomposition so that an error there shows in the evaluation."""
    g, segment = C_GS, upper_arm_rot
    if arm_side == "left":
        g, segment = _MIRROR_X @ g, upper_arm_rot @ _MIRROR_Z
    R_rel = np.swapaxes(scapula_rot @ g, -1, -2) @ paper_rot_from_segment(segment)
    if len(R_rel) == 0:
        return np.zeros((0, 3))
    with warnings.catch_warnings():  # "Gimbal lock detected": gamma = 0 is the documented choice
        warnings.simplefilter("ignore", UserWarning)
        return Rotation.from_matrix(R_rel).as_euler("YXZ")


def elbow_angle(upper_arm_rot: np.ndarray, elbow: np.ndarray, wrist: np.ndarray) -> np.ndarray:
    """Elbow angle (N,) rad between the humerus axis x_A and the forearm axis (elbow to wrist);
    0 = straight arm (the quantity of Eq. 11)."""
    xf = wrist - elbow
    xf = xf / np.linalg.norm(xf, axis=1, keepdims=True)
    return np.arccos(np.clip(np.einsum("ni,ni->n", upper_arm_rot[:, :, 0], xf), -1.0, 1.0))


@dataclass
class Truth:
    """Ground truth at times t (N,) s. Positions (N, 3) m in R; quaternions (N, 4) [w,x,y,z];
    angles rad. cycles: the cycle table; nominal_shoulder (3,) m: the patient's true nominal
    (calibration-posture) shoulder; meta: session parameters and realised sensor faults."""

    t: np.ndarray
    shoulder: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray
    hand: np.ndarray
    upper_arm_quat: np.ndarray
    sensor_quat: np.ndarray
    elbow_angle: np.ndarray
    gh_angles: np.ndarray
    trunk_angles: np.ndarray
    girdle_angles: np.ndarray
    compensation: np.ndarray
    phase: np.ndarray
    cycles: list[Cycle] = field(default_factory=list)
    nominal_shoulder: np.ndarray = field(default_factory=lambda: np.zeros(3))
    meta: dict = field(default_factory=dict)

    @property
    def shoulder_displacement(self) -> np.ndarray:
        """(N,) m, distance of the true shoulder from the nominal one."""
        return np.linalg.norm(self.shoulder - self.nominal_shoulder, axis=1)

    def interpolate(self, t: np.ndarray, name: str) -> np.ndarray:
        """Sample-wise field ``name`` linearly interpolated at times t (quaternions
        renormalised)."""
        v = getattr(self, name)
        t = np.asarray(t, dtype=float)
        if v.ndim == 1:
            return np.interp(t, self.t, v)
        out = np.stack([np.interp(t, self.t, v[:, j]) for j in range(v.shape[1])], -1)
        if name.endswith("_quat"):
            out /= np.linalg.norm(out, axis=1, keepdims=True)
        return out


def truth_from_kinematics(kin: BodyKinematics, sensor_rot: np.ndarray, cycles: list[Cycle],
                          nominal_shoulder: np.ndarray, meta: dict | None = None,
                          arm_side: str = "right") -> Truth:
    """Truth at the times of ``kin`` (the true sensor orientation sensor_rot (N, 3, 3) at the same times)."""
    return Truth(
        t=np.asarray(kin.t, dtype=float), shoulder=kin.shoulder, elbow=kin.elbow, wrist=kin.wrist, hand=kin.hand,
        upper_arm_quat=matrix_to_quat(kin.upper_arm_rot), sensor_quat=matrix_to_quat(sensor_rot),
        elbow_angle=elbow_angle(kin.upper_arm_rot, kin.elbow, kin.wrist),
        gh_angles=gh_angles_yxz(kin.scapula_rot, kin.upper_arm_rot, arm_side),
        trunk_angles=kin.trunk_angles, girdle_angles=kin.girdle_angles,
        compensation=kin.compensation, phase=kin.phase,
        cycles=list(cycles), nominal_shoulder=np.asarray(nominal_shoulder, dtype=float), meta=dict(meta or {}),
    )


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_truth(truth: Truth, out_dir: str | Path) -> Path:
    """Write DIR/truth/{samples.csv, cycles.csv, header.json}; returns the truth folder."""
    folder = Path(out_dir) / TRUTH_DIR
    folder.mkdir(parents=True, exist_ok=True)
    cols = [np.asarray(getattr(truth, name), dtype=float).reshape(len(truth.t), -1) for name, _ in _LAYOUT]
    table = np.concatenate(cols, axis=1)
    with open(folder / "samples.csv", "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(TRUTH_COLUMNS) + "\n")
        f.writelines(",".join(map(repr, row)) + "\n" for row in table.tolist())
    write_cycles(folder / "cycles.csv", truth.cycles)
    header = {"format": TRUTH_FORMAT, "version": TRUTH_VERSION, "columns": list(TRUTH_COLUMNS),
              "nominal_shoulder": truth.nominal_shoulder.tolist(), "meta": truth.meta}
    tmp = folder / "header.json.tmp"
    tmp.write_text(json.dumps(header, indent=2, default=_json_default), encoding="utf-8")
    tmp.replace(folder / "header.json")
    return folder


def _read_csv_table(path: Path, expected: tuple[str, ...]) -> list[list[str]]:
    if not path.is_file():
        raise FileNotFoundError(f"truth file {path}: no such file")
    lines = path.read_text(encoding="utf-8").splitlines()
    if not lines or tuple(lines[0].split(",")) != expected:
        raise ValueError(f"truth file {path}: expected the header line {','.join(expected)!r}")
    rows = [ln.split(",") for ln in lines[1:] if ln.strip()]
    for i, r in enumerate(rows):
        if len(r) != len(expected):
            raise ValueError(f"truth file {path}: line {i + 2}: expected {len(expected)} fields, got {len(r)}")
    return rows


def write_cycles(path: Path, cycles: list[Cycle]) -> None:
    """The cycle table as CSV (``CYCLE_COLUMNS``; floats by repr); shared by both truth kinds."""
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(CYCLE_COLUMNS) + "\n")
        for c in cycles:
            f.write(f"{c.index},{c.t_start!r},{c.t_end!r},{c.label},{c.fraction_outside!r},{c.max_displacement!r}\n")


def read_cycles(path: Path) -> list[Cycle]:
    """The cycle table written by ``write_cycles``; errors name the file and line."""
    cycles = []
    for i, r in enumerate(_read_csv_table(path, CYCLE_COLUMNS)):
        try:
            cycles.append(Cycle(int(r[0]), float(r[1]), float(r[2]), r[3], float(r[4]), float(r[5])))
        except ValueError:
            raise ValueError(f"truth file {path}: line {i + 2}: malformed cycle") from None
    return cycles


def read_truth(out_dir: str | Path) -> Truth:
    """Read the truth written by ``write_truth`` from DIR (or DIR/truth). Errors name the file."""
    from tracking.sim.optical_truth import OPTICAL_TRUTH_DIR, OPTICAL_TRUTH_FORMAT

    folder = Path(out_dir)
    if folder.name != TRUTH_DIR and (folder / TRUTH_DIR).is_dir():
        folder = folder / TRUTH_DIR
    hpath = folder / "header.json"
    other = "an optical-exoskeleton truth, not an end-effector one: read it with " \
            "tracking.sim.optical_truth.read_optical_truth"
    if folder.name != TRUTH_DIR and (folder / OPTICAL_TRUTH_DIR / "header.json").is_file():
        raise ValueError(f"truth folder {folder}: holds {other} ({OPTICAL_TRUTH_DIR}/)")
    if not hpath.is_file():
        raise FileNotFoundError(f"truth file {hpath}: no such file")
    try:
        header = json.loads(hpath.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise ValueError(f"truth file {hpath}: not valid JSON ({e})") from None
    if isinstance(header, dict) and header.get("format") == OPTICAL_TRUTH_FORMAT:
        raise ValueError(f"truth file {hpath}: format {OPTICAL_TRUTH_FORMAT!r} is {other}")
    if header.get("format") != TRUTH_FORMAT or not isinstance(header.get("version"), int):
        raise ValueError(f"truth file {hpath}: not a {TRUTH_FORMAT} header")
    if header["version"] > TRUTH_VERSION:
        raise ValueError(f"truth file {hpath}: version {header['version']} is newer than this reader ({TRUTH_VERSION})")
    spath = folder / "samples.csv"
    rows = _read_csv_table(spath, TRUTH_COLUMNS)
    try:
        table = np.array(rows, dtype=float).reshape(len(rows), len(TRUTH_COLUMNS))
    except ValueError:
        raise ValueError(f"truth file {spath}: a field is not a number") from None
    values, j = {}, 0
    for name, suf in _LAYOUT:
        block = table[:, j:j + len(suf)]
        values[name] = block[:, 0].copy() if len(suf) == 1 else block.copy()
        j += len(suf)
    cycles = read_cycles(folder / "cycles.csv")
    return Truth(**values, cycles=cycles, nominal_shoulder=np.array(header["nominal_shoulder"], dtype=float),
                 meta=header.get("meta", {}))


def is_optical_truth(truth) -> bool:
    """Whether ``truth`` is an exoskeleton session's (``OpticalTruth`` in memory or
    ``OpticalTruthRecord`` from disk: frames and encoder samples) rather than a ``Truth``."""
    return hasattr(truth, "t_exo")


def write_source_truth(truth, out_dir: str | Path, meta: dict | None = None) -> Path:
    """Write either kind of truth beside a recording: ``write_optical_truth`` (DIR/optical_truth/)
    for an exoskeleton session, ``write_truth`` (DIR/truth/) otherwise. meta: the optical
    truth's meta (subject, dataset, seed); the end-effector truth carries its own."""
    if is_optical_truth(truth):
        from tracking.sim.optical_truth import write_optical_truth

        return write_optical_truth(truth, out_dir, meta)
    return write_truth(truth, out_dir)


def read_source_truth(out_dir: str | Path):
    """The truth a recording folder holds, of either kind (``read_truth`` of DIR/truth/ or
    ``read_optical_truth`` of DIR/optical_truth/), or None when it holds none."""
    from tracking.sim.optical_truth import OPTICAL_TRUTH_DIR, read_optical_truth

    folder = Path(out_dir)
    if (folder / TRUTH_DIR / "header.json").is_file():
        return read_truth(folder)
    if (folder / OPTICAL_TRUTH_DIR / "header.json").is_file():
        return read_optical_truth(folder)
    return None


def cycle_label_counts(cycles: list[Cycle]) -> dict[str, int]:
    """Number of cycles per behaviour label."""
    out: dict[str, int] = {}
    for c in cycles:
        out[c.label] = out.get(c.label, 0) + 1
    return out
