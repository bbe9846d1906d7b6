"""Marker maps: which markers of a motion-capture layout give which body part.

A map is a TOML file (``assets/motion_maps/<name>.toml``; the shipped ``ue_adl`` documents
every field). Marker names may hold ``{S}`` (the moving arm's side prefix) and ``{O}`` (the
other side's). Required: the clusters ``acromion``, ``other_acromion``, ``upper_arm``,
``forearm``, ``hand`` (3 or more markers each), the marker ``sternum`` and the landmarks
``lateral_epicondyle``, ``medial_epicondyle``, ``radial_styloid``, ``ulnar_styloid``, each
rebuilt through one of the clusters when the trials do not carry it (from the static trial).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from tracking.io.toml import check_choice, check_known, check_table, check_text, field_error, read_named_toml

MAPS_DIR = Path(__file__).resolve().parents[3] / "assets" / "motion_maps"
CLUSTERS = ("acromion", "other_acromion", "upper_arm", "forearm", "hand")
MARKERS = ("sternum",)
LANDMARKS = ("lateral_epicondyle", "medial_epicondyle", "radial_styloid", "ulnar_styloid")
UP_AXES = {"+x": (0, 1.0), "-x": (0, -1.0), "+y": (1, 1.0), "-y": (1, -1.0), "+z": (2, 1.0), "-z": (2, -1.0)}


@dataclass(frozen=True)
class Landmark:
    marker: str
    cluster: str


@dataclass(frozen=True)
class SideMap:
    """A marker map resolved for one arm side: plain marker names."""

    side: str
    clusters: dict[str, tuple[str, ...]]
    markers: dict[str, str]
    landmarks: dict[str, Landmark]

    def required_in_trials(self) -> set[str]:
        """Markers every trial must carry (clusters and single markers)."""
        return {m for names in self.clusters.values() for m in names} | set(self.markers.values())


@dataclass(frozen=True)
class MarkerMap:
    """A marker layout (module docstring). up_axis: the laboratory's vertical, e.g. "+z"."""

    name: str
    side_prefix: dict[str, str]
    up_axis: str
    clusters: dict[str, tuple[str, ...]]
    markers: dict[str, str]
    landmarks: dict[str, Landmark]
    source: str = ""

    def for_side(self, side: str) -> SideMap:
        other = "left" if side == "right" else "right"
        fill = {"S": self.side_prefix[side], "O": self.side_prefix[other]}

        def name(s: str) -> str:
            return s.format(**fill)

        return SideMap(side, {k: tuple(name(m) for m in v) for k, v in self.clusters.items()},
                       {k: name(v) for k, v in self.markers.items()},
                       {k: Landmark(name(v.marker), v.cluster) for k, v in self.landmarks.items()})

    def sides_in(self, names: set[str]) -> list[str]:
        """The arm sides whose required markers are all among ``names``."""
        return [s for s in ("right", "left") if self.for_side(s).required_in_trials() <= names]


def shipped_maps() -> list[str]:
    return sorted(p.stem for p in MAPS_DIR.glob("*.toml"))


def _names(where: str, name: str, value, minimum: int) -> tuple[str, ...]:
    if not (isinstance(value, list) and len(value) >= minimum):
        raise field_error(where, name, f"a list of at least {minimum} marker names", value)
    return tuple(check_text(where, f"{name}[{i}]", v) for i, v in enumerate(value))


def _required_table(where: str, d: dict, name: str, required: tuple[str, ...]) -> dict:
    table = check_table(where, name, d.get(name))
    check_known(where, table, required, prefix=f"{name}.")
    if missing := [k for k in required if k not in table]:
        raise field_error(where, f"{name}.{missing[0]}", "an entry (required)", None)
    return table


def load_marker_map(name_or_path: str | Path) -> MarkerMap:
    """A shipped map by name (``ue_adl``) or a map file; errors name the file and field."""
    path, d = read_named_toml(name_or_path, MAPS_DIR, "marker map", shipped_maps)
    where = str(path)
    check_known(where, d, ("name", "side_prefix", "up_axis", "clusters", "markers", "landmarks"))
    prefix = _required_table(where, d, "side_prefix", ("right", "left"))
    prefix = {k: check_text(where, f"side_prefix.{k}", v) for k, v in prefix.items()}
    up = check_choice(where, "up_axis", d.get("up_axis", "+z"), tuple(UP_AXES))
    clusters = {k: _names(where, f"clusters.{k}", v, 3)
                for k, v in _required_table(where, d, "clusters", CLUSTERS).items()}
    markers = {k: check_text(where, f"markers.{k}", v)
               for k, v in _required_table(where, d, "markers", MARKERS).items()}
    landmarks = {}
    for k, v in _required_table(where, d, "landmarks", LANDMARKS).items():
        lm = check_table(where, f"landmarks.{k}", v)
        check_known(where, lm, ("marker", "cluster"), prefix=f"landmarks.{k}.")
        landmarks[k] = Landmark(check_text(where, f"landmarks.{k}.marker", lm.get("marker")),
                                check_choice(where, f"landmarks.{k}.cluster", lm.get("cluster"), CLUSTERS))
    name = check_text(where, "name", d.get("name", path.stem))
    return MarkerMap(name, prefix, up, clusters, markers, landmarks, where)


def choose_marker_map(names: set[str], given: str | Path | None = None) -> tuple[MarkerMap, list[str]]:
    """The map to use for trials carrying ``names``: ``given``, or the shipped map whose
    required markers the trials carry; with the sides it fits. Raises naming what is missing."""
    candidates = [load_marker_map(given)] if given is not None else [load_marker_map(n) for n in shipped_maps()]
    for mm in candidates:
        sides = mm.sides_in(names)
        if sides:
            return mm, sides
    if given is not None:
        missing = sorted(candidates[0].for_side("right").required_in_trials() - names)
        raise ValueError(f"marker map {candidates[0].source}: the trials lack the markers {missing}")
    raise ValueError(f"no shipped marker map ({shipped_maps()}) fits markers {sorted(names)}; "
                     "give one with --motion-map MAP.toml")
