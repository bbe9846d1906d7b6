"""Atomic file writes: a crash (even SIGKILL) leaves either the old file or the new one.

The content goes to a temporary file in the target's folder, is fsync'ed, and then
replaces the target with ``os.replace`` (atomic on POSIX and Windows within one file
system). Used for session.json, the patient settings and the report figures.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yields a temporary path beside ``path``; when the block ends without an error
    the temporary file (written by the block) is fsync'ed and replaces ``path``. On an
    error it is removed and ``path`` is untouched. suffix: the temporary file's ending
    (default the target's, so tools that infer the format from it, e.g. matplotlib's
    ``savefig``, still do)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=path.suffix if suffix is None else suffix,
                               dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)
