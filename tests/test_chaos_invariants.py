"""The chaos test's invariants on synthetic run outputs: a sound run keeps them all, and
each way a run can go wrong breaks exactly the invariant that names it."""
import math
from dataclasses import replace

import pytest

from chaos.live import device_label, emulator_errors
from chaos.output import RunOutput, read_session_file
from chaos.invariants import check, cycle_counts, foreign_periods, misjudged
from tracking.truth.cycles import Cycle, write_cycles


def _cycle(index, verdict, truth="proper", t0=None):
    t0 = 20.0 + 5.0 * index if t0 is None else t0
    c = {"index": index, "t_start": t0, "t_end": t0 + 4.6, "verdict": verdict, "reason": "..."}
    if truth is not None:
        c["truth_label"] = truth
    return c


def _session(cycles, complete=True, reason=None, duration_s=30.0):
    return {"format": "rehab-game-session/1", "cycles": cycles, "complete": complete, "reason": reason,
            "duration_s": duration_s, "counts": {}, "settings": {}}


def _sound(**kw) -> RunOutput:
    cycles = [_cycle(1, "proper"), _cycle(2, "compensatory", "compensatory"), _cycle(3, "unjudged"),
              _cycle(4, "compensatory", "transition"), _cycle(5, "proper", None)]
    out = RunOutput(index=3, kind="sim", planned_play_s=30.0, returncode=0, stderr="", session=_session(cycles))
    return replace(out, **kw)


def _broken(out):
    return sorted({v.invariant for v in check(out)})


def test_a_sound_run_keeps_every_invariant():
    out = _sound()
    assert check(out) == []
    assert cycle_counts(out) == (4, 1)  # transition and unlabelled cycles are judged, just not compared


def test_a_judged_cycle_against_its_truth_label_breaks_the_verdicts():
    out = _sound()
    out.session["cycles"].append(_cycle(6, "compensatory", "proper"))
    assert _broken(out) == ["verdicts"]
    assert [c["index"] for c in misjudged(out)] == [6]
    assert "1 of 3 judged cycles wrong: cycle 6 (50.0-54.6 s) compensatory for proper" in str(check(out)[0])
    out.session["cycles"][-1]["verdict"] = "unjudged"  # not judging a cycle is never wrong
    assert check(out) == []


def test_a_live_run_compares_every_cycle_with_the_devices_one_behaviour():
    cycles = [_cycle(1, "proper", None), _cycle(2, "compensatory", None), _cycle(3, "unjudged", None)]
    live = RunOutput(0, "lsl", 15.0, 0, "", session=_session(cycles, duration_s=15.0), device_label="proper")
    assert [c["index"] for c in misjudged(live)] == [2]
    assert misjudged(replace(live, device_label="compensatory")) == [cycles[0]]
    assert misjudged(replace(live, device_label=None)) == []  # no truth: nothing compared


@pytest.mark.parametrize("change, invariant", [
    (dict(stderr="Traceback (most recent call last):\n  File ...\nIndexError: too many indices\n",
          returncode=1, session=None, session_error="no session.json in /x/game"), ["crash", "record"]),
    (dict(returncode=None, timed_out=True), ["crash"]),
    (dict(error_log="Traceback (most recent call last):\n  ...\nIndexError: too many indices\n", returncode=4,
          session=_session([], complete=False, reason="IndexError: too many indices")), ["crash"]),
    (dict(returncode=-11), ["crash"]),
    (dict(returncode=0, session=None, session_error="no session.json in /x/game"), ["record"]),
    (dict(session={"format": "something else"}), ["record", "silent_end"]),
    (dict(emulator_errors=["device-1: traceback: OSError"]), ["emulator"]),
])
def test_each_failure_breaks_its_invariant(change, invariant):
    assert _broken(_sound(**change)) == invariant


def test_a_live_session_outlasts_device_outages_shorter_than_the_game_waits():
    outages = (("restart at 29.6 s for 11.0 s (the game ended 5.6 s into it)", 11.0),)
    silent = _sound(outages=outages)
    silent.session.update(duration_s=3.7)  # "complete" after 5 s of silence
    assert _broken(silent) == ["outage", "silent_end"]
    gave_up = _sound(outages=outages, returncode=2, stderr="error: calibration: the source ended after 34 s\n")
    gave_up.session.update(complete=False, reason="the game stopped during calibration")
    assert _broken(gave_up) == ["crash", "outage"]
    assert "after device outages it must outlast: restart at 29.6 s" in str(check(gave_up)[1])
    assert check(_sound(outages=outages)) == []  # waited, came back, played to the end
    long = _sound(outages=(("restart at 20.0 s for 130.0 s", 130.0),), returncode=3)
    long.session.update(complete=False, reason="device lost for 120 s")
    assert check(long) == []  # an outage longer than the game waits may end it


def test_a_session_cut_short_must_say_so_and_why():
    short = _sound()
    short.session["duration_s"] = 3.7  # of 30 s planned, yet "complete"
    assert _broken(short) == ["silent_end"]
    assert "complete: true after 3.7 s of the planned 30 s of play" in str(check(short)[0])
    short.session.update(complete=False, reason="imu: clock 1e9 s ahead for 120 s: session ended")
    lasting = ("time_jump(imu 4.5+infs 1e+09)",)
    assert _broken(replace(short, returncode=3, lasting_faults=lasting)) == []
    short.session.update(reason="")
    assert _broken(replace(short, returncode=3, lasting_faults=lasting)) == ["silent_end"]
    nearly = _sound()
    nearly.session["duration_s"] = 29.5  # within the tolerance of the play's end
    assert check(nearly) == []


