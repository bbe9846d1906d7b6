"""The game with live and faulty sources: what the set-up reports (never the truth), the
palm offset from the device, unjudged cycles, lost streams in the HUD and session.json,
atomic files, and (slow) a SIGKILLed live session whose recording reads back."""
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pygame
import pytest

from game import hud
from game.runner import SessionRunner, UntilSourceEnds
from game.settings import DEFAULT_CUFF_TO_PALM_M, PatientSettings
from tracking.hal import StreamState, StreamStatus, live_source
from test_game_fakes import scripted

ROOT = Path(__file__).resolve().parents[1]


def run_session(runner, step=0.05):
    t = 0.0
    while not runner.finished:
        t += step
        runner.advance_to(t)
    return runner


# -- 3. the live virtual patient reports measurements, not the truth ----------------------
def test_live_patient_reports_the_calibrated_setup_as_the_simulated_source_does():
    from tracking.sim.live_patient import LivePatientSource
    from tracking.sim.source import SimulatedSource

    live = LivePatientSource("S1", "rectangle", seed=3)
    sim = SimulatedSource(subject="S1", profile="proper", level="rectangle", seed=3, duration=5.0)
    true_nominal = live.motion.nominal_shoulder
    nominal = np.asarray(live.info.nominal_shoulder)
    err = np.linalg.norm(nominal - true_nominal)
    assert 0.0 < err < 0.03  # 5 mm RMS 3-D calibration noise
    # the same errors as the scripted simulation of the same subject and seed
    np.testing.assert_allclose(nominal, sim.info.nominal_shoulder, atol=1e-12)
    l_a = live.info.params["upper_arm_length_m"]
    assert l_a != live.motion.subject.upper_arm_length
    assert l_a == pytest.approx(sim.info.params["upper_arm_length_m"], abs=1e-12)
    # the path centre the set-up measured is where the patient's path is
    centre = [live.info.params[f"path_centre_{a}_m"] for a in "xyz"]
    np.testing.assert_allclose(centre, live.path.centre)


def test_measured_setup_without_calibration_errors_is_the_truth():
    from dataclasses import replace

    from tracking.sim.live_patient import measured_setup
    from tracking.sim.sensor_config import CalibrationConfig

    cal = replace(CalibrationConfig(), enabled=False)
    nominal, l_a = measured_setup(np.array([0.1, 0.2, 0.9]), 0.3, cal, 7)
    np.testing.assert_array_equal(nominal, [0.1, 0.2, 0.9])
    assert l_a == 0.3
    on = CalibrationConfig(upper_arm_length_sd_m=0.0, upper_arm_length_error_m=0.02)
    assert measured_setup(np.zeros(3), 0.3, on, 7)[1] == pytest.approx(0.32)


# -- 2. the palm offset ---------------------------------------------------------------------
def _with_params(source, **params):
    from dataclasses import replace

    source.info = replace(source.info, params={**source.info.params, **params})
    return source


def test_cuff_to_palm_comes_from_the_device_unless_the_therapist_set_it():
    source, tracker, level, _ = scripted()
    r = SessionRunner(source, PatientSettings(), level, tracker=tracker)
    assert r.settings.cuff_to_palm_m == DEFAULT_CUFF_TO_PALM_M == 0.10
    source, tracker, level, _ = scripted()
    r = SessionRunner(_with_params(source, cuff_to_palm_m=0.12), PatientSettings(), level, tracker=tracker)
    assert r.settings.cuff_to_palm_m == 0.12
    source, tracker, level, _ = scripted()
    r = SessionRunner(_with_params(source, cuff_to_palm_m=0.12), PatientSettings(cuff_to_palm_m=0.05), level,
                      tracker=tracker)
    assert r.settings.cuff_to_palm_m == 0.05


