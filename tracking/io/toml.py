"""Reading and checking the project's TOML files: patient settings, levels, subjects, sensors.

``read_toml`` / ``read_named_toml`` read a file (errors: missing file, invalid TOML, unknown
name); the ``check_*`` functions check one field's value and return it in its Python type.
Every refusal is a ``TomlError`` (a ``ValueError``; a missing file a ``FileNotFoundError``)
in one form, naming the file (``where``), the field (a dotted name for nested tables) and
what was expected::

    <where>: field '<name>': expected <what>, got <value>
    <where>: unknown field '<name>'; expected one of <known fields>

The game shows these refusals to the therapist in the patient's language, and tracking must
not import the game (docs/architecture.md): so each refusal also carries its message as a
``Text``, a code and its parameters (as ``tracking.reasons.Reason`` does for the judge). The
English templates of ``TEMPLATES`` are also the msgids of the game's catalogue; the game
renders a refusal with ``render(exc.text, translate=_, number=...)``, ``str(exc)`` is the
English text.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Collection, Sequence

# -- refusals as codes with parameters -------------------------------------------------------
FILE_NOT_FOUND = "file_not_found"
NOT_TOML = "not_toml"
NOT_UTF8 = "not_utf8"
UNKNOWN_NAME = "unknown_name"
FIELD = "field"  # the one field refusal: expected ..., got ...
FIELD_MISSING = "field_missing"
UNKNOWN_FIELD = "unknown_field"
NOT_THE_ONE_ASKED = "not_the_one_asked"

# code -> English template (also the catalogue's msgid). Parameters: ``where`` (a file or
# what was read), ``name`` (a field), ``value`` (the value as written), ``detail`` (the TOML
# parser's words) are data shown as they are; numbers go through ``render``'s ``number``;
# a nested ``Text`` is rendered in the same language; ``file_kind`` is one of FILE_KINDS,
# translated.
TEMPLATES: dict[str, str] = {
    FILE_NOT_FOUND: "{where}: {file_kind} file not found",
    NOT_TOML: "{where}: not valid TOML ({detail})",
    NOT_UTF8: "{where}: not a UTF-8 text file ({detail})",
    UNKNOWN_NAME: "unknown {file_kind} {name}: expected one of {names} or a .toml file",
    FIELD: "{where}: field '{name}': expected {expected}, got {value}",
    FIELD_MISSING: "{where}: field '{name}': missing (expected {expected})",
    UNKNOWN_FIELD: "{where}: unknown field '{name}'{note}; expected one of {known}",
    NOT_THE_ONE_ASKED: "{where}: field '{name}': the file is for {found}, not for {asked} (the one asked for); "
                       "correct its {name} or choose {found}",
    # what was expected (the ``expected`` of FIELD / FIELD_MISSING)
    "number": "a number",
    "integer": "an integer",
    "number_limits": "a number {limits}",
    "integer_limits": "an integer {limits}",
    "number_outside": "a number {limits} (the allowed range)",
    "integer_outside": "an integer {limits} (the allowed range)",
    "vector": "{n} finite numbers{what}",
    "vector_bounded": "{n} finite numbers{what}, each within +-{bound}",
    "choice": "one of {choices}",
    "text": "a non-empty text",
    "texts": "a non-empty list of names",
    "flag": "true or false",
    "table": "a table ([{name}])",
    # ranges (``limits``); ``unit`` is data: "" or " Hz"
    "in_closed": "in [{lo}, {hi}]{unit}",
    "in_half_open": "in ({lo}, {hi}]{unit}",
    "at_least": ">= {lo}{unit}",
    "above": "> {lo}{unit}",
    "at_most": "<= {hi}{unit}",
}
# the files' kinds (``file_kind``), translated where shown
FILE_KINDS = ("settings", "level", "subject", "sensor", "fault", "marker map")


@dataclass(frozen=True)
class Text:
    """A message as code (one of TEMPLATES) and parameters: str (data, shown as is), int or
    float (a number), Text (a nested message), or for ``file_kind`` one of FILE_KINDS."""
    code: str
    params: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.code not in TEMPLATES:
            raise ValueError(f"message code {self.code!r}: expected one of {sorted(TEMPLATES)}")
        if "file_kind" in self.params and self.params["file_kind"] not in FILE_KINDS:
            raise ValueError(f"file kind {self.params['file_kind']!r}: expected one of {', '.join(FILE_KINDS)}")

    def __str__(self) -> str:
        return render(self)


def short_number(value: float) -> str:
    """A number as few digits as it needs (``:g``), English."""
    return f"{value:g}"


def render(text: Text, translate: Callable[[str], str] = lambda s: s,
           number: Callable[[float], str] = short_number) -> str:
    """``text`` as one string: its template and every nested Text through ``translate`` (the
    game's catalogue; identity: English), numbers through ``number``."""
    values = {}
    for k, v in text.params.items():
        if isinstance(v, Text):
            values[k] = render(v, translate, number)
        elif k == "file_kind":
            values[k] = translate(v)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            values[k] = number(v)
        else:
            values[k] = str(v)
    return translate(TEMPLATES[text.code]).format(**values)


class TomlError(Exception):
    """A refused TOML file or field: ``text`` is the message as a ``Text``, ``str()`` its English."""

    def __init__(self, text: Text):
        super().__init__(render(text))
        self.text = text


class TomlValueError(TomlError, ValueError):
    """A TOML file or field that is not what was expected."""


class TomlFileNotFoundError(TomlError, FileNotFoundError):
    """A TOML file that is not there."""


def read_named_toml(name_or_path: str | Path, folder: Path, kind: str,
                    shipped: Callable[[], list[str]]) -> tuple[Path, dict]:
    """(path, parsed table) of ``folder/<name>.toml`` for a bare name without suffix that is
    no existing file, else of the file ``name_or_path``. kind: one of FILE_KINDS (for the
    messages); shipped: the names available in ``folder``."""
    text = str(name_or_path)
    path = Path(text)
    if not path.suffix and not path.exists():
        path = folder / f"{text}.toml"
        if not path.exists():
            raise TomlValueError(Text(UNKNOWN_NAME, {"file_kind": kind, "name": repr(text), "names": str(shipped())}))
    return path, read_toml(path, kind)


def read_toml(path: str | Path, kind: str) -> dict:
    """The parsed table of the TOML file ``path``; kind (one of FILE_KINDS) names it in errors."""
    path = Path(path)
    if not path.is_file():
        raise TomlFileNotFoundError(Text(FILE_NOT_FOUND, {"where": str(path), "file_kind": kind}))
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise TomlValueError(Text(NOT_TOML, {"where": str(path), "detail": str(exc)})) from None
    except UnicodeDecodeError as exc:
        raise TomlValueError(Text(NOT_UTF8, {"where": str(path), "detail": str(exc)})) from None


def field_error(where: str, name: str, expected: Text | str, value: Any) -> TomlValueError:
    """The one refusal: ``<where>: field '<name>': expected <expected>, got <value!r>``.
    expected: a Text (translated where shown) or, for files only developers write, English."""
    return TomlValueError(Text(FIELD, {"where": where, "name": name, "expected": expected, "value": repr(value)}))


def missing_field(where: str, name: str, expected: Text | str) -> TomlValueError:
    """``<where>: field '<name>': missing (expected <expected>)``."""
    return TomlValueError(Text(FIELD_MISSING, {"where": where, "name": name, "expected": expected}))


def check_known(where: str, table: dict, known: Collection[str], prefix: str = "", note: str = "") -> None:
    """Refuse the first key of ``table`` not in ``known``; prefix: the table's dotted name
    with a final "."; note: appended to the field's name (data, e.g. " for kind 'circle'")."""
    for key in table:
        if key not in known:
            raise TomlValueError(Text(UNKNOWN_FIELD, {"where": where, "name": f"{prefix}{key}", "note": note,
                                                      "known": ", ".join(sorted(known))}))


def check_same(where: str, name: str, found: str, asked: str) -> None:
    """Refuse a file whose field ``name`` says it is ``found``'s when ``asked``'s was asked
    for (a profile of another patient)."""
    if found != asked:
        raise TomlValueError(Text(NOT_THE_ONE_ASKED, {"where": where, "name": name, "found": repr(found),
                                                      "asked": repr(asked)}))


def check_table(where: str, name: str, value: Any) -> dict:
    """``value`` when it is a TOML table (``[name]``)."""
    if not isinstance(value, dict):
        raise field_error(where, name, Text("table", {"name": name}), value)
    return value


def is_number(value: Any) -> bool:
    """Whether ``value`` is a finite int or float (a TOML boolean is not a number)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def limits(lo: float | None, hi: float | None, lo_open: bool = False, unit: str = "") -> Text | None:
    """The allowed range: ``in [lo, hi]``, ``in (lo, hi]``, ``> lo``, ``<= hi``, ... plus the
    unit; None when both ends are open."""
    u = f" {unit}" if unit else ""
    if lo is not None and hi is not None:
        return Text("in_half_open" if lo_open else "in_closed", {"lo": lo, "hi": hi, "unit": u})
    if lo is not None:
        return Text("above" if lo_open else "at_least", {"lo": lo, "unit": u})
    return Text("at_most", {"hi": hi, "unit": u}) if hi is not None else None


def expected_number(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
                    integer: bool = False, unit: str = "", outside: bool = False) -> Text:
    """"a number in [lo, hi]" (``integer``: "an integer ..."; ``outside``: "... (the allowed range)")."""
    kind = "integer" if integer else "number"
    r = limits(lo, hi, lo_open, unit)
    if r is None:
        return Text(kind)
    return Text(f"{kind}_outside" if outside else f"{kind}_limits", {"limits": r})


def check_number(where: str, name: str, value: Any, lo: float | None = None, hi: float | None = None, *,
                 lo_open: bool = False, integer: bool = False, unit: str = "") -> float | int:
    """``value`` as a float (an int when ``integer``) when it is a finite number in the
    range [lo, hi] (None: open; ``lo_open``: lo itself excluded); unit: for the message."""
    if not is_number(value) or (integer and not float(value).is_integer()):
        raise field_error(where, name, expected_number(lo, hi, lo_open=lo_open, integer=integer, unit=unit), value)
    if (lo is not None and (value < lo or (lo_open and value == lo))) or (hi is not None and value > hi):
        raise field_error(where, name, expected_number(lo, hi, lo_open=lo_open, integer=integer, unit=unit,
                                                       outside=True), value)
    return int(value) if integer else float(value)


def check_vector(where: str, name: str, value: Any, n: int, bound: float | None = None,
                 what: str = "") -> tuple[float, ...]:
    """``value`` as a tuple of ``n`` floats when it is a list of n finite numbers, each of
    magnitude <= ``bound`` (when given); what: the components' names, e.g. "[x, y, z] m"."""
    if (not isinstance(value, (list, tuple)) or len(value) != n or not all(is_number(v) for v in value)
            or (bound is not None and any(abs(v) > bound for v in value))):
        w = f" {what}" if what else ""
        expected = Text("vector", {"n": n, "what": w}) if bound is None else \
            Text("vector_bounded", {"n": n, "what": w, "bound": bound})
        raise field_error(where, name, expected, value)
    return tuple(float(v) for v in value)


def check_choice(where: str, name: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` when it is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise field_error(where, name, Text("choice", {"choices": ", ".join(repr(c) for c in choices)}), value)
    return value


def check_text(where: str, name: str, value: Any) -> str:
    """``value`` when it is a text with more than white space."""
    if not isinstance(value, str) or not value.strip():
        raise field_error(where, name, Text("text"), value)
    return value


def check_texts(where: str, name: str, value: Any) -> tuple[str, ...]:
    """``value`` as a tuple when it is a non-empty list of non-empty texts (a single text: one)."""
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or not items or not all(isinstance(v, str) and v for v in items):
        raise field_error(where, name, Text("texts"), value)
    return tuple(items)


def check_flag(where: str, name: str, value: Any) -> bool:
    """``value`` when it is a TOML boolean."""
    if not isinstance(value, bool):
        raise field_error(where, name, Text("flag"), value)
    return value
