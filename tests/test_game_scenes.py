"""The interactive scenes driven by posted pygame events (keyboard and mouse) with a
manual clock: start, settings edit and save, calibration, play, pause, results."""
import numpy as np
import pygame
import pytest

from game.app import GameApp, PlayConfig
from game.runner import LevelEnd
from game.loop import ManualClock
from game.player_input import PygameInput
from game.settings import load_file


class PointerAt(PygameInput):
    """The pygame window's input with the pointer set by the test (the dummy video driver
    has no pointer); the lean key is the real modifier state (``pygame.key.set_mods``)."""

    def __init__(self):
        self.at: tuple[int, int] | None = None

    def pointer(self):
        return self.at


def press_shift(app, down: bool):
    """What a real Shift press or release does: the key event and the modifier state."""
    pygame.key.set_mods(pygame.KMOD_LSHIFT if down else 0)
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN if down else pygame.KEYUP, key=pygame.K_LSHIFT,
                                         unicode="", mod=pygame.key.get_mods(), scancode=0))
    app.frame()


def post_key(app, key, unicode="", mod=0):
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=key, unicode=unicode, mod=mod, scancode=0))
    app.frame()


def type_text(app, s):
    for ch in s:
        post_key(app, pygame.key.key_code(ch) if ch.isalnum() else 0, unicode=ch)


def click(app, pos):
    pygame.event.post(pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=1, pos=pos))
    app.frame()


def wait_while_busy(app, limit_s=60.0) -> int:
    """Frames (10 ms of game time each) while the busy scene's work runs (giving up after
    ``limit_s`` of wall time); returns their count."""
    import time

    frames, t_end = 0, time.monotonic() + limit_s
    while app.scene.name == "busy" and time.monotonic() < t_end:
        app.clock.advance(10)
        app.frame()
        frames += 1
        time.sleep(0.005)
    return frames