def test_palm_estimate_of_the_simulated_robot_lies_on_the_path():
    """With the default offset the palm estimated from the cuffs is on the patient's path
    within the sensors' noise (the 8 cm used before put it ~2 cm inside on S5)."""
    from game.exercise import palm_estimate
    from tracking.hal import RobotSample
    from tracking.sim.source import SimulatedSource

    src = SimulatedSource(subject="S5", profile="proper", level="rectangle", seed=0, duration=30.0)
    path = src.motion.placement.path
    rob = [s for s in src if isinstance(s, RobotSample)]
    w = np.array([s.wrist_cuff for s in rob])
    e = np.array([s.elbow for s in rob])

    def median_distance(c):
        return float(np.median(path.distance(np.array([palm_estimate(a, b, c) for a, b in zip(w, e)]))))

    assert median_distance(DEFAULT_CUFF_TO_PALM_M) < 0.017
    assert median_distance(DEFAULT_CUFF_TO_PALM_M) < median_distance(0.08) - 0.005


def test_path_from_the_shoulder_is_scaled_by_the_arm():
    from game.exercise import ARM_PER_UPPER_ARM, arm_length_estimate, session_path
    from tracking.hal import SourceInfo
    from tracking.level import load_level
    from tracking.body.subject import load_subject

    level = load_level("rectangle")
    subj = load_subject("S4")
    placed = level.place(subj)
    info = SourceInfo("end-effector", "right", {"imu": 100.0, "robot": 25.0},
                      params={"upper_arm_length_m": subj.upper_arm_length})
    arm = arm_length_estimate(PatientSettings(), info)
    assert arm == pytest.approx(ARM_PER_UPPER_ARM * subj.upper_arm_length)
    assert arm_length_estimate(PatientSettings(upper_arm_length_m=0.30), info) == pytest.approx(ARM_PER_UPPER_ARM * 0.3)
    scaled = session_path(level, placed.nominal_shoulder, "right", None, arm).polyline(64)
    fixed = session_path(level, placed.nominal_shoulder, "right", None).polyline(64)
    truth = placed.path.polyline(64)
    assert np.abs(scaled - truth).max() < 0.5 * np.abs(fixed - truth).max()


# -- 4c. cycles the game could not see ----------------------------------------------------------
class UnseenTracker:
    """Wraps a scripted tracker: in [t0, t1) the shoulder estimate is gone (status lost)."""

    def __init__(self, inner, t0, t1):
        self.inner, self.t0, self.t1 = inner, t0, t1
        self.guard = inner.guard
        self.state = None

    def push(self, s):
        from dataclasses import replace

        st = self.inner.push(s)
        if self.t0 <= s.t < self.t1:
            st = replace(st, shoulder=None, status="lost", flags=("imu_lost",))
        self.state = st
        return st


@pytest.mark.slow
def test_cycles_without_tracking_are_neither_judged_nor_scored(tmp_path):
    source, tracker, level, t_play = scripted(displacements=(0.03, 0.15, 0.03, 0.15))
    # the IMU is lost for the whole second cycle (the compensatory one)
    lost = (t_play + 4.6 + 0.2, t_play + 2 * 4.6 - 0.2)
    # the scripted source is four cycles long by design: its end is the session's planned end
    r = SessionRunner(source, PatientSettings(), level, out_dir=tmp_path, tracker=UnseenTracker(tracker, *lost),
                      hold_s=0.5, end=UntilSourceEnds())
    run_session(r)
    data = r.close()
    verdicts = [c["verdict"] for c in data["cycles"]]
    assert verdicts[:4] == ["proper", "unjudged", "proper", "compensatory"]
    unseen = data["cycles"][1]
    assert unseen["points"] == 0 and math.isnan(unseen["accuracy"])
    assert "available for only" in unseen["reason"] and unseen["reason"].endswith("(why: IMU sensor lost)")
    assert "why" not in data["cycles"][2]["reason"]  # the next cycle starts its own count
    assert data["counts"]["unjudged"] == 1 and data["counts"]["compensatory"] == 1
    assert data["score"] == sum(c["points"] for c in data["cycles"])
    saved = json.loads((tmp_path / "session.json").read_text())
    assert saved["cycles"][1]["verdict"] == "unjudged" and saved["cycles"][1]["accuracy"] is None
    assert saved["complete"] is True
    # the report copes with it
    from game.report import build_report

    build_report(tmp_path)
    rows = (tmp_path / "report" / "cycles.csv").read_text().splitlines()
    assert len(rows) == 1 + len(data["cycles"]) and ",unjudged," in rows[2]


