"""Heading-offset estimation on a real BROAD trial (Laidig et al. 2021, doi:10.3390/data6070072).

    python main.py evaluate broad FILE.hdf5 [--rotate-deg D] [--json OUT] [--method default|published]

The trial's optical position of the IMU's rigid body, resampled to 25 Hz and rotated about
the vertical by D degrees, plays the robot's joint measurement with zero lever arm (the
"joint" is the sensor itself). The online inertial tracker runs over the IMU samples (its
6-D VQF orientation) and these robot samples; its heading offset is compared with the
true offset between the 6-D reference frame and the rotated optical frame, known from the
optical orientation: q_RI = Rz(D) q_opt q_6D^-1. Reported over the windows with
considerable motion that the estimator accepted (the offset it applies from that moment
on, against the truth at that moment); windows without horizontal excitation are counted
as skipped. A window is one heading update (every ``step_s``); the counts
(``window_counts``) are over the updates inside the movement phase of the trial:
``windows`` (scored) + ``windows_skipped`` + ``windows_accepted_unscored`` =
``windows_evaluated`` = the sum of ``window_verdicts``; updates outside it are
``windows_outside_movement``. ``inclination_rmse_deg``: angle between the vertical seen by the 6-D filter
and by the optical reference, in the sensor frame, over the movement samples.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from tracking.evaluation.metrics import to_json
from tracking.geometry.rotations import quat_conj, quat_from_yaw, quat_mul, quat_rotate, quat_yaw, wrap_angle
from tracking.hal import ImuSample, RobotSample, SourceInfo
from tracking.inertial.heading import Verdict

ROBOT_RATE = 25.0
MAX_GAP_S = 0.2  # optical gaps longer than this produce no robot samples


def load_broad(path: str | Path) -> dict:
    """The fields of a BROAD HDF5 trial as arrays, with a time vector (s)."""
    import h5py

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"BROAD trial {path}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise ValueError(f"BROAD trial {path}: not a readable HDF5 file ({e})") from None
    with f:
        need = ("imu_gyr", "imu_acc", "opt_quat", "opt_pos", "movement")
        missing = [k for k in need if k not in f]
        if missing:
            raise ValueError(f"BROAD trial {path}: missing datasets {missing} (expected {list(need)})")
        if "sampling_rate" not in f.attrs:
            raise ValueError(f"BROAD trial {path}: missing root attribute 'sampling_rate'")
        d = {k: np.asarray(f[k][:]) for k in need}
        rate = float(f.attrs["sampling_rate"])
    n = len(d["imu_gyr"])
    for k, width in (("imu_gyr", 3), ("imu_acc", 3), ("opt_quat", 4), ("opt_pos", 3)):
        if d[k].shape != (n, width):
            raise ValueError(f"BROAD trial {path}: dataset {k!r} has shape {d[k].shape}, expected ({n}, {width})")
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"BROAD trial {path}: sampling_rate {rate!r} is not a positive rate")
    if not (np.isfinite(d["imu_gyr"]).all() and np.isfinite(d["imu_acc"]).all()):
        raise ValueError(f"BROAD trial {path}: IMU data contain NaN/inf")
    d["movement"] = d["movement"].astype(bool).reshape(n)
    d["rate"] = rate
    d["t"] = np.arange(n) / rate
    return d


def robot_from_optical(t: np.ndarray, pos: np.ndarray, rotate: float, rate: float = ROBOT_RATE):
    """Optical positions resampled to ``rate`` over the valid (non-NaN) rows and rotated
    about z by ``rotate`` rad: (t_robot (M,), p (M, 3)); no samples inside gaps > MAX_GAP_S."""
    ok = np.isfinite(pos).all(axis=1)
    tv, pv = t[ok], pos[ok]
    tr = np.arange(math.ceil(tv[0] * rate), math.floor(tv[-1] * rate) + 1) / rate
    p = np.column_stack([np.interp(tr, tv, pv[:, k]) for k in range(3)])
    j = np.searchsorted(tv, tr)
    gap = tv[np.clip(j, 0, len(tv) - 1)] - tv[np.clip(j - 1, 0, len(tv) - 1)]
    keep = gap <= MAX_GAP_S
    c, s = math.cos(rotate), math.sin(rotate)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return tr[keep], p[keep] @ rot.T


SKIPPED_VERDICTS = (Verdict.LOW_EXCITATION, Verdict.INCOHERENT, Verdict.NO_MOTION, Verdict.OUTLIER, Verdict.SHORT)


@dataclass(frozen=True)
class WindowCounts:
    """How the heading updates of a trial count (``window_counts``)."""

    windows: int
    windows_skipped: int
    windows_accepted_unscored: int
    windows_evaluated: int
    window_verdicts: dict[str, int]
    windows_outside_movement: int


def window_counts(windows, t0: float, t1: float) -> WindowCounts:
    """How the heading updates (``WindowResult``, one every ``step_s``) of a trial count.

    A window is one heading update; only the updates at a time t in the movement phase
    [t0, t1] s are evaluated. Of these: ``windows`` are the accepted ones with an applied
    offset (the scored ones), ``windows_skipped`` those the estimator set aside
    (``SKIPPED_VERDICTS``), ``windows_accepted_unscored`` accepted ones before the first
    applied offset; the three add up to ``windows_evaluated`` = the sum of
    ``window_verdicts`` (per verdict, movement phase only). The updates before or after the
    movement phase are counted apart in ``windows_outside_movement``."""
    inside = [w for w in windows if t0 <= w.t <= t1]
    verdicts: dict[str, int] = {}
    for w in inside:
        verdicts[w.verdict] = verdicts.get(w.verdict, 0) + 1
    scored = sum(w.verdict == Verdict.ACCEPTED and w.offset is not None for w in inside)
    skipped = sum(w.verdict in SKIPPED_VERDICTS for w in inside)
    return WindowCounts(windows=int(scored), windows_skipped=int(skipped),
                        windows_accepted_unscored=int(len(inside) - scored - skipped), windows_evaluated=len(inside),
                        window_verdicts=verdicts, windows_outside_movement=len(windows) - len(inside))


@dataclass(frozen=True)
class WindowErrors:
    """Absolute heading errors of the scored windows, deg (None without a scored window)."""

    median: float | None
    p90: float | None
    max: float | None


@dataclass(frozen=True)
class TimeErrors:
    """Absolute error of the applied heading offset over the movement phase's states, deg."""

    median: float | None
    p90: float | None


