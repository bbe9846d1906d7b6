"""The heading-offset method on a short slice of the real BROAD trial in shared/data."""
import math

import numpy as np
import pytest

from conftest import SHARED
from tracking.evaluation.broad import evaluate_trial, load_broad, robot_from_optical

TRIAL = SHARED / "data" / "broad" / "10_undisturbed_slow_translation_A.hdf5"
pytestmark = pytest.mark.skipif(not TRIAL.is_file(), reason="BROAD trial not present")


@pytest.fixture(scope="module")
def data():
    return load_broad(TRIAL)


def _slice(d, t0, t1):
    m = (d["t"] >= t0) & (d["t"] < t1)
    out = {k: (v[m] if isinstance(v, np.ndarray) and len(v) == len(m) else v) for k, v in d.items()}
    out["t"] = out["t"] - t0
    return out


def test_the_file_is_read_as_the_readme_says(data):
    assert data["rate"] == pytest.approx(285.714, abs=1e-3)
    assert len(data["t"]) == 55409
    assert np.isnan(data["opt_pos"]).any(axis=1).sum() == 42


def test_optical_positions_become_25hz_robot_samples_rotated_about_z(data):
    t, p = robot_from_optical(data["t"], data["opt_pos"], math.radians(90.0))
    assert np.all(np.isfinite(p))
    assert np.median(np.diff(t)) == pytest.approx(0.04)
    k = np.searchsorted(data["t"], t[100])
    ok = np.isfinite(data["opt_pos"][k])
    if ok.all():
        x, y, z = data["opt_pos"][k]
        assert np.allclose(p[100], [-y, x, z], atol=5e-3)


def test_known_rotation_recovered_on_a_slice(data):
    sl = _slice(data, 25.0, 95.0)
    res = evaluate_trial(sl, rotate_deg=137.0)
    c = res.counts
    assert c.windows >= 8
    assert res.heading_error_deg.median < 0.75
    assert res.heading_error_deg.p90 < 1.5
    assert res.inclination_rmse_deg < 1.0
    # the counts describe one set of windows (those in the movement phase) and add up
    assert c.windows + c.windows_skipped + c.windows_accepted_unscored == c.windows_evaluated
    assert sum(c.window_verdicts.values()) == c.windows_evaluated
    assert c.window_verdicts.get("accepted", 0) >= c.windows
    # the JSON of evaluate broad keeps the counts at the top level
    back = res.as_dict()
    assert back["windows"] == c.windows and back["heading_error_deg"]["median"] == res.heading_error_deg.median
    assert list(back)[:4] == ["trial", "method", "rotate_deg", "heading_error_deg"] and "counts" not in back


def test_window_counts_add_up_and_keep_outside_updates_apart():
    from dataclasses import asdict

    from tracking.evaluation.broad import window_counts
    from tracking.inertial.heading import WindowResult

    ws = [WindowResult(2.0, "no_motion"), WindowResult(10.0, "accepted", offset=None),
          WindowResult(14.0, "accepted", offset=0.1), WindowResult(18.0, "low_excitation"),
          WindowResult(22.0, "accepted", offset=0.2), WindowResult(40.0, "accepted", offset=0.2)]
    c = window_counts(ws, 5.0, 30.0)
    assert asdict(c) == {"windows": 2, "windows_skipped": 1, "windows_accepted_unscored": 1, "windows_evaluated": 4,
                 "window_verdicts": {"accepted": 3, "low_excitation": 1}, "windows_outside_movement": 2}


def test_windows_without_horizontal_excitation_are_skipped(data):
    sl = _slice(data, 25.0, 75.0)
    pos = sl["opt_pos"].copy()
    # keep only the vertical part of the motion (plus a large vertical excursion): the
    # joint leaves the 10-cm sphere but the horizontal accelerations carry no heading
    pos[:, 0] = np.nanmean(pos[:, 0])
    pos[:, 1] = np.nanmean(pos[:, 1])
    pos[:, 2] = pos[:, 2] + 0.15 * np.sin(2 * np.pi * sl["t"] / 3.0)
    sl["opt_pos"] = pos
    c = evaluate_trial(sl, rotate_deg=137.0).counts
    assert c.windows == 0
    assert c.window_verdicts.get("low_excitation", 0) + c.window_verdicts.get("incoherent", 0) >= 5


def test_bad_files_give_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        load_broad(tmp_path / "missing.hdf5")
    bad = tmp_path / "bad.hdf5"
    bad.write_bytes(b"not hdf5")
    with pytest.raises(ValueError, match="not a readable HDF5"):
        load_broad(bad)
    import h5py

    f = tmp_path / "partial.hdf5"
    with h5py.File(f, "w") as h:
        h["imu_gyr"] = np.zeros((10, 3))
    with pytest.raises(ValueError, match="missing datasets"):
        load_broad(f)