def test_the_exit_status_says_how_the_session_ended():
    assert _broken(_sound(returncode=2)) == ["crash", "exit_status"]
    cut = _sound(lasting_faults=("time_jump(robot 4.5+infs -1e+09)",))
    cut.session.update(complete=False, reason="robot: no valid sample for 120 s")
    assert _broken(cut) == ["exit_status"]  # exit 0 for a session a fault ended
    assert check(replace(cut, returncode=2)) == []


def test_giving_up_on_a_fault_the_session_should_outlast_is_a_crash():
    gave_up = _sound(returncode=2, stderr="RuntimeWarning: overflow\nerror: array must not contain infs or NaNs\n")
    gave_up.session.update(complete=False, reason="the game stopped during calibration")
    assert [str(v) for v in check(gave_up)] == [
        "crash: exit status 2 under faults it should outlast: error: array must not contain infs or NaNs"]
    assert check(replace(gave_up, lasting_faults=("time_jump(imu 4.5+infs 1e+09)",))) == []


def test_session_file_reading_says_why_there_is_none(tmp_path):
    assert read_session_file(tmp_path) == (None, f"no session.json in {tmp_path}")
    (tmp_path / "session.json").write_text('{"format": "rehab-game-session/1", "cyc')
    data, why = read_session_file(tmp_path)
    assert data is None and "unreadable" in why
    (tmp_path / "session.json").write_text('{"format": "rehab-game-session/1", "cycles": []}')
    assert read_session_file(tmp_path) == ({"format": "rehab-game-session/1", "cycles": []}, None)


def test_the_devices_label_is_the_one_label_of_its_truth_files(tmp_path):
    for name, labels in (("device-1", ["proper", "proper"]), ("device-2", ["proper"]),
                         ("foreign-1", ["compensatory"])):  # the foreign device's truth is not the device's
        (tmp_path / name / "truth").mkdir(parents=True)
        write_cycles(tmp_path / name / "truth" / "cycles.csv",
                     [Cycle(i, 4.6 * i, 4.6 * (i + 1), lab, 0.0, 0.0) for i, lab in enumerate(labels)])
    assert device_label(tmp_path) == "proper"
    write_cycles(tmp_path / "device-2" / "truth" / "cycles.csv", [Cycle(0, 0.0, 4.6, "transition", 0.0, 0.0)])
    assert device_label(tmp_path) is None  # two behaviours: no single truth
    assert device_label(tmp_path / "nothing") is None


def test_an_emulator_failing_by_itself_is_reported_but_not_one_the_run_killed(tmp_path):
    class Proc:
        returncode = 1

    class Emu:
        folder = tmp_path / "device-1"
        proc = Proc()
        killed = False

        def stderr_text(self):
            return "Traceback (most recent call last):\n  ...\nOSError: no route\n"

    assert emulator_errors(Emu()) == ["device-1: traceback: OSError: no route", "device-1: exit status 1"]
    Emu.killed, Proc.returncode = True, -9
    Emu.stderr_text = lambda self: ""
    assert emulator_errors(Emu()) == []


def _ident(session, source=None):
    return {"name": "S-robot", "source_id": f"{source or 'S'}/robot", "hostname": "vm", "device_session": session,
            "uid": session + "-uid"}


def test_foreign_periods_are_the_connections_to_another_outlet_than_the_first():
    events = [{"t": 0.0, "stream": "robot", "status": "ok", "identity": _ident("S")},
              {"t": 10.0, "stream": "robot", "status": "lost"},
              {"t": 15.0, "stream": "robot", "status": "ok", "identity": _ident("X")},
              {"t": 22.0, "stream": "robot", "status": "lost"},
              {"t": 30.0, "stream": "robot", "status": "ok", "identity": {**_ident("S"), "uid": "restarted"}},
              {"t": 40.0, "stream": "robot", "status": "ok", "identity": _ident("S", source="S-foreign")}]
    assert foreign_periods(events) == [("robot", 15.0, 22.0, "device_session X"),
                                       ("robot", 40.0, math.inf, "source_id S-foreign/robot")]
    assert foreign_periods([{"t": 0.0, "stream": "imu", "status": "ok"}]) == []  # no identities (replay, sim)


def test_tracking_or_judging_a_foreign_devices_data_breaks_foreign():
    events = [{"t": 0.0, "stream": "robot", "status": "ok", "identity": _ident("S")},
              {"t": 30.0, "stream": "robot", "status": "ok", "identity": _ident("X")},
              {"t": 45.0, "stream": "robot", "status": "lost"}]
    session = _session([_cycle(1, "proper", None, t0=21.0), _cycle(2, "unjudged", None, t0=33.0)],
                       duration_s=15.0)
    session["stream_events"] = events
    refused = [(20.0 + 0.5 * k, "ok") for k in range(20)] + [(30.0 + 0.5 * k, "lost") for k in range(30)]
    out = RunOutput(0, "lsl", 15.0, 0, "", session=session, device_label="proper",
                    states=tuple(refused[:22]) + ((31.2, "ok"),) + tuple(refused[22:]))
    assert [str(v) for v in check(out)] == [
        "foreign: tracked another device: 1 states not lost, 0 cycles judged while connected to "
        "device_session X from 30.0 s"]
    assert check(replace(out, states=tuple(refused))) == []  # waited for its device: lost throughout
    session["cycles"][1]["verdict"] = "compensatory"  # a cycle judged on the foreign data: wrong, and foreign
    assert [v.invariant for v in check(replace(out, states=tuple(refused)))] == ["verdicts", "foreign"]
    assert "0 states not lost, 1 cycles judged" in str(check(replace(out, states=tuple(refused)))[1])
