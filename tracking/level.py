"""Exercise levels: one TOML file each in ``levels/`` (adding a level = adding a file).

A level says what path the hand traces (kind and geometry in table coordinates), where the
table and the box stand relative to the patient's nominal shoulder (so that every subject
can trace it with shoulder and elbow alone: box top slightly below shoulder height, in
front; mirrored for a left arm), and how many cycles at what pace. The compensation
thresholds are not a level's: they are the patient's, set by the therapist
(``game.settings``, ``--tolerance-cm``), the same whatever the exercise; a file with
``[thresholds]`` is refused saying so. Units: metres, seconds; angles in degrees only in
the file (``*_deg``).

Robot frame R (see docs/virtual-patient.md): origin on the floor below the centre of the
table's front edge (the edge facing the patient), x to the patient's right, y forward
(away from the patient, across the table), z up. The path centre lies on the table's
centre line x = 0; the box's front face is ``table.box_front`` m beyond the table's front
edge; the patient's chair (hip pivot) is placed from the path by ``[placement]``.

File layout (all lengths m)::

    name = "rectangle"          # file stem by default
    title = "Suitcase rectangle"
    kind = "rectangle"          # rectangle | circle | figure8 | reaching
    cycles = 20                 # cycles per session (reaching: or duration = s)
    cycle_time = 4.6            # target pace, s per cycle
    tolerance_band = 0.05       # path tolerance band (half width), m
    [geometry]                  # rectangle/figure8: width, depth; circle: radius;
    width = 0.36                # reaching: radius, n_targets, first_angle_deg
    depth = 0.22
    centre_offset = [0.0, 0.0]  # extra shift of the path centre (u right, v forward), m
    [placement]                 # path centre relative to the nominal shoulder, for an
    forward = 0.34              # arm (upper arm + forearm + hand) of reference_arm m;
    lateral = -0.06             # scaled by the subject's arm / reference_arm
    below = 0.12                # (reference_arm = 0 turns the scaling off)
    reference_arm = 0.62        # forward: in front, lateral: towards the arm side (+),
                                # below: path (palm centre) below the shoulder, m
    [table]
    height = 0.65               # table top above the floor, m
    width = 1.2
    depth = 0.8
    box_front = 0.02            # front face of the box beyond the table's front edge, m
    hand_clearance = 0.03       # palm centre above the box top, m
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path as FsPath

import numpy as np

from tracking.body.arm_ik import girdle_points
from tracking.paths import CirclePath, FigureEightPath, Path, ReachingPath, RectanglePath
from tracking.io.toml import (check_choice, check_known, check_number, check_table, check_text, check_vector,
                              expected_number, missing_field, read_named_toml)

LEVELS_DIR = FsPath(__file__).resolve().parents[1] / "levels"
KINDS = ("rectangle", "circle", "figure8", "reaching")


@dataclass(frozen=True)
class Placement:
    """Where things stand for one subject, robot frame R (m).

    hip: (3,) hip pivot (midpoint of the hip joint centres). nominal_shoulder: (3,)
    upright GH centre. path: the exercise path. table_centre/table_size: (3,) the table top
    box (centre, full extents). box_centre/box_size: (3,) the suitcase.
    """

    hip: np.ndarray
    nominal_shoulder: np.ndarray
    path: Path
    table_centre: np.ndarray
    table_size: np.ndarray
    box_centre: np.ndarray
    box_size: np.ndarray


@dataclass(frozen=True)
class Level:
    """An exercise level (see module docstring for the file fields)."""

    name: str
    title: str
    kind: str
    geometry: dict
    cycles: int | None = 20
    duration: float | None = None
    cycle_time: float = 4.6
    tolerance_band: float = 0.05
    placement: dict = field(default_factory=lambda: dict(PLACEMENT_DEFAULTS))
    table: dict = field(default_factory=lambda: dict(TABLE_DEFAULTS))
    source: str = ""

    @property
    def session_duration(self) -> float:
        """Planned session length, s (duration, else cycles x cycle_time)."""
        if self.duration is not None:
            return float(self.duration)
        return float(self.cycles) * self.cycle_time

    def make_path(self, centre, side: float = 1.0) -> Path:
        """The level's path centred at ``centre`` (3,) in R for an arm side (+1/-1)."""
        g = self.geometry
        c = np.asarray(centre, dtype=float) + np.array([side * g["centre_offset"][0], g["centre_offset"][1], 0.0])
        if self.kind == "rectangle":
            return RectanglePath(c, g["width"], g["depth"], side)
        if self.kind == "circle":
            return CirclePath(c, g["radius"], side)
        if self.kind == "figure8":
            return FigureEightPath(c, g["width"], g["depth"], side)
        return ReachingPath(c, g["radius"], g["n_targets"], math.radians(g["first_angle_deg"]), side)

    def extent(self) -> tuple[float, float]:
        """Full (x, y) extent of the path in table coordinates, m."""
        g = self.geometry
        if self.kind in ("rectangle", "figure8"):
            return g["width"], g["depth"]
        return 2 * g["radius"], 2 * g["radius"]

    def shoulder_to_path(self, side: float = 1.0, arm_length: float | None = None) -> np.ndarray:
        """(3,) m: vector from the nominal shoulder to the path's base centre (before
        ``geometry.centre_offset``) in R: ``k [side*lateral, forward, -below]``, the
        placement offsets scaled by k = arm_length / placement.reference_arm (k = 1 when either is
        missing or 0). arm_length: upper arm + forearm + hand, m."""
        pl = self.placement
        k = arm_length / pl["reference_arm"] if arm_length and pl["reference_arm"] > 0 else 1.0
        return k * np.array([side * pl["lateral"], pl["forward"], -pl["below"]])

    def path_from_shoulder(self, nominal_shoulder, side: float = 1.0, arm_length: float | None = None) -> Path:
        """The level's path for a patient whose nominal shoulder (3,) m in R was measured at
        calibration: the inverse of ``place`` (same path as ``place(subject).path`` when
        arm_length is the subject's)."""
        base = np.asarray(nominal_shoulder, dtype=float) + self.shoulder_to_path(side, arm_length)
        return self.make_path(base, side)

    def place(self, subject) -> Placement:
        """Place table, box, path and chair for ``subject`` (tracking.body.subject.Subject).

        The path centre lies on the table's centre line; the patient sits so that the
        upright shoulder is ``placement.forward`` behind, ``placement.lateral`` beside and
        ``placement.below`` above the path centre (all scaled by the subject's arm length
        / ``placement.reference_arm``, see ``shoulder_to_path``). Raises ValueError when
        the box would not fit between table and path height.
        """
        side = subject.side_sign
        tb = self.table
        ex, ey = self.extent()
        path_y = tb["box_front"] + 0.5 * ey
        shoulder_up = girdle_points(subject, np.zeros(3), np.zeros((1, 3)), np.zeros((1, 2)))["shoulder"][0]
        hip_z = subject.hip_height
        shoulder_z = hip_z + shoulder_up[2]
        arm = subject.upper_arm_length + subject.forearm_length + subject.hand_length
        to_path = self.shoulder_to_path(side, arm)
        path_z = shoulder_z + to_path[2]
        nominal = np.array([0.0 - to_path[0], path_y - to_path[1], shoulder_z])
        hip = nominal - np.array([shoulder_up[0], shoulder_up[1], 0.0])
        hip[2] = hip_z
        box_top = path_z - tb["hand_clearance"]
        box_h = box_top - tb["height"]
        if not 0.0 <= box_h <= 0.6:
            raise ValueError(
                f"{self.source or self.name}: field 'table.height': the box top of subject {subject.name!r} "
                f"would be {box_h:.3f} m above the table (expected 0..0.6 m); lower/raise the table")
        margin = 0.03
        box_size = np.array([ex + 2 * margin, ey + 2 * margin, max(box_h, 1e-3)])
        if self.kind == "rectangle":
            box_size[:2] = [ex, ey]  # the hand traces the box top's edge
        box_centre = np.array([0.0, path_y, tb["height"] + 0.5 * box_size[2]])
        table_size = np.array([tb["width"], tb["depth"], 0.03])
        table_centre = np.array([0.0, 0.5 * tb["depth"], tb["height"] - 0.015])
        path = self.make_path([0.0, path_y, path_z], side)
        return Placement(hip=hip, nominal_shoulder=nominal, path=path, table_centre=table_centre,
                         table_size=table_size, box_centre=box_centre, box_size=box_size)


