"""Reading and checking the project's TOML files: patient settings, levels, subjects, sensors.

``read_toml`` / ``read_named_toml`` read a file (errors: missing file, invalid TOML, unknown
name); the ``check_*`` functions check one field's value and return it in its Python type.
Every refusal is a ``ValueError`` in one form, naming the file (``where``), the field (a
dotted name for nested tables) and what was expected::

    <where>: field '<name>': expected <what>, got <value>
    <where>: unknown field '<name>'; expected one of <known fields>
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any, Callable, Collection, Sequence


def read_named_toml(name_or_path: str | Path, folder: Path, kind: str,
                    shipped: Callable[[], list[str]]) -> tuple[Path, dict]:
    """(path, parsed table) of ``folder/<name>.toml`` for a bare name without suffix that is
    no existing file, else of the file ``name_or_path``. kind: "level", "subject" (for the
    messages); shipped: the names available in ``folder``."""
    text = str(name_or_path)
    path = Path(text)
    if not path.suffix and not path.exists():
        path = folder / f"{text}.toml"
        if not path.exists():
            raise ValueError(f"unknown {kind} {text!r}: expected one of {shipped()} or a .toml file")
    return path, read_toml(path, kind)


def read_toml(path: str | Path, kind: str) -> dict:
    """The parsed table of the TOML file ``path``; kind ("sensor", ...) names it in errors."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: {kind} file not found")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a UTF-8 text file ({exc})") from None


def field_error(where: str, name: str, expected: str, value: Any) -> ValueError:
    """The one refusal: ``<where>: field '<name>': expected <expected>, got <value!r>``."""
    return ValueError(f"{where}: field '{name}': expected {expected}, got {value!r}")


def check_known(where: str, table: dict, known: Collection[str], prefix: str = "", note: str = "") -> None:
    """Refuse the first key of ``table`` not in ``known``; prefix: the table's dotted name
    with a final "."; note: appended to the message (e.g. which kind the fields are of)."""
    for key in table:
        if key not in known:
            raise ValueError(f"{where}: unknown field '{prefix}{key}'{note}; expected one of {', '.join(sorted(known))}")


def check_table(where: str, name: str, value: Any) -> dict:
    """``value`` when it is a TOML table (``[name]``)."""
    if not isinstance(value, dict):
        raise field_error(where, name, f"a table ([{name}])", value)
    return value


def is_number(value: Any) -> bool:
    """Whether ``value`` is a finite int or float (a TOML boolean is not a number)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def number_range(lo: float | None, hi: float | None, lo_open: bool = False, unit: str = "") -> str:
    """The allowed range as text: ``in [lo, hi]``, ``in (lo, hi]``, ``> lo``, ``<= hi``, ... plus the unit."""
    u = f" {unit}" if unit else ""
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}]{u}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}{u}"
    return f"<= {hi:g}{u}" if hi is not None else ""


def check_number(where: str, name: str, value: Any, lo: float | None = None, hi: float | None = None, *,
                 lo_open: bool = False, integer: bool = False, unit: str = "") -> float | int:
    """``value`` as a float (an int when ``integer``) when it is a finite number in the
    range [lo, hi] (None: open; ``lo_open``: lo itself excluded); unit: for the message."""
    kind = "an integer" if integer else "a number"
    limits = number_range(lo, hi, lo_open, unit)
    if not is_number(value) or (integer and not float(value).is_integer()):
        raise field_error(where, name, f"{kind} {limits}".rstrip(), value)
    if (lo is not None and (value < lo or (lo_open and value == lo))) or (hi is not None and value > hi):
        raise field_error(where, name, f"{kind} {limits} (the allowed range)", value)
    return int(value) if integer else float(value)


def check_vector(where: str, name: str, value: Any, n: int, bound: float | None = None,
                 what: str = "") -> tuple[float, ...]:
    """``value`` as a tuple of ``n`` floats when it is a list of n finite numbers, each of
    magnitude <= ``bound`` (when given); what: the components' names, e.g. "[x, y, z] m"."""
    limits = f", each within +-{bound:g}" if bound is not None else ""
    if (not isinstance(value, (list, tuple)) or len(value) != n or not all(is_number(v) for v in value)
            or (bound is not None and any(abs(v) > bound for v in value))):
        raise field_error(where, name, f"{n} finite numbers {what}{limits}".replace("  ", " ").rstrip(), value)
    return tuple(float(v) for v in value)


def check_choice(where: str, name: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` when it is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise field_error(where, name, f"one of {', '.join(repr(c) for c in choices)}", value)
    return value


def check_text(where: str, name: str, value: Any) -> str:
    """``value`` when it is a text with more than white space."""
    if not isinstance(value, str) or not value.strip():
        raise field_error(where, name, "a non-empty text", value)
    return value


def check_flag(where: str, name: str, value: Any) -> bool:
    """``value`` when it is a TOML boolean."""
    if not isinstance(value, bool):
        raise field_error(where, name, "true or false", value)
    return value
