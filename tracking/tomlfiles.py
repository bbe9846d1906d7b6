"""Reading the project's TOML files (levels, subjects, sensors): a shipped file by name or any path.

Errors name the file and what is wrong (unknown name, missing file, invalid TOML).
"""
from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Callable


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
