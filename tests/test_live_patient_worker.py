"""The live virtual patient in a worker process: the readings of the in-process source for
the same inputs, a dead or stalled worker reported as a lost device, and a clean end."""
from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from tracking.hal import StreamState, live_source
from tracking.sim import live_patient_worker as lpw
from tracking.sim.live_patient import LivePatientSource
from tracking.sim.live_patient_worker import LivePatientProcess, open_live_patient

pytestmark = pytest.mark.slow  # each test forks a worker process


def inputs(source, seconds: float, start: float = 0.0):
    """Game-step inputs (every 10 ms): the hand along the path, a jump, a lean."""
    path = source.path
    for k in range(int(round(start / 0.01)) + 1, int(round((start + seconds) / 0.01)) + 1):
        t = 0.01 * k
        target = path.point_at(t / 5.0) + (np.array([0.05, 0.0, 0.0]) if 150 <= k < 160 else 0.0)
        yield t, (None if k % 7 == 0 else target), 120 <= k < 240


def in_process(seconds: float):
    """The in-process source read as a paced feed reads it: after each input, what it made."""
    from tracking.sim.live_patient import chunk_samples

    src = LivePatientSource("S1", "rectangle", seed=2)
    out = []
    for t, target, lean in inputs(src, seconds):
        src.push_input(t, target, lean)
        for chunk in src.take_chunks():
            out += chunk_samples(chunk)
    return out, src.truth


def polled(patient, seconds: float, start: float = 0.0, until=None):
    out = []
    for t, target, lean in inputs(patient, seconds, start):
        patient.push_input(t, target, lean)
        out += patient.poll()
        if until is not None and until(out):
            break
    return out


def drained(patient, t_last: float, timeout_s: float = 20.0) -> list:
    """What the worker still sends (polled as the game polls, between frames) until its
    reading at t_last s is out."""
    out, t_end = [], time.monotonic() + timeout_s
    while not (out and out[-1].t >= t_last) and time.monotonic() < t_end and not patient.ended:
        out += patient.poll()
        time.sleep(0.005)
    return out


def assert_same(a, b):
    assert [type(s) for s in a] == [type(s) for s in b] and [s.t for s in a] == [s.t for s in b]
    for x, y in zip(a, b):
        for f in x.__dataclass_fields__:
            assert np.array_equal(getattr(x, f), getattr(y, f)), (x.t, f)


def test_the_worker_sends_the_in_process_readings_for_the_same_inputs():
    expected, truth = in_process(4.0)
    patient = open_live_patient("S1", "rectangle", seed=2, worker=True)
    try:
        assert isinstance(patient, LivePatientProcess) and live_source(patient) is patient
        got = polled(patient, 4.0)
        got += drained(patient, expected[-1].t)  # poll waits only for a child far behind: the last come late
        assert expected[-1].t >= 4.0 - 0.05  # readings up to the newest input less the source's shortest chunk
        assert_same(got, expected)
        assert len(truth.t) >= 396  # 100 Hz up to the last reading
        np.testing.assert_array_equal(patient.truth.t, truth.t)  # the truth of what came: no reading past it
        np.testing.assert_array_equal(patient.truth.shoulder, truth.shoulder)
        assert patient.health() == {"imu": StreamState.OK, "robot": StreamState.OK} and not patient.ended
        assert patient.info == LivePatientSource("S1", "rectangle", seed=2).info
    finally:
        patient.close()
    assert not patient.process.is_alive() and patient.ended and patient.end_reason is None


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM])
def test_a_dead_worker_is_a_lost_device_that_ends_the_source(how):
    patient = open_live_patient("S1", "rectangle", seed=2, worker=True)
    try:
        before = polled(patient, 1.0)
        os.kill(patient.process.pid, how)
        patient.process.join(5)
        after = polled(patient, 1.0, start=1.0, until=lambda out: patient.ended)
        assert patient.ended and "device lost" in patient.end_reason and str(-how) in patient.end_reason
        assert patient.health() == {"imu": StreamState.LOST, "robot": StreamState.LOST}
        assert [e.status for e in patient.events][-2:] == [StreamState.LOST] * 2
        # what it sent before it died came out in order, nothing after it
        times = [s.t for s in before + after]
        assert times == sorted(times) and len(after) <= 10
        patient.push_input(5.0, None, False)  # inputs after the end are dropped, never raise
        assert patient.poll() == []
    finally:
        patient.close()


