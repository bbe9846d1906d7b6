"""Plausible ranges of what a device says about itself (``tracking.hal.SourceInfo``).

Device metadata comes from a recording's header, an LSL stream's ``desc/rehab``, a sensor
file or a simulated set-up; a unit error (mm for m, kHz for Hz) or a typo there would
otherwise be believed: a cuff-to-elbow distance of 1e9 m puts the elbow anywhere, a
1e6 Hz rate makes a simulation allocate gigabytes. Each range is wide enough for every
adult arm and every device this game knows, and narrow enough to catch such errors.
Lengths m, rates Hz, positions m in the robot frame R.

``check_metadata_value(where, field, value)`` raises a ValueError naming the field, the
value and the expected range; ``check_position`` does it for an (x, y, z) position.
"""
from __future__ import annotations

import math

# the fastest stream of any device the game reads: IMUs send 100-1000 Hz (the paper's MTx
# 100 Hz), robots 25-1000 Hz, cameras 30-90 Hz; beyond this a rate is a unit error
MAX_RATE_HZ = 2000.0
# every position a device reports lies within this distance of the robot frame's origin
# (the floor below the table's front edge): a room, not a building, m
MAX_POSITION_M = 5.0

# params key -> (lowest, highest) plausible value; keys not listed are only checked finite
PARAM_RANGES: dict[str, tuple[float, float]] = {
    "cuff_to_elbow_m": (0.0, 0.30),  # l_p of Eq. 13: on the forearm, less than its length (23-28 cm)
    "upper_arm_length_m": (0.15, 0.45),  # l_A of Eq. 12; Sec. 4.2: 0.28-0.33 m
    "imu_to_elbow_m": (0.0, 0.40),  # the IMU on the upper arm, from the elbow along the humerus
    "imu_lateral_offset_m": (-0.15, 0.15),  # the IMU beside the humerus axis: about the arm's radius
    "cuff_to_palm_m": (0.0, 0.25),  # wrist cuff to palm centre along the forearm
    "imu_rate_hz": (0.0, MAX_RATE_HZ),
    "robot_rate_hz": (0.0, MAX_RATE_HZ),
    **{f"path_centre_{a}_m": (-MAX_POSITION_M, MAX_POSITION_M) for a in "xyz"},
}


def _range_text(lo: float, hi: float, unit: str) -> str:
    return f"[{lo:g}, {hi:g}] {unit}".rstrip()


def _unit(field: str) -> str:
    for suffix, unit in (("_hz", "Hz"), ("_m", "m"), ("_s", "s"), ("_deg", "deg")):
        if field.endswith(suffix):
            return unit
    return ""


def check_metadata_value(where: str, field: str, value: float) -> float:
    """``value`` of the metadata field ``field`` (a ``params`` key) as a float: finite, and
    within ``PARAM_RANGES`` when the field has one; else ValueError("<where>.<field>: ...")."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: field {field!r}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{where}: field {field!r}: expected a finite number, got {value!r}")
    if field in PARAM_RANGES:
        lo, hi = PARAM_RANGES[field]
        if not lo <= v <= hi:
            raise ValueError(f"{where}: field {field!r}: {v:g} is implausible, expected "
                             f"{_range_text(lo, hi, _unit(field))}")
    return v


def check_rate(where: str, stream: str, rate: float) -> float:
    """A stream's nominal rate, Hz: positive, finite, at most ``MAX_RATE_HZ``."""
    if not (isinstance(rate, (int, float)) and not isinstance(rate, bool) and math.isfinite(rate) and rate > 0):
        raise ValueError(f"{where}: rates[{stream!r}]: expected a positive rate in Hz, got {rate!r}")
    if rate > MAX_RATE_HZ:
        raise ValueError(f"{where}: rates[{stream!r}]: {rate:g} Hz is implausible, expected (0, {MAX_RATE_HZ:g}] Hz")
    return float(rate)


def check_position(where: str, field: str, value) -> tuple[float, float, float]:
    """An (x, y, z) position, m in R: three finite numbers within ``MAX_POSITION_M`` of the origin."""
    try:
        xyz = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: field {field!r}: expected (x, y, z) in m, got {value!r}") from None
    if len(xyz) != 3 or not all(math.isfinite(v) for v in xyz):
        raise ValueError(f"{where}: field {field!r}: expected three finite numbers (x, y, z) in m, got {value!r}")
    if math.hypot(*xyz) > MAX_POSITION_M:
        raise ValueError(f"{where}: field {field!r}: {[round(v, 3) for v in xyz]} m is "
                         f"{math.hypot(*xyz):.2f} m from the robot frame's origin, implausible: expected within "
                         f"{MAX_POSITION_M:g} m")
    return xyz
