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
from typing import Iterable, Iterator, Literal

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


BLOCK_BYTES = 1 << 22  # bytes of a file parsed at once (4 MiB): bounds the memory of a long table


class TableFile:
    """One CSV table opened for reading block by block (``blocks``), so that a long file
    is never whole in memory; ``read_table`` joins the blocks. Opening reads the line of
    column names and counts the lines (``rows``: the complete data lines); a last line
    without a final newline (``torn``) is dropped here with a TornRecordingWarning
    ("warn", a recording cut by a crash) or refused ("raise", a file written whole, then
    cut). Arguments as ``read_table``'s; every block is checked as ``read_table`` checks
    a file (``seq`` increasing across blocks too), errors naming the file's line."""

    def __init__(self, path: str | Path, required: tuple[str, ...], optional: tuple[str, ...] = (),
                 integer: tuple[str, ...] = (), text: tuple[str, ...] = (),
                 torn: Literal["warn", "raise"] = "warn", stacklevel: int = 2):
        self.path = path = Path(path)
        self.required, self.optional, self.integer, self.text = required, optional, integer, text
        newlines, last_newline, size = 0, -1, 0
        with open(path, "rb") as f:
            while chunk := f.read(BLOCK_BYTES):
                k = chunk.rfind(b"\n")
                if k >= 0:
                    newlines += chunk.count(b"\n")
                    last_newline = size + k
                size += len(chunk)
            end = last_newline + 1
            if end < size:
                if torn == "raise":
                    raise ValueError(f"{path}:{newlines + 1}: last line has no final newline (file cut off)")
                warnings.warn(f"{path}:{newlines + 1}: last line is incomplete (torn write); dropped",
                              TornRecordingWarning, stacklevel=stacklevel)
            if end == 0:
                raise ValueError(f"{path}:1: expected a line of column names, got an empty file")
            f.seek(0)
            head = f.readline()
        self.names = _decode(path, head).rstrip("\r\n").split(",")
        wanted = required + optional + text
        missing = [c for c in wanted if c not in self.names]
        if missing:
            shown = "columns " + ",".join(wanted) if len(wanted) <= 12 else f"{len(wanted)} named columns"
            raise ValueError(f"{path}:1: expected {shown}; missing column(s) {','.join(missing[:5])}"
                             + (" ..." if len(missing) > 5 else ""))
        self.rows = newlines - 1
        self._body, self._end = len(head), end

    def blocks(self) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
        """(line number of the block's first line, its columns as ``read_table`` gives
        them) for consecutive blocks of about BLOCK_BYTES, in file order. A defect raises
        the ValueError of ``read_table`` when its block is reached, after the blocks
        before it were given."""
        line, seq_before, carry = 2, None, b""
        with open(self.path, "rb") as f:
            f.seek(self._body)
            left = self._end - self._body
            while left > 0:
                chunk = f.read(min(BLOCK_BYTES, left))
                left -= len(chunk)
                data = carry + chunk
                cut = data.rfind(b"\n") + 1
                if cut == 0:
                    carry = data
                    continue
                body, carry = _decode(self.path, data[:cut]), data[cut:]
                cols = _parse_block(self.path, body, self.names, self.required, self.optional, self.integer,
                                    self.text, line, seq_before)
                if "seq" in cols and len(cols["seq"]):
                    seq_before = float(cols["seq"][-1])
                yield line, cols
                line += body.count("\n")


def _decode(path: Path, data: bytes) -> str:
    """UTF-8 text with CRLF line ends made LF (the csv module writes CRLF)."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not a text file ({e})") from None
    return text.replace("\r\n", "\n") if "\r" in text else text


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
    "raise" refuses the file (one written whole, then cut). The blocks of ``TableFile``, joined."""
    table = TableFile(path, required, optional, integer, text, torn, stacklevel=3)
    parts = [cols for _, cols in table.blocks()]
    out: dict[str, np.ndarray] = {}
    # joined a column at a time, each block's part let go once joined: the peak is the
    # table plus one column, not the table twice
    for name in required + optional:
        if any(name + "__empty" in c for c in parts):
            out[name + "__empty"] = np.concatenate([c.pop(name + "__empty") if name + "__empty" in c
                                                    else np.zeros(len(c[name]), bool) for c in parts])
        out[name] = np.concatenate([c.pop(name) for c in parts]) if parts else np.zeros(0)
    for name in text:
        out[name] = np.concatenate([c.pop(name) for c in parts]) if parts else np.array([], dtype=str)
    return out


