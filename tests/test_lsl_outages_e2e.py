"""A live session through device outages, end to end over loopback (issue 11): the
emulator in separate processes, the headless game with ``--source lsl`` in another. One
scenario (real time ~1.6 min, marked slow), checked by the tests below:

- 0-56 s: the device (profile proper) with every stream stalled for 8 s (27-35 s): the
  game waits ("device lost, reconnecting"), resumes, the gap's cycles unjudged with the
  reason, the cycles after it judged;
- 56 s: the device is killed (SIGKILL); another device already waits under the same stream
  names (``--device-session intruder``, profile compensatory): the LSL layer announces
  it, the stream guard refuses it (the game keeps waiting for the pinned device);
- 5 s later the device is back (same ``--session``): accepted, its samples tracked again;
- 12 s later it is killed for good: after ``--lsl-max-outage`` 10 s the session ends for
  that fault: ``complete: false``, the reason, exit code 4.
"""
import csv
import json
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
STALL = (27.0, 35.0)  # (after the calibration, ~20 s, and the play's lead-in)
# (the inertial tracker re-estimates its heading for ~10 s after the outage: 21 s to judge again)
# the device dies at KILL_AT: late enough after the outage for the heading to be re-estimated
# (a re-anchored heading is not judged until a window after the gap is accepted, ~13 s)
KILL_AT, RESTART_PLAY_S, MAX_OUTAGE_S = 70.0, 12.0, 10.0
RESTART_AFTER_S = 5.0  # the device is back this long after it died (the intruder meanwhile)
JUDGED = ("proper", "compensatory")


class Emulator:
    """``python main.py publish`` in its own process; ``started`` is set (and ``t0`` the
    monotonic time of its session's time 0) once it publishes."""

    def __init__(self, out: Path, session: str, profile: str, duration: float, *extra: str):
        # (the emulator simulates its whole session before it publishes: seconds per minute)
        cmd = [sys.executable, "main.py", "publish", "--subject", "S1", "--profile", profile, "--duration", str(duration),
               "--out", str(out), "--session", session, "--wait", "60", *extra]
        self.proc = subprocess.Popen(cmd, cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True)
        self.lines: list[str] = []
        self.up = threading.Event()  # its outlets are there
        self.started = threading.Event()
        self.t0 = None
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(f"[{time.monotonic():.1f}] {line}")
            if "waiting up to" in line:
                self.up.set()
            if " started (" in line and not self.started.is_set():
                self.t0 = time.monotonic() + 0.2  # (publish starts 0.2 s after it says so)
                self.started.set()

    def kill(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)


