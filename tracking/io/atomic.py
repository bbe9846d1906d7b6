"""Atomic file writes: a crash (even SIGKILL) leaves either the old file or the new one.

The content goes to a temporary file in the target's folder, is fsync'ed, replaces the
target with ``os.replace`` (atomic on POSIX and Windows within one file system), and the
folder is fsync'ed so that the rename itself survives a power loss. Used for the session
files, the patient settings, the report figures, the recording and truth headers and the
publisher's record.

Permissions: ``mode`` is the new file's mode before the umask. The default 0o600 keeps a
patient's files (settings, session, report) private to the user; a recording's or a
truth's header takes ``SHARED`` (0o666, what ``open()`` creates, less the umask) like the
CSV files written beside it.
"""
from __future__ import annotations

import contextlib
import json
import os
import secrets
from pathlib import Path
from typing import Any, Iterator

import numpy as np

PRIVATE = 0o600
SHARED = 0o666


def fsync_dir(path: str | os.PathLike) -> None:
    """Make a rename in the folder ``path`` durable (POSIX; a no-op where folders cannot
    be opened, e.g. Windows)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _create_temporary(path: Path, suffix: str, mode: int) -> Path:
    """A new empty file beside ``path`` (hidden name, random part), created exclusively."""
    while True:
        tmp = path.parent / f".{path.name}.{secrets.token_hex(4)}{suffix}"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None, mode: int = PRIVATE) -> Iterator[Path]:
    """Yields a temporary path beside ``path``; when the block ends without an error
    the temporary file (written by the block) is fsync'ed and replaces ``path``, and the
    folder is fsync'ed. On an error it is removed and ``path`` is untouched. suffix: the
    temporary file's ending (default the target's, so tools that infer the format from
    it, e.g. matplotlib's ``savefig``, still do). mode: see the module docstring."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _create_temporary(path, path.suffix if suffix is None else suffix, mode)
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    fsync_dir(path.parent)


def write_text_atomic(path: str | os.PathLike, text: str, mode: int = PRIVATE) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_path(path, mode=mode) as tmp:
        tmp.write_text(text, encoding="utf-8", newline="\n")
    return Path(path)


def write_bytes_atomic(path: str | os.PathLike, data: bytes, mode: int = PRIVATE) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path. (Content rendered in memory
    first, e.g. a figure, so that the temporary file lives only for this one write.)"""
    with atomic_path(path, mode=mode) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def remove_stale_temporaries(folder: str | os.PathLike) -> list[Path]:
    """Remove the temporary files that writes killed mid-way (SIGKILL: no cleanup ran) left
    in ``folder`` (``.<name>.<8 hex><suffix>``, ``_create_temporary``); returns them."""
    import re

    pattern = re.compile(r"^\.(.+)\.[0-9a-f]{8}(\.[^.]*)?$")
    gone = []
    for p in Path(folder).iterdir() if Path(folder).is_dir() else ():
        if p.is_file() and pattern.match(p.name):
            with contextlib.suppress(OSError):
                p.unlink()
                gone.append(p)
    return gone


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.ndarray, np.generic)):  # in truth meta and headers
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json_atomic(path: str | os.PathLike, data: Any, mode: int = PRIVATE) -> Path:
    """Write ``data`` as indented JSON (numpy arrays and scalars as lists and numbers, a
    final newline) atomically; returns the path."""
    return write_text_atomic(path, json.dumps(data, indent=2, default=_json_default) + "\n", mode)
