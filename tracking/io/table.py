"""CSV tables of numbers by column name: recordings' streams, the truths, the game's tracking log.

One format everywhere: a first line of column names, then one line per row, fields split
by ``,`` (no quoting: no field holds a comma), floats written with ``repr`` (the shortest
text that reads back to the identical double). Columns are found by name; extra columns
are ignored (a newer writer may add some).

``read_table`` parses a clean file with ``np.loadtxt`` (2-2.5x faster than splitting it
in Python) and only when that fails reads it again with the checking reader, which finds
the defect and raises a ``ValueError`` naming the file, the line and the field, and what
was expected. Both paths give identical arrays. A last line without a final newline (what
a SIGKILL mid-write leaves) is dropped with a ``TornRecordingWarning`` or refused.
"""
from __future__ import annotations

import io
import warnings
from pathlib import Path
from typing import Iterable, Literal

import numpy as np


class TornRecordingWarning(UserWarning):
    """The last line of a recording file was cut off (the recorder was killed)."""


_plain_formatwarning = warnings.formatwarning


def format_warning(message, category, filename, lineno, line=None) -> str:
    """``warnings.formatwarning`` that shows a TornRecordingWarning as one clean line,
    ``warning: <file>:<line>: last line is incomplete (torn write); dropped``, instead of
    Python's ``table.py:NN: TornRecordingWarning`` with an echoed source line (the message
    already names the recording file). Other warnings keep the previous format."""
    if isinstance(category, type) and issubclass(category, TornRecordingWarning):
        return f"warning: {message}\n"
    return _plain_formatwarning(message, category, filename, lineno, line)


warnings.formatwarning = format_warning  # command lines and the game show torn recordings cleanly


def write_table(path: str | Path, columns: Iterable[str], table: np.ndarray | Iterable[np.ndarray]) -> None:
    """Write ``table`` (rows, len(columns)) of floats, or the blocks of rows of an iterable
    of such tables one after the other (a long table never whole in memory), under a line
    of column names, every value by ``repr`` (exact round trip through ``read_table``)."""
    blocks = [table] if isinstance(table, np.ndarray) else table
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(columns) + "\n")
        for block in blocks:
            f.writelines(",".join(map(repr, row)) + "\n" for row in np.asarray(block, dtype=float).tolist())


def read_table(path: str | Path, required: tuple[str, ...], optional: tuple[str, ...] = (),
               integer: tuple[str, ...] = (), text: tuple[str, ...] = (),
               torn: Literal["warn", "raise"] = "warn") -> dict[str, np.ndarray]:
    """Read one CSV into float64 columns by name.

    required: columns that must be present and hold a number on every line. optional:
    columns that may be empty (read as NaN; ``<name>__empty`` holds the boolean mask when
    any is). integer: required columns that must hold integers. text: columns read as
    they are (str arrays). The first line names the columns (extra ones are ignored);
    ``seq``, when read, must increase strictly. A last line without a final newline
    (``torn``): "warn" drops it with a TornRecordingWarning (a recording cut by a crash),
    "raise" refuses the file (one written whole, then cut)."""
    path = Path(path)
    try:
        content = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not a text file ({e})") from None
    end = content.rfind("\n") + 1
    if end < len(content):
        n_lines = content.count("\n") + 1
        if torn == "raise":
            raise ValueError(f"{path}:{n_lines}: last line has no final newline (file cut off)")
        warnings.warn(f"{path}:{n_lines}: last line is incomplete (torn write); dropped", TornRecordingWarning,
                      stacklevel=2)
        content = content[:end]
    if not content:
        raise ValueError(f"{path}:1: expected a line of column names, got an empty file")
    head = content.index("\n")
    names = content[:head].split(",")
    wanted = required + optional + text
    missing = [c for c in wanted if c not in names]
    if missing:
        shown = "columns " + ",".join(wanted) if len(wanted) <= 12 else f"{len(wanted)} named columns"
        raise ValueError(f"{path}:1: expected {shown}; missing column(s) {','.join(missing[:5])}"
                         + (" ..." if len(missing) > 5 else ""))
    body = content[head + 1:]
    if not text:
        fast = _parse_clean(body, len(names))
        if fast is not None:
            out = {name: fast[:, names.index(name)].copy() for name in required + optional}
            if _check_values(out, integer):
                return out
    return _read_checked(path, body, names, required, optional, integer, text)


def _parse_clean(body: str, n: int) -> np.ndarray | None:
    """The (rows, n) floats of a body of clean lines (n numbers each), else None."""
    rows = body.count("\n")
    if rows == 0:
        return np.empty((0, n))
    try:
        table = np.loadtxt(io.StringIO(body), delimiter=",", dtype=np.float64, comments=None, ndmin=2)
    except ValueError:  # an empty or bad field, or a line with another number of fields
        return None
    # loadtxt skips blank lines, which the checking reader refuses
    return table if table.shape == (rows, n) else None


def _check_values(out: dict[str, np.ndarray], integer: tuple[str, ...]) -> bool:
    """Whether the integer columns hold integers and ``seq`` increases (the checking
    reader says where they do not)."""
    for name in integer:
        v = out[name]
        if not np.all(np.isfinite(v) & (v == np.round(v))):
            return False
    seq = out.get("seq")
    return seq is None or len(seq) < 2 or bool(np.all(np.diff(seq) > 0))


def _read_checked(path: Path, body: str, names: list[str], required: tuple[str, ...], optional: tuple[str, ...],
                  integer: tuple[str, ...], text: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The checking reader: every field on its own, errors naming line and field."""
    rows = [line.split(",") for line in body.split("\n")[:-1]]
    n = len(names)
    lens = np.fromiter(map(len, rows), dtype=np.int64, count=len(rows))
    bad = np.flatnonzero(lens != n)
    if bad.size:
        i = int(bad[0])
        shown = f" ({','.join(names)})" if n <= 12 else " (as the line of column names)"
        raise ValueError(f"{path}:{i + 2}: expected {n} fields{shown}, got {lens[i]}")
    cells = np.array(rows, dtype=str).reshape(len(rows), n)
    out: dict[str, np.ndarray] = {name: cells[:, names.index(name)] for name in text}
    for name in required + optional:
        col = cells[:, names.index(name)]
        empty = col == ""
        if empty.any():
            if name not in optional:
                i = int(np.flatnonzero(empty)[0])
                raise ValueError(f"{path}:{i + 2}: field {name!r}: expected a number, got an empty field")
            col = np.where(empty, "nan", col)
            out[name + "__empty"] = empty
        try:
            values = col.astype(np.float64)
        except ValueError:
            for i, tok in enumerate(col.tolist()):
                try:
                    float(tok)
                except ValueError:
                    raise ValueError(f"{path}:{i + 2}: field {name!r}: expected a number, got {tok!r}") from None
            raise
        if name in integer:
            nonint = ~(np.isfinite(values) & (values == np.round(values)))
            if nonint.any():
                i = int(np.flatnonzero(nonint)[0])
                raise ValueError(f"{path}:{i + 2}: field {name!r}: expected an integer, got {str(col[i])!r}")
        out[name] = values
    if "seq" in out and len(out["seq"]) > 1:
        dec = np.flatnonzero(np.diff(out["seq"]) <= 0)
        if dec.size:
            i = int(dec[0]) + 1
            raise ValueError(f"{path}:{i + 2}: field 'seq': expected a sample number above "
                             f"{int(out['seq'][i - 1])}, got {int(out['seq'][i])} (lines out of order or corrupt)")
    return out
