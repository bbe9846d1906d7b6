"""Therapist settings and patient profiles: load, validate, save (TOML, one file a patient).

A patient's profile lives in ``<data_dir>/patients/<safe name>/settings.toml``; the
patient's session history beside it in ``history.jsonl``. The data folder is chosen with
``--data-dir``; the default is ``$XDG_DATA_HOME/rehab-game`` (``~/.local/share/rehab-game``).

Units: SI inside (m, s, fractions 0..1); the TOML file stores the same SI values with the
unit in the key name (``tolerance_m``). The settings scene shows cm.

Invalid values are refused with ``SettingsError`` naming the file, the field and the
allowed range; saving writes a temporary file and renames it over the old one
(``os.replace``), so a crash never leaves a half-written profile, and an invalid profile is
never written at all. ``load_or_keep`` returns the previous valid settings on error.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import unicodedata
import warnings
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from game.i18n import LANGUAGES, error_text
from tracking.hal import ARM_SIDES, ROBOT_KINDS, SourceInfo
from tracking.io.atomic import PRIVATE, write_text_atomic
from tracking.io.table import TornRecordingWarning
from tracking.io.toml import (TomlValueError, check_choice, check_flag, check_known, check_number, check_same,
                              check_text, check_texts, read_toml)
from tracking.tracker_config import TrackerConfig

DIFFICULTY_MIN, DIFFICULTY_MAX = 1, 10


class SettingsError(TomlValueError):
    """A settings value or file is invalid; the message names the file and the field, and
    carries its ``text`` (``tracking.io.toml.Text``) for the screens' language
    (``game.i18n.error_text``)."""


class TornHistoryWarning(TornRecordingWarning):
    """A line of a patient's history.jsonl is not valid JSON (a write cut short); it is skipped."""


# field -> (min, max) for numbers; allowed values for strings.
NUMERIC_RANGES: dict[str, tuple[float, float]] = {
    "tolerance_m": (0.02, 0.30),  # Sec. 3.4: 0.10 m
    "fraction_outside": (0.0, 1.0),  # Sec. 3.4: 0.20 of a cycle
    "time_outside_s": (0.0, 10.0),  # non-cyclic exercises
    "upper_arm_length_m": (0.15, 0.45),  # Sec. 4.2: 0.28-0.33 m
    "sensor_to_elbow_m": (0.0, 0.30),  # upper-arm IMU to elbow along the humerus
    "cuff_to_palm_m": (0.0, 0.20),  # wrist cuff to palm centre, along the forearm
    "difficulty": (DIFFICULTY_MIN, DIFFICULTY_MAX),
    "audio_volume": (0.0, 1.0),  # share of full loudness
    "session_duration_s": (60.0, 3600.0),  # the therapist's session length (play, after calibration)
}
BOOLEANS = ("difficulty_override", "audio_muted", "large_text")  # yes / no fields
CHOICES: dict[str, tuple[str, ...]] = {
    "robot_kind": ROBOT_KINDS,
    "arm_side": ARM_SIDES,
    "language": LANGUAGES,
}


@dataclass(frozen=True)
class PatientSettings:
    """One patient's profile and the therapist's thresholds (SI units).

    tolerance_m: radius of the tolerated shoulder region around the nominal position, m.
    fraction_outside: share of a cycle the shoulder may spend outside (cyclic exercises).
    time_outside_s: time the shoulder may spend outside during one movement (non-cyclic).
    upper_arm_length_m: l_A of Eq. 12 (the therapist's tape measurement). sensor_to_elbow_m:
    distance from the upper-arm IMU to the elbow along the humerus. Both None = use the
    values the device reports (``SourceInfo.params``); None is written to TOML by omission.
    cuff_to_palm_m: from the robot's wrist cuff to the palm centre (the point that traces
    the path) along the forearm axis, m; None = the device's ``params["cuff_to_palm_m"]``
    when it reports one, else ``DEFAULT_CUFF_TO_PALM_M`` (``resolve_device_values``).
    exercise_plan: level names played in order. difficulty: 1..10 (adapted between
    sessions unless difficulty_override is set by the therapist).
    audio_volume: loudness of the audio cues 0..1 (``game.audio``); audio_muted: no sound.
    session_duration_s: s of play after calibration; None = the level's cycles or
    duration (a scripted virtual patient: its whole session). ``--duration`` overrides it.
    language: the language of the game and the report for this patient (``game.i18n``;
    ``--lang`` overrides it). large_text: the large-text / high-contrast mode
    (``game.hud.set_style``; ``--large-text`` switches it on).
    """

    name: str = "guest"
    tolerance_m: float = 0.10
    fraction_outside: float = 0.20
    time_outside_s: float = 1.0
    robot_kind: str = "end-effector"
    arm_side: str = "right"
    upper_arm_length_m: float | None = None
    sensor_to_elbow_m: float | None = None
    cuff_to_palm_m: float | None = None
    exercise_plan: tuple[str, ...] = ("rectangle",)
    difficulty: int = 5
    difficulty_override: bool = False
    audio_volume: float = 0.6
    audio_muted: bool = False
    session_duration_s: float | None = None
    language: str = "en"
    large_text: bool = False

    # -- the therapist's rule, in the form the compensation judge takes --------------
    def thresholds(self):
        """``tracking.compensation.CompensationThresholds`` for these settings."""
        from tracking.compensation import CompensationThresholds

        return CompensationThresholds(radius=self.tolerance_m, fraction_outside=self.fraction_outside,
                                      time_outside=self.time_outside_s)

    # -- what the tracker is told, built once a session ---------------------------------
    def tracker_config(self, info: SourceInfo) -> TrackerConfig:
        """The ``TrackerConfig`` of a session with the device ``info``: the therapist's
        lengths where set (else the device's), the device's arm side and nominal shoulder."""
        return TrackerConfig.from_source(info, upper_arm_length_m=self.upper_arm_length_m,
                                         sensor_to_elbow_m=self.sensor_to_elbow_m)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["exercise_plan"] = list(self.exercise_plan)
        return d


