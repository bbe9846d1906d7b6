"""Calibration plausibility (issue 11, case 7): after tracking converged, the shoulder it
tracks is compared with the device's nominal shoulder, and the side on which the elbow
moves with the device's arm side; on a mismatch no cycle is judged, the therapist is asked
to recalibrate, and session.json says why."""
import dataclasses

import numpy as np
import pytest

from game.calibration_phase import MAX_SHOULDER_MISMATCH_M, Calibration
from game.runner import SessionRunner
from game.session import no_cycles_reason
from game.settings import PatientSettings
from tracking.hal import ListSource
from tracking.level import load_level
from tracking.state import CONVERGING, OK, TrackingState

NOMINAL = np.array([0.06, -0.18, 0.92])


def states(shoulder_offset, elbow_dx, n=200, rate=25.0):
    """A calibration's states: the shoulder at NOMINAL + offset, the elbow 25 cm below it and
    ``elbow_dx`` m to the side (x), converging, then OK at the last one."""
    out = []
    for k in range(n):
        sh = NOMINAL + np.asarray(shoulder_offset, float)
        out.append(TrackingState(t=k / rate, shoulder=sh, elbow=sh + [elbow_dx, 0.05, -0.25], hand=sh + [0, 0.3, -0.1],
                                 status=OK if k == n - 1 else CONVERGING, convergence=k / n))
    return out


def calibrate(arm_side, shoulder_offset=(0.0, 0.0, 0.0), elbow_dx=0.05):
    cal = Calibration(NOMINAL, hold_s=1.0, arm_side=arm_side)
    for st in states(shoulder_offset, elbow_dx):
        cal.update(st)
    return cal


def test_consistent_calibration_is_done():
    assert calibrate("right").done and calibrate("left", elbow_dx=-0.05).done
    # a leaning patient (20 cm) still calibrates: compensation is judged in play, not here
    assert calibrate("right", shoulder_offset=(0.0, 0.2, 0.0)).done


def test_shoulder_far_from_the_nominal_one_is_implausible():
    cal = calibrate("right", shoulder_offset=(0.0, -1.4, 0.0))
    assert not cal.done and cal.step == "implausible"
    assert "tracked shoulder is 140 cm from the nominal shoulder" in cal.problem
    assert calibrate("right", shoulder_offset=(0.0, MAX_SHOULDER_MISMATCH_M + 0.01, 0.0)).step == "implausible"


def test_elbow_on_the_other_side_is_the_other_arm():
    cal = calibrate("left", elbow_dx=0.05)
    assert cal.step == "implausible"
    assert "to the right of the shoulder, as a right arm does, but the device says arm_side = left" in cal.problem
    assert calibrate("right", elbow_dx=-0.05).step == "implausible"


@pytest.fixture(scope="module")
def recorded():
    from tracking.sim.source import SimulatedSource

    src = SimulatedSource("S1", "proper", seed=2, duration=45.0)
    return src.info, list(src)


def run_calibration(info, samples, tmp_path):
    r = SessionRunner(ListSource(info, samples), PatientSettings(), load_level("rectangle"), out_dir=tmp_path)
    t = 0.0
    while not r.exhausted and r.exercise is None and r.calibration.problem is None:
        t += 0.5
        r.advance_to(t)
    return r


@pytest.mark.parametrize("change, expected", [
    (lambda i: dataclasses.replace(i, nominal_shoulder=tuple(np.add(i.nominal_shoulder, [0.0, 1.4, 0.0]))),
     "tracked shoulder is 1"),
    (lambda i: dataclasses.replace(i, arm_side="left"), "but the device says arm_side = left"),
])
def test_wrong_device_metadata_stops_before_any_cycle_is_judged(recorded, tmp_path, change, expected):
    """Before: a nominal shoulder 1.4 m away made every cycle 'compensatory at 136 cm'; a
    left arm_side with right-arm data mirrored the path away, 0 cycles, exit 0."""
    info, samples = recorded
    good = run_calibration(info, samples, tmp_path / "good")
    assert good.exercise is not None and good.calibration.problem is None
    r = run_calibration(change(info), samples, tmp_path / "bad")
    assert r.exercise is None and expected in r.calibration.problem
    data = r.close(f"calibration implausible: {r.calibration.problem}")
    assert data["cycles"] == [] and data["calibration"]["problem"] == r.calibration.problem
    assert "the calibration is implausible" in no_cycles_reason(data)
