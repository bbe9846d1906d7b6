"""The two languages: the .po compiler against GNU gettext, the German catalogue's coverage
of every marked text, and every text that reaches the screen or the report translated."""
import gettext
import io
import re
import shutil
import subprocess
import time
from pathlib import Path

import matplotlib
import numpy as np
import pygame
import pytest

from conftest import without_report
from game import i18n
from game.i18n import compile_mo, marked_messages, parse_po

ROOT = Path(__file__).resolve().parent.parent

PO = r'''# a comment
msgid ""
msgstr ""
"Content-Type: text/plain; charset=UTF-8\n"

msgid "Pause"
msgstr "Pause"

msgid "MOVE SHOULDER BACK"
msgstr "SCHULTER ZURÜCK"

msgid ""
"two\n"
"lines with \"quotes\" and a \\ backslash"
msgstr "zwei\nZeilen mit \"Anführung\" und \\"

#, fuzzy
msgid "unsure"
msgstr "unsicher"

msgid "untranslated"
msgstr ""
'''


def test_parse_po_reads_escapes_continuations_and_skips_fuzzy_and_empty():
    cat = parse_po(PO)
    assert cat["MOVE SHOULDER BACK"] == "SCHULTER ZURÜCK"
    assert cat['two\nlines with "quotes" and a \\ backslash'] == 'zwei\nZeilen mit "Anführung" und \\'
    assert "unsure" not in cat and "untranslated" not in cat
    assert cat[""].startswith("Content-Type: text/plain; charset=UTF-8")


def test_compiled_catalogue_is_read_by_the_standard_library():
    t = gettext.GNUTranslations(io.BytesIO(compile_mo(parse_po(PO))))
    assert t.gettext("MOVE SHOULDER BACK") == "SCHULTER ZURÜCK"
    assert t.gettext('two\nlines with "quotes" and a \\ backslash').startswith("zwei\nZeilen")
    assert t.gettext("unsure") == "unsure"  # fuzzy: the English stays
    assert t.gettext("not in the catalogue") == "not in the catalogue"
    assert t.info()["content-type"] == "text/plain; charset=UTF-8"


@pytest.mark.skipif(shutil.which("msgfmt") is None, reason="GNU msgfmt not installed")
def test_compiler_agrees_with_gnu_msgfmt_on_the_german_catalogue(tmp_path):
    """Ground truth from GNU gettext's own compiler: every entry looks up the same."""
    mo = tmp_path / "de.mo"
    subprocess.run(["msgfmt", "-o", str(mo), str(i18n.po_path("de"))], check=True, capture_output=True)
    gnu = gettext.GNUTranslations(mo.open("rb"))
    ours = i18n.translations("de")
    cat = parse_po(i18n.po_path("de").read_text(encoding="utf-8"))
    assert len(cat) > 150
    for msgid in cat:
        if msgid:
            assert ours.gettext(msgid) == gnu.gettext(msgid), msgid


@pytest.mark.parametrize("text, where", [('msgid "a"\nmsgstr "b\\q"\n', "x.po:2"),
                                         ('msgstr "b"\n', "x.po:1"),
                                         ('msgid "a"\nmsgstr "b"\nmsgid "a"\nmsgstr "c"\n', "twice"),
                                         ('msgid a\n', "x.po:1")])
def test_bad_po_names_file_and_line(text, where):
    with pytest.raises(ValueError, match=re.escape(where)):
        parse_po(text, where="x.po")


def required_messages() -> dict[str, str]:
    """Every text the game and the report may show: the marked ones, the tracker's flag
    messages, the judge's reason templates, the refused files' templates and kinds, the
    level titles."""
    import tomllib

    from tracking.io import toml
    from tracking.reasons import TEMPLATES
    from tracking.state import FLAG_MESSAGES

    need = marked_messages(sorted((ROOT / "game").rglob("*.py")))
    need.update({m: "tracking/state.py FLAG_MESSAGES" for m in FLAG_MESSAGES.values()})
    need.update({m: "tracking/reasons.py TEMPLATES" for m in TEMPLATES.values()})
    need.update({m: "tracking/io/toml.py TEMPLATES" for m in toml.TEMPLATES.values()})
    need.update({m: "tracking/io/toml.py FILE_KINDS" for m in toml.FILE_KINDS})
    for f in sorted((ROOT / "levels").glob("*.toml")):
        need[tomllib.loads(f.read_text())["title"]] = str(f)
    return need