def validate(values: dict[str, Any], where: str = "settings") -> PatientSettings:
    """A PatientSettings from a dict of raw values; unknown or invalid fields raise
    SettingsError("<where>: field '<f>': ... allowed ...")."""
    try:
        check_known(where, values, [f.name for f in fields(PatientSettings)])
    except TomlValueError as exc:
        raise SettingsError(exc.text) from None
    defaults = PatientSettings()
    out = {key: _check_field(key, value, where) for key, value in values.items()}
    merged = {**asdict(defaults), **out}
    merged["exercise_plan"] = tuple(merged["exercise_plan"])
    return PatientSettings(**merged)


OPTIONAL = ("upper_arm_length_m", "sensor_to_elbow_m", "cuff_to_palm_m", "session_duration_s")

# wrist cuff to palm centre, m, when neither therapist nor device says: the cable robot's
# wrist cuff sits 3 cm before the wrist centre (the simulated robot's wrist_cuff_to_wrist_m)
# and the palm centre 6.9-8.3 cm beyond it (subjects S1-S5: 0.4 of the hand length)
DEFAULT_CUFF_TO_PALM_M = 0.10


def resolve_device_values(settings: "PatientSettings", info: SourceInfo) -> "PatientSettings":
    """The settings a session uses with the device ``info`` (``tracking.hal.SourceInfo``):
    a ``cuff_to_palm_m`` left open (None) becomes the device's ``params["cuff_to_palm_m"]``
    or ``DEFAULT_CUFF_TO_PALM_M``. (upper_arm_length_m / sensor_to_elbow_m stay None: the
    tracker's config takes those from ``info.params``, ``tracker_config``.)"""
    if settings.cuff_to_palm_m is not None:
        return settings
    value = info.params.get("cuff_to_palm_m", DEFAULT_CUFF_TO_PALM_M)
    return replace(settings, cuff_to_palm_m=_check_field("cuff_to_palm_m", float(value), "device params"))


def _check_field(key: str, value: Any, where: str) -> Any:
    """The value of settings field ``key`` in its Python type; SettingsError naming ``where``,
    the field and what is allowed (``tracking.io.toml``)."""
    try:
        if value is None and key in OPTIONAL:
            return None
        if key == "difficulty":
            return check_number(where, key, value, DIFFICULTY_MIN, DIFFICULTY_MAX, integer=True)
        if key in NUMERIC_RANGES:
            return check_number(where, key, value, *NUMERIC_RANGES[key])
        if key in CHOICES:
            return check_choice(where, key, value, CHOICES[key])
        if key == "name":
            return check_text(where, key, value).strip()
        if key == "exercise_plan":
            return check_texts(where, key, value)  # level names
        if key in BOOLEANS:
            return check_flag(where, key, value)
    except TomlValueError as exc:
        raise SettingsError(exc.text) from None
    raise AssertionError(f"settings field {key!r} has no check")  # pragma: no cover (validate checks the names)


def with_value(settings: PatientSettings, key: str, value: Any, where: str = "settings") -> PatientSettings:
    """A copy of ``settings`` with one field changed (validated)."""
    return replace(settings, **{key: _check_field(key, value, where)})


# -- file names ---------------------------------------------------------------------
def safe_name(patient: str) -> str:
    """A file-system-safe folder name for a patient's display name.

    ASCII letters, digits, '-' and '_' only (accents folded, everything else '-'), at most
    40 characters, plus an 8-hex hash of the full name, so that different names never share
    a folder and no name reaches outside the data folder ("../x" -> "x-<hash>")."""
    try:
        check_text("patient", "name", patient)
    except TomlValueError as exc:
        raise SettingsError(exc.text) from None
    folded = unicodedata.normalize("NFKD", patient.strip()).encode("ascii", "ignore").decode()
    slug = re.sub(r"[^A-Za-z0-9_-]+", "-", folded).strip("-_").lower()[:40] or "patient"
    digest = hashlib.sha1(patient.strip().encode("utf-8")).hexdigest()[:8]
    return f"{slug}-{digest}"