def run_for(app, ms, step_ms=1000):
    for _ in range(ms // step_ms):
        app.clock.advance(step_ms)
        app.frame()


def trace_with_mouse(app, seconds, cycle_s=4.6, step_ms=100):
    """Move the mouse along the path in the play scene (the live virtual patient's hand follows)."""
    scene = app.scene
    path = app.runner.exercise.path
    for _ in range(int(seconds * 1000) // step_ms):
        if app.scene is not scene:
            return
        phase = app.runner.t_game / cycle_s
        px = scene.proj(path.point_at(phase)[:2])
        app.input.at = (int(px[0]), int(px[1]))
        app.clock.advance(step_ms)
        app.frame()


def start_play(app):
    """Start in the start scene, then calibrate until play begins."""
    post_key(app, pygame.K_RETURN)
    for _ in range(90):
        if app.scene.name == "play":
            break
        wait_while_busy(app)
        run_for(app, 1000)
    assert app.scene.name == "play"


def make_app(tmp_path, scripted: bool):
    clock = ManualClock()
    a = GameApp(PlayConfig(profile="proper", duration=15.0, data_dir=str(tmp_path / "data"),
                           out=str(tmp_path / "session"), view3d=False, scripted=scripted), clock=clock,
                  player_input=PointerAt())
    a.loop.max_steps_per_frame = 1000
    from game.scenes.start import StartScene

    a.set_scene(StartScene(a))
    a.frame()
    return a


@pytest.fixture()
def app(tmp_path):
    """The game with the scripted virtual patient (profile proper) as source."""
    a = make_app(tmp_path, scripted=True)
    yield a
    a.close()
    pygame.display.quit()


@pytest.fixture()
def live_app(tmp_path):
    """The game with the live virtual patient (mouse and Shift key)."""
    a = make_app(tmp_path, scripted=False)
    yield a
    pygame.key.set_mods(0)
    a.close()
    pygame.display.quit()


@pytest.mark.slow
def test_start_settings_calibration_play_pause_results(app, tmp_path):
    # start: a new patient
    post_key(app, pygame.K_n)
    type_text(app, "Tester")
    post_key(app, pygame.K_RETURN)
    assert app.settings.name == "Tester"
    path = app.store.settings_path("Tester")
    assert path.exists()

    # settings: change the allowed fraction with the arrow keys, refuse a bad tolerance, save
    post_key(app, pygame.K_s)
    assert app.scene.name == "settings"
    post_key(app, pygame.K_DOWN)  # row 1: fraction outside
    post_key(app, pygame.K_RIGHT)
    assert app.scene.draft.fraction_outside == pytest.approx(0.25)
    post_key(app, pygame.K_UP)  # row 0: tolerance
    post_key(app, pygame.K_RETURN)
    type_text(app, "40")
    post_key(app, pygame.K_RETURN)
    assert app.scene.msg_error and "Shoulder tolerance radius" in app.scene.msg and "2 to 30 cm" in app.scene.msg
    assert app.scene.draft.tolerance_m == 0.10  # the previous valid value stays
    post_key(app, pygame.K_RETURN)
    type_text(app, "8")
    post_key(app, pygame.K_RETURN)
    assert app.scene.draft.tolerance_m == pytest.approx(0.08)
    post_key(app, pygame.K_s, mod=pygame.KMOD_CTRL)
    assert not app.scene.msg_error
    assert load_file(path).tolerance_m == pytest.approx(0.08) and load_file(path).fraction_outside == pytest.approx(0.25)

    # a bad file on disk: reloading names file and field, the game keeps the previous settings
    text = path.read_text().replace("tolerance_m = 0.08", "tolerance_m = 2.0")
    path.write_text(text)
    post_key(app, pygame.K_l)
    assert app.scene.msg_error and str(path) in app.scene.msg and "tolerance_m" in app.scene.msg
    assert app.settings.tolerance_m == pytest.approx(0.08)
    post_key(app, pygame.K_ESCAPE)
    assert app.scene.name == "start"

    # start -> calibration (hold still, then keep moving) -> play
    post_key(app, pygame.K_RETURN)
    assert app.scene.name == "busy"  # opening the source: behind a progress display
    wait_while_busy(app)
    assert app.scene.name == "calibration"
    run_for(app, 2000)
    assert app.runner.calibration.step == "hold"
    run_for(app, 3000)
    assert app.runner.calibration.step == "move"
    for _ in range(90):
        if app.scene.name == "play":
            break
        wait_while_busy(app)
        run_for(app, 1000)
    assert app.scene.name == "play" and app.runner.exercise is not None

    # pause: the session's time stands still
    trace_with_mouse(app, 3.0)
    t_before = app.runner.t_game
    post_key(app, pygame.K_p)
    assert app.scene.name == "pause"
    run_for(app, 5000)
    assert app.runner.t_game == t_before
    post_key(app, pygame.K_SPACE)
    assert app.scene.name == "play"

    # play to the end (15 s) -> results with the history
    trace_with_mouse(app, 20.0)
    assert app.scene.name == "results"
    data = app.last_session
    assert data["counts"]["cycles"] >= 1 and data["settings"]["tolerance_m"] == pytest.approx(0.08)
    assert (tmp_path / "session" / "session.json").exists()
    assert (tmp_path / "session" / "report" / "summary.png").exists()
    assert len(app.store.history("Tester")) == 1
    post_key(app, pygame.K_RETURN)
    assert app.scene.name == "start"


@pytest.mark.slow
def test_live_virtual_patient_follows_mouse_and_leans_with_shift(live_app):
    app = live_app
    start_play(app)
    app.runner.end = LevelEnd()  # play on to the level's end
    trace_with_mouse(app, 10.0)  # lead-in and a proper cycle
    n_before = len(app.runner.exercise.results)
    assert n_before >= 1 and all(r.verdict == "proper" for r in app.runner.exercise.results)
    press_shift(app, True)
    warned = []
    for _ in range(21):  # the lean's displacement depends on where the hand is on the path: watch it all
        trace_with_mouse(app, 0.5)
        warned.append(app.runner.exercise.feedback.warning)
    assert any(warned)  # leaning: the shoulder left the tolerance for long
    press_shift(app, False)
    verdicts = [r.verdict for r in app.runner.exercise.results[n_before:]]
    assert "compensatory" in verdicts
    trace_with_mouse(app, 6.0)
    assert not app.runner.exercise.feedback.warning
    # the mouse-driven patient's truth: each cycle labelled by the rule on the true shoulder
    results = app.runner.exercise.results
    assert all(r.truth_label in ("proper", "compensatory") for r in results)
    assert [r.truth_label for r in results[:n_before]] == ["proper"] * n_before
    assert "compensatory" in [r.truth_label for r in results[n_before:]]
    leaning = [r for r in results if r.truth_label == "compensatory"]
    assert all(r.truth_fraction_outside > app.runner.settings.fraction_outside for r in leaning)
    assert [r.verdict for r in results if r.verdict != "unjudged"] == [r.truth_label for r in results
                                                                       if r.verdict != "unjudged"]
    app.runner.log.flush()
    from game.session import read_tracking_csv

    cols = read_tracking_csv(app.runner.out_dir / "tracking.csv")
    truth_d = cols["truth_displacement"][cols["cycle"] > 0]
    assert len(truth_d) > 100 and np.isfinite(truth_d).all()  # true-shoulder columns filled
    assert truth_d.max() > app.runner.settings.tolerance_m > np.median(truth_d[:200])


@pytest.mark.slow  # a whole session played through the game
def test_shift_released_during_pause_ends_the_lean(live_app):
    """The lean is the Shift key's state now: a release the pause scene received (the play
    scene never saw the key-up) leaves the patient upright after resuming."""
    app = live_app
    start_play(app)
    leans = []
    push = app.live_patient.push_input
    app.live_patient.push_input = lambda t, target, lean: (leans.append(lean), push(t, target, lean))
    trace_with_mouse(app, 1.0)
    assert leans and not any(leans)
    press_shift(app, True)
    trace_with_mouse(app, 1.0)
    assert leans[-1]
    post_key(app, pygame.K_p)
    assert app.scene.name == "pause"
    press_shift(app, False)  # released while paused: the key-up goes to the pause scene
    run_for(app, 2000)
    post_key(app, pygame.K_p)
    assert app.scene.name == "play"
    n = len(leans)
    trace_with_mouse(app, 2.0)
    assert len(leans) > n and not any(leans[n:])
    # and a Shift pressed during the pause leans from the first step after it
    post_key(app, pygame.K_p)
    press_shift(app, True)
    post_key(app, pygame.K_p)
    n = len(leans)
    trace_with_mouse(app, 1.0)
    assert len(leans) > n and all(leans[n:])


def test_mouse_opens_settings_and_steps_values(app):
    from game.scenes.settings_scene import FIELDS

    settings_button = next(b for b in app.scene.buttons if b.label == "Settings")
    click(app, settings_button.rect.center)
    assert app.scene.name == "settings"
    plus = [b for b in app.scene.buttons if b.label == "+"]
    click(app, plus[FIELDS.index(next(f for f in FIELDS if f.key == "difficulty"))].rect.center)
    assert app.scene.draft.difficulty == app.settings.difficulty + 1
    for _ in range(12):  # past the top of the range: refused with the range named
        click(app, plus[9].rect.center)
    assert app.scene.draft.difficulty == 10 and "1 to 10" in app.scene.msg
    back = next(b for b in app.scene.buttons if b.label == "Back")
    click(app, back.rect.center)
    assert app.scene.name == "start" and app.settings.difficulty == 5  # not saved: unchanged


def test_bad_level_keeps_the_previous_exercise(app, tmp_path, monkeypatch):
    import tracking.level as level_mod

    bad = tmp_path / "levels"
    bad.mkdir()
    for name in level_mod.list_levels():
        (bad / f"{name}.toml").write_text((level_mod.LEVELS_DIR / f"{name}.toml").read_text())
    (bad / "circle.toml").write_text((level_mod.LEVELS_DIR / "circle.toml").read_text()
                                     .replace("cycle_time = ", "cycle_time = -1 #"))
    monkeypatch.setattr(level_mod, "LEVELS_DIR", bad)
    from game.scenes.start import StartScene

    app.set_scene(StartScene(app))
    assert app.exercise_name == "rectangle"
    post_key(app, pygame.K_LEFT)  # alphabetical order: circle, figure8, reaching, rectangle
    post_key(app, pygame.K_LEFT)
    post_key(app, pygame.K_LEFT)  # -> circle: refused
    assert app.scene.msg_error and "circle.toml" in app.scene.msg and "cycle_time" in app.scene.msg
    assert app.exercise_name == "figure8"


def test_patient_choice_follows_the_exercise_plan(app):
    from game.settings import PatientSettings

    app.store.save(PatientSettings(name="Ada", exercise_plan=("figure8", "circle")))
    from game.scenes.start import StartScene

    app.set_scene(StartScene(app))
    for _ in range(3):
        if app.settings.name == "Ada":
            break
        post_key(app, pygame.K_DOWN)
    assert app.settings.name == "Ada" and app.exercise_name == "figure8"
    app.follow_plan(after="figure8")
    assert app.exercise_name == "circle"
    app.follow_plan(after="circle")
    assert app.exercise_name == "figure8"


def test_interactive_entry_point_quits_on_window_close(tmp_path):
    from game.interactive import run_interactive

    pygame.display.init()
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    cfg = PlayConfig(data_dir=str(tmp_path / "d"), view3d=False)
    # run_interactive opens the window, handles the queued QUIT in its first frame, returns
    assert run_interactive(cfg) == 0


def test_window_closed_while_busy_ends_there(app):
    """The window closed while a busy scene's work is done but its next scene not yet shown:
    the frame stops at the close (before, the busy scene went on to build the play scene on
    the session just kept and closed: AttributeError on its runner)."""
    from game.scenes.busy import BusyScene

    made = []
    busy = BusyScene(app, lambda: None, lambda: made.append(1) or pytest.fail("next scene built after close"), "busy")
    busy._thread.join()
    app.set_scene(busy)
    assert app.frame() == 0  # the loop's timing starts
    app.clock.advance(50)  # steps are due in the next frame
    pygame.event.post(pygame.event.Event(pygame.QUIT))
    assert app.frame() == 0
    assert not app.running and not made and app.scene is busy


def test_starting_a_session_never_freezes_the_window(app, monkeypatch):
    """Opening the source and building the session take seconds: while that work is held
    in progress, every frame returns, takes the window's events and draws the progress
    display anew (counted, not timed); the session's clock starts only when calibration
    does."""
    import threading

    from game.scenes.busy import BusyScene

    gate, real_start = threading.Event(), app.start_session

    def held_start():  # the work stays in progress until the test has run its frames
        assert gate.wait(60.0), "the test never released the session's start"
        real_start()

    monkeypatch.setattr(app, "start_session", held_start)
    drawn = []
    real_draw = BusyScene.draw
    monkeypatch.setattr(BusyScene, "draw", lambda self, surface: drawn.append(self.elapsed_ms) or real_draw(self, surface))
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_KP_ENTER, unicode="", mod=0, scancode=0))
    app.frame()  # keypad Enter works like Enter
    assert app.scene.name == "busy"
    busy, screens = app.scene, []
    for i in range(8):
        pygame.event.post(pygame.event.Event(pygame.MOUSEMOTION, pos=(100 + i, 100), rel=(1, 0), buttons=(0, 0, 0)))
        app.clock.advance(200)
        app.frame()
        assert app.scene is busy and not busy.done  # the work is still running
        assert not pygame.event.peek(pygame.MOUSEMOTION)  # the frame took the window's events
        screens.append(pygame.image.tobytes(app.screen, "RGB"))
    assert len(drawn) >= 9 and drawn[-8:] == sorted(drawn[-8:]) and len(set(drawn[-8:])) == 8
    assert len(set(screens)) >= 4  # the progress display moves: the bar sweeps, the seconds count
    gate.set()
    wait_while_busy(app)
    assert app.scene.name == "calibration"
    assert app.runner_time() <= 0.02  # the session's time did not run while busy (a step or two since)