def placeholders(s: str) -> set[str]:
    return set(re.findall(r"\{[^{}]*\}", s))


def test_german_catalogue_covers_every_marked_text_with_the_same_placeholders():
    cat = parse_po(i18n.po_path("de").read_text(encoding="utf-8"))
    need = required_messages()
    missing = {m: at for m, at in need.items() if m not in cat}
    assert not missing, f"not in the German catalogue: {missing}"
    bad = {m: cat[m] for m in need if placeholders(m) != placeholders(cat[m])}
    assert not bad, f"placeholders differ: {bad}"
    stale = [m for m in cat if m and m not in need]
    assert not stale, f"catalogue entries no code shows: {stale}"


def test_unknown_language_is_refused():
    with pytest.raises(ValueError, match="language: expected one of en, de"):
        i18n.set_language("fr")


def test_german_numbers_use_the_decimal_comma():
    i18n.set_language("de")
    try:
        assert i18n.number(12.345, 1) == "12,3"
        assert i18n._("MOVE SHOULDER BACK") == "SCHULTER ZURÜCK"
    finally:
        i18n.set_language("en")
    assert i18n.number(12.345, 1) == "12.3"


# -- nothing untranslated reaches the screen or the report --------------------------------
OPEN, CLOSE = "\u00ab", "\u00bb"


def pseudo_translation() -> gettext.GNUTranslations:
    """Every catalogue text wrapped in guillemets: a text shown without them did not pass
    through the catalogue."""
    cat = {m: f"{OPEN}{m}{CLOSE}" for m in required_messages()}
    cat[""] = "Content-Type: text/plain; charset=UTF-8\n"
    return gettext.GNUTranslations(io.BytesIO(compile_mo(cat)))


def untranslated(texts, data_words) -> set[str]:
    """The texts that carry a word (two letters or more) outside the guillemets, other than
    data (names, paths, identifiers)."""
    bad = set()
    for s in texts:
        rest, n = s, 1
        while n:  # innermost first: translated texts are formatted into translated texts
            rest, n = re.subn(f"{OPEN}[^{OPEN}{CLOSE}]*{CLOSE}", " ", rest)
        rest = re.sub(r"\S*/\S*", " ", rest)  # file paths
        words = set(re.findall(r"[^\W\d_]{2,}", rest)) - data_words
        if words:
            bad.add(s)
    return bad


@pytest.fixture()
def pseudo(monkeypatch):
    """The pseudo language installed as "de", and every text pygame renders collected."""
    from game import hud

    shown: list[str] = []
    real = hud._rendered
    monkeypatch.setattr(hud, "_rendered", lambda s, *a: shown.append(s) or real(s, *a))
    i18n.install(pseudo_translation(), "de")
    yield shown
    i18n.set_language("en")


