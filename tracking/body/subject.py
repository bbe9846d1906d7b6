"""Anthropometry of a virtual subject: body height, segment lengths, seat.

Segment lengths default to fixed fractions of body height H after Drillis and Contini
(1966) as tabulated by Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed.
(Wiley 2009), Fig. 4.1 / Table 4.1:

================================  =========  ==========================================
quantity                          fraction   note
================================  =========  ==========================================
upper arm (GH centre - elbow)     0.186 H    Winter Fig. 4.1
forearm (elbow - wrist)           0.146 H    Winter Fig. 4.1
hand (wrist - fingertip)          0.108 H    Winter Fig. 4.1; palm centre at 0.4 of it
bi-acromial breadth               0.259 H    Winter Fig. 4.1
acromion height (standing)        0.818 H    Winter Fig. 4.1
hip (greater trochanter) height   0.530 H    Winter Fig. 4.1
================================  =========  ==========================================

Derived (modelling assumptions, documented in docs/virtual-patient.md): the GH centre lies
``acromion_offset`` = 0.02 H below the acromion; the sternoclavicular (SC) joint is level
with the GH centre, so hip-to-SC height ``trunk_length`` = (0.818 - 0.530) H -
acromion_offset; SC joint 0.012 H beside the midline, GH centre 0.015 H medial of the
acromion tip and ``clavicle_back`` = 0.02 H behind the SC joint. Seat at the popliteal
height, about 0.25 H; hip joint centre ``hip_above_seat`` = 0.09 m above the seat.

The five subjects S1..S5 of Passon et al. (2020) span 160-192 cm and upper-arm lengths
28-33 cm; their upper-arm lengths are given explicitly (overriding 0.186 H). All lengths in
metres. A subject file (TOML) may set any field; unset fields take the defaults above.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path

from tracking.io.toml import check_choice, check_known, check_number, check_text, read_named_toml

ASSETS_SUBJECTS = Path(__file__).resolve().parents[2] / "assets" / "subjects"

# Winter (2009) Fig. 4.1 fractions of body height (Drillis & Contini 1966).
WINTER = {
    "upper_arm": 0.186,
    "forearm": 0.146,
    "hand": 0.108,
    "biacromial": 0.259,
    "acromion_height": 0.818,
    "hip_height": 0.530,
}
PALM_CENTRE_FRACTION = 0.4  # wrist-to-palm-centre / wrist-to-fingertip
SEAT_FRACTION = 0.25  # seat at popliteal height ~ 0.25 H

# field -> (min, max) allowed, metres unless noted; None = not numeric
RANGES: dict[str, tuple[float, float]] = {
    "height": (1.2, 2.2),
    "upper_arm_length": (0.20, 0.45),
    "forearm_length": (0.15, 0.40),
    "hand_length": (0.03, 0.15),
    "trunk_length": (0.30, 0.75),
    "shoulder_breadth": (0.25, 0.60),
    "sc_lateral": (0.0, 0.06),
    "clavicle_length": (0.08, 0.26),
    "clavicle_back": (0.0, 0.08),
    "acromion_offset": (0.01, 0.08),
    "acromion_lateral": (-0.06, 0.06),  # a recording's acromion cluster: ADL001 right 2.1, left 4.0 cm medial
    "acromion_forward": (-0.05, 0.05),
    "seat_height": (0.30, 0.75),
    "hip_above_seat": (0.03, 0.20),
}
ARM_SIDES = ("right", "left")
DEFAULT_BASE = "S3"  # subject a file without height or base starts from


@dataclass(frozen=True)
class Subject:
    """A seated subject; lengths in metres (see module docstring for the defaults).

    upper_arm_length: GH centre to elbow centre. forearm_length: elbow to wrist centre.
    hand_length: wrist centre to palm centre (the point that traces the path).
    trunk_length: hip joint centre height to SC joint height (upright).
    shoulder_breadth: bi-acromial breadth. sc_lateral: SC joint beside the midline.
    clavicle_length: SC joint to GH centre, lateral component. clavicle_back: GH centre
    behind the SC joint. acromion_offset / acromion_lateral / acromion_forward: acromion
    landmark above / lateral of / in front of the GH centre in the upright posture (where
    the shoulder marker sits; a recording's acromion cluster may sit medial of the GH
    centre, ``tracking.sim.mocap.recorded_motion.RecordedMotion.subject``). seat_height: seat surface above the floor.
    hip_above_seat: hip joint centre above the seat surface.
    """

    name: str
    height: float
    arm_side: str = "right"
    upper_arm_length: float = float("nan")
    forearm_length: float = float("nan")
    hand_length: float = float("nan")
    trunk_length: float = float("nan")
    shoulder_breadth: float = float("nan")
    sc_lateral: float = float("nan")
    clavicle_length: float = float("nan")
    clavicle_back: float = float("nan")
    acromion_offset: float = float("nan")
    acromion_lateral: float = float("nan")
    acromion_forward: float = 0.0
    seat_height: float = float("nan")
    hip_above_seat: float = 0.09

    def __post_init__(self) -> None:
        h = self.height
        defaults = subject_defaults(h) if isinstance(h, (int, float)) and math.isfinite(h) else {}
        for key, value in defaults.items():
            if isinstance(getattr(self, key), float) and math.isnan(getattr(self, key)):
                object.__setattr__(self, key, value)
        # clavicle default depends on the (possibly explicit) breadth
        if math.isnan(self.clavicle_length) and math.isfinite(self.shoulder_breadth):
            object.__setattr__(self, "clavicle_length",
                               0.5 * self.shoulder_breadth - self.sc_lateral - 0.015 * h)
        validate_subject(self, where=f"subject {self.name!r}")

    @property
    def side_sign(self) -> float:
        """+1 for the right arm, -1 for the left (the x sign of the arm side)."""
        return 1.0 if self.arm_side == "right" else -1.0

    @property
    def hip_height(self) -> float:
        """Hip joint centre above the floor, m."""
        return self.seat_height + self.hip_above_seat

    def with_side(self, arm_side: str) -> "Subject":
        return replace(self, arm_side=arm_side)

    def to_dict(self) -> dict:
        """All fields (m), e.g. for a recording's header; ``Subject(**d)`` restores it."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def subject_defaults(height: float) -> dict[str, float]:
    """Default lengths (m) for body height ``height`` (m), Winter (2009) Fig. 4.1."""
    h = float(height)
    acromion_offset = 0.02 * h
    return {
        "upper_arm_length": WINTER["upper_arm"] * h,
        "forearm_length": WINTER["forearm"] * h,
        "hand_length": PALM_CENTRE_FRACTION * WINTER["hand"] * h,
        "trunk_length": (WINTER["acromion_height"] - WINTER["hip_height"]) * h - acromion_offset,
        "shoulder_breadth": WINTER["biacromial"] * h,
        "sc_lateral": 0.012 * h,
        "clavicle_back": 0.02 * h,
        "acromion_offset": acromion_offset,
        "acromion_lateral": 0.015 * h,
        "seat_height": SEAT_FRACTION * h,
    }


