"""--source sim | replay PATH | lsl: parsing, and the sources it opens (with --faults, --record)."""
import argparse

import numpy as np
import pytest

from tracking.hal import ImuSample
from tracking.sources.faults import FaultySource
from tracking.sources.recorder import TeeSource, record
from tracking.sources.replay import ReplaySource
from tracking.sources.select import add_source_arguments, open_source, parse_source_spec
from tracking.sources.synthetic import SyntheticSource


def _args(argv):
    p = argparse.ArgumentParser()
    add_source_arguments(p)
    return p.parse_args(argv)


def test_source_spec_parsing_and_errors():
    assert parse_source_spec(["replay", "runs/x"]) == ("replay", "runs/x")
    assert parse_source_spec("replay runs/x y") == ("replay", "runs/x y")
    assert parse_source_spec("lsl") == ("lsl", None)
    assert _args([]).source == ["sim"]
    with pytest.raises(ValueError, match="expected one of sim, replay, lsl"):
        parse_source_spec(["camera"])
    with pytest.raises(ValueError, match="--source replay: expected exactly one recording folder"):
        parse_source_spec(["replay"])
    with pytest.raises(ValueError, match="--source sim: takes no path"):
        parse_source_spec(["sim", "x"])


def test_replay_with_faults_and_record_opens_the_wrapped_source(tmp_path):
    record(SyntheticSource(1.0), tmp_path / "rec")
    faults = tmp_path / "f.toml"
    faults.write_text('[[fault]]\nkind = "nan"\nstream = "imu"\nstart = 0.5\n')
    args = _args(["--source", "replay", str(tmp_path / "rec"), "--faults", str(faults),
                  "--record", str(tmp_path / "again")])
    src = open_source(args.source, args)
    assert isinstance(src, TeeSource) and isinstance(src.source, FaultySource)
    assert isinstance(src.source.source, ReplaySource)
    seen = list(src)
    src.close()
    nan_imu = [s for s in seen if isinstance(s, ImuSample) and np.isnan(s.gyr).all()]
    assert len(nan_imu) == 50 and min(s.t for s in nan_imu) == 0.5
    again = list(ReplaySource(tmp_path / "again"))  # what the consumer got, faults included
    assert len(again) == len(seen) and sum(isinstance(s, ImuSample) and np.isnan(s.gyr).all() for s in again) == 50


def test_record_command_keeps_the_simulation_truth_and_replay_offers_it(tmp_path):
    from tracking.sources import cli_record

    p = argparse.ArgumentParser()
    cli_record.add_arguments(p)
    assert cli_record.run(p.parse_args(["--source", "sim", "--profile", "compensatory", "--duration", "8",
                                        "--out", str(tmp_path / "sim")])) == 0
    first = ReplaySource(tmp_path / "sim")
    from tracking.sim.source import SimulatedSource

    sim = SimulatedSource("S1", "compensatory", duration=8.0)
    assert first.truth is not None and first.truth.cycles == sim.truth.cycles
    assert np.array_equal(first.truth.shoulder, sim.truth.shoulder)
    assert cli_record.run(p.parse_args(["--source", "replay", str(tmp_path / "sim"), "--out",
                                        str(tmp_path / "copy")])) == 0
    copy = ReplaySource(tmp_path / "copy")
    assert copy.counts == first.counts and np.array_equal(copy.truth.t, first.truth.t)
    assert ReplaySource(tmp_path / "sim").info == copy.info
