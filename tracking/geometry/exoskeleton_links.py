"""The exoskeleton as a device: its URDF asset and the links the cameras and cuffs are
named by, shared by the simulation (which generates the URDF and renders the device) and
the optical tracker (which computes the links' poses from the encoders)."""
from __future__ import annotations

from pathlib import Path

URDF = Path(__file__).resolve().parents[2] / "assets" / "exoskeleton" / "armeo_like.urdf"
URDF_LEFT = URDF.with_name("armeo_like_left.urdf")  # the sagittal mirror image (tracking.geometry.mirror)
CAMERA_LINKS = {"r0": "l0", "r1": "l5"}  # the link each camera is mounted on
UPPER_ARM_LINK = "l5"  # the link of the upper-arm bar (camera r1, the upper-arm cuff)
HAND_LINK = "l9"


def urdf_path(arm_side: str = "right") -> Path:
    """The URDF of the exoskeleton for the ``arm_side`` ("right" or "left") arm."""
    if arm_side not in ("right", "left"):
        raise ValueError(f"exoskeleton: arm_side: expected 'right' or 'left', got {arm_side!r}")
    return URDF if arm_side == "right" else URDF_LEFT