def test_success_rate_leaves_unjudged_cycles_out():
    from game.difficulty import success_rate

    cyc = [{"verdict": "proper", "accuracy": 0.9}, {"verdict": "unjudged", "accuracy": None},
           {"verdict": "compensatory", "accuracy": 0.9}]
    assert success_rate(cyc) == 0.5
    assert success_rate([{"verdict": "unjudged", "accuracy": None}]) is None


# -- 4b. lost streams: the HUD and session.json -------------------------------------------------
class HealthSource:
    """A live source (``tracking.hal.LiveSource``) over a ListSource's samples: each poll
    brings the next ``frame_s`` of samples (one game frame), and the imu stream is lost
    from t_lost on."""

    truth = None

    def __init__(self, inner, t_lost, frame_s=0.05):
        self.samples, self.info, self.t_lost, self.frame_s = list(inner), inner.info, t_lost, frame_s
        self.events = [StreamStatus(0.04, "imu", StreamState.OK), StreamStatus(0.04, "robot", StreamState.OK)]
        self.clock_offsets, self.origin = [(0.0, "imu", 0.0), (0.0, "robot", 0.0)], 100.0  # one host
        self._i, self._now = 0, self.samples[0].t
        self._lost = False

    def now(self):
        return self._now

    def poll(self):
        self._now += self.frame_s
        out = []
        while self._i < len(self.samples) and self.samples[self._i].t - self._now <= 1e-9:
            s = self.samples[self._i]
            self._i += 1
            if s.t >= self.t_lost and not self._lost:
                self._lost = True
                self.events.append(StreamStatus(s.t, "imu", StreamState.LOST))
            out.append(s)
        return out

    @property
    def ended(self):
        return self._i >= len(self.samples)

    end_reason = None  # the samples ran out: a normal end

    def health(self):
        return {"imu": StreamState.LOST if self._lost else StreamState.OK, "robot": StreamState.OK}

    def __iter__(self):  # pragma: no cover - a live source is polled
        raise AssertionError("iterated a live source")

    def close(self):
        pass


def test_a_lost_stream_shows_in_the_hud_and_in_session_json(tmp_path):
    from game.app import GameApp, PlayConfig
    from game.scenes.play import PlayScene

    source, tracker, level, t_play = scripted()
    src = HealthSource(source, t_play + 2.0)
    assert live_source(src) is src  # it is a LiveSource: the runner polls it
    r = SessionRunner(src, PatientSettings(), level, out_dir=tmp_path, tracker=tracker, hold_s=0.5)
    t = 0.0
    while r.t_game < t_play + 1.0:
        t += 0.05
        r.advance_to(t)
    assert r.stream_problems() == []
    app = GameApp(PlayConfig(headless=True, view3d=False, out=str(tmp_path), data_dir=str(tmp_path / "d")))
    try:
        app.runner = r
        scene = PlayScene(app)
        scene.draw(app.screen)
        probe = (scene.layout.status.left + 4, scene.layout.status.centery)
        assert tuple(app.screen.get_at(probe))[:3] != hud.RED
        while r.t_game < t_play + 3.0:
            t += 0.05
            r.advance_to(t)
        assert r.stream_problems() == ["IMU sensor lost", "device lost, reconnecting"]
        scene.draw(app.screen)
        assert tuple(app.screen.get_at(probe))[:3] == hud.RED
    finally:
        app.runner = None
        app.close()
        pygame.display.quit()
    run_session(r)
    data = r.close()
    assert {"stream": "imu", "status": "lost"}.items() <= data["stream_events"][-1].items()
    assert data["stream_events"][-1]["t"] == pytest.approx(t_play + 2.0, abs=0.05)


