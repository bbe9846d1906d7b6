"""The end-effector session's ground truth, kept beside the sensor samples (never inside them).

``Truth`` holds, at the IMU sample times, the true positions (shoulder, elbow, wrist, hand;
robot frame R, m), the upper-arm segment orientation and the true IMU sensor orientation
(quaternions [w, x, y, z], segment/sensor axes in R), the elbow angle, the gleno-humeral
angles, trunk and girdle angles and the behaviour's compensation level; plus the cycle
table (``tracking.truth.cycles.Cycle``) and the patient's nominal shoulder. The simulation
computes it (``tracking.sim.truth.truth_from_kinematics``).

On disk (``write_truth`` / ``read_truth``), in ``DIR/truth/``:

- ``samples.csv``: header line of column names (``TRUTH_COLUMNS``), then one line per IMU
  sample time; floats written with ``repr`` (exact round trip).
- ``cycles.csv``: index, t_start, t_end, label, fraction_outside, max_displacement.
- ``header.json``: format name/version, nominal shoulder, arm side, session parameters and
  the realised sensor faults (gyroscope bias, misalignment, ...), for evaluation only.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from tracking.io.atomic import SHARED, write_json_atomic
from tracking.io.header import read_format_header
from tracking.io.table import read_table, write_table
from tracking.truth.cycles import Cycle, read_cycles, write_cycles

TRUTH_FORMAT = "rehab-truth"
TRUTH_VERSION = 1
TRUTH_DIR = "truth"
OPTICAL_TRUTH_DIR = "optical_truth"  # the other kind's folder (tracking.truth.optical), refused by name
OPTICAL_TRUTH_FORMAT = "rehab-optical-truth"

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


SAMPLE_FIELDS: tuple[str, ...] = tuple(name for name, _ in _LAYOUT)


class StreamedTruth:
    """The truth of a long simulated session, kept compact: ``t`` (N,) s and ``shoulder``
    (N, 3) m (what a game reads while it plays), the cycle table, the nominal shoulder and
    the meta as in ``Truth``; every other sample field is computed again by the simulation
    when asked for: ``blocks()`` gives the whole truth as consecutive ``Truth`` blocks in
    time order (what ``write_truth`` writes, never whole in memory), a field such as
    ``truth.elbow`` or ``interpolate`` joins them once into a ``Truth`` (cached; short
    sessions, the evaluation). ``blocks`` is the simulation's generator of those blocks,
    bit for bit the fields its whole-session truth holds."""

    def __init__(self, t: np.ndarray, shoulder: np.ndarray, cycles: list[Cycle], nominal_shoulder: np.ndarray,
                 meta: dict, blocks: Callable[[], Iterator[Truth]]):
        self.t, self.shoulder = t, shoulder
        self.cycles, self.nominal_shoulder, self.meta = list(cycles), np.asarray(nominal_shoulder, dtype=float), meta
        self._blocks = blocks
        self._whole: Truth | None = None

    def blocks(self) -> Iterator[Truth]:
        """The whole truth as consecutive blocks (``Truth`` each, cycles and meta empty)."""
        return self._blocks()

    def whole(self) -> Truth:
        """The whole truth in memory (computed once, then kept)."""
        if self._whole is None:
            parts = list(self.blocks())
            values = {name: np.concatenate([getattr(b, name) for b in parts]) for name in SAMPLE_FIELDS}
            self._whole = Truth(**values, cycles=self.cycles, nominal_shoulder=self.nominal_shoulder, meta=self.meta)
        return self._whole

    @property
    def shoulder_displacement(self) -> np.ndarray:
        """(N,) m, distance of the true shoulder from the nominal one."""
        return np.linalg.norm(self.shoulder - self.nominal_shoulder, axis=1)

    def interpolate(self, t: np.ndarray, name: str) -> np.ndarray:
        """``Truth.interpolate`` of the whole truth."""
        return self.whole().interpolate(t, name)


def _whole_field(name: str) -> property:
    return property(lambda self: getattr(self.whole(), name), doc=f"``Truth.{name}`` of the whole truth.")


for _name in SAMPLE_FIELDS:
    if _name not in ("t", "shoulder"):
        setattr(StreamedTruth, _name, _whole_field(_name))


def write_truth(truth: Truth | StreamedTruth, out_dir: str | Path) -> Path:
    """Write DIR/truth/{samples.csv, cycles.csv, header.json} (the header last, atomically);
    returns the truth folder. A ``StreamedTruth`` is written block by block."""
    folder = Path(out_dir) / TRUTH_DIR
    folder.mkdir(parents=True, exist_ok=True)
    blocks = truth.blocks() if isinstance(truth, StreamedTruth) else iter([truth])
    write_table(folder / "samples.csv", TRUTH_COLUMNS, (_sample_table(b) for b in blocks))
    write_cycles(folder / "cycles.csv", truth.cycles)
    header = {"format": TRUTH_FORMAT, "version": TRUTH_VERSION, "columns": list(TRUTH_COLUMNS),
              "nominal_shoulder": truth.nominal_shoulder.tolist(), "meta": truth.meta}
    write_json_atomic(folder / "header.json", header, mode=SHARED)
    return folder


def _sample_table(truth: Truth) -> np.ndarray:
    cols = [np.asarray(getattr(truth, name), dtype=float).reshape(len(truth.t), -1) for name in SAMPLE_FIELDS]
    return np.concatenate(cols, axis=1)


def read_truth(out_dir: str | Path) -> Truth:
    """Read the truth written by ``write_truth`` from DIR (or DIR/truth). Errors name the
    file (and the line and field); the optical truth and a newer version are refused."""
    folder = Path(out_dir)
    if folder.name != TRUTH_DIR and (folder / TRUTH_DIR).is_dir():
        folder = folder / TRUTH_DIR
    hpath = folder / "header.json"
    other = "an optical-exoskeleton truth, not an end-effector one: read it with " \
            "tracking.truth.optical.read_optical_truth"
    if folder.name != TRUTH_DIR and (folder / OPTICAL_TRUTH_DIR / "header.json").is_file():
        raise ValueError(f"truth folder {folder}: holds {other} ({OPTICAL_TRUTH_DIR}/)")
    if not hpath.is_file():
        raise FileNotFoundError(f"truth file {hpath}: no such file")
    header = read_format_header(hpath, TRUTH_FORMAT, TRUTH_VERSION, "truth", {OPTICAL_TRUTH_FORMAT: f"is {other}"})
    spath = folder / "samples.csv"
    if not spath.is_file():
        raise FileNotFoundError(f"truth file {spath}: no such file")
    cols = read_table(spath, TRUTH_COLUMNS, torn="raise")
    values, j = {}, 0
    for name, suf in _LAYOUT:
        block = [cols[TRUTH_COLUMNS[j + k]] for k in range(len(suf))]
        values[name] = block[0] if len(suf) == 1 else np.column_stack(block)
        j += len(suf)
    cycles = read_cycles(folder / "cycles.csv")
    return Truth(**values, cycles=cycles, nominal_shoulder=np.array(header["nominal_shoulder"], dtype=float),
                 meta=header.get("meta", {}))