def test_every_text_of_every_scene_passes_through_the_catalogue(pseudo, tmp_path):
    from game.app import GameApp, PlayConfig
    from game.loop import ManualClock
    from game.scenes.pause import PauseScene
    from game.scenes.results import ResultsScene
    from game.scenes.settings_scene import SettingsScene
    from game.scenes.start import StartScene

    app = GameApp(PlayConfig(profile="paper", duration=8.0, data_dir=str(tmp_path / "data"), patient="Anna",
                             out=str(tmp_path / "s"), view3d=True, lang="de", scripted=True), clock=ManualClock())
    app.loop.max_steps_per_frame = 1000
    try:
        for scene in (StartScene, SettingsScene):
            app.set_scene(scene(app))
            app.frame()
        app.scene.msg, app.scene.msg_error = app.scene.msg or "", False
        app.set_scene(StartScene(app))
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_KP_ENTER, unicode="", mod=0, scancode=0))
        app.frame()
        for _step in range(2000):  # opening the source behind the busy scene (a thread)
            if app.scene.name != "busy":
                break
            app.clock.advance(10)
            app.frame()
            time.sleep(0.005)
        assert app.scene.name == "calibration"  # keypad Enter starts like Enter
        t_end = time.monotonic() + 120
        while app.scene.name != "play" and time.monotonic() < t_end:
            app.clock.advance(1000 if app.scene.name == "calibration" else 10)
            app.frame()
            if app.scene.name == "busy":  # building the play scene: a thread
                time.sleep(0.005)
        assert app.scene.name == "play"
        for _step in range(30):
            app.clock.advance(250)
            app.frame()
            if app.runner is not None and app.runner.exercise.results:
                break
        app.set_scene(PauseScene(app, app.scene))
        app.frame()
        app.set_scene(app.scene.play)
        for _step in range(30):
            app.clock.advance(1000)
            app.frame()
            if app.scene.name == "results":
                break
        assert app.scene.name == "results"
        app.frame()
    finally:
        app.close()
        pygame.display.quit()
    bad = untranslated(pseudo, data_words={"Anna", "rectangle", "paper", "S1"})
    assert len(set(pseudo)) > 60
    assert not bad, f"shown without the catalogue: {sorted(bad)}"


def test_every_text_of_the_report_passes_through_the_catalogue(pseudo, tmp_path, monkeypatch):
    from game import report
    from game.app import PlayConfig
    from game.headless import run_headless

    with without_report():  # built below, its texts collected
        run_headless(PlayConfig(profile="demo", duration=45.0, out=str(tmp_path / "s"), view3d=False, lang="de"))
    texts = []
    real = report.save_figure

    def collect(fig, path, close=True):
        texts.extend(t.get_text() for t in fig.findobj(matplotlib.text.Text) if t.get_text())
        real(fig, path, close)

    monkeypatch.setattr(report, "save_figure", collect)
    report.build_report(tmp_path / "s")
    assert len(texts) > 40
    # the progress page over sessions (here the same session twice)
    from game.history import session_metrics
    from game.progress import SessionRecord, progress_figure
    from game.session import read_session

    data = read_session(tmp_path / "s")
    fig = progress_figure([SessionRecord(tmp_path / "s", data, session_metrics(data))] * 2, "guest")
    texts.extend(t.get_text() for t in fig.findobj(matplotlib.text.Text) if t.get_text())
    bad = untranslated(texts, data_words={"guest", "csv", "json"})
    assert not bad, f"report texts without the catalogue: {sorted(bad)}"


def test_the_judges_reasons_are_shown_through_the_catalogue(pseudo):
    """The judge (tracking) gives codes; the banner says them in the patient's language,
    session.json keeps the English text beside the codes."""
    from game.exercise import CycleResult, reason_text, unusable_cause
    from tracking import reasons
    from tracking.compensation import CompensationThresholds, judge_cycle

    t = np.arange(0.0, 10.0, 0.04)
    seen = np.where(t < 2.0, 0.02, np.nan)  # the shoulder estimate for 20 % of the cycle only
    idle = (t > 8.0)
    unjudged = judge_cycle(t, seen, CompensationThresholds(), idle=idle)
    leaning = judge_cycle(t, np.where(t < 6.0, 0.2, 0.02), CompensationThresholds())
    reaching = judge_cycle(t, np.where(t < 6.0, 0.2, 0.02), CompensationThresholds(), cyclic=False)
    assert [r.code for r in unjudged.reasons] == [reasons.UNUSABLE, reasons.IDLE_LEFT_OUT]
    assert unjudged.reason.startswith("shoulder estimate available for only 2")  # English, stable
    why = unusable_cause({"": 10, "imu_lost": 9, "marker_m0_unseen": 2})
    assert why.params["flags"] == ("imu_lost",)
    shown = []
    for v, extra in ((unjudged, [why]), (leaning, []), (reaching, [])):
        codes = [r.to_dict() for r in (*v.reasons, *extra)]
        shown.append(reason_text(codes))
        res = CycleResult(index=1, t_start=0.0, t_end=10.0, verdict=v.verdict, reason=v.reason, time_outside_s=0.0,
                          fraction_outside=v.fraction_outside, max_displacement_m=v.max_displacement, accuracy=0.5,
                          mean_path_distance_m=0.0, pace=1.0, normalized_jerk=0.0, smoothness=1.0, points=0,
                          reason_codes=codes)
        shown.extend(res.banner())
    assert len(shown) == 9 and all(shown)
    bad = untranslated(shown, data_words=set())
    assert not bad, f"reasons without the catalogue: {sorted(bad)}"
    # the English rendering is what session.json keeps
    assert reasons.render(leaning.reasons) == leaning.reason and "more than the allowed" in leaning.reason