def test_results_on_a_fresh_launch_show_the_patients_latest_session(tmp_path, monkeypatch):
    """R right after starting the game: the patient's last kept session, not "no session"."""
    from game import hud
    from game.headless import run_headless
    from game.scenes.start import StartScene

    first, folder = run_headless(PlayConfig(profile="proper", duration=6.0, data_dir=str(tmp_path / "d"),
                                            patient="Ria", view3d=False, quiet=True))
    shown = []
    real = hud._rendered
    monkeypatch.setattr(hud, "_rendered", lambda s, *a: shown.append(s) or real(s, *a))
    app = GameApp(PlayConfig(data_dir=str(tmp_path / "d"), patient="Ria", view3d=False), clock=ManualClock())
    try:
        app.set_scene(StartScene(app))
        app.frame()
        post_key(app, pygame.K_r)
        assert app.scene.name == "results"
        assert app.scene.data["created"] == first["created"] and app.scene.data_dir == folder
        assert any(s.startswith(f"Suitcase rectangle: {first['counts']['cycles']} cycles in") for s in shown)
        assert "no session played yet" not in shown
    finally:
        app.close()
        pygame.display.quit()


def test_ctrl_c_in_interactive_play_ends_without_a_traceback(tmp_path, monkeypatch, capsys):
    """The invisible window's notice says "stop it with Ctrl+C": the game ends with one line
    and exit status 130 (was: a KeyboardInterrupt traceback); a running session is kept as
    cut short by ``GameApp.abandon``, as when the display is lost."""
    from game import interactive
    from game.app import GameApp

    frames = {"n": 0}
    real = GameApp.frame

    def frame(self):
        frames["n"] += 1
        if frames["n"] == 2:
            raise KeyboardInterrupt
        return real(self)

    monkeypatch.setattr(GameApp, "frame", frame)
    pygame.display.init()
    cfg = PlayConfig(data_dir=str(tmp_path / "d"), view3d=False)
    assert interactive.run_interactive(cfg) == interactive.EXIT_INTERRUPTED
    assert capsys.readouterr().err.strip().endswith("play: interrupted (Ctrl+C)")