def _sleep_until(t):
    time.sleep(max(0.0, t - time.monotonic()))


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("outages")
    session = f"e2e-out-{uuid.uuid4().hex[:8]}"
    (tmp / "stall.toml").write_text(f'[[fault]]\nkind = "stall"\nstream = "*"\nstart = {STALL[0]}\nend = {STALL[1]}\n')
    device = Emulator(tmp / "emu", session, "proper", KILL_AT + 40.0, "--faults", str(tmp / "stall.toml"))
    game_dir = tmp / "game"
    game_err = open(tmp / "game.err", "w+")
    game = subprocess.Popen([sys.executable, "main.py", "play", "--headless", "--no-3d", "--quiet", "--source", "lsl",
                             "--lsl-source-id", session, "--lsl-timeout", "60", "--lsl-max-outage", str(MAX_OUTAGE_S),
                             "--out", str(game_dir), "--duration", "600",
                             # (no interval screenshots: drawing the hand trail after an outage is
                             # case 1 of issue 11, fixed beside the stream guard; not what this checks)
                             "--screenshot-every", "1000"],
                            cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=game_err, text=True)
    emulators = [device]
    try:
        assert device.started.wait(90), "".join(device.lines)
        # the intruder starts early (its outlets are there when the device dies)
        _sleep_until(device.t0 + KILL_AT - 25.0)
        intruder = Emulator(tmp / "intruder", session, "compensatory", 40.0, "--device-session", "intruder")
        # the restart, scripted ahead (an emulator takes seconds to start): 5 s after the kill
        back_at = time.time() + (device.t0 + KILL_AT + RESTART_AFTER_S - time.monotonic())
        restarted = Emulator(tmp / "restarted", session, "proper", 30.0, "--not-before", f"{back_at:.3f}")
        emulators += [intruder, restarted]
        _sleep_until(device.t0 + KILL_AT)
        assert intruder.up.wait(30), "".join(intruder.lines)  # (its outlets are there: a loaded machine is slow)
        device.kill()
        t_kill = time.monotonic() - device.t0
        # (it starts once the game is connected)
        assert restarted.started.wait(60), "".join(intruder.lines + restarted.lines) + \
            f"device t0 {device.t0:.1f}\n" + (tmp / "game.err").read_text()
        time.sleep(1.0)
        intruder.kill()
        _sleep_until(restarted.t0 + RESTART_PLAY_S)
        restarted.kill()
        out, _ = game.communicate(timeout=MAX_OUTAGE_S + 60)
    finally:
        for e in emulators:
            if e.proc.poll() is None:
                e.kill()
        if game.poll() is None:
            game.kill()
    err = (tmp / "game.err").read_text()
    data = json.loads((game_dir / "session.json").read_text())
    with open(game_dir / "tracking.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {"session": session, "t_kill": t_kill, "rc": game.returncode, "stdout": out, "stderr": err, "data": data, "rows": rows}


def _ok_events(data, stream="imu"):
    return [e for e in data["stream_events"] if e["stream"] == stream and e["status"] == "ok"]


def _overlap(a0, a1, b0, b1):
    return min(a1, b1) - max(a0, b0)


def _spans(scenario):
    """(t of the intruder's connection, t of the restarted device's), samples' clock."""
    oks = _ok_events(scenario["data"])
    intruder = [e["t"] for e in oks if e["identity"]["device_session"] == "intruder"]
    back = [e["t"] for e in oks if e["identity"]["device_session"] == scenario["session"] and e["t"] > scenario["t_kill"]]
    assert intruder and back, oks
    return intruder[0], back[0]


@pytest.mark.slow
def test_an_8_s_outage_is_waited_through_and_the_gaps_cycles_are_not_judged(scenario):
    data = scenario["data"]
    assert "imu stream lost at" in scenario["stderr"] and "device lost, reconnecting" in scenario["stderr"]
    lost = [e["t"] for e in data["stream_events"] if e["status"] == "lost" and e["t"] < STALL[1]]
    oks = _ok_events(data)
    assert lost and STALL[0] <= min(lost) < STALL[0] + 0.5  # lost at once
    back = [e for e in oks if STALL[1] <= e["t"] < STALL[1] + 0.5]
    assert back and back[0]["identity"] == oks[0]["identity"]  # the same outlet, silent meanwhile
    gap = [c for c in data["cycles"] if _overlap(c["t_start"], c["t_end"], *STALL) > 0.5 * (c["t_end"] - c["t_start"])]
    assert gap and all(c["verdict"] == "unjudged" and "device lost" in c["reason"] for c in gap), gap
    after = [c for c in data["cycles"] if c["t_start"] > STALL[1] and c["t_end"] < scenario["t_kill"]]
    assert any(c["verdict"] == "proper" for c in after), after  # judged again, and rightly
    assert all(c["verdict"] != "compensatory" for c in data["cycles"] if c["t_end"] < scenario["t_kill"])


@pytest.mark.slow
def test_a_restarted_device_is_accepted(scenario):
    data = scenario["data"]
    _, t_back = _spans(scenario)
    first = _ok_events(data)[0]["identity"]
    back = [e["identity"] for e in _ok_events(data) if e["t"] == t_back][0]
    assert back["uid"] != first["uid"] and {k: v for k, v in back.items() if k != "uid"} == \
        {k: v for k, v in first.items() if k != "uid"}
    # its samples are tracked (the hand moves on, laps are counted); the inertial tracker
    # re-estimates the heading after the restart, so its cycles may stay unjudged, never wrong
    tracked = [r for r in scenario["rows"] if float(r["t"]) > t_back + 1.0 and r["hand_x"] not in ("", "nan")]
    assert len(tracked) > 150, len(tracked)  # (25 states a second, the robot's rate)
    later = [c for c in data["cycles"] if c["t_start"] > t_back]
    assert later and all(c["verdict"] != "compensatory" for c in later), later


@pytest.mark.slow
def test_a_foreign_outlet_taking_over_the_names_is_refused(scenario):
    data = scenario["data"]
    t_intruder, t_back = _spans(scenario)
    # the LSL layer announced the intruder for what it is
    seen = [e["identity"] for e in _ok_events(data) if e["t"] == t_intruder][0]
    assert seen["device_session"] == "intruder" and seen["source_id"] == f"{scenario['session']}/imu"
    # the guard refused it: none of its (compensatory) data was judged, and the game said why
    during = [c for c in data["cycles"] if _overlap(c["t_start"], c["t_end"], t_intruder, t_back) > 0]
    assert all(c["verdict"] not in JUDGED for c in during), during
    assert all(c["verdict"] != "compensatory" for c in data["cycles"]), data["cycles"]
    # the stream guard refused the intruder's samples, and the game said so on stderr
    refused = data["stream_guard"]["refused"]
    assert any(counts.get("foreign_device", 0) > 0 for counts in refused.values()), data["stream_guard"]
    assert "another device" in scenario["stderr"] or "different device" in scenario["stderr"]


@pytest.mark.slow
def test_a_device_lost_longer_than_the_maximum_outage_ends_the_session_for_that_fault(scenario):
    data = scenario["data"]
    assert scenario["rc"] == 4, scenario["stderr"][-2000:]
    assert data["complete"] is False
    assert data["reason"].startswith(f"device lost: no samples for {MAX_OUTAGE_S:g} s (the maximum outage)")
    assert "error: session cut short: device lost: no samples for" in scenario["stderr"]
    assert "Traceback" not in scenario["stderr"]