def default_data_dir() -> Path:
    """``$XDG_DATA_HOME/rehab-game``, else ``~/.local/share/rehab-game``."""
    base = os.environ.get("XDG_DATA_HOME") or os.path.join(os.path.expanduser("~"), ".local", "share")
    return Path(base) / "rehab-game"


# -- TOML ---------------------------------------------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # a JSON string is a valid TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(settings: PatientSettings) -> str:
    lines = ["# Patient profile and therapist thresholds (SI units: m, s, fractions 0..1)"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in settings.to_dict().items() if v is not None]
    return "\n".join(lines) + "\n"


def load_file(path: str | os.PathLike, patient: str | None = None) -> PatientSettings:
    """Read and validate one settings TOML; errors name the file and the field.

    patient: the patient the file is read for (``--patient``, the start scene's choice):
    it decides the profile's name. A file whose ``name`` names another patient is refused
    (SettingsError naming both), so that a session is never filed under the wrong patient;
    a file without ``name`` is this patient's."""
    path = Path(path)
    try:
        raw = read_toml(path, "settings")
        if patient is not None:
            patient = patient.strip()
            stored = raw.get("name", patient)
            if isinstance(stored, str):
                check_same(str(path), "name", stored.strip(), patient)
                raw = {**raw, "name": patient}
    except TomlValueError as exc:
        raise SettingsError(exc.text) from None
    return validate(raw, where=str(path))


def save_file(settings: PatientSettings, path: str | os.PathLike) -> Path:
    """Validate, then write atomically (temporary file in the same folder + os.replace)."""
    path = Path(path)
    validate(settings.to_dict(), where=str(path))  # never write an invalid profile
    write_text_atomic(path, dumps(settings))
    return path


def load_or_keep(path: str | os.PathLike, previous: PatientSettings,
                 patient: str | None = None) -> tuple[PatientSettings, str | None]:
    """(settings, None) when the file is valid (and, given ``patient``, is that patient's:
    ``load_file``), else (previous, the error message in the current language)."""
    try:
        return load_file(path, patient), None
    except (SettingsError, OSError) as exc:
        return previous, error_text(exc)


@dataclass
class SettingsStore:
    """The patients' profiles in one data folder."""

    data_dir: Path = field(default_factory=default_data_dir)

    def __post_init__(self) -> None:
        self.data_dir = Path(self.data_dir).expanduser()

    def patient_dir(self, patient: str) -> Path:
        return self.data_dir / "patients" / safe_name(patient)

    def settings_path(self, patient: str) -> Path:
        return self.patient_dir(patient) / "settings.toml"

    def history_path(self, patient: str) -> Path:
        return self.patient_dir(patient) / "history.jsonl"

    def patients(self) -> list[str]:
        """Display names of the stored patients (sorted); unreadable profiles are skipped."""
        root = self.data_dir / "patients"
        names = []
        for p in sorted(root.glob("*/settings.toml")) if root.is_dir() else []:
            try:
                names.append(load_file(p).name)
            except (SettingsError, OSError):
                continue
        return sorted(names, key=str.lower)

    def load(self, patient: str) -> PatientSettings:
        """The stored profile of ``patient``, or defaults with this name when there is none
        yet. The patient asked for decides the name; a file naming another patient is
        refused (``load_file``)."""
        path = self.settings_path(patient)
        if not path.exists():
            return PatientSettings(name=patient.strip())
        return load_file(path, patient)

    def save(self, settings: PatientSettings) -> Path:
        return save_file(settings, self.settings_path(settings.name))

    def history(self, patient: str) -> list[dict]:
        """Summaries of the patient's past sessions, oldest first. A line that is not a
        JSON object (a write cut short by a crash or a full disk) is skipped with a
        ``TornHistoryWarning`` naming the file and the line; the other sessions stay."""
        path = self.history_path(patient)
        if not path.exists():
            return []
        out = []
        for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if not line.strip():
                continue
            try:
                entry = json.loads(line)
            except json.JSONDecodeError as exc:
                entry, why = None, f"not valid JSON ({exc.msg})"
            else:
                why = "expected a JSON object"
            if isinstance(entry, dict):
                out.append(entry)
            else:
                warnings.warn(f"{path}:{n}: {why}; line skipped", TornHistoryWarning, stacklevel=2)
        return out

    def append_history(self, patient: str, summary: dict) -> None:
        """One line more in the patient's history.jsonl, a new file private to the user
        (mode 0600 before the umask, as every patient file: ``tracking.io.atomic.PRIVATE``)."""
        path = self.history_path(patient)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, PRIVATE)
        with open(fd, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(summary, sort_keys=True) + "\n")
