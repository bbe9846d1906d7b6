"""The game's two languages: every text a patient or therapist reads goes through ``_``.

English is the source language: the messages in the code are English and need no
catalogue. German comes from the gettext catalogue ``game/locale/de/LC_MESSAGES/rehab.po``.
Only the ``.po`` source is kept in the repository; it is compiled in memory when the
language is chosen (``compile_mo``, the GNU ``.mo`` format that the standard library's
``gettext.GNUTranslations`` reads), so no build step and no generated file can go stale.

Texts defined at import time (setting labels, the tracker's flag messages) are marked
with ``N_`` and translated where they are shown (``_(label)``): the language can change
while the game runs (a patient with another language is chosen).

    set_language("de"); _("Pause")  # -> "Pause"
"""
from __future__ import annotations

import ast
import gettext
import io
import struct
from functools import lru_cache
from pathlib import Path

LANGUAGES = ("en", "de")
DOMAIN = "rehab"
LOCALE_DIR = Path(__file__).with_name("locale")

_translation: gettext.NullTranslations = gettext.NullTranslations()
_language = "en"


def _(message: str) -> str:
    """``message`` in the current language (unchanged when the catalogue lacks it; "" stays
    "", not the catalogue's header)."""
    return _translation.gettext(message) if message else message


def N_(message: str) -> str:
    """Mark ``message`` for the catalogue without translating it now (translate when shown)."""
    return message


def number(value: float, decimals: int | None = None) -> str:
    """``value`` with ``decimals`` decimals (None: as few as it needs, ``:g``) and the
    language's decimal sign (German: comma)."""
    s = f"{value:g}" if decimals is None else f"{value:.{decimals}f}"
    return s.replace(".", ",") if _language == "de" else s


def language() -> str:
    return _language


def set_language(lang: str) -> None:
    """Switch every later ``_`` to ``lang`` (one of LANGUAGES)."""
    global _translation, _language
    if lang not in LANGUAGES:
        raise ValueError(f"language: expected one of {', '.join(LANGUAGES)}, got {lang!r}")
    _translation = gettext.NullTranslations() if lang == "en" else translations(lang)
    _language = lang


def install(translation: gettext.NullTranslations, lang: str) -> None:
    """Use ``translation`` for ``lang`` (tests install a pseudo-language this way)."""
    global _translation, _language
    _translation, _language = translation, lang


def po_path(lang: str) -> Path:
    return LOCALE_DIR / lang / "LC_MESSAGES" / f"{DOMAIN}.po"


@lru_cache(maxsize=None)
def translations(lang: str) -> gettext.GNUTranslations:
    """The compiled catalogue of ``lang``."""
    path = po_path(lang)
    catalogue = parse_po(path.read_text(encoding="utf-8"), where=str(path))
    return gettext.GNUTranslations(io.BytesIO(compile_mo(catalogue)))


# -- texts of the tracking layer, translated where the game shows them ----------------------
STATUS_WORDS = {"converging": N_("converging"), "ok": N_("ok"), "degraded": N_("degraded"), "lost": N_("lost")}


def flag_message(flag: str) -> str:
    """The on-screen message of a tracker flag (``tracking.state.FLAG_MESSAGES``, which
    the catalogue covers), in the current language."""
    from tracking.state import FLAG_MESSAGES

    return _(FLAG_MESSAGES.get(flag, flag))


# flags whose detail (``TrackingState.flag_details``) the HUD shows beside the message: the
# stream guard's "different device" detail is data (stream key, the pinned and the seen
# identity fields: "robot: hostname: 'lab-pc' != 'laptop'"), readable in every language;
# "stream refused" shows which stream and why ("imu: time 9.100 s, +60.000 s from the local
# clock": the stream key first, then the guard's English diagnostic), since the therapist
# must know which sensor to check; the other details are English diagnostics, kept in
# session.json and tracking.csv
DETAILED_FLAGS = ("foreign_device", "stream_refused")
DETAIL_CHARS = 60  # the longest detail shown, so that the flags after it stay on the status bar


def shortened(text: str, n: int) -> str:
    """``text`` cut to n characters, ending in "..." when cut."""
    return text if len(text) <= n else text[:max(n - 3, 0)] + "..."


def flag_messages(state) -> list[str]:
    """A ``TrackingState``'s flags as the HUD shows them, in the current language: each
    flag's message, with its detail for ``DETAILED_FLAGS`` ("different device: robot:
    hostname: 'lab-pc' != 'laptop'"), the detail shortened to ``DETAIL_CHARS``."""
    details = dict(state.flag_details)
    return [flag_message(f) + (f": {shortened(details[f], DETAIL_CHARS)}" if f in DETAILED_FLAGS and f in details
                               else "") for f in state.flags]


