"""The game as a person plays it, in a real window: an X server (Xvfb) started by the test,
the game started as a subprocess (``main.py play``), the mouse and the keyboard driven
with xdotool (XTEST, the same path as a real mouse).

The player goes through the start screen and the calibration (the live patient moves by
itself), then traces the rectangle with the mouse: proper laps, laps with Shift held
(the virtual patient leans), a pause during which Shift is released, proper laps, a rest
with the hand parked (``XVFB_REST_S`` s, 20 by default to keep CI short; the issue's
60 s: ``XVFB_REST_S=60``), proper laps, laps the wrong way and proper laps again, then
closes the window (WM_DELETE_WINDOW, what a window manager's close button sends).
It checks the verdicts against the live patient's truth, the session files and the
history. A second test kills the X server mid-session: session.json must hold the
cycles judged until then.

The game's progress is read from its session.json, rewritten after every judged cycle.
``XVFB_SHOTS=DIR`` saves screenshots of the X screen there (``import``, ImageMagick).
Needs Xvfb and xdotool (``.ci/run`` installs them); skipped with the reason without.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from game.settings import SettingsStore

ROOT = Path(__file__).resolve().parents[1]
REST_S = float(os.environ.get("XVFB_REST_S", "20"))
SHOTS = os.environ.get("XVFB_SHOTS")
LAP_S = 4.6  # s a lap, the level's cycle time (difficulty 5)
PATIENT = "Xvfb"

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("Xvfb") is None or shutil.which("xdotool") is None,
                       reason="interactive end-to-end test skipped: Xvfb and xdotool are not installed "
                              "(apt-get install xvfb xdotool; .ci/run installs them)"),
]


class Display:
    """An Xvfb server of its own (display number chosen by the server)."""

    def __init__(self, size=(1280, 720)):
        r, w = os.pipe()
        self.proc = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", f"{size[0]}x{size[1]}x24",
                                      "-nolisten", "tcp"], pass_fds=(w,), stderr=subprocess.DEVNULL)
        os.close(w)
        with os.fdopen(r) as f:
            self.name = ":" + f.readline().strip()
        self.env = {**os.environ, "DISPLAY": self.name, "SDL_AUDIODRIVER": "dummy"}
        self.env.pop("SDL_VIDEODRIVER", None)

    def xdo(self, *args: str, check: bool = True) -> str:
        out = subprocess.run(["xdotool", *args], env=self.env, capture_output=True, text=True, timeout=60)
        if check and out.returncode != 0:
            raise RuntimeError(f"xdotool {' '.join(args)}: {out.stderr.strip()}")
        return out.stdout.strip()

    def shot(self, name: str) -> None:
        if SHOTS and shutil.which("import"):
            Path(SHOTS).mkdir(parents=True, exist_ok=True)
            subprocess.run(["import", "-window", "root", str(Path(SHOTS) / f"{name}.png")], env=self.env,
                           timeout=30, check=False)

    def close_window(self, window: int) -> None:
        """Send WM_DELETE_WINDOW to the window, as a window manager's close button does."""
        x11 = ctypes.CDLL(ctypes.util.find_library("X11"))
        x11.XOpenDisplay.restype = ctypes.c_void_p
        x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
        x11.XInternAtom.restype = ctypes.c_ulong
        x11.XInternAtom.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int]

        class ClientMessage(ctypes.Structure):
            _fields_ = [("type", ctypes.c_int), ("serial", ctypes.c_ulong), ("send_event", ctypes.c_int),
                        ("display", ctypes.c_void_p), ("window", ctypes.c_ulong), ("message_type", ctypes.c_ulong),
                        ("format", ctypes.c_int), ("data", ctypes.c_long * 5), ("pad", ctypes.c_long * 12)]

        x11.XSendEvent.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_int, ctypes.c_long,
                                   ctypes.POINTER(ClientMessage)]
        dpy = x11.XOpenDisplay(self.name.encode())
        ev = ClientMessage(type=33, window=window, format=32,  # ClientMessage
                           message_type=x11.XInternAtom(dpy, b"WM_PROTOCOLS", 0))
        ev.data[0] = x11.XInternAtom(dpy, b"WM_DELETE_WINDOW", 0)
        x11.XSendEvent(dpy, window, 0, 0, ctypes.byref(ev))
        x11.XFlush.argtypes = x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
        x11.XFlush(dpy)
        x11.XCloseDisplay(dpy)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)


@pytest.fixture()
def display():
    d = Display()
    yield d
    d.kill()