@dataclass(frozen=True)
class BroadResult:
    """The figures of one trial (degrees): trial name, method, the optical frame's rotation,
    the scored windows' heading errors, the window counts, the time-based heading error,
    the inclination RMSE (None without optical orientations in the movement phase) and the
    true heading drift of the 6-D frame (deg/s)."""

    trial: str
    method: str
    rotate_deg: float
    heading_error_deg: WindowErrors
    counts: WindowCounts
    time_based_heading_error_deg: TimeErrors
    inclination_rmse_deg: float | None
    true_drift_deg_s: float

    def as_dict(self) -> dict:
        """The JSON of ``evaluate broad``: the counts at the top level."""
        out = {}
        for key, value in asdict(self).items():
            if key == "counts":
                out.update(value)
            else:
                out[key] = value
        return out


def evaluate_trial(data: dict, rotate_deg: float = 0.0, method: str = "default") -> BroadResult:
    """Run the tracker over one loaded trial (``load_broad``)."""
    from tracking.inertial.orientation import orientation_batch
    from tracking.inertial.tracker import make_inertial_tracker, make_published_tracker
    from tracking.tracker_config import TrackerConfig

    rot = math.radians(rotate_deg)
    t = data["t"]
    tr, pr = robot_from_optical(t, data["opt_pos"], rot)
    info = SourceInfo("end-effector", "right", {"imu": data["rate"], "robot": ROBOT_RATE}, name="BROAD",
                      params={"imu_to_elbow_m": 0.0})
    make = make_published_tracker if method == "published" else make_inertial_tracker
    # the "robot" positions are the IMU's own optical positions (joint = sensor); the trial's clock is trusted
    config = TrackerConfig(upper_arm_length_m=0.0, sensor_to_elbow_m=0.0, time_jump_s=1e9)
    tracker = make(info, config, diagnostics=True)
    gyr, acc = data["imu_gyr"], data["imu_acc"]
    imu = [ImuSample(tt, g, a) for tt, g, a in zip(t.tolist(), gyr, acc)]
    rob = [RobotSample(tt, p, p, p) for tt, p in zip(tr.tolist(), pr)]
    from tracking.hal import merge_in_time_order

    for s in merge_in_time_order(imu, rob):
        tracker.push(s)
    diag = tracker.diag.arrays()

    # truth at the published states: q_RI = Rz(D) q_opt q_6D^-1 (q_6D: the tracker's latest
    # quaternion, from the IMU sample at or before the state's time; q_opt from that sample)
    ts = diag["t"]
    idx = np.clip(np.searchsorted(t, ts + 1e-9, side="right") - 1, 0, len(t) - 1)
    q_opt = data["opt_quat"][idx]
    ok = np.isfinite(q_opt).all(axis=1) & np.isfinite(diag["quat"]).all(axis=1)
    q_RI = quat_mul(quat_from_yaw(rot), quat_mul(q_opt[ok], quat_conj(diag["quat"][ok])))
    t_ok = ts[ok]
    true_delta = np.unwrap(quat_yaw(q_RI))

    mov = data["movement"]
    t_mov0, t_mov1 = t[mov][0], t[mov][-1]
    counts = window_counts(tracker.windows, t_mov0, t_mov1)
    scored = [w for w in tracker.windows
              if t_mov0 <= w.t <= t_mov1 and w.verdict == Verdict.ACCEPTED and w.offset is not None]
    errs = np.array([math.degrees(float(wrap_angle(w.offset - np.interp(w.t, t_ok, true_delta)))) for w in scored])
    errs = np.abs(errs)

    # inclination: the vertical in sensor coordinates, 6-D (same filter, batch) vs optical
    q6 = orientation_batch(gyr, acc, data["rate"], **tracker.coeffs.orientation)
    z = np.array([0.0, 0.0, 1.0])
    sel = np.isfinite(data["opt_quat"]).all(axis=1) & mov
    z6 = quat_rotate(quat_conj(q6[sel]), z)
    zo = quat_rotate(quat_conj(data["opt_quat"][sel]), z)
    incl = np.degrees(np.arccos(np.clip(np.sum(z6 * zo, axis=1), -1.0, 1.0)))
    # time-based error of the applied offset over the movement phase
    applied = diag["offset"][ok]
    in_mov = (t_ok >= t_mov0) & (t_ok <= t_mov1) & np.isfinite(applied)
    tb = np.abs(np.degrees(wrap_angle(applied[in_mov] - true_delta[in_mov])))
    drift = np.polyfit(t_ok[in_mov], true_delta[in_mov], 1)[0] if in_mov.sum() > 2 else float("nan")
    return BroadResult(
        trial=str(data.get("name", "")), method=method, rotate_deg=rotate_deg,
        heading_error_deg=WindowErrors(_pct(errs, 50), _pct(errs, 90), _pct(errs, 100)),
        counts=counts,
        time_based_heading_error_deg=TimeErrors(_pct(tb, 50), _pct(tb, 90)),
        inclination_rmse_deg=float(np.sqrt(np.mean(incl ** 2))) if len(incl) else None,
        true_drift_deg_s=float(np.degrees(drift)))


def _pct(x: np.ndarray, q: float):
    return float(np.percentile(x, q)) if len(x) else None


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE.hdf5", help="a BROAD trial (HDF5)")
    p.add_argument("--rotate-deg", type=float, default=0.0, help="rotate the optical frame about z by D degrees")
    p.add_argument("--method", choices=("default", "published"), default="default", help="heading estimator variant")
    p.add_argument("--json", metavar="OUT", help="write the figures as JSON to OUT")


def run(args: argparse.Namespace) -> int:
    data = load_broad(args.file)
    data["name"] = Path(args.file).stem
    res = evaluate_trial(data, args.rotate_deg, args.method)
    text = to_json(res.as_dict())
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(text + "\n")
    print(text)
    return 0
