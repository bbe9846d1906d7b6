"""``evaluate inertial --source replay DIR``: a recorded session evaluates to exactly the
figures of the live (simulated) run it recorded; faults and missing truth."""
import argparse
import json

import numpy as np
import pytest

from tracking.evaluation import cli
from tracking.evaluation.inertial.runs import evaluate_subject
from tracking.evaluation.inertial.sessions import SessionSpec
from tracking.evaluation.inertial.summary import summarise

SPEC = SessionSpec(subject="S3", seed=0, duration=45.0, sensitivity=False)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    from tracking.truth.end_effector import write_truth
    from tracking.sources.recorder import record
    from tracking.sim.source import SimulatedSource

    out = tmp_path_factory.mktemp("rec") / "session"
    src = SimulatedSource("S3", "paper", seed=0, duration=45.0)
    record(src, out, truth_writer=lambda d: write_truth(src.truth, d))
    return out


def _parse(argv):
    p = argparse.ArgumentParser()
    cli.add_arguments(p)
    return p.parse_args(argv)


@pytest.mark.slow
def test_a_replayed_session_evaluates_to_the_live_result(recorded):
    live = evaluate_subject(SPEC)
    replay = evaluate_subject(SessionSpec(source=("replay", str(recorded)), sensitivity=False))
    assert replay.subject == "S3" and replay.cycles == live.cycles
    assert replay.motion_start == live.motion_start
    for name in ("default", "published", "conventional"):
        a, b = live.variants[name], replay.variants[name]
        for key in ("t", "ok", "shoulder_err", "elbow_err"):
            np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=f"{name}.{key}")
        # (as JSON: NaN where a cycle had no estimate)
        assert json.dumps([v.to_dict() for v in a.verdicts]) == json.dumps([v.to_dict() for v in b.verdicts])
    assert json.dumps(summarise([replay]).headline.as_dict()) == json.dumps(summarise([live]).headline.as_dict())


@pytest.mark.slow
def test_cli_replay_with_faults_and_errors(recorded, tmp_path):
    faults = tmp_path / "faults.toml"
    faults.write_text('[[fault]]\nkind = "stall"\nstream = "imu"\nstart = 30.0\nduration = 5.0\n')
    args = _parse(["inertial", "--source", "replay", str(recorded), "--faults", str(faults), "--out",
                   str(tmp_path / "out"), "--json", str(tmp_path / "h.json"), "--no-sensitivity", "--jobs", "1"])
    assert cli.run(args) == 0
    h = json.loads((tmp_path / "h.json").read_text())
    assert h["cycles"] >= 3 and (tmp_path / "out" / "tables.md").is_file()
    # a recording without truth cannot be evaluated
    from tracking.sources.recorder import record
    from tracking.sources.replay import ReplaySource

    bare = tmp_path / "bare"
    record(ReplaySource(recorded), bare)
    with pytest.raises(ValueError, match="no truth to compare with"):
        cli.run(_parse(["inertial", "--source", "replay", str(bare), "--out", str(tmp_path / "o2")]))
    with pytest.raises(ValueError, match="--source: expected one of"):
        cli.run(_parse(["inertial", "--source", "tape", "--out", str(tmp_path / "o3")]))
