"""Every session kept (a new folder each, history entries that find them), thresholds and
session length from the command line, and the patient's progress report over sessions."""
import json
import re
from pathlib import Path

import pytest

import main
from game.history import history_entry, locate_session, session_metrics
from game.settings import SettingsStore


def play(data_dir, *extra):
    argv = ["play", "--headless", "--profile", "proper", "--duration", "12", "--no-3d", "--screenshot-every", "100",
            "--patient", "P", "--data-dir", str(data_dir), "--quiet"] + list(extra)
    assert main.main(argv) == 0


@pytest.fixture(scope="module")
def patient(tmp_path_factory):
    """Two short sessions of patient P, the second with a narrower tolerance from the command line."""
    data_dir = tmp_path_factory.mktemp("data")
    play(data_dir)
    play(data_dir, "--tolerance-cm", "8", "--fraction-outside", "0.3")
    return data_dir


@pytest.mark.slow
def test_two_sessions_keep_two_folders_found_from_the_history(patient, capsys):
    store = SettingsStore(patient)
    folders = sorted((store.patient_dir("P") / "sessions").iterdir())
    assert len(folders) == 2 and all((f / "session.json").exists() for f in folders)
    assert all(re.fullmatch(r"\d{4}-\d\d-\d\d_\d{6}(-\d+)?-rectangle", f.name) for f in folders)
    history = store.history("P")
    assert [locate_session(h, patient) for h in history] == folders
    # the thresholds given on the command line were used, the stored profile kept its own
    second = json.loads((folders[1] / "session.json").read_text())
    assert second["settings"]["tolerance_m"] == pytest.approx(0.08)
    assert second["settings"]["fraction_outside"] == pytest.approx(0.3)
    assert history[1]["metrics"]["tolerance_m"] == pytest.approx(0.08)
    assert store.load("P").tolerance_m == pytest.approx(0.10)


def test_history_entry_survives_a_moved_data_folder(tmp_path):
    data = {"created": "2026-01-01T10:00:00+00:00", "level": {"name": "circle"}, "counts": {
        "cycles": 2, "proper": 1, "compensatory": 1}, "score": 90, "success_rate": 0.5,
        "difficulty": {"before": 5}, "duration_s": 10.0, "settings": {
            "tolerance_m": 0.1, "fraction_outside": 0.2, "time_outside_s": 1.0},
        "cycles": [{"verdict": "proper", "t_start": 0.0, "t_end": 4.0, "time_outside_s": 0.0,
                    "max_displacement_m": 0.04, "accuracy": 0.8, "smoothness": 0.9, "pace": 1.0},
                   {"verdict": "compensatory", "t_start": 4.0, "t_end": 10.0, "time_outside_s": 3.0,
                    "max_displacement_m": 0.16, "accuracy": 0.6, "smoothness": 0.7, "pace": 0.5},
                   {"verdict": "unjudged", "t_start": 10.0, "t_end": 14.0, "time_outside_s": 0.0,
                    "max_displacement_m": 0.5, "accuracy": None, "smoothness": None, "pace": None}]}
    old = tmp_path / "old"
    folder = old / "patients" / "x" / "sessions" / "s1"
    folder.mkdir(parents=True)
    (folder / "session.json").write_text("{}")
    entry = history_entry(data, folder, old)
    assert entry["folder_in_data"] == "patients/x/sessions/s1" and Path(entry["folder"]).is_absolute()
    old.rename(tmp_path / "new")
    assert locate_session(entry, tmp_path / "new") == tmp_path / "new" / "patients/x/sessions/s1"
    assert locate_session(entry, tmp_path / "elsewhere") is None
    m = entry["metrics"]  # unjudged cycles are left out of every metric
    assert m["proper_share"] == 0.5 and m["median_displacement_m"] == pytest.approx(0.10)
    assert m["time_outside_share"] == pytest.approx(0.3) and m["accuracy"] == pytest.approx(0.7)
    assert m["pace"] == pytest.approx(0.75) and session_metrics(data)["tolerance_m"] == 0.1


def test_out_holding_a_session_is_refused_unless_overwrite(tmp_path, capsys):
    out = tmp_path / "s"
    out.mkdir()
    (out / "session.json").write_text("{}")
    argv = ["play", "--headless", "--duration", "1", "--no-3d", "--out", str(out), "--quiet",
            "--data-dir", str(tmp_path / "d")]
    assert main.main(argv) == 2
    err = capsys.readouterr().err
    assert str(out) in err and "--overwrite" in err
    assert (out / "session.json").read_text() == "{}"


@pytest.mark.parametrize("option, value", [("--tolerance-cm", "50"), ("--fraction-outside", "1.5"),
                                           ("--time-outside-s", "-1")])
def test_thresholds_out_of_range_on_the_command_line_are_refused(tmp_path, capsys, option, value):
    argv = ["play", "--headless", "--out", str(tmp_path / "s"), option, value]
    assert main.main(argv) == 2
    err = capsys.readouterr().err
    assert option in err and "allowed range" in err
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("duration, expected", [(None, 90.0), (20.0, 20.0)])
def test_session_length_from_the_settings_unless_given(tmp_path, duration, expected):
    from dataclasses import replace

    from game.app import GameApp, PlayConfig

    store = SettingsStore(tmp_path / "d")
    store.save(replace(store.load("Q"), session_duration_s=90.0))
    app = GameApp(PlayConfig(headless=True, view3d=False, data_dir=str(tmp_path / "d"), patient="Q",
                             duration=duration, out=str(tmp_path / "s")))
    app.start_session()
    from game.runner import PlayFor
    from game.scenes.play import play_length

    assert app.runner.end == PlayFor(expected) and play_length(app.runner) == expected
    app.runner.close()