def validate_subject(s: Subject, where: str = "subject") -> None:
    """Raise ValueError naming ``where`` and the field when a value is out of range."""
    check_text(where, "name", s.name)
    check_choice(where, "arm_side", s.arm_side, ARM_SIDES)
    for key, (lo, hi) in RANGES.items():
        check_number(where, key, getattr(s, key), lo, hi, unit="m")


def list_subjects() -> list[str]:
    """Names of the shipped subjects (assets/subjects/*.toml)."""
    return sorted(p.stem for p in ASSETS_SUBJECTS.glob("*.toml"))


def load_subject(name_or_path: str | Path, arm_side: str | None = None) -> Subject:
    """A shipped subject by name ("S1".."S5") or a subject TOML file.

    Every field of a file is optional: unset fields come from ``base`` (a shipped subject,
    default "S3" when the file gives no ``height``) or, with a ``height`` and no base, from
    the anthropometric table. ``arm_side`` overrides the file's side.
    Raises ValueError naming the file and the field on bad input.
    """
    path, data = read_named_toml(name_or_path, ASSETS_SUBJECTS, "subject", list_subjects)
    data = dict(data.get("subject", data))
    base: dict = {}
    if "base" in data or "height" not in data:
        base_name = check_choice(str(path), "base", data.pop("base", DEFAULT_BASE), list_subjects())
        base = dict(read_named_toml(base_name, ASSETS_SUBJECTS, "subject", list_subjects)[1])
    check_known(str(path), data, [f.name for f in fields(Subject)])
    merged = {**base, **data}
    merged.setdefault("name", path.stem)
    if arm_side is not None:
        merged["arm_side"] = arm_side
    for key, (lo, hi) in RANGES.items():
        if key in merged:  # a number before the defaults are derived from it
            merged[key] = check_number(str(path), key, merged[key], lo, hi, unit="m")
    try:
        return Subject(**merged)
    except ValueError as exc:
        raise ValueError(f"{path}: {str(exc).split(': ', 1)[1]}") from None
