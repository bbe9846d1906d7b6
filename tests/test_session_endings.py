"""The session record survives every ending (issue 11, case 8): a calibration that does
not complete, a tracker error, a full disk; a bad --out is refused before the session
starts. Each ends with session.json ``complete: false`` and a ``reason`` wherever it can
still be written, whatever was judged kept, a one-line error and a non-zero exit."""
import errno
import json

import numpy as np
import pygame
import pytest

import main
from game import session as sess
from game.app import GameApp, PlayConfig
from game.endings import EXIT_SESSION_FAULT, fault_line, session_exit_status
from game.loop import ManualClock
from game.runner import SessionRunner
from game.settings import PatientSettings
from test_game_fakes import scripted
from test_stream_guard_cases import _LiveWithReconnects


def saved(folder):
    return json.loads((folder / "session.json").read_text())


@pytest.fixture()
def app(tmp_path):
    """A headless game whose session is the scripted fake (source + tracker, no simulator)."""
    a = GameApp(PlayConfig(headless=True, out=str(tmp_path / "s"), data_dir=str(tmp_path / "d"), view3d=False),
                clock=ManualClock())
    yield a
    a.close()
    pygame.display.quit()


def start_fake(app, tmp_path, tracker_wrapper=None):
    source, tracker, level, _ = scripted(displacements=(0.03, 0.15, 0.03, 0.03))
    if tracker_wrapper is not None:
        tracker = tracker_wrapper(tracker)
    app.runner = SessionRunner(source, PatientSettings(), level, out_dir=tmp_path / "s", tracker=tracker, hold_s=0.5)
    app.last_session_dir = tmp_path / "s"
    return app.runner


def play_until(runner, cycles: int, t_max: float = 60.0) -> float:
    t = 0.0
    while t < t_max and (runner.exercise is None or len(runner.exercise.results) < cycles):
        t += 0.05
        runner.advance_to(t)
    return t