@pytest.mark.slow
def test_patient_report_has_a_page_per_session_and_a_progress_page(patient, capsys):
    assert main.main(["report", "--patient", "P", "--data-dir", str(patient), "--quiet"]) == 0
    out = capsys.readouterr().out
    folder = SettingsStore(patient).patient_dir("P") / "report"
    pdf = folder / "progress_report.pdf"
    assert str(pdf) in out
    from matplotlib.image import imread

    raw = pdf.read_bytes()
    assert raw.startswith(b"%PDF") and len(re.findall(rb"/Type\s*/Page(?!s)", raw)) == 3  # 2 sessions + progress
    png = imread(folder / "progress.png")
    assert png.shape[0] > png.shape[1] > 500


@pytest.mark.slow  # a whole session played through the game
def test_progress_figure_marks_both_sessions_dates_and_threshold_change(patient):
    from game.progress import date_label, patient_sessions, progress_figure

    records, missing = patient_sessions(SettingsStore(patient), "P")
    assert len(records) == 2 and missing == []
    fig = progress_figure(records, "P")
    ax = fig.axes[1]  # shoulder displacement with the tolerance in force
    assert [t.get_text() for t in ax.get_xticklabels()] == [date_label(r.created) for r in records]
    tol = [c for c in ax.collections if c.get_label() == "tolerance in force"][0]
    assert [seg[0][1] for seg in tol.get_segments()] == pytest.approx([10.0, 8.0])
    session = [ln for ln in ax.get_lines() if ln.get_label() == "session"][0]
    assert list(session.get_ydata()) == pytest.approx([100 * r.metrics["median_displacement_m"] for r in records])
    assert any(ln.get_linestyle() == ":" for ln in ax.get_lines())  # the threshold change is marked
    values = {t.get_text() for t in ax.texts}
    assert all(f"{100 * r.metrics['median_displacement_m']:.1f}" in values for r in records)


def test_report_needs_a_folder_or_a_patient(tmp_path, capsys):
    assert main.main(["report"]) == 2
    assert "--patient" in capsys.readouterr().err
    assert main.main(["report", "--patient", "Nobody", "--data-dir", str(tmp_path)]) == 2
    assert "no kept session" in capsys.readouterr().err


def test_results_screen_plots_the_trend_at_its_values(tmp_path):
    import pygame

    from game.app import GameApp, PlayConfig
    from game import hud
    from game.scenes import results as res

    app = GameApp(PlayConfig(headless=True, view3d=False, data_dir=str(tmp_path / "d"), patient="R"))
    entries = [{"created": "2026-03-02T09:30:00+00:00", "metrics": {"proper_share": 0.25, "accuracy": 0.8}},
               {"created": "2026-03-09T09:30:00+00:00", "metrics": {"proper_share": 0.75, "accuracy": 0.6}},
               {"created": "2026-03-16T09:30:00+00:00", "proper_share": 0.5}]  # an entry without metrics
    for e in entries:
        app.store.append_history("R", e)
    scene = res.ResultsScene(app)
    app.screen.fill((0, 0, 0))
    scene.draw(app.screen)  # no session played in this run: the history is shown all the same
    panel = pygame.Rect(690, 150, 560, 400)
    plot = res.trend_plot_rect(panel)
    xs = res.session_xs(plot, 3)
    for x, share in zip(xs, (25, 75, 50)):
        assert tuple(app.screen.get_at((x, res.value_y(plot, share)))[:3]) == tuple(hud.GREEN)
    for x, acc in zip(xs[:2], (80, 60)):
        assert tuple(app.screen.get_at((x + 5, res.value_y(plot, acc) + 5)))[:3] == tuple(hud.YELLOW)
    assert res.trend_value(entries[2], "accuracy") is None
    assert res.entry_time({"created": "junk"}) is None
    # words at the line ends: right of the newest session, in the series' colour
    right = app.screen.subsurface(pygame.Rect(xs[-1] + 14, plot.top, panel.right - 8 - xs[-1] - 14, plot.height))
    colours = {tuple(right.get_at((i, j))[:3]) for i in range(right.get_width()) for j in range(right.get_height())}
    assert tuple(hud.GREEN) in colours and tuple(hud.YELLOW) in colours
    pygame.display.quit()


def test_direct_labels_keep_their_order_and_never_overlap():
    from game.scenes.results import spread_labels

    assert spread_labels([100.0, 300.0], 24) == [100.0, 300.0]  # far apart: where the lines end
    a, b = spread_labels([210.0, 200.0], 24)
    assert a - b == pytest.approx(24) and (a + b) / 2 == pytest.approx(205.0)  # pushed apart both ways
    assert spread_labels([], 24) == []



def test_settings_scene_edits_session_length_in_minutes_and_sound(tmp_path):
    import pygame

    from game.app import GameApp, PlayConfig
    from game.scenes.settings_scene import FIELDS, SettingsScene

    app = GameApp(PlayConfig(headless=True, view3d=False, data_dir=str(tmp_path / "d"), patient="S"))
    scene = SettingsScene(app)
    keys = [f.key for f in FIELDS]
    scene.row = keys.index("session_duration_s")
    scene.set_text("15")
    assert scene.draft.session_duration_s == pytest.approx(900.0)
    scene.set_text("500")  # refused: the range in the field's unit, the value kept
    assert "1 to 60 min" in scene.msg and scene.draft.session_duration_s == pytest.approx(900.0)
    scene.row = keys.index("audio_muted")
    scene.step(+1)
    scene.row = keys.index("audio_volume")
    scene.step(-1)
    scene.save()
    stored = app.store.load("S")
    assert (stored.session_duration_s, stored.audio_muted, stored.audio_volume) == (900.0, True, pytest.approx(0.5))
    pygame.display.quit()