class Player:
    """The game in a subprocess on ``display`` and the person at its mouse and keyboard."""

    def __init__(self, display: Display, tmp_path: Path):
        from game import hud
        from game.exercise import session_path
        from tracking.level import load_level
        from tracking.sim.live_patient import LivePatientSource

        self.d = display
        self.out = tmp_path / "session"
        self.data = tmp_path / "data"
        self.log = open(tmp_path / "game.log", "w")
        self.proc = subprocess.Popen([sys.executable, "main.py", "play", "--patient", PATIENT, "--data-dir",
                                      str(self.data), "--out", str(self.out), "--no-3d", "--seed", "0"],
                                     cwd=ROOT, env=display.env, stdout=self.log, stderr=subprocess.STDOUT)
        self.window = self.find_window()
        # where the path is drawn: as the play scene fits it (the set-up's path centre)
        level = load_level("rectangle")
        patient = LivePatientSource("S1", level, seed=0)
        self.path = session_path(level, None, patient.info.arm_side, np.asarray(patient.path.centre))
        self.proj = hud.PathProjection.fit(hud.layout(hud.SIZE).path, self.path.polyline(256)[:, :2])
        self.phase = 0.0

    def find_window(self, timeout_s: float = 120.0) -> int:
        """The game's window (SDL sets _NET_WM_PID; this xdotool does not match SDL's UTF-8
        title): the visible one that is still there half a second later (at load 17-30 the
        first window found was one SDL destroyed again: BadWindow at the first mouse move)."""
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            found = self.d.xdo("search", "--sync", "--onlyvisible", "--pid", str(self.proc.pid)).split()
            time.sleep(0.5)
            if found and self.d.xdo("getwindowgeometry", found[-1], check=False) and \
                    found[-1] in self.d.xdo("search", "--onlyvisible", "--pid", str(self.proc.pid), check=False).split():
                return int(found[-1])
            assert self.proc.poll() is None, f"the game ended ({self.proc.returncode}): see {self.log.name}"
        raise AssertionError(f"no lasting window of the game in {timeout_s:.0f} s")

    def record(self) -> dict | None:
        try:
            return json.loads((self.out / "session.json").read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            return None

    def cycles(self) -> int:
        rec = self.record()
        return 0 if rec is None else len(rec["cycles"])

    def key(self, *keys: str) -> None:
        self.d.xdo("key", *keys)

    def move_to(self, phase: float) -> None:
        x, y = self.proj(self.path.point_at(phase)[:2])
        self.d.xdo("mousemove", "--window", str(self.window), str(int(x)), str(int(y)))

    def trace(self, laps: float, direction: int = 1, rate_hz: float = 25.0, until_cycles: int | None = None,
              max_laps: float = 8.0) -> None:
        """Move the mouse ``laps`` laps along the path (direction -1: the wrong way), then on
        until the session has judged ``until_cycles`` cycles (if given; ``max_laps`` laps at
        most): under load the game's time falls behind the mouse's, fewer laps count."""
        t0, start, checked = time.monotonic(), self.phase, 0.0
        while (t := time.monotonic() - t0) < abs(max_laps if until_cycles is not None else laps) * LAP_S:
            if until_cycles is not None and t >= abs(laps) * LAP_S and t - checked >= 0.5:
                checked = t
                if self.cycles() >= until_cycles:
                    break
            self.phase = start + direction * t / LAP_S
            self.move_to(self.phase)
            time.sleep(max(0.0, 1.0 / rate_hz - 0.004))
        assert self.proc.poll() is None, f"the game ended early ({self.proc.returncode}): see {self.log.name}"

    def start_and_calibrate(self, timeout_s: float = 150.0) -> dict:
        self.d.xdo("windowfocus", "--sync", str(self.window), check=False)
        self.d.xdo("mousemove", "--window", str(self.window), "600", "500")
        time.sleep(1.0)
        self.d.shot("01_start")
        self.key("Return")  # Start: calibration (the live patient moves by itself)
        t_end = time.monotonic() + timeout_s
        time.sleep(8.0)
        self.d.shot("02_calibration")
        while time.monotonic() < t_end:
            rec = self.record()
            if rec is not None and rec["calibration_s"] is not None:
                # the hand where the calibration left it: the mouse takes over there
                self.phase = rec["calibration_s"] / LAP_S
                return rec
            assert self.proc.poll() is None, f"the game ended ({self.proc.returncode}): see {self.log.name}"
            time.sleep(0.2)
        raise AssertionError(f"calibration did not end in {timeout_s:.0f} s")

    def wait_exit(self, timeout_s: float = 90.0) -> int:
        rc = self.proc.wait(timeout_s)
        self.log.close()
        return rc

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        self.log.close()


def judged_against_truth(cycles: list[dict]) -> list[dict]:
    return [c for c in cycles if c["verdict"] != "unjudged" and c.get("truth_label") in ("proper", "compensatory")]


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    """One session played through in a real window (see the module text): (session.json
    content, session folder, data folder, the cycles judged at each mark, the game's exit
    code and output)."""
    tmp_path = tmp_path_factory.mktemp("xvfb_session")
    display = Display()
    p = Player(display, tmp_path)
    marks = {}
    try:
        p.start_and_calibrate()
        p.trace(2.3, until_cycles=1)  # the warm-up to the first boundary and proper laps
        display.shot("03_play_proper")
        marks["lean"] = p.cycles()
        p.trace(0.1)
        display.xdo("keydown", "shift")  # lean with the trunk
        p.trace(2.2, until_cycles=marks["lean"] + 2)  # a whole lap leaning
        display.shot("04_play_lean")
        marks["pause"] = p.cycles()
        p.key("p")  # pause with Shift still held ...
        time.sleep(1.0)
        display.shot("05_pause")
        display.xdo("keyup", "shift")  # ... and let go of it while paused
        time.sleep(1.5)
        p.key("p")
        marks["resume"] = p.cycles()
        p.trace(3.0, until_cycles=marks["resume"] + 2)  # a whole lap upright
        marks["rest"] = p.cycles()
        time.sleep(REST_S)  # the hand parked on the path
        display.shot("06_after_rest")
        p.trace(3.0)
        marks["reverse"] = p.cycles()
        p.trace(2.0, direction=-1)  # the wrong way
        marks["forward"] = p.cycles()
        p.trace(3.2, until_cycles=8)
        display.shot("07_end")
        marks["end"] = p.cycles()
        display.close_window(p.window)
        rc = p.wait_exit()
    finally:
        p.stop()
        display.kill()
    data = json.loads((p.out / "session.json").read_text())
    print("\nmarks (cycles judged when each part began):", marks)
    print("cycles (index, verdict, truth, estimated / true max displacement m):",
          [(c["index"], c["verdict"], c.get("truth_label"), round(c["max_displacement_m"] or math.nan, 3),
            round(c["truth_max_displacement_m"], 3)) for c in data["cycles"]])
    return data, p.out, p.data, marks, rc, (tmp_path / "game.log").read_text()


def test_a_session_played_with_the_mouse_in_a_real_window(played):
    data, out, data_dir, marks, rc, log = played
    assert rc == 0, log  # the window closed: the session ended as the player meant
    cycles = data["cycles"]
    table = [(c["index"], c["verdict"], c.get("truth_label")) for c in cycles]
    assert data["complete"] is True and data["reason"] is None and data["source"]["kind"] == "live"
    assert len(cycles) >= marks["end"] >= 8
    # every cycle has the truth of the mouse-driven patient
    assert all(c.get("truth_label") in ("proper", "compensatory") for c in cycles)
    assert data["counts"]["agreement"]["judged_against_truth"] == len(judged_against_truth(cycles))
    # leaning laps are compensatory, in truth and as judged
    leaning = cycles[marks["lean"]:marks["pause"] + 1]
    assert any(c["truth_label"] == c["verdict"] == "compensatory" for c in leaning), table
    # Shift released during the pause: the patient sits upright in the laps after it
    after_pause = cycles[marks["resume"] + 1:marks["rest"]]
    assert after_pause and all(c["truth_label"] == "proper" for c in after_pause), table
    # the session files: tracking.csv with the true shoulder, the report, the history
    from game.session import read_tracking_csv

    cols = read_tracking_csv(out / "tracking.csv")
    in_play = cols["cycle"] > 0
    # a row per tracker state (the robot's 25 Hz) through play, however slow the game ran
    assert in_play.sum() > 20 * data["duration_s"] > 400 and np.isfinite(cols["truth_displacement"][in_play]).all()
    assert (out / "report" / "summary.png").exists()
    history = SettingsStore(data_dir).history(PATIENT)
    assert len(history) == 1 and history[0]["complete"] is True and history[0]["cycles"] == len(cycles)


def test_verdicts_of_the_session_played_in_a_real_window_agree_with_the_truth(played):
    cycles = played[0]["cycles"]
    judged = judged_against_truth(cycles)
    assert len(judged) >= 8
    assert [c["verdict"] for c in judged] == [c["truth_label"] for c in judged], [
        (c["index"], c["verdict"], c["truth_label"]) for c in cycles]


def test_killing_the_display_mid_session_keeps_the_cycles_judged(display, tmp_path):
    p = Player(display, tmp_path)
    try:
        p.start_and_calibrate()
        p.trace(2.4, until_cycles=1)
        n = p.cycles()
        assert n >= 1
        display.kill()  # the X server goes away under the game
        rc = p.wait_exit(60)
    finally:
        p.stop()
    log = (tmp_path / "game.log").read_text()
    data = json.loads((p.out / "session.json").read_text())
    print("session.json after the display was killed:", json.dumps(
        {k: data[k] for k in ("complete", "reason", "counts", "duration_s")}))
    assert rc == 3, log  # game.display_guard.EXIT_DISPLAY_LOST
    assert data["complete"] is False and "display lost" in data["reason"], data["reason"]
    assert len(data["cycles"]) >= n and all(c.get("truth_label") for c in data["cycles"])
    history = SettingsStore(p.data).history(PATIENT)
    assert len(history) == 1 and history[0]["complete"] is False and history[0]["cycles"] == len(data["cycles"])