TABLE_DEFAULTS = {"height": 0.65, "width": 1.2, "depth": 0.8, "box_front": 0.02, "hand_clearance": 0.03}
PLACEMENT_DEFAULTS = {"forward": 0.34, "lateral": -0.06, "below": 0.12, "reference_arm": 0.62}
GEOMETRY_FIELDS = {  # kind -> {field: (lo, hi, default or None = required)}
    "rectangle": {"width": (0.05, 1.0, None), "depth": (0.05, 1.0, None)},
    "circle": {"radius": (0.03, 0.5, None)},
    "figure8": {"width": (0.05, 1.0, None), "depth": (0.03, 1.0, None)},
    "reaching": {"radius": (0.03, 0.5, None), "n_targets": (1, 16, 8), "first_angle_deg": (-360.0, 360.0, 90.0)},
}


def _num(where: str, table: dict, key: str, prefix: str, lo: float, hi: float, default=None, integer=False):
    """A number from ``table`` in [lo, hi]; ValueError naming file and field otherwise."""
    name = f"{prefix}{key}"
    if key not in table:
        if default is None:
            raise missing_field(where, name, expected_number(lo, hi, integer=integer))
        return default
    return check_number(where, name, table[key], lo, hi, integer=integer)


def _section(where: str, data: dict, key: str) -> dict:
    return check_table(where, key, data.get(key, {}))


