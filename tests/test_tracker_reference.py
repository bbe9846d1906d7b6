"""The online inertial tracker publishes the same numbers as before its speed work (issue
17): every state, the diagnostics and the heading windows of a simulated session with
slack bursts, stalls, NaN samples and duplicates against the reference recorded by
``tests/fixtures/make_tracker_reference.py`` (main's tracker at 4208c90), to 1e-9."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from tracking.inertial.tracker import make_inertial_tracker

FIXTURES = Path(__file__).with_name("fixtures")


def _reference_module():
    spec = importlib.util.spec_from_file_location("make_tracker_reference", FIXTURES / "make_tracker_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def runs():
    ref = dict(np.load(FIXTURES / "tracker_reference.npz"))
    return ref, _reference_module().record(make_inertial_tracker)


def test_the_reference_session_exercises_every_path(runs):
    ref, _ = runs
    flags = set(",".join(ref["flags"]).split(","))
    assert {"rope_slack", "imu_lost", "robot_lost", "invalid_sample"} <= flags
    assert len(ref["gaps"]) >= 1 and (ref["window_verdict"] == "accepted").sum() >= 5


def test_states_diagnostics_and_windows_are_the_reference_to_1e9(runs):
    ref, new = runs
    assert sorted(new) == sorted(ref)
    for key in sorted(ref):
        if ref[key].dtype.kind in "US":
            np.testing.assert_array_equal(new[key], ref[key], err_msg=key)
        else:
            assert new[key].shape == ref[key].shape, key
            np.testing.assert_allclose(new[key], ref[key], rtol=0, atol=1e-9, equal_nan=True, err_msg=key)


def test_the_cached_zero_phase_lowpass_is_scipys_sosfiltfilt():
    from scipy import signal

    from tracking.inertial.joint_acceleration import butter_lowpass, lowpass

    x = np.random.default_rng(4).normal(size=(300, 3)).cumsum(axis=0)
    for n in (300, 40, 2):
        sos = butter_lowpass(2.5, 100.0, 5)
        want = signal.sosfiltfilt(sos, x[:n], axis=0, padlen=min(n - 1, 3 * (2 * len(sos) + 1)))
        np.testing.assert_array_equal(lowpass(x[:n], 100.0, 2.5, 5, zero_phase=True), want)
        np.testing.assert_array_equal(lowpass(x[:n, 0], 100.0, 2.5, 5, zero_phase=True), want[:, 0])


def test_the_joint_specific_force_is_eq1_with_numpys_cross():
    from tracking.inertial.joint_acceleration import joint_specific_force

    rng = np.random.default_rng(5)
    acc, gyr, gd, p_E = rng.normal(size=(50, 3)), rng.normal(size=(50, 3)), rng.normal(size=(50, 3)), rng.normal(size=3)
    want = acc + np.cross(gyr, np.cross(gyr, p_E)) + np.cross(gd, p_E)
    np.testing.assert_array_equal(joint_specific_force(acc, gyr, gd, p_E), want)
