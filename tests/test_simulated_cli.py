"""simulate command: records sensors + truth; replay returns the identical samples."""
import argparse

import numpy as np
import pytest

from tracking.hal import ImuSample, RobotSample
from tracking.sources import cli_simulate as cli
from tracking.truth.end_effector import read_truth

pytest.importorskip("tracking.sim.patient")


def parse(*argv):
    p = argparse.ArgumentParser()
    cli.add_arguments(p)
    return p.parse_args(list(argv))


def test_simulate_records_sensors_and_truth(tmp_path, capsys):
    from tracking.sources.replay import ReplaySource
    from tracking.sim.source import SimulatedSource

    out = tmp_path / "rec"
    assert cli.run(parse("--subject", "S2", "--profile", "proper", "--duration", "12", "--seed", "3",
                         "--arm", "left", "--out", str(out))) == 0
    line = capsys.readouterr().out.strip()
    assert line.count("\n") == 0 and "samples imu 1199, robot 299" in line and "cycles" in line
    assert "median shoulder displacement" in line and "left arm" in line
    truth = read_truth(out)
    assert len(truth.t) == 1199 and truth.cycles and truth.meta["arm_side"] == "left"
    replay = ReplaySource(out)
    assert replay.info == SimulatedSource("S2", "proper", seed=3, duration=12.0, arm_side="left").info
    fresh = list(SimulatedSource("S2", "proper", seed=3, duration=12.0, arm_side="left"))
    back = list(replay)
    assert len(back) == len(fresh)
    for a, b in zip(fresh, back):
        assert type(a) is type(b) and a.t == b.t
        if isinstance(a, ImuSample):
            assert np.array_equal(a.gyr, b.gyr) and np.array_equal(a.acc, b.acc)
        else:
            assert isinstance(a, RobotSample)
            assert np.array_equal(a.elbow, b.elbow) and np.array_equal(a.deflection, b.deflection)
    replay.close()


def test_simulate_rejects_bad_input(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot.noise]\nlength_std_m = -1\n")
    with pytest.raises(ValueError, match="bad.toml.*robot.noise.length_std_m"):
        cli.run(parse("--sensor-file", str(bad), "--out", str(tmp_path / "x"), "--duration", "5"))
    with pytest.raises(ValueError, match="seed"):
        cli.run(parse("--seed", "-2", "--out", str(tmp_path / "y")))


@pytest.mark.slow
def test_whole_paper_session_records_and_reads_back(tmp_path, capsys):
    from tracking.sources.replay import ReplaySource

    out = tmp_path / "paper"
    assert cli.run(parse("--subject", "S4", "--profile", "paper", "--seed", "1", "--out", str(out))) == 0
    assert "compensatory" in capsys.readouterr().out
    truth = read_truth(out)
    replay = ReplaySource(out)
    n_imu = sum(1 for s in replay if isinstance(s, ImuSample))
    assert n_imu == len(truth.t) > 40000
    labels = {c.label for c in truth.cycles}
    assert {"proper", "compensatory"} <= labels
