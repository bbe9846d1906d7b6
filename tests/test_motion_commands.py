"""simulate / evaluate with --motion: recorded motion through the commands, end to end."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import ROOT, SHARED
from tests.test_mocap import _synthetic
from tracking.compensation import CompensationThresholds
from tracking.evaluation.inertial.runs import judge_truth_cycles
from tracking.state import OK, TrackingState
from tracking.truth.cycles import Cycle

UE_ADL = SHARED / "data" / "ue_adl" / "ADL001"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "main.py", *args], cwd=ROOT, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_simulate_motion_writes_a_recording_whose_truth_is_the_trials(tmp_path):
    truth = _synthetic(tmp_path)
    out = tmp_path / "rec"
    r = _run("simulate", "--motion", str(truth["folder"]), "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "cycles 1 (proper 1)" in r.stdout
    header = json.loads((out / "truth" / "header.json").read_text())
    cycles = (out / "truth" / "cycles.csv").read_text().splitlines()
    assert len(cycles) == 2 and ",proper," in cycles[1]
    assert header["meta"]["level"] == "custom"
    # a marker file that is not one is refused naming it
    bad = tmp_path / "bad" / "x.trc"
    bad.parent.mkdir()
    bad.write_text("nothing\n")
    r = _run("simulate", "--motion", str(bad), "--out", str(tmp_path / "rec2"), "--quiet")
    assert r.returncode != 0 and "x.trc" in r.stderr and "PathFileType" in r.stderr


def _state(t: float, d: float | None) -> TrackingState:
    nominal = np.zeros(3)
    shoulder = None if d is None else np.array([d, 0.0, 0.0])
    return TrackingState(t, shoulder, None, None, nominal_shoulder=nominal, status=OK if d is not None else "lost")


def test_truth_cycles_are_judged_by_the_rule_and_unseen_ones_stay_unjudged():
    th = CompensationThresholds()
    t = np.arange(0.0, 30.0, 0.1)
    disp = np.where((t >= 10) & (t < 15), 0.15, 0.02)  # cycle 1: outside for half of it
    states = [_state(ti, None if ti >= 20 else di) for ti, di in zip(t, disp)]
    cycles = [Cycle(0, 0.0, 10.0, "proper", 0.0, 0.02), Cycle(1, 10.0, 20.0, "compensatory", 0.5, 0.15),
              Cycle(2, 20.0, 30.0, "proper", 0.0, 0.02)]
    v = judge_truth_cycles(states, cycles, th)
    assert [x.verdict for x in v] == ["proper", "compensatory", "unjudged"]
    assert v[1].fraction_outside == pytest.approx(0.5, abs=0.02)


@pytest.mark.slow
@pytest.mark.skipif(not UE_ADL.is_dir(), reason="../shared/data/ue_adl is not here")
def test_evaluate_inertial_on_the_shipped_subjects_real_motion(tmp_path):
    r = _run("evaluate", "inertial", "--motion", str(UE_ADL), "--out", str(tmp_path / "ev"), "--json",
             str(tmp_path / "ev.json"), "--no-sensitivity", "--quiet")
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "ev.json").read_text())
    assert d["shoulder_error_cm"]["proper"]["hybrid"] <= 2.0
    assert d["shoulder_error_cm"]["proper"]["hybrid"] < d["shoulder_error_cm"]["proper"]["conventional"]
    assert d["elbow_error_deg"]["proper"]["hybrid"] <= 2.0
    assert d["confusion"]["proper"]["compensatory"] == 0  # the subject does not compensate
    assert d["cycles"] >= 20
    assert "ADL001 left" in (tmp_path / "ev" / "tables.md").read_text()


@pytest.mark.slow
@pytest.mark.acceptance
@pytest.mark.skipif(not UE_ADL.is_dir(), reason="../shared/data/ue_adl is not here")
def test_with_added_lean_every_judged_cycle_is_right(tmp_path):
    """Issue 13: 12 cm of added trunk lean on half the trials; every judged cycle right, the
    leaned trials that hover at the tolerance unjudged with that reason (docs/real-motion.md)."""
    r = _run("evaluate", "inertial", "--motion", str(UE_ADL), "--lean-cm", "12", "--out", str(tmp_path / "ev"),
             "--json", str(tmp_path / "ev.json"), "--no-sensitivity", "--quiet")
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "ev.json").read_text())
    for arm, f in d["per_subject"].items():
        c = f["confusion"]
        assert c["proper"]["compensatory"] == 0 and c["compensatory"]["proper"] == 0, arm
        assert c["compensatory"]["compensatory"] >= 3, arm  # the clearly leaned trials are caught
    assert "too close to the tolerance" in (tmp_path / "ev" / "tables.md").read_text()