def test_a_stalled_worker_is_reported_lost_then_back_with_the_same_readings(monkeypatch):
    monkeypatch.setattr(lpw, "STALL_S", 1.0)  # (a child starved for 0.3 s at load 20 looked stalled)
    expected, _ = in_process(3.0)
    patient = open_live_patient("S1", "rectangle", seed=2, worker=True)
    try:
        got = polled(patient, 1.0)
        os.kill(patient.process.pid, signal.SIGSTOP)
        t0 = time.monotonic()
        got += polled(patient, 1.0, start=1.0)  # 100 inputs: the game does not block on its pipe
        stalled_s = time.monotonic() - t0
        assert patient.health()["imu"] is StreamState.LOST and not patient.ended
        assert stalled_s < 10 * lpw.STALL_S  # waited once per stall, not per input
        os.kill(patient.process.pid, signal.SIGCONT)
        got += polled(patient, 1.0, start=2.0)
        t_end = time.monotonic() + 10.0
        while patient.health()["imu"] is StreamState.LOST and time.monotonic() < t_end:  # the game goes on
            got += patient.poll()
            time.sleep(0.01)
        got += drained(patient, expected[-1].t)
        assert patient.health()["imu"] is StreamState.OK
        assert [e.status for e in patient.events if e.stream == "imu"] == [StreamState.OK, StreamState.LOST,
                                                                           StreamState.OK]
        assert_same(got, expected)  # late, not lost
    finally:
        os.kill(patient.process.pid, signal.SIGCONT) if patient.process.is_alive() else None
        patient.close()


def test_a_failing_worker_ends_the_source_naming_the_error(monkeypatch, capsys):
    def broken(self, t, target, lean):
        raise RuntimeError("sensor model exploded")

    source = LivePatientSource("S1", "rectangle", seed=2)
    monkeypatch.setattr(LivePatientSource, "push_input", broken)  # inherited by the fork
    patient = LivePatientProcess(source, worker=True)
    try:
        polled(patient, 1.0, until=lambda out: patient.ended)
        assert patient.ended and "sensor model exploded" in patient.end_reason
        assert "Traceback" in capsys.readouterr().err
    finally:
        patient.close()


def test_closing_ends_the_worker_and_the_worker_ends_with_its_game():
    patient = open_live_patient("S1", "rectangle", seed=2, worker=True)
    polled(patient, 0.5)
    t0 = time.monotonic()
    patient.close()
    assert not patient.process.is_alive() and time.monotonic() - t0 < 2.0
    patient.close()  # idempotent
    # the worker's only reason to live is its command pipe: EOF when the game is gone
    orphan = open_live_patient("S1", "rectangle", seed=2, worker=True)
    orphan.push_input(0.01, None, False)  # the first input forks it
    orphan._commands.close()
    orphan.process.join(5)
    assert orphan.process.exitcode == 0
    orphan._closed = True


def test_without_a_worker_the_source_plays_inline_with_the_same_readings():
    expected, _ = in_process(2.0)
    patient = open_live_patient("S1", "rectangle", seed=2, worker=False)
    assert_same(polled(patient, 2.0), expected)
    assert patient.process is None and live_source(patient) is patient
    patient.close()
    assert patient.ended and patient.end_reason is None


def test_the_game_goes_on_when_its_live_patients_worker_dies(tmp_path):
    """Killed mid-play: the session ends for a lost device, kept, and nothing after the
    death is judged; the game shows its results."""
    import pygame

    from test_game_scenes import make_app, start_play, trace_with_mouse

    import threading

    from tracking.sim.fork_worker import can_fork_worker

    if not can_fork_worker():  # the game forks only from a process with one thread (.ci/run runs this file alone)
        pytest.skip("the game forks its worker only in a process with one thread; this one has "
                    + ", ".join(t.name for t in threading.enumerate()) + " (run this file in a process of its own)")
    app = make_app(tmp_path, scripted=False)
    try:
        start_play(app)
        assert isinstance(app.live_patient, LivePatientProcess)
        assert app.live_patient.process is not None  # the game forked the worker
        trace_with_mouse(app, 6.0)
        patient = app.live_patient
        t_death = app.runner.state.t
        os.kill(patient.process.pid, signal.SIGKILL)
        trace_with_mouse(app, 3.0)
        assert app.scene.name == "results" and app.running
        data = app.last_session
        assert not data["complete"] and "device lost" in data["reason"]
        assert all(c["t_end"] <= t_death + 0.2 for c in data["cycles"] if c["verdict"] != "unjudged")
        assert not patient.process.is_alive()
    finally:
        app.close()
        pygame.display.quit()
