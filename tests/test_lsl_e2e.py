"""End to end over loopback: the device emulator in one process, the headless game with
``--source lsl`` in another; every judged cycle's verdict matches the truth the emulator
wrote, and the game's Markers stream (``rehab-game-events``), received here, published
every verdict of session.json. Real time (1.5 and 2.5 min), so marked slow:
``python -m pytest -m slow``."""
import json
import os
import subprocess
import sys
import threading
import uuid
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}


def _overlap(a0, a1, b0, b1):
    return min(a1, b1) - max(a0, b0)


def _live_session(tmp_path, profile, duration, faults=None):
    session = f"e2e-{uuid.uuid4().hex[:8]}"
    emu_dir, game_dir = tmp_path / "emu", tmp_path / "game"
    publish = [sys.executable, "main.py", "publish", "--subject", "S1", "--profile", profile, "--duration",
               str(duration), "--out", str(emu_dir), "--session", session, "--wait", "60"]
    if faults:
        (tmp_path / "faults.toml").write_text(faults)
        publish += ["--faults", str(tmp_path / "faults.toml")]
    emulator = subprocess.Popen(publish, cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    markers: list[str] = []
    stop = threading.Event()
    listener = threading.Thread(target=_receive_game_events, args=(f"{session}-robot", markers, stop), daemon=True)
    listener.start()
    try:
        game = subprocess.run([sys.executable, "main.py", "play", "--headless", "--no-3d", "--source", "lsl",
                               "--lsl-source-id", session, "--lsl-timeout", "30", "--out", str(game_dir),
                               "--duration", str(duration)],  # live play would run the level's cycles
                              cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=duration + 120)
    finally:
        emu_out, _ = emulator.communicate(timeout=duration + 120)
        stop.set()
        listener.join(timeout=10)
    assert game.returncode == 0, game.stderr[-2000:]
    assert emulator.returncode == 0, emu_out[-2000:]
    from tracking.truth.end_effector import read_truth

    session_data = json.loads((game_dir / "session.json").read_text())
    _check_published(session_data, markers)
    clock = session_data["clock"]  # what maps the raw LSL stamps onto the samples' times
    assert clock["origin_local_s"] is not None and {o["stream"] for o in clock["offsets"]} >= {"imu", "robot"}
    return session_data, read_truth(emu_dir)


def _receive_game_events(device: str, markers: list, stop: threading.Event) -> None:
    """Collect the markers of the game's rehab-game-events stream that follows ``device``
    until ``game-end`` (or ``stop``), as LabRecorder would record them."""
    import pylsl

    from game.events import STREAM_NAME

    inlet = None
    while inlet is None and not stop.is_set():
        found = [s for s in pylsl.resolve_byprop("name", STREAM_NAME, timeout=0.5)
                 if s.source_id() == f"{STREAM_NAME}/{device}"]
        if found:
            inlet = pylsl.StreamInlet(found[0])
            inlet.open_stream(timeout=5.0)
    while inlet is not None and not stop.is_set():
        sample, _ = inlet.pull_sample(timeout=0.2)
        if sample:
            markers.append(sample[0])
            if sample[0].startswith("game-end"):
                return


def _check_published(session: dict, markers: list[str]) -> None:
    """Every cycle verdict of session.json came as a cycle-verdict marker with the same
    fraction outside and maximal displacement; the calibration and the end came too."""
    from game.events import parse_event

    events = [parse_event(m) for m in markers]
    kinds = [k for k, _ in events]
    assert "calibration-done" in kinds and kinds[-1] == "game-end", kinds[:5]
    published = {int(f["cycle"]): f for k, f in events if k == "cycle-verdict"}
    assert session["cycles"], "no cycles"
    for c in session["cycles"]:
        f = published.get(c["index"])
        assert f is not None and f["verdict"] == c["verdict"], (c["index"], f)
        assert float(f["fraction_outside"]) == pytest.approx(c["fraction_outside"], abs=1e-9)
        if c["max_displacement_m"] is not None:
            assert float(f["max_displacement_m"]) == pytest.approx(c["max_displacement_m"], abs=1e-9)


def _check_verdicts(session, truth) -> dict:
    """Every judged cycle's verdict equals the label of the truth cycle it covers
    (transition cycles excepted); returns the judged counts."""
    judged = {"proper": 0, "compensatory": 0}
    for c in session["cycles"]:
        if c["verdict"] not in judged or c["t_end"] > truth.cycles[-1].t_end + 0.5:
            continue  # (a cycle cut by the session's end has no truth cycle)
        best = max(truth.cycles, key=lambda k: _overlap(k.t_start, k.t_end, c["t_start"], c["t_end"]))
        assert _overlap(best.t_start, best.t_end, c["t_start"], c["t_end"]) > 0.5 * (c["t_end"] - c["t_start"])
        if best.label == "transition":
            continue  # either verdict is right while the compensation grows
        assert c["verdict"] == best.label, (c, best)
        judged[c["verdict"]] += 1
    return judged


@pytest.mark.slow
def test_live_game_verdicts_match_the_emulators_truth(tmp_path):
    # transition: 30 s proper (the game calibrates over the first ~20 s), 90 s of growing
    # compensation, 30 s compensatory
    session, truth = _live_session(tmp_path, "transition", 150.0)
    judged = _check_verdicts(session, truth)
    assert judged["proper"] >= 1 and judged["compensatory"] >= 2, judged


@pytest.mark.slow
def test_live_game_with_the_imu_stalled_for_5_s_judges_no_cycle_it_could_not_see(tmp_path):
    stall = (40.0, 45.0)
    session, truth = _live_session(tmp_path, "transition", 90.0, faults=f'[[fault]]\nkind = "stall"\nstream = "imu"\n'
                                                           f'start = {stall[0]}\nend = {stall[1]}\n')
    # a cycle the game saw for less than half its time (min_usable) is not judged, not guessed
    blind = [c for c in session["cycles"]
             if _overlap(c["t_start"], c["t_end"], *stall) > 0.5 * (c["t_end"] - c["t_start"])]
    assert blind and all(c["verdict"] == "unjudged" for c in blind), blind
    assert all("available for only" in c["reason"] for c in session["cycles"] if c["verdict"] == "unjudged")
    later = [c for c in session["cycles"] if c["t_start"] > stall[1] + 10.0]
    assert any(c["verdict"] in ("proper", "compensatory") for c in later)  # tracking came back
    _check_verdicts(session, truth)  # and what was judged is right
