"""The truth beside a recording, of either kind: ``DIR/truth/`` (an end-effector session's
``Truth``) or ``DIR/optical_truth/`` (an exoskeleton session's optical truth)."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

from tracking.truth.end_effector import OPTICAL_TRUTH_DIR, TRUTH_DIR, StreamedTruth, Truth, read_truth, write_truth
from tracking.truth.optical import OpticalTruthArrays, OpticalTruthRecord, read_optical_truth, write_optical_truth


def write_source_truth(truth: Truth | StreamedTruth | OpticalTruthArrays, out_dir: str | Path,
                       joint_names: Sequence[str] = ()) -> Path:
    """Write either kind of truth beside a recording: a ``Truth`` (or a long simulation's ``StreamedTruth``) to DIR/truth/, an optical
    truth to DIR/optical_truth/ (a record with its own joint names and meta; the
    simulation's in-memory one with ``joint_names``, the source's ``SourceInfo.exo_joints``)."""
    if isinstance(truth, (Truth, StreamedTruth)):
        return write_truth(truth, out_dir)
    if isinstance(truth, OpticalTruthRecord):
        return write_optical_truth(truth, out_dir, truth.joint_names, truth.meta)
    return write_optical_truth(truth, out_dir, joint_names)


def read_source_truth(out_dir: str | Path) -> Truth | OpticalTruthRecord | None:
    """The truth a recording folder holds, of either kind (``read_truth`` of DIR/truth/ or
    ``read_optical_truth`` of DIR/optical_truth/), or None when it holds none."""
    folder = Path(out_dir)
    if (folder / TRUTH_DIR / "header.json").is_file():
        return read_truth(folder)
    if (folder / OPTICAL_TRUTH_DIR / "header.json").is_file():
        return read_optical_truth(folder)
    return None