def _parse_block(path: Path, body: str, names: list[str], required: tuple[str, ...], optional: tuple[str, ...],
                 integer: tuple[str, ...], text: tuple[str, ...], first_line: int,
                 seq_before: float | None) -> dict[str, np.ndarray]:
    """The columns of ``body`` (complete lines, the first the file's line ``first_line``):
    the np.loadtxt fast path, else the checking reader that names the defect."""
    if not text:
        fast = _parse_clean(body, len(names))
        if fast is not None:
            out = {name: fast[:, names.index(name)].copy() for name in required + optional}
            if _check_values(out, integer, seq_before):
                return out
    return _read_checked(path, body, names, required, optional, integer, text, first_line, seq_before)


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


def _check_values(out: dict[str, np.ndarray], integer: tuple[str, ...], seq_before: float | None = None) -> bool:
    """Whether the integer columns hold integers and ``seq`` increases, from above
    ``seq_before`` (the last of the previous block) when given (the checking reader says
    where they do not)."""
    for name in integer:
        v = out[name]
        if not np.all(np.isfinite(v) & (v == np.round(v))):
            return False
    seq = out.get("seq")
    if seq is None or not len(seq):
        return True
    if seq_before is not None and not seq[0] > seq_before:
        return False
    return len(seq) < 2 or bool(np.all(np.diff(seq) > 0))


def _read_checked(path: Path, body: str, names: list[str], required: tuple[str, ...], optional: tuple[str, ...],
                  integer: tuple[str, ...], text: tuple[str, ...], first_line: int = 2,
                  seq_before: float | None = None) -> dict[str, np.ndarray]:
    """The checking reader: every field on its own, errors naming line and field (the
    body's first line is the file's line ``first_line``; ``seq`` must rise above
    ``seq_before``, the previous block's last, when given)."""
    rows = [line.split(",") for line in body.split("\n")[:-1]]
    n = len(names)
    lens = np.fromiter(map(len, rows), dtype=np.int64, count=len(rows))
    bad = np.flatnonzero(lens != n)
    if bad.size:
        i = int(bad[0])
        shown = f" ({','.join(names)})" if n <= 12 else " (as the line of column names)"
        raise ValueError(f"{path}:{i + first_line}: expected {n} fields{shown}, got {lens[i]}")
    # the fields by column, as str arrays only for the columns read (a view into one
    # (rows, n) array would keep every field of the block alive)
    fields = list(zip(*rows)) if rows else [()] * n
    out: dict[str, np.ndarray] = {name: np.array(fields[names.index(name)], dtype=str) for name in text}
    for name in required + optional:
        col = np.array(fields[names.index(name)], dtype=str)
        empty = col == ""
        if empty.any():
            if name not in optional:
                i = int(np.flatnonzero(empty)[0])
                raise ValueError(f"{path}:{i + first_line}: field {name!r}: expected a number, got an empty field")
            col = np.where(empty, "nan", col)
            out[name + "__empty"] = empty
        try:
            values = col.astype(np.float64)
        except ValueError:
            for i, tok in enumerate(col.tolist()):
                try:
                    float(tok)
                except ValueError:
                    raise ValueError(f"{path}:{i + first_line}: field {name!r}: expected a number, got {tok!r}") from None
            raise
        if name in integer:
            nonint = ~(np.isfinite(values) & (values == np.round(values)))
            if nonint.any():
                i = int(np.flatnonzero(nonint)[0])
                raise ValueError(f"{path}:{i + first_line}: field {name!r}: expected an integer, got {str(col[i])!r}")
        out[name] = values
    if "seq" in out and len(out["seq"]):
        seq = out["seq"] if seq_before is None else np.concatenate([[seq_before], out["seq"]])
        dec = np.flatnonzero(np.diff(seq) <= 0)
        if dec.size:
            i = int(dec[0]) + 1
            line = i + first_line - (0 if seq_before is None else 1)
            raise ValueError(f"{path}:{line}: field 'seq': expected a sample number above "
                             f"{int(seq[i - 1])}, got {int(seq[i])} (lines out of order or corrupt)")
    return out
