"""The chaos test's schedules: run k's plan follows from the seed and k alone, every fault
kind and device event is drawn, absurd values and times are among them, and a plan's fault
file is a fault file that loads back to its faults."""
import math

import pytest

from chaos.schedule import (CALIBRATION_S, LSL_PROFILES, SENSOR_KINDS, DeviceEventKind, draw_plan, kind_ordinal,
                            run_kind)
from tracking.sources.faults import FaultKind, dump_faults, load_faults

N = 200


@pytest.fixture(scope="module")
def plans():
    return [draw_plan(3, k) for k in range(N)]


def test_a_run_is_drawn_from_the_seed_and_its_index_alone(plans):
    assert [draw_plan(3, k) for k in (57, 5, 0)] == [plans[57], plans[5], plans[0]]
    assert draw_plan(4, 5) != plans[5]
    assert len({p.describe() for p in plans}) > 0.9 * N  # schedules differ from run to run


def test_every_eighth_run_from_run_0_is_live_and_ordinals_count_each_kind():
    kinds = [run_kind(k, 8) for k in range(24)]
    assert [k for k, kind in enumerate(kinds) if kind == "lsl"] == [0, 8, 16]
    assert [kind_ordinal(k, 8) for k in range(24) if kinds[k] == "lsl"] == [0, 1, 2]
    assert [kind_ordinal(k, 8) for k in range(24) if kinds[k] == "sim"] == list(range(21))
    assert {run_kind(k, 0) for k in range(24)} == {"sim"}


def test_every_fault_kind_and_device_event_is_drawn_in_few_runs():
    # the first item of each run cycles through its kind's pool: 24 runs are 3 lsl runs (one
    # per device event) and 21 sim runs (more than the 10 sensor fault kinds)
    few = [draw_plan(11, k) for k in range(24)]
    sim_kinds = {f.kind for p in few if p.kind == "sim" for f in p.faults}
    assert sim_kinds == set(SENSOR_KINDS) == set(FaultKind) - {FaultKind.MARKER_UNSEEN}
    assert {e.kind for p in few if p.kind == "lsl" for e in p.device_events} == set(DeviceEventKind)


def test_absurd_values_and_times_are_drawn(plans):
    faults = [f for p in plans for f in p.faults]
    assert any(f.kind is FaultKind.ABSURD and abs(f.value) >= 1e300 for f in faults)
    assert any(f.kind is FaultKind.BAD_TIME and math.isinf(f.value) for f in faults)
    assert any(f.kind is FaultKind.BAD_TIME and math.isnan(f.value) for f in faults)
    assert any(f.kind is FaultKind.TIME_JUMP and abs(f.value) == 1e9 for f in faults)
    assert any(f.kind is FaultKind.NAN for f in faults)


def test_faults_fall_in_the_session_and_lsl_runs_play_one_behaviour(plans):
    for p in plans:
        for f in p.faults:
            assert 0 <= f.start < CALIBRATION_S + p.play_s and f.end > f.start
        if p.kind == "lsl":
            assert p.profile in LSL_PROFILES and p.device_events
            assert [e.t for e in p.device_events] == sorted(e.t for e in p.device_events)
            assert all(5.0 <= e.t <= p.session_s and 1.0 <= e.duration <= 15.0 for e in p.device_events)
        else:
            assert p.faults and not p.device_events


def test_the_fault_file_of_a_plan_loads_back_to_its_faults(plans, tmp_path):
    path = tmp_path / "faults.toml"
    for p in plans[:40]:
        path.write_text(p.fault_file())
        faults, seed = load_faults(path)
        assert seed == p.fault_seed and len(faults) == len(p.faults)
        assert dump_faults(faults, seed) == p.fault_file()  # (nan != nan: compare the texts)


def test_only_a_clock_broken_or_out_of_sync_for_good_is_a_fault_a_session_may_end_for():
    from dataclasses import replace

    from tracking.sources.faults import Fault

    plan = replace(draw_plan(0, 1), faults=(Fault("time_jump", "robot", 40.0, value=-1e9),
                                            Fault("time_jump", "imu", 30.0, value=0.5),
                                            Fault("time_jump", "imu", 35.0, value=0.05),   # within the skew
                                            Fault("time_jump", "*", 25.0, value=1.5),      # every clock: outlasted
                                            Fault("time_jump", "imu", 10.0, 12.0, value=1e9),
                                            Fault("stall", "*", 20.0, 30.0)))
    assert plan.lasting_faults() == ("time_jump(robot 40.0+infs -1e+09)", "time_jump(imu 30.0+infs 0.5)")


def test_a_calm_run_is_the_same_session_without_faults():
    for k in (0, 1, 9):
        rough, calm = draw_plan(5, k), draw_plan(5, k, calm=True)
        assert not calm.faults and not calm.device_events and calm.describe() == "no faults"
        assert (calm.level, calm.subject, calm.profile, calm.patient_seed, calm.play_s) == \
            (rough.level, rough.subject, rough.profile, rough.patient_seed, rough.play_s)


def test_a_negative_seed_or_index_is_refused():
    with pytest.raises(ValueError, match="non-negative"):
        draw_plan(-1, 0)


def test_the_game_plays_the_plans_session_with_its_faults(tmp_path):
    from chaos.execute import play_command

    sim = draw_plan(2, 1)
    cmd = play_command(sim, tmp_path)
    options = dict(zip(cmd, cmd[1:]))
    assert cmd[2:4] == ["play", "--headless"] and options["--exercise"] == sim.level
    assert options["--profile"] == sim.profile and options["--seed"] == str(sim.patient_seed)
    assert options["--faults"] == str(tmp_path / "faults.toml") and float(options["--duration"]) == sim.play_s
    live = play_command(draw_plan(2, 0), tmp_path, session_id="chaos2-0-abc")
    assert "--faults" not in live and "--profile" not in live  # the emulator injects, the device plays
    assert live[live.index("--source") + 1] == "lsl" and live[live.index("--lsl-source-id") + 1] == "chaos2-0-abc"


def test_a_foreign_device_takes_the_devices_stream_names_and_only_its_identity_differs():
    from chaos.live import foreign_identity

    assert foreign_identity("chaos0-16-abc", 17) == ("--device-session", "chaos0-16-abc-foreign17")
    # another source id, which the game's --lsl-source-id prefix still lets through
    option, prefix = foreign_identity("chaos0-16-abc", 18)
    assert option == "--source-id" and prefix.startswith("chaos0-16-abc")