def parse_level(data: dict, where: str, default_name: str = "level") -> Level:
    """Validate a level's TOML content (a dict); errors name ``where`` and the field."""
    if "thresholds" in data:  # parsed and never used before: a therapist would have believed it
        raise ValueError(f"{where}: field 'thresholds': a level sets no thresholds; the shoulder tolerance and the "
                         "time/fraction outside are the patient's settings (tolerance_m, fraction_outside, "
                         "time_outside_s; this session: --tolerance-cm, --fraction-outside, --time-outside-s)")
    check_known(where, data, ("name", "title", "kind", "cycles", "duration", "cycle_time", "tolerance_band",
                              "geometry", "placement", "table", "description"))
    kind = check_choice(where, "kind", data.get("kind"), KINDS)
    name = check_text(where, "name", data.get("name", default_name))
    title = check_text(where, "title", data.get("title", name.capitalize()))

    geo_in = _section(where, data, "geometry")
    geometry: dict = {}
    for key, (lo, hi, default) in GEOMETRY_FIELDS[kind].items():
        geometry[key] = _num(where, geo_in, key, "geometry.", lo, hi, default, integer=(key == "n_targets"))
    off = check_vector(where, "geometry.centre_offset", geo_in.get("centre_offset", [0.0, 0.0]), 2, bound=0.5,
                       what="[u, v] m")
    geometry["centre_offset"] = list(off)
    check_known(where, geo_in, geometry, "geometry.", note=f" for kind {kind!r}")

    cycles = duration = None
    if "duration" in data or kind == "reaching" and "cycles" not in data:
        duration = _num(where, data, "duration", "", 5.0, 7200.0, None if kind == "reaching" else 60.0)
    if "cycles" in data or duration is None:
        cycles = _num(where, data, "cycles", "", 1, 10000, 20, integer=True)
    cycle_time = _num(where, data, "cycle_time", "", 0.5, 60.0, 4.6)
    band = _num(where, data, "tolerance_band", "", 0.005, 0.5, 0.05)

    pl_in = _section(where, data, "placement")
    placement = {"forward": _num(where, pl_in, "forward", "placement.", 0.05, 0.7, PLACEMENT_DEFAULTS["forward"]),
                 "lateral": _num(where, pl_in, "lateral", "placement.", -0.5, 0.5, PLACEMENT_DEFAULTS["lateral"]),
                 "below": _num(where, pl_in, "below", "placement.", -0.2, 0.5, PLACEMENT_DEFAULTS["below"]),
                 "reference_arm": _num(where, pl_in, "reference_arm", "placement.", 0.0, 1.5,
                                       PLACEMENT_DEFAULTS["reference_arm"])}
    tb_in = _section(where, data, "table")
    table = {"height": _num(where, tb_in, "height", "table.", 0.3, 1.2, TABLE_DEFAULTS["height"]),
             "width": _num(where, tb_in, "width", "table.", 0.3, 3.0, TABLE_DEFAULTS["width"]),
             "depth": _num(where, tb_in, "depth", "table.", 0.3, 2.0, TABLE_DEFAULTS["depth"]),
             "box_front": _num(where, tb_in, "box_front", "table.", 0.0, 1.0, TABLE_DEFAULTS["box_front"]),
             "hand_clearance": _num(where, tb_in, "hand_clearance", "table.", 0.0, 0.2,
                                    TABLE_DEFAULTS["hand_clearance"])}
    for sec, given, allowed in (("placement", pl_in, placement), ("table", tb_in, table)):
        check_known(where, given, allowed, sec + ".")
    level = Level(name=name, title=title, kind=kind, geometry=geometry, cycles=cycles, duration=duration,
                  cycle_time=cycle_time, tolerance_band=band, placement=placement, table=table, source=where)
    ex, ey = level.extent()
    if table["box_front"] + ey > table["depth"]:
        raise ValueError(f"{where}: field 'table.depth': the path ({ey:.2f} m deep, "
                         f"{table['box_front']:.2f} m from the edge) does not fit on the table")
    return level


def list_levels() -> list[str]:
    """Names of the levels shipped in ``levels/``."""
    return sorted(p.stem for p in LEVELS_DIR.glob("*.toml"))


def load_level(name_or_path: str | FsPath) -> Level:
    """A shipped level by name (``levels/<name>.toml``) or any level TOML file."""
    path, data = read_named_toml(name_or_path, LEVELS_DIR, "level", list_levels)
    return parse_level(data, str(path), default_name=path.stem)