# -- refused settings files in the screens' language (codes + parameters from tracking/io) --
BAD_SETTINGS = {  # settings.toml content -> the code of the refusal and of what was expected
    "tolerance_m = 0.5\n": ("field", "number_outside"),
    "tolerance_m = 'ten'\n": ("field", "number_limits"),
    "difficulty = 2.5\n": ("field", "integer_limits"),
    "arm_side = 'up'\n": ("field", "choice"),
    "audio_muted = 1\n": ("field", "flag"),
    "exercise_plan = []\n": ("field", "texts"),
    "tolernce_m = 0.1\n": ("unknown_field", None),
    "name = 'Bob'\n": ("not_the_one_asked", None),
    "tolerance_m = \n": ("not_toml", None),
}


@pytest.mark.parametrize("content", list(BAD_SETTINGS))
def test_a_refused_settings_file_carries_its_code_and_reads_translated(content, pseudo, tmp_path):
    """tracking/io refuses with a code and parameters; the game renders them through the
    catalogue: no word of the message but the file, the field and the value is English."""
    from game.settings import SettingsError, load_file, load_or_keep, PatientSettings

    path = tmp_path / "settings.toml"
    path.write_text(content, encoding="utf-8")
    with pytest.raises(SettingsError) as err:
        load_file(path, patient="Anna")
    code, expected = BAD_SETTINGS[content]
    assert err.value.text.code == code
    if expected:
        assert err.value.text.params["expected"].code == expected
        assert err.value.text.params["name"] == content.split(" ")[0]
    keep = PatientSettings(name="Anna")
    settings, message = load_or_keep(path, keep, "Anna")
    assert settings is keep and message.startswith(OPEN) and str(path) in message
    detail = {"tolerance_m", "tolernce_m", "difficulty", "arm_side", "audio_muted", "exercise_plan", "name",
              "up", "right", "left", "ten", "Bob", "Anna", "true", "false"}
    if code == "not_toml":  # the TOML parser's own words, kept in English as data
        detail |= set(re.findall(r"[^\W\d_]{2,}", str(err.value.text.params["detail"])))
    known = set(re.findall(r"[^\W\d_]{2,}", str(err.value.text.params.get("known", ""))))
    assert not untranslated([message], data_words=detail | known), message


def test_a_refused_settings_value_reads_in_german_with_the_decimal_comma(tmp_path):
    from game.settings import PatientSettings, load_or_keep

    path = tmp_path / "settings.toml"
    path.write_text("tolerance_m = 0.5\n", encoding="utf-8")
    i18n.set_language("de")
    try:
        _settings, message = load_or_keep(path, PatientSettings(), None)
        _settings, missing = load_or_keep(tmp_path / "gone.toml", PatientSettings(), None)
    finally:
        i18n.set_language("en")
    assert message == (f"{path}: Feld 'tolerance_m': erwartet eine Zahl in [0,02; 0,3] (der erlaubte Bereich), "
                       "angegeben 0.5")
    assert missing == f"{tmp_path / 'gone.toml'}: Einstellungs-Datei nicht gefunden"
    _settings, english = load_or_keep(path, PatientSettings(), None)
    assert english == f"{path}: field 'tolerance_m': expected a number in [0.02, 0.3] (the allowed range), got 0.5"