def error_text(exc: BaseException) -> str:
    """An error as the screens show it: a refused file or field (``tracking.io.toml.TomlError``,
    the settings' ``SettingsError``) in the current language from its code and parameters;
    any other error as its own (English) text."""
    from tracking.io.toml import TomlError, render

    return render(exc.text, _, number) if isinstance(exc, TomlError) else str(exc)


def status_word(status: str) -> str:
    """A ``TrackingState.status`` in the current language."""
    return _(STATUS_WORDS.get(status, status))


# -- .po source -> .mo bytes (stdlib only) ------------------------------------------------
_ESCAPES = {"n": "\n", "t": "\t", '"': '"', "\\": "\\"}


def _unquote(s: str, where: str) -> str:
    """The value of one quoted .po string literal ``"..."`` with C escapes."""
    if len(s) < 2 or s[0] != '"' or s[-1] != '"':
        raise ValueError(f"{where}: expected a quoted string, got {s!r}")
    out, i, body = [], 0, s[1:-1]
    while i < len(body):
        c = body[i]
        if c == "\\":
            if i + 1 >= len(body) or body[i + 1] not in _ESCAPES:
                raise ValueError(f"{where}: unknown escape in {s!r}")
            out.append(_ESCAPES[body[i + 1]])
            i += 2
        else:
            out.append(c)
            i += 1
    return "".join(out)


def parse_po(text: str, where: str = "catalogue") -> dict[str, str]:
    """msgid -> msgstr of a .po file (the header entry under ""). Entries flagged
    ``#, fuzzy`` and empty translations are left out (gettext then shows the English).
    Supports the subset the project writes: comments, ``#,`` flags, ``msgid``/``msgstr``
    with continuation lines; no plural forms, no contexts."""
    entries: dict[str, str] = {}
    msgid = msgstr = None
    key, fuzzy, next_fuzzy = None, False, False

    def flush():
        if msgid is not None and msgstr is not None and msgstr and not fuzzy:
            if msgid in entries:
                raise ValueError(f"{where}: msgid {msgid!r} appears twice")
            entries[msgid] = msgstr

    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        at = f"{where}:{n}"
        if not line:
            continue
        if line.startswith("#"):
            if line.startswith("#,") and "fuzzy" in line:
                next_fuzzy = True
            continue
        if line.startswith("msgid "):
            flush()
            msgid, msgstr, key = _unquote(line[6:].strip(), at), None, "msgid"
            fuzzy, next_fuzzy = next_fuzzy, False
        elif line.startswith("msgstr "):
            if msgid is None:
                raise ValueError(f"{at}: msgstr without msgid")
            msgstr, key = _unquote(line[7:].strip(), at), "msgstr"
        elif line.startswith('"'):
            if key == "msgid":
                msgid += _unquote(line, at)
            elif key == "msgstr":
                msgstr += _unquote(line, at)
            else:
                raise ValueError(f"{at}: string outside an entry")
        else:
            raise ValueError(f"{at}: expected msgid, msgstr, a quoted string or a comment, got {line[:40]!r}")
    flush()
    return entries


def compile_mo(catalogue: dict[str, str]) -> bytes:
    """The GNU .mo file of a msgid -> msgstr mapping (little endian, revision 0, no hash
    table; the keys sorted, as GNU msgfmt writes them)."""
    keys = sorted(catalogue)
    ids = [k.encode("utf-8") for k in keys]
    strs = [catalogue[k].encode("utf-8") for k in keys]
    n = len(keys)
    header = 7 * 4
    start = header + 16 * n  # after both (length, offset) tables
    blob, id_table, str_table = bytearray(), [], []
    for table, items in ((id_table, ids), (str_table, strs)):
        for b in items:
            table.append((len(b), start + len(blob)))
            blob += b + b"\0"
    out = struct.pack("<7I", 0x950412DE, 0, n, header, header + 8 * n, 0, start)
    out += b"".join(struct.pack("<2I", *e) for e in id_table)
    out += b"".join(struct.pack("<2I", *e) for e in str_table)
    return out + bytes(blob)


# -- the marked messages of the code ---------------------------------------------------------
def marked_messages(paths: list[Path]) -> dict[str, str]:
    """msgid -> "file:line" of every ``_("...")`` / ``N_("...")`` call with a literal in
    the Python files ``paths`` (what the catalogue must cover)."""
    found: dict[str, str] = {}
    for path in paths:
        tree = ast.parse(Path(path).read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("_", "N_")
                    and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
                found.setdefault(node.args[0].value, f"{path}:{node.lineno}")
    return found