def no_space(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_full_disk_for_tracking_csv_keeps_the_verdicts_in_session_json(app, tmp_path, monkeypatch):
    runner = start_fake(app, tmp_path)
    t = play_until(runner, 2)
    verdicts = [r.verdict for r in runner.exercise.results]
    assert verdicts == ["proper", "compensatory"]
    monkeypatch.setattr(sess.TrackingLog, "flush", no_space)  # the disk is full from now on for the CSV
    with pytest.raises(OSError) as err:
        for k in range(200):
            runner.advance_to(t + 0.05 * k)
    app.fail(err.value)
    data = saved(tmp_path / "s")
    assert data["complete"] is False and data["reason"].startswith("disk full: [Errno 28] No space left")
    assert [c["verdict"] for c in data["cycles"]][:2] == verdicts
    assert app.last_session["not_written"] == ["tracking.csv: [Errno 28] No space left on device"]
    assert session_exit_status(app.last_session) == EXIT_SESSION_FAULT
    line = fault_line(app.last_session, tmp_path / "s")
    assert "\n" not in line and "disk full" in line and "NOT written: tracking.csv" in line


def test_full_disk_for_every_file_still_says_the_verdicts(app, tmp_path, monkeypatch):
    runner = start_fake(app, tmp_path)
    t = play_until(runner, 2)
    monkeypatch.setattr(sess.TrackingLog, "flush", no_space)
    monkeypatch.setattr(sess.atomic, "write_json_atomic", no_space)  # session.json cannot be written either
    with pytest.raises(OSError) as err:
        for k in range(200):
            runner.advance_to(t + 0.05 * k)
    app.fail(err.value)
    data = app.last_session
    assert data["complete"] is False and data["reason"].startswith("disk full")
    assert [c["verdict"] for c in data["cycles"]][:2] == ["proper", "compensatory"]
    assert [e.split(":")[0] for e in data["not_written"]] == ["tracking.csv", "session.json"]
    line = fault_line(data, tmp_path / "s")
    assert "judged 2 cycles (1 proper, 1 compensatory" in line or "judged 3 cycles" in line
    on_disk = saved(tmp_path / "s")  # what was last written: the record after cycle 2, cut short
    assert on_disk["complete"] is False and len(on_disk["cycles"]) == 2


class FailingTracker:
    """The scripted tracker, raising as an estimator does on absurd input after ``after_s``."""

    def __init__(self, tracker, after_s):
        self.tracker, self.after_s = tracker, after_s
        self.guard = tracker.guard  # Tracker.guard: the wrapped tracker's

    def push(self, s):
        if s.t >= self.after_s:
            raise ValueError("array must not contain infs or NaNs")
        return self.tracker.push(s)

    @property
    def state(self):
        return self.tracker.state


@pytest.mark.slow  # a whole session played through the game
def test_tracker_error_keeps_the_session_with_the_reason_and_the_traceback(app, tmp_path):
    runner = start_fake(app, tmp_path, lambda tr: FailingTracker(tr, after_s=12.0))
    with pytest.raises(ValueError) as err:
        play_until(runner, 99)
    app.fail(err.value)
    data = saved(tmp_path / "s")
    assert data["complete"] is False
    assert data["reason"] == "error during play: ValueError: array must not contain infs or NaNs"
    assert len(data["cycles"]) >= 1  # what was judged before the error
    assert "ValueError" in (tmp_path / "s" / "error.log").read_text()
    assert (tmp_path / "s" / "report" / "summary.png").exists()
    assert session_exit_status(app.last_session) == EXIT_SESSION_FAULT


@pytest.mark.parametrize("make_out, expected", [
    (lambda p: (p / "f").write_text("x") and p / "f", r"--out .*f: is a file; expected a folder"),
    (lambda p: (p / "f").write_text("x") and p / "f" / "sub", r"--out .*sub: a part of the path is a file"),
    (lambda p: "/proc/rehab-no-such-place/s", r"--out /proc/rehab-no-such-place/s: cannot write there"),
])
def test_bad_out_is_one_line_error_before_the_session(tmp_path, capsys, make_out, expected):
    out = make_out(tmp_path)
    rc = main.main(["play", "--headless", "--source", "replay", str(tmp_path / "no-recording"), "--out", str(out),
                    "--quiet", "--data-dir", str(tmp_path / "d")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    import re
    assert re.search(expected, err), err


@pytest.mark.slow
def test_calibration_not_completed_keeps_the_session_and_its_no_cycles_report(tmp_path, capsys):
    """A recording that ends before tracking converged: before, a ValueError raised before
    finish_session (no session.json, no report)."""
    from tracking.sources.recorder import record
    from tracking.sources.synthetic import SyntheticSource

    record(SyntheticSource(4.0), tmp_path / "rec")
    rc = main.main(["play", "--headless", "--source", "replay", str(tmp_path / "rec"), "--out", str(tmp_path / "s"),
                    "--quiet", "--data-dir", str(tmp_path / "d"), "--patient", "Ana"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == EXIT_SESSION_FAULT
    assert err[-1].startswith("error: session cut short: calibration not completed: the source ended after 4 s")
    data = saved(tmp_path / "s")
    assert data["complete"] is False and data["reason"].startswith("calibration not completed")
    assert data["patient"] == "Ana" and data["cycles"] == []
    assert sess.no_cycles_reason(data).startswith("No cycles: calibration not completed")
    assert (tmp_path / "s" / "report" / "summary.png").stat().st_size > 0
    from game.settings import SettingsStore

    (entry,) = SettingsStore(tmp_path / "d").history("Ana")
    assert entry["complete"] is False and entry["reason"] == data["reason"]


def fake_start(tracker_wrapper=None):
    """A GameApp.start_session that starts the scripted fake session (no simulator)."""
    def start_session(self):
        from game.audio import AudioFeedback

        source, tracker, level, _ = scripted(displacements=(0.03, 0.15, 0.03, 0.03))
        if tracker_wrapper is not None:
            tracker = tracker_wrapper(tracker)
        out = self.session_dir()
        self.runner = SessionRunner(source, self.session_settings(), level, out_dir=out, tracker=tracker, hold_s=0.5)
        self.runner_t0_ms = self.loop.game_ms
        self.audio = AudioFeedback(self.audio_player(), log=self.runner.audio_cues)
        self.last_session_dir = out
    return start_session


@pytest.mark.parametrize("wrapper, reason", [
    (lambda tr: FailingTracker(tr, after_s=12.0), "error during play: ValueError: array must not contain infs"),
    (lambda tr: FailingTracker(tr, after_s=1.0), "error during calibration: ValueError"),
])
@pytest.mark.slow  # headless play sessions through main
def test_headless_play_ended_by_an_error_exits_non_zero_with_one_line(tmp_path, capsys, monkeypatch, wrapper,
                                                                      reason):
    """Through the command line, the scenes and run_headless: before, a traceback and no
    session.json with the reason."""
    monkeypatch.setattr(GameApp, "start_session", fake_start(wrapper))
    rc = main.main(["play", "--headless", "--out", str(tmp_path / "s"), "--quiet", "--no-3d",
                    "--data-dir", str(tmp_path / "d"), "--patient", "Ana"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == EXIT_SESSION_FAULT and len(err) == 1
    assert err[0].startswith(f"error: session cut short: {reason}") and str(tmp_path / "s") in err[0]
    data = saved(tmp_path / "s")
    assert data["complete"] is False and data["reason"].startswith(reason)
    assert (tmp_path / "s" / "report" / "summary.png").exists()
    from game.settings import SettingsStore

    (entry,) = SettingsStore(tmp_path / "d").history("Ana")
    assert entry["complete"] is False and entry["reason"] == data["reason"]


def test_headless_play_on_a_full_disk_keeps_and_counts_the_verdicts(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(GameApp, "start_session", fake_start())
    flushes = []
    plain = sess.TrackingLog.flush

    def flush(self):  # the disk fills up after the first 12 s of states
        flushes.append(1)
        if len(flushes) > 12:
            no_space()
        plain(self)

    monkeypatch.setattr(sess.TrackingLog, "flush", flush)
    rc = main.main(["play", "--headless", "--out", str(tmp_path / "s"), "--quiet", "--no-3d",
                    "--data-dir", str(tmp_path / "d")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == EXIT_SESSION_FAULT and len(err) == 1 and "disk full" in err[0]
    data = saved(tmp_path / "s")
    assert data["complete"] is False and data["reason"].startswith("disk full")
    assert [c["verdict"] for c in data["cycles"]] == ["proper"]  # judged before the disk filled: kept


class _LiveEndingForAFault(_LiveWithReconnects):
    """A live source over samples that ends for a fault (``end_reason``) when they run out,
    as LslSource does after the maximum outage."""

    FAULT = "device lost: no samples for 120 s (the maximum outage) from robot ('rehab-robot', source id 'r-1')"

    @property
    def end_reason(self):
        return self.FAULT if self.ended else None


def test_a_device_fault_during_calibration_says_the_device_reason_in_session_json_and_on_the_start_screen(tmp_path):
    """Before: 'calibration not completed: the source ended after 5 s ...', the device's
    reason nowhere."""
    from game.scenes.calibration_scene import CalibrationScene
    from game.scenes.start import StartScene

    app = GameApp(PlayConfig(out=str(tmp_path / "s"), data_dir=str(tmp_path / "d"), view3d=False), clock=ManualClock())
    try:
        source, tracker, level, _ = scripted()
        tracker.converge_s = 1e9  # tracking never converges
        app.runner = SessionRunner(_LiveEndingForAFault(source.info, list(source), []), PatientSettings(), level, out_dir=tmp_path / "s",
                                   tracker=tracker, hold_s=0.5)
        app.runner_t0_ms = app.loop.game_ms
        app.last_session_dir = tmp_path / "s"
        app.set_scene(CalibrationScene(app))
        for _ in range(10_000):
            if isinstance(app.scene, StartScene):
                break
            app.scene.update(0)
        assert isinstance(app.scene, StartScene) and app.scene.msg_error
        fault = _LiveEndingForAFault.FAULT
        assert app.scene.msg.startswith("calibration not completed after") and fault in app.scene.msg
        data = saved(tmp_path / "s")
        assert data["complete"] is False and data["reason"] == app.scene.msg
        assert app.fault == data["reason"] and session_exit_status(app.last_session) == EXIT_SESSION_FAULT
    finally:
        app.close()
        pygame.display.quit()


def test_calibration_gives_up_after_its_bound_of_tracking_time():
    """Faults in calibration delay the convergence (chaos seed 1 run 47: 88 s): calibration
    waits, up to ``max_s`` of tracking time: not while the device is out, its streams refused
    or silent (chaos seed 2 run 88: a device out for 30 s, then a foreign one refused, counted
    before, ended the calibration after 123 s of tracking)."""
    from game.calibration_phase import MAX_CALIBRATION_S, Calibration
    from tracking.state import CONVERGING, DEVICE_LOST, LOST, TrackingState

    def state(t, lost=False):
        return TrackingState(t, None if lost else np.zeros(3), None, None, status=LOST if lost else CONVERGING,
                             flags=(DEVICE_LOST,) if lost else ())

    cal = Calibration(np.zeros(3), max_s=20.0)
    for t in np.arange(0.0, 15.0, 0.04):
        cal.update(state(t))
    for t in np.arange(15.0, 75.0, 0.04):  # the device out for 60 s (lost states): not counted
        cal.update(state(t, lost=True))
    for t in np.arange(75.0, 77.0, 0.04):
        cal.update(state(t))
    for t in np.arange(107.0, 109.9, 0.04):  # after 30 s without any state: not counted
        cal.update(state(t))
    assert cal.step == "move" and not cal.expired and cal.elapsed_s == pytest.approx(19.9, abs=0.1)
    cal.update(state(110.2))
    assert cal.expired and cal.step == "expired"
    assert MAX_CALIBRATION_S >= 120.0  # longer than the slowest calibration under chaos faults (88 s)


def test_a_calibration_past_its_bound_ends_the_session_saying_so_and_the_screen_says_it_waits(tmp_path, monkeypatch):
    from game import hud
    from game.scenes import calibration_scene
    from game.scenes.calibration_scene import CalibrationScene
    from game.scenes.start import StartScene

    app = GameApp(PlayConfig(out=str(tmp_path / "s"), data_dir=str(tmp_path / "d"), view3d=False), clock=ManualClock())
    try:
        source, tracker, level, _ = scripted()
        tracker.converge_s = 1e9  # tracking never converges
        r = SessionRunner(source, PatientSettings(), level, out_dir=tmp_path / "s", tracker=tracker, hold_s=0.5)
        r.calibration.max_s = 6.0
        app.runner, app.runner_t0_ms, app.last_session_dir = r, app.loop.game_ms, tmp_path / "s"
        app.set_scene(CalibrationScene(app))
        monkeypatch.setattr("game.calibration_phase.LONGER_THAN_USUAL_S", 2.0)
        drawn = []
        monkeypatch.setattr(hud, "fit_text", lambda surface, text, *a, **k: drawn.append(text))
        r.advance_to(4.0)
        app.scene.draw(app.screen)
        assert any(t.startswith("tracking takes longer than usual (3 s): keep moving; the calibration gives up "
                                "after 6 s") for t in drawn), drawn
        r.advance_to(7.0)
        app.scene.update(0)
        assert isinstance(app.scene, StartScene) and app.scene.msg_error
        assert app.scene.msg == calibration_scene.CALIBRATION_EXPIRED.format(max=6.0)
        data = saved(tmp_path / "s")
        assert data["complete"] is False and data["reason"] == "calibration not completed: tracking did not " \
                                                              "converge within 6 s"
        assert data["calibration"]["step"] == "expired" and session_exit_status(app.last_session) == EXIT_SESSION_FAULT
    finally:
        app.close()
        pygame.display.quit()
