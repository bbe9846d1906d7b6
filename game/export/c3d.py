"""C3D export of a session (``python main.py export c3d SESSION_DIR --out FILE.c3d``), with ezc3d.

Points (``POINT``, mm, robot frame R: x right, y forward away from the patient, z up;
origin the robot's reference point), at the tracking rate: the estimated ``shoulder``,
``elbow`` and ``hand``, the ``nominal_shoulder`` set at calibration, the robot's
``wrist_cuff`` and ``proximal_cuff`` when the session kept its sensors, and
``true_shoulder`` when the session is simulated. A point the game had no estimate for
is NaN (residual -1 in C3D readers: "missing").

Analogs (``ANALOG``), when the session kept its sensors: the IMU's ``gyr_x gyr_y gyr_z``
(rad/s) and ``acc_x acc_y acc_z`` (m/s^2, specific force), sensor frame, at the IMU
rate rounded to a whole multiple of the point rate (C3D's rule).

Events (``EVENT``): ``cycle-start`` at each cycle's start and the verdict (``proper``,
``compensatory``, ``unjudged``) at its end, context ``General``, times in s from the
first frame; the description holds the cycle number, fraction outside and maximal
displacement. The group ``REHAB`` says the frame, the first frame's session time and
the level.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from game.export.session_data import SessionData, on_grid

MM_PER_M = 1000.0


def write_c3d(data: SessionData, path: str | Path) -> Path:
    """Write ``data`` as a C3D file at ``path``; returns the path."""
    import ezc3d

    path = Path(path)
    pts = data.points
    names = list(pts.columns)
    xyz = [pts.columns[n] for n in names]
    if data.cuffs is not None:
        for n in ("wrist_cuff", "proximal_cuff"):
            names.append(n)
            xyz.append(on_grid(data.cuffs.t, data.cuffs.columns[n], pts.t, pts.rate))
    n_frames = len(pts.t)
    points = np.ones((4, len(names), n_frames))
    for j, v in enumerate(xyz):
        points[:3, j, :] = v.T * MM_PER_M
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = np.array([pts.rate])
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(names)
    c["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = tuple(data.descriptions.get(n, n) for n in names)
    c["data"]["points"] = points
    c.add_parameter("POINT", "UNITS", "mm")
    if data.imu is not None:
        ratio = max(1, round(data.imu.rate / pts.rate))
        t_analog = pts.t[0] + np.arange(n_frames * ratio) / (pts.rate * ratio)
        gyr = on_grid(data.imu.t, data.imu.columns["gyr"], t_analog, pts.rate * ratio)
        acc = on_grid(data.imu.t, data.imu.columns["acc"], t_analog, pts.rate * ratio)
        c["parameters"]["ANALOG"]["RATE"]["value"] = np.array([pts.rate * ratio])
        c["parameters"]["ANALOG"]["LABELS"]["value"] = ("gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z")
        c["parameters"]["ANALOG"]["UNITS"]["value"] = ("rad/s",) * 3 + ("m/s^2",) * 3
        c["data"]["analogs"] = np.concatenate([gyr, acc], axis=1).T[None, :, :]
    t0 = float(pts.t[0])
    for cyc in data.session["cycles"]:
        detail = (f"cycle {cyc['index']}: fraction outside {_num(cyc.get('fraction_outside'))}, "
                  f"max displacement {_num(cyc.get('max_displacement_m'))} m")
        for label, t in (("cycle-start", cyc["t_start"]), (cyc["verdict"], cyc["t_end"])):
            seconds = max(0.0, float(t) - t0)
            c.add_event([0, seconds], context="General", label=label, description=detail)
    c.add_parameter("REHAB", "FRAME", "robot frame R: x right, y forward (away from the patient), z up; mm")
    c.add_parameter("REHAB", "T0_S", np.array([t0]))
    c.add_parameter("REHAB", "LEVEL", str(data.session["level"]["name"]))
    path.parent.mkdir(parents=True, exist_ok=True)
    c.write(str(path))
    return path


def _num(v) -> str:
    return "n/a" if v is None or not math.isfinite(float(v)) else f"{float(v):.4f}"
