"""Format/version headers: the JSON object that names a file set's ``format`` and ``version``
(a recording's header.json, the truths' header.json)."""
from __future__ import annotations

import json
from pathlib import Path


def read_format_header(hpath: Path, format_name: str, max_version: int, what: str,
                       other_kinds: dict[str, str] | None = None) -> dict:
    """The JSON object of a header file that names its ``format`` and ``version``:
    refused, naming the file and the field, when it is not JSON, not of ``format_name``
    (``other_kinds``: format -> a hint for a known other kind), or of a version above
    ``max_version`` (``what`` names the format in that message)."""
    try:
        header = json.loads(hpath.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{hpath}: not valid JSON ({e})") from None
    got = header.get("format") if isinstance(header, dict) else type(header).__name__
    if got in (other_kinds or {}):
        raise ValueError(f"{hpath}: field 'format': {got!r} {other_kinds[got]}")
    if got != format_name:
        raise ValueError(f"{hpath}: field 'format': expected {format_name!r}, got {got!r}")
    version = header.get("version")
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        raise ValueError(f"{hpath}: field 'version': expected a positive integer, got {version!r}")
    if version > max_version:
        raise ValueError(f"{hpath}: {what} version {version} is newer than this program reads "
                         f"(up to {max_version}); update the program to read it")
    return header