def test_the_hud_says_which_fields_of_a_different_device_differ_shortened_and_in_german(tmp_path, monkeypatch):
    """Before: the status bar said "different device" and nothing of which device."""
    import dataclasses

    from game import i18n
    from game.app import GameApp, PlayConfig
    from game.scenes.play import PlayScene

    source, tracker, level, t_play = scripted()
    r = SessionRunner(source, PatientSettings(), level, tracker=tracker, hold_s=0.5)
    t = 0.0
    while r.exercise is None:
        t += 0.05
        r.advance_to(t)
    shown: list[list[str]] = []
    monkeypatch.setattr(hud, "draw_status", lambda surface, rect, messages: shown.append(list(messages)))
    app = GameApp(PlayConfig(headless=True, view3d=False, out=str(tmp_path), data_dir=str(tmp_path / "d")))
    try:
        app.runner = r
        scene = PlayScene(app)
        detail = "robot: hostname: 'lab-pc' != 'visitor-laptop'"
        r.state = dataclasses.replace(r.state, flags=("foreign_device", "robot_lost"),
                                      flag_details=(("foreign_device", detail),))
        scene.draw(app.screen)
        assert shown[-1] == [f"different device: {detail}", "robot position lost"]
        long = "robot: " + "; ".join(f"field{k}: 'pinned-{k}' != 'seen-{k}'" for k in range(4))
        r.state = dataclasses.replace(r.state, flag_details=(("foreign_device", long),))
        scene.draw(app.screen)
        first = shown[-1][0]
        assert first.startswith("different device: robot: field0: 'pinned-0'") and first.endswith("...")
        assert len(first) == len("different device: ") + i18n.DETAIL_CHARS and shown[-1][1] == "robot position lost"
        i18n.set_language("de")
        try:
            r.state = dataclasses.replace(r.state, flag_details=(("foreign_device", detail),))
            scene.draw(app.screen)
            assert shown[-1][0] == f"anderes Gerät: {detail}"
        finally:
            i18n.set_language("en")
    finally:
        app.runner = None
        app.close()
        pygame.display.quit()


def test_sources_without_health_have_no_stream_events(tmp_path):
    source, tracker, level, _ = scripted()
    r = run_session(SessionRunner(source, PatientSettings(), level, tracker=tracker, hold_s=0.5))
    assert r.stream_problems() == [] and r.summary()["stream_events"] == []


