"""Ground truth of an exoskeleton session on disk: the optical truth folder.

The in-memory truth of the simulated exoskeleton (``OpticalTruth``) holds the body
kinematics and the exoskeleton fit as objects; what an evaluation of the optical tracker
needs is a handful of arrays (``OpticalTruthArrays``), written here beside a recording so
that a recorded or live session can be evaluated afterwards (``evaluate optical --source
replay``) and read back as an ``OpticalTruthRecord``.

On disk (``write_optical_truth`` / ``read_optical_truth``), in ``DIR/optical_truth/`` (the
end-effector truth of ``tracking.truth.end_effector`` lives in ``DIR/truth/``; the two kinds have
different folders and format tags, and each reader refuses the other kind by name):

- ``frames.csv``: one line per camera frame pair (the frames' exposure times): ``t`` (s),
  the true GH angles ``gh_y, gh_x, gh_z`` (rad, intrinsic Y-X'-Z'' of the arm frame P in the
  GH reference frame G, ``tracking.geometry.arm_frames``), the poses in the exoskeleton base
  frame E (= robot frame R, m) of the markers ``m0``, ``m1``, the joint frames ``G`` (GH CS),
  ``elw`` (elbow CS), ``arm`` (upper-arm frame P at the midpoint of the GH and elbow centres)
  and the cameras ``r0``, ``r1``, then the true exoskeleton joints ``q_<joint>`` (rad or m).
- ``encoders.csv``: one line per encoder sample: ``t``, the true (unquantised) joint values
  ``q_<joint>``, and the poses of ``m0``, ``m1``, ``G``, ``elw``, ``arm`` at the encoder times
  (what the exoskeleton-angle baseline, which publishes at encoder times, is compared with).
- ``cycles.csv``: the labelled cycle table of an exercise-driven session (the columns of
  the end-effector truth's, ``tracking.truth.cycles.write_cycles``; no lines for a dataset).
- ``header.json``: ``format`` (``rehab-optical-truth``), ``version``, ``columns`` per CSV,
  ``joint_names``, the true marker-to-joint transforms ``mounts`` (T_G^m0, T_elw^m1,
  T_arm^m1) and camera-to-link transforms ``cam_link`` (T_r^l) as 4x4 nested lists,
  ``nominal_shoulder`` (3,) m, and ``meta`` (subject, dataset, seed, ...).

A pose ``X`` (4x4 homogeneous, ``T_X^E``) takes 12 columns ``X_00 .. X_23``: element (row,
column) of its first three rows (row-major; the fourth row is 0 0 0 1). Floats are written
with ``repr`` (exact round trip), in CSV and JSON alike. Errors name the file and the line
(``path:line: ...``) or the header field.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, Sequence

import numpy as np

from tracking.geometry.se3 import inv_T
from tracking.io.atomic import SHARED, write_json_atomic
from tracking.io.header import read_format_header
from tracking.io.table import read_table, write_table
from tracking.truth.cycles import CYCLE_COLUMNS, Cycle, read_cycles, write_cycles
from tracking.truth.end_effector import OPTICAL_TRUTH_DIR, OPTICAL_TRUTH_FORMAT, TRUTH_DIR, TRUTH_FORMAT

OPTICAL_TRUTH_VERSION = 1
FRAMES_FILE = "frames.csv"
ENCODERS_FILE = "encoders.csv"
CYCLES_FILE = "cycles.csv"

POSE_ELEMENTS = tuple(f"{i}{j}" for i in range(3) for j in range(4))
FRAME_POSES = ("m0", "m1", "G", "elw", "arm", "r0", "r1")  # per camera frame
ENCODER_POSES = ("m0", "m1", "G", "elw", "arm")  # per encoder sample
MOUNTS = ("T_G_m0", "T_elw_m1", "T_arm_m1")
GH_COLUMNS = ("gh_y", "gh_x", "gh_z")
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])


def pose_columns(name: str) -> tuple[str, ...]:
    """The 12 column names of pose ``name``: ``name_RC`` for row R in 0..2, column C in 0..3."""
    return tuple(f"{name}_{e}" for e in POSE_ELEMENTS)


def frame_columns(joint_names: tuple[str, ...]) -> tuple[str, ...]:
    """Columns of frames.csv."""
    return (("t",) + GH_COLUMNS + tuple(c for p in FRAME_POSES for c in pose_columns(p))
            + tuple(f"q_{j}" for j in joint_names))


def encoder_columns(joint_names: tuple[str, ...]) -> tuple[str, ...]:
    """Columns of encoders.csv."""
    return (("t",) + tuple(f"q_{j}" for j in joint_names)
            + tuple(c for p in ENCODER_POSES for c in pose_columns(p)))


@dataclass
class OpticalTruthRecord:
    """The optical truth as read back from disk (the fields an evaluation needs, with the
    names of ``OpticalTruth`` so that evaluation code takes either).

    At the frames' times t (N,) s: gh (N, 3) rad; markers {"m0", "m1"}, joints {"G", "elw",
    "arm"}, cameras {"r0", "r1"}: (N, 4, 4) T^E, m; q (N, J) true joints. At the encoder
    times t_exo (M,) s: q_exo (M, J); exo_markers, exo_joints: as markers / joints.
    mounts: {"T_G_m0", "T_elw_m1", "T_arm_m1"} (4, 4); cam_link: {"r0", "r1"} true T_r^l
    (4, 4); joint_names: the J joint names; cycles: the labelled cycles of an exercise
    session (``Cycle``; empty for a dataset); nominal_shoulder: (3,) m, the
    upright GH centre in E; meta: subject, dataset, seed, ...
    """

    t: np.ndarray
    gh: np.ndarray
    markers: dict
    joints: dict
    cameras: dict
    q: np.ndarray
    t_exo: np.ndarray
    q_exo: np.ndarray
    exo_markers: dict
    exo_joints: dict
    mounts: dict
    cam_link: dict
    joint_names: tuple[str, ...] = ()
    cycles: list[Cycle] = field(default_factory=list)
    nominal_shoulder: np.ndarray = field(default_factory=lambda: np.zeros(3))
    meta: dict = field(default_factory=dict)

    @property
    def T_arm_m0(self) -> np.ndarray:
        """True arm pose in the m0 frame (Eq. 10), (N, 4, 4)."""
        return inv_T(self.markers["m0"]) @ self.joints["arm"]

    @property
    def shoulder(self) -> np.ndarray:
        """True GH centres (N, 3) m in E at the frames' times (what a game session compares
        its shoulder estimate with)."""
        return self.joints["G"][:, :3, 3]


def _pose_block(T: np.ndarray, what: str, n: int) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (n, 4, 4):
        raise ValueError(f"write_optical_truth: {what}: expected shape ({n}, 4, 4), got {T.shape}")
    bad = np.flatnonzero(~np.all(T[:, 3, :] == _LAST_ROW, axis=1))
    if bad.size:
        raise ValueError(f"write_optical_truth: {what}[{int(bad[0])}]: not a homogeneous transform "
                         f"(last row {T[bad[0], 3].tolist()}, expected [0, 0, 0, 1])")
    return T[:, :3, :].reshape(n, 12)


def _matrix(T, what: str) -> list:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"write_optical_truth: {what}: expected a 4x4 matrix, got shape {T.shape}")
    return T.tolist()


class OpticalTruthArrays(Protocol):
    """What ``write_optical_truth`` writes: the arrays of the simulation's in-memory
    ``OpticalTruth`` or of an ``OpticalTruthRecord`` (fields as documented there)."""

    t: np.ndarray
    gh: np.ndarray
    markers: dict
    joints: dict
    cameras: dict
    q: np.ndarray
    t_exo: np.ndarray
    q_exo: np.ndarray
    exo_markers: dict
    exo_joints: dict
    mounts: dict
    cam_link: dict
    cycles: list[Cycle]
    nominal_shoulder: np.ndarray


def write_optical_truth(truth: OpticalTruthArrays, out_dir: str | Path, joint_names: Sequence[str],
                        meta: dict | None = None) -> Path:
    """Write DIR/optical_truth/{frames.csv, encoders.csv, cycles.csv, header.json}; returns
    the folder. joint_names: names of the q columns (the source's ``SourceInfo.exo_joints``;
    a record's ``joint_names``). meta: subject, dataset, seed, ... (a record's ``meta``).
    The header is written last, atomically."""
    t = np.asarray(truth.t, dtype=float)
    t_exo = np.asarray(truth.t_exo, dtype=float)
    n, m = len(t), len(t_exo)
    q = np.asarray(truth.q, dtype=float)
    q_exo = np.asarray(truth.q_exo, dtype=float)
    if q.ndim != 2 or q.shape[0] != n or q_exo.shape != (m, q.shape[1]):
        raise ValueError(f"write_optical_truth: q {q.shape} / q_exo {q_exo.shape}: expected ({n}, J) and ({m}, J)")
    gh = np.asarray(truth.gh, dtype=float)
    if gh.shape != (n, 3):
        raise ValueError(f"write_optical_truth: gh: expected shape ({n}, 3), got {gh.shape}")
    names = tuple(joint_names)
    if len(names) != q.shape[1]:
        raise ValueError(f"write_optical_truth: joint_names: expected {q.shape[1]} names, got {len(names)}")
    nominal = np.asarray(truth.nominal_shoulder, dtype=float)
    if nominal.shape != (3,):
        raise ValueError(f"write_optical_truth: nominal_shoulder: expected shape (3,), got {nominal.shape}")
    at_frames = {**truth.markers, **truth.joints, **truth.cameras}
    at_encoders = {**truth.exo_markers, **truth.exo_joints}
    frames = np.concatenate([t[:, None], gh] + [_pose_block(at_frames[p], p, n) for p in FRAME_POSES] + [q], axis=1)
    encoders = np.concatenate([t_exo[:, None], q_exo]
                              + [_pose_block(at_encoders[p], f"exo {p}", m) for p in ENCODER_POSES], axis=1)
    folder = Path(out_dir) / OPTICAL_TRUTH_DIR
    folder.mkdir(parents=True, exist_ok=True)
    fcols, ecols = frame_columns(names), encoder_columns(names)
    write_table(folder / FRAMES_FILE, fcols, frames)
    write_table(folder / ENCODERS_FILE, ecols, encoders)
    write_cycles(folder / CYCLES_FILE, list(truth.cycles))
    header = {"format": OPTICAL_TRUTH_FORMAT, "version": OPTICAL_TRUTH_VERSION,
              "columns": {FRAMES_FILE: list(fcols), ENCODERS_FILE: list(ecols), CYCLES_FILE: list(CYCLE_COLUMNS)},
              "joint_names": list(names),
              "mounts": {k: _matrix(truth.mounts[k], f"mounts[{k!r}]") for k in MOUNTS},
              "cam_link": {k: _matrix(v, f"cam_link[{k!r}]") for k, v in sorted(truth.cam_link.items())},
              "nominal_shoulder": nominal.tolist(),
              "meta": dict(meta or {})}
    write_json_atomic(folder / "header.json", header, mode=SHARED)
    return folder


# -- reading ---------------------------------------------------------------------------

def _read_csv(path: Path, columns: tuple[str, ...]) -> np.ndarray:
    """The float table (rows, len(columns)) of ``columns`` (found by name; others ignored),
    read by ``tracking.io.table.read_table`` but refused when cut off; ``t`` must increase."""
    if not path.is_file():
        raise FileNotFoundError(f"optical truth file {path}: no such file")
    cols = read_table(path, columns, torn="raise")
    table = np.column_stack([cols[c] for c in columns]) if len(cols[columns[0]]) else np.empty((0, len(columns)))
    t = table[:, 0]
    back = np.flatnonzero(~(np.diff(t) > 0))
    if back.size:
        i = int(back[0]) + 1
        raise ValueError(f"{path}:{i + 2}: field 't': expected a time after {t[i - 1]!r}, got {t[i]!r}")
    return table


def _poses(table: np.ndarray, start: int, names: tuple[str, ...]) -> tuple[dict, int]:
    out, n = {}, len(table)
    for p in names:
        T = np.empty((n, 4, 4))
        T[:, :3, :] = table[:, start:start + 12].reshape(n, 3, 4)
        T[:, 3, :] = _LAST_ROW
        out[p] = T
        start += 12
    return out, start


def _header_matrix(hpath: Path, header: dict, group: str, key: str) -> np.ndarray:
    try:
        T = np.array(header[group][key], dtype=float)
    except (KeyError, TypeError):
        raise ValueError(f"{hpath}: field '{group}.{key}': missing") from None
    except ValueError:
        raise ValueError(f"{hpath}: field '{group}.{key}': expected a 4x4 matrix of numbers") from None
    if T.shape != (4, 4):
        raise ValueError(f"{hpath}: field '{group}.{key}': expected a 4x4 matrix, got shape {T.shape}")
    return T


def optical_truth_folder(path: str | Path) -> Path:
    """The optical truth folder of ``path`` (a recording folder DIR or DIR/optical_truth).
    A folder holding the end-effector truth instead raises a ValueError saying so."""
    folder = Path(path)
    if folder.name != OPTICAL_TRUTH_DIR and (folder / OPTICAL_TRUTH_DIR).is_dir():
        return folder / OPTICAL_TRUTH_DIR
    if folder.name in (OPTICAL_TRUTH_DIR, TRUTH_DIR) and (folder / "header.json").is_file():
        return folder  # the reader checks the format tag
    if (folder / TRUTH_DIR / "header.json").is_file():
        raise ValueError(f"{folder}: holds an end-effector truth ({TRUTH_DIR}/, format {TRUTH_FORMAT!r}), not an "
                         f"optical one ({OPTICAL_TRUTH_DIR}/): read it with tracking.truth.end_effector.read_truth")
    raise FileNotFoundError(f"optical truth file {folder / OPTICAL_TRUTH_DIR / 'header.json'}: no such file")


def read_optical_truth(path: str | Path) -> OpticalTruthRecord:
    """Read the truth written by ``write_optical_truth`` from DIR (or DIR/optical_truth).
    Errors name the file and line or header field; a newer version or the other truth
    kind is refused."""
    folder = optical_truth_folder(path)
    hpath = folder / "header.json"
    header = read_format_header(hpath, OPTICAL_TRUTH_FORMAT, OPTICAL_TRUTH_VERSION, "optical truth", {
        TRUTH_FORMAT: f"is the end-effector truth, not an optical one ({OPTICAL_TRUTH_FORMAT!r}): read it with "
                      "tracking.truth.end_effector.read_truth"})
    names = header.get("joint_names")
    if not isinstance(names, list) or not names or not all(isinstance(s, str) and s for s in names):
        raise ValueError(f"{hpath}: field 'joint_names': expected a list of joint names, got {names!r}")
    names = tuple(names)
    mounts = {k: _header_matrix(hpath, header, "mounts", k) for k in MOUNTS}
    cam_link = {k: _header_matrix(hpath, header, "cam_link", k) for k in sorted(header.get("cam_link") or {})}
    meta = header.get("meta", {})
    if not isinstance(meta, dict):
        raise ValueError(f"{hpath}: field 'meta': expected an object, got {meta!r}")
    try:
        nominal = np.array(header.get("nominal_shoulder", [0.0, 0.0, 0.0]), dtype=float)
    except (TypeError, ValueError):
        nominal = None
    if nominal is None or nominal.shape != (3,):
        raise ValueError(f"{hpath}: field 'nominal_shoulder': expected 3 numbers (m), got {header['nominal_shoulder']!r}")
    cycles = read_cycles(folder / CYCLES_FILE)
    J = len(names)
    fr = _read_csv(folder / FRAMES_FILE, frame_columns(names))
    poses, j = _poses(fr, 4, FRAME_POSES)
    enc = _read_csv(folder / ENCODERS_FILE, encoder_columns(names))
    exo_poses, _ = _poses(enc, 1 + J, ENCODER_POSES)
    return OpticalTruthRecord(
        t=fr[:, 0].copy(), gh=fr[:, 1:4].copy(),
        markers={k: poses[k] for k in ("m0", "m1")}, joints={k: poses[k] for k in ("G", "elw", "arm")},
        cameras={k: poses[k] for k in ("r0", "r1")}, q=fr[:, j:j + J].copy(),
        t_exo=enc[:, 0].copy(), q_exo=enc[:, 1:1 + J].copy(),
        exo_markers={k: exo_poses[k] for k in ("m0", "m1")},
        exo_joints={k: exo_poses[k] for k in ("G", "elw", "arm")},
        mounts=mounts, cam_link=cam_link, joint_names=names, cycles=cycles, nominal_shoulder=nominal, meta=meta)