# -- 4d. atomic files -------------------------------------------------------------------------------
def test_atomic_write_leaves_the_old_file_on_error(tmp_path):
    from tracking.io.atomic import atomic_path, write_text_atomic

    target = tmp_path / "session.json"
    write_text_atomic(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("crash while writing")
    assert target.read_text() == "old"
    write_text_atomic(target, "new")
    assert target.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["session.json"]  # no temporary files left


@pytest.mark.slow
def test_report_figures_are_replaced_atomically(tmp_path, monkeypatch):
    """A failing figure leaves the previous report file as it was."""
    from game import report

    source, tracker, level, _ = scripted()
    run_session(SessionRunner(source, PatientSettings(), level, out_dir=tmp_path, tracker=tracker, hold_s=0.5)).close()
    report.build_report(tmp_path)
    before = (tmp_path / "report" / "summary.png").read_bytes()

    def broken(data, cols):
        raise RuntimeError("matplotlib failed")

    monkeypatch.setattr(report, "summary_page", broken)
    with pytest.raises(RuntimeError):
        report.build_report(tmp_path)
    assert (tmp_path / "report" / "summary.png").read_bytes() == before
    assert not [p for p in (tmp_path / "report").iterdir() if p.name.startswith(".")]


# -- 4a. a live session killed with SIGKILL -------------------------------------------------------------
@pytest.mark.slow
def test_sigkilled_live_session_keeps_its_recording_up_to_the_last_second(tmp_path):
    """Emulator and headless game in two processes over LSL loopback; the test is a third
    receiver and knows what was published. After kill -9 of the game, OUT/sensors reads
    back (torn last line dropped) and reaches to within 1 s of what had been published."""
    from tracking.sources.lsl import LslSource
    from tracking.sources.replay import ReplaySource

    session = f"k9{os.getpid()}"
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "PYTHONUNBUFFERED": "1"}
    pub = subprocess.Popen([sys.executable, "main.py", "publish", "--subject", "S1", "--profile", "demo",
                            "--duration", "40", "--out", str(tmp_path / "pub"), "--session", session, "--wait", "20"],
                           cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    game = subprocess.Popen([sys.executable, "main.py", "play", "--headless", "--source", "lsl", "--lsl-source-id",
                             session, "--no-3d", "--lsl-timeout", "20", "--out", str(tmp_path / "game")],
                            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        watcher = LslSource(source_id=session, timeout=20.0)
        imu_csv = tmp_path / "game" / "sensors" / "imu.csv"
        t_seen, deadline = -1.0, time.monotonic() + 60.0
        while time.monotonic() < deadline:
            for s in watcher.poll():
                t_seen = max(t_seen, s.t)
            if t_seen > 12.0 and imu_csv.exists():
                break
            time.sleep(0.01)
        assert t_seen > 12.0, "the emulator did not publish"
        game.send_signal(signal.SIGKILL)
        game.wait(10)
        for s in watcher.poll():
            t_seen = max(t_seen, s.t)
        watcher.close()
    finally:
        for p in (game, pub):
            if p.poll() is None:
                p.kill()
                p.wait(10)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a torn last line is allowed (TornRecordingWarning)
        rec = ReplaySource(tmp_path / "game" / "sensors")
        samples = list(rec)
    assert rec.info.robot_kind == "end-effector"
    t_last = max(s.t for s in samples)
    print(f"SIGKILL: recording reads back to {t_last:.2f} s, published {t_seen:.2f} s")
    assert t_last >= t_seen - 1.0, (t_last, t_seen)
    assert {s.stream for s in samples} == {"imu", "robot"}
    ts = np.array([s.t for s in samples if s.stream == "imu"])
    assert np.all(np.diff(ts) > 0) and math.isclose(np.median(np.diff(ts)), 0.01, rel_tol=1e-6)


def test_a_second_live_session_in_the_same_folder_records_beside_the_first(tmp_path):
    from game.app import fresh_folder

    assert fresh_folder(tmp_path / "sensors") == tmp_path / "sensors"
    (tmp_path / "sensors").mkdir()
    assert fresh_folder(tmp_path / "sensors") == tmp_path / "sensors"  # empty: usable
    (tmp_path / "sensors" / "header.json").write_text("{}")
    assert fresh_folder(tmp_path / "sensors") == tmp_path / "sensors-2"
    (tmp_path / "sensors-2").mkdir()
    (tmp_path / "sensors-2" / "header.json").write_text("{}")
    assert fresh_folder(tmp_path / "sensors") == tmp_path / "sensors-3"


def test_atomic_files_keep_their_permissions(tmp_path):
    import os
    import stat

    from tracking.io.atomic import SHARED, write_json_atomic, write_text_atomic

    old = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "settings.toml", "x")  # a patient's file: private
        write_json_atomic(tmp_path / "header.json", {"a": np.arange(2)}, mode=SHARED)  # beside CSVs from open()
        with open(tmp_path / "imu.csv", "w"):
            pass
    finally:
        os.umask(old)
    mode = {p.name: stat.S_IMODE(p.stat().st_mode) for p in tmp_path.iterdir()}
    assert mode == {"settings.toml": 0o600, "header.json": 0o644, "imu.csv": 0o644}
    assert (tmp_path / "header.json").read_text() == '{\n  "a": [\n    0,\n    1\n  ]\n}\n'
