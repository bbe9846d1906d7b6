"""Kinematics of the seated upper body as small vectorised numpy functions.

Robot frame R: x to the patient's right, y forward, z up, metres. Every function takes
arrays whose first axis is time (N) and returns arrays of the same leading shape.
``side`` is +1 for a right arm, -1 for a left arm (the x sign of the arm side); a left
body is the mirror image (x -> -x) of the right one.

Chain (see docs/virtual-patient.md):

- trunk at the hip pivot: ``R_T = Rx(-flexion) Ry(side*bend) Rz(-side*axial)``
  (flexion forward +, lateral bend and axial rotation towards the arm side +);
- SC joint at ``hip + R_T [0, 0, trunk_length]``;
- shoulder girdle about the SC joint: ``R_S = R_T Rz(side*protraction) Ry(-side*elevation)``;
  GH centre at ``SC + R_S [side*clavicle_length, -clavicle_back, 0]``; acromion at
  ``GH + R_S [side*acromion_lateral, acromion_forward, acromion_offset]``;
- arm: two-link inverse kinematics GH -> elbow -> wrist with a swivel rule; segment frame
  A (x_A to the elbow, z_A the elbow flexion axis, y_A = z_A x x_A towards the forearm),
  forearm frame before pronation F0 = A Rz(elbow_flexion);
- forearm and hand: ``F = F0 Rx(-side*pronation)``, ``H = F Ry(side*wrist_flexion)
  Rz(wrist_deviation)``; palm centre at ``wrist + hand_length x_H``. Pronation 0 = thumb
  up (palm facing medially), +pi/2 = palm down; wrist flexion + towards the palm;
  deviation + radial (towards the thumb).
"""
from __future__ import annotations

import numpy as np

from tracking.geometry.rotations import cross3, rot_x, rot_y, rot_z

MIN_ELBOW_FLEXION = np.deg2rad(15.0)  # keep the arm off full extension: frames defined
MAX_ELBOW_FLEXION = np.deg2rad(150.0)


def euler_xyz(rot: np.ndarray) -> np.ndarray:
    """Angles (N, 3) (a, b, c) with rot = Rx(a) Ry(b) Rz(c) (intrinsic x-y-z), rad;
    b in [-pi/2, pi/2]."""
    a = np.arctan2(-rot[:, 1, 2], rot[:, 2, 2])
    b = np.arctan2(rot[:, 0, 2], np.hypot(rot[:, 1, 2], rot[:, 2, 2]))
    c = np.arctan2(-rot[:, 0, 1], rot[:, 0, 0])
    return np.stack([a, b, c], axis=-1)


def normalize(v: np.ndarray) -> np.ndarray:
    """Unit vectors along the last axis (``np.linalg.norm``'s sum of squares, without its
    argument handling: the same numbers, a third of the cost on the live patient's chunks)."""
    return v / np.sqrt(np.sum(v * v, axis=-1, keepdims=True))


def apply(rot: np.ndarray, v: np.ndarray) -> np.ndarray:
    """rot (N,3,3) applied to vectors v (N,3) or one vector (3,)."""
    if v.ndim == 1:
        return rot @ v
    return np.einsum("nij,nj->ni", rot, v)


def xyz_matrix(a, b, c) -> np.ndarray:
    """(N, 3, 3) Rx(a) Ry(b) Rz(c) in closed form (angles (N,), rad)."""
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    out = np.empty(np.shape(a) + (3, 3))
    out[..., 0, 0] = cb * cc
    out[..., 0, 1] = -cb * sc
    out[..., 0, 2] = sb
    out[..., 1, 0] = ca * sc + sa * sb * cc
    out[..., 1, 1] = ca * cc - sa * sb * sc
    out[..., 1, 2] = -sa * cb
    out[..., 2, 0] = sa * sc - ca * sb * cc
    out[..., 2, 1] = sa * cc + ca * sb * sc
    out[..., 2, 2] = ca * cb
    return out


def zy_matrix(a, b) -> np.ndarray:
    """(N, 3, 3) Rz(a) Ry(b) in closed form (angles (N,), rad)."""
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    out = np.empty(np.shape(a) + (3, 3))
    out[..., 0, 0] = ca * cb
    out[..., 0, 1] = -sa
    out[..., 0, 2] = ca * sb
    out[..., 1, 0] = sa * cb
    out[..., 1, 1] = ca
    out[..., 1, 2] = sa * sb
    out[..., 2, 0] = -sb
    out[..., 2, 1] = 0.0
    out[..., 2, 2] = cb
    return out


def trunk_rotation(trunk_angles: np.ndarray, side: float) -> np.ndarray:
    """Thorax frame R_T (N,3,3) from trunk_angles (N,3) = (hip flexion, lateral bend,
    axial rotation), rad; identity when upright: Rx(-flexion) Ry(side bend) Rz(-side axial)."""
    a = np.asarray(trunk_angles, dtype=float)
    return xyz_matrix(-a[:, 0], side * a[:, 1], -side * a[:, 2])


def girdle_rotation(trunk_rot: np.ndarray, girdle_angles: np.ndarray, side: float) -> np.ndarray:
    """Shoulder-girdle (scapula / acromion) frame R_S (N,3,3) from girdle_angles (N,2) =
    (elevation, protraction), rad: R_T Rz(side protraction) Ry(-side elevation)."""
    g = np.asarray(girdle_angles, dtype=float)
    return trunk_rot @ zy_matrix(side * g[:, 1], -side * g[:, 0])


def girdle_points(subject, hip: np.ndarray, trunk_angles: np.ndarray, girdle_angles: np.ndarray) -> dict:
    """Trunk and shoulder-girdle forward kinematics.

    hip: (3,) or (N,3) hip pivot in R, m. Returns dict with trunk_rot, scapula_rot (N,3,3),
    sc, shoulder (GH centre), acromion (N,3), m, robot frame R.
    """
    side = subject.side_sign
    rt = trunk_rotation(trunk_angles, side)
    rs = girdle_rotation(rt, girdle_angles, side)
    sc = hip + apply(rt, np.array([side * subject.sc_lateral, 0.0, subject.trunk_length]))
    gh = sc + apply(rs, np.array([side * subject.clavicle_length, -subject.clavicle_back, 0.0]))
    acromion = gh + apply(rs, np.array([side * subject.acromion_lateral, subject.acromion_forward,
                                        subject.acromion_offset]))
    return {"trunk_rot": rt, "scapula_rot": rs, "sc": sc, "shoulder": gh, "acromion": acromion}


def girdle_jacobian(subject) -> np.ndarray:
    """(3, 5) derivative of the GH centre (m) with respect to (flexion, bend, axial,
    elevation, protraction) (rad) at the upright posture (all angles 0), by central
    differences of ``girdle_points``."""
    h = 1e-6
    eye = np.eye(5)
    cols = []
    for k in range(5):
        ang = np.stack([eye[k] * h, -eye[k] * h])
        p = girdle_points(subject, np.zeros(3), ang[:, :3], ang[:, 3:])["shoulder"]
        cols.append((p[0] - p[1]) / (2 * h))
    return np.stack(cols, axis=1)


def smooth_clamp(x: np.ndarray, lo: float, hi: float, knee: float) -> np.ndarray:
    """x limited to (lo, hi): identity on [lo + knee, hi - knee], tanh knees outside
    (value, first and second derivative continuous: C2), asymptotic to the bounds."""
    x = np.asarray(x, dtype=float)
    a, b = lo + knee, hi - knee
    y = np.where(x > b, b + knee * np.tanh((x - b) / knee), x)
    return np.where(x < a, a + knee * np.tanh((x - a) / knee), y)


def two_link_ik(shoulder: np.ndarray, target: np.ndarray, l1: float, l2: float,
                swivel_dir: np.ndarray, swivel_angle: np.ndarray | float = 0.0,
                min_flexion: float = MIN_ELBOW_FLEXION, max_flexion: float = MAX_ELBOW_FLEXION):
    """Analytic two-link inverse kinematics of the arm.

    shoulder, target: (N,3) m. l1: upper-arm length, l2: elbow-to-target length, m.
    swivel_dir: (N,3) or (3,) preferred direction of the elbow away from the
    shoulder-target axis (the elbow is placed in the half-plane of this direction, then
    rotated by ``swivel_angle`` (rad) about the axis). The shoulder-target distance is
    limited smoothly so the elbow flexion stays within [min_flexion, max_flexion]; the
    point actually reached is returned.

    Returns (elbow (N,3), reached (N,3), elbow_flexion (N,) rad, 0 = straight arm).
    """
    axis = target - shoulder
    dist = np.sqrt(np.sum(axis * axis, axis=-1))
    n = axis / dist[:, None]
    d_max = np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * np.cos(min_flexion))
    d_min = np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * np.cos(max_flexion))
    d = smooth_clamp(dist, d_min, d_max, knee=0.02)
    cos_a = np.clip((l1**2 + d**2 - l2**2) / (2 * l1 * d), -1.0, 1.0)  # angle at the shoulder
    sin_a = np.sqrt(1.0 - cos_a**2)
    sw = np.broadcast_to(swivel_dir, axis.shape)
    u = normalize(sw - np.sum(sw * n, axis=-1, keepdims=True) * n)
    w = cross3(n, u)
    ang = np.broadcast_to(np.asarray(swivel_angle, dtype=float), dist.shape)
    u = np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * w
    elbow = shoulder + l1 * (cos_a[:, None] * n + sin_a[:, None] * u)
    reached = shoulder + d[:, None] * n
    cos_e = np.clip((l1**2 + l2**2 - d**2) / (2 * l1 * l2), -1.0, 1.0)
    flexion = np.pi - np.arccos(cos_e)
    return elbow, reached, flexion


def arm_frames(shoulder: np.ndarray, elbow: np.ndarray, wrist: np.ndarray):
    """Segment frames from joint centres (N,3): upper arm A (x_A to the elbow, z_A the
    elbow flexion axis = x_A x x_F normalised, y_A = z_A x x_A), forearm before
    pronation F0 (x_F elbow to wrist, z_F = z_A). Returns (R_A, R_F0, elbow_flexion)."""
    xa = normalize(elbow - shoulder)
    xf = normalize(wrist - elbow)
    za = normalize(cross3(xa, xf))
    ya = cross3(za, xa)
    yf = cross3(za, xf)
    ra = np.stack([xa, ya, za], axis=-1)
    rf0 = np.stack([xf, yf, za], axis=-1)
    flexion = np.arctan2(np.sum(xf * ya, axis=-1), np.sum(xf * xa, axis=-1))
    return ra, rf0, flexion


def hand_frame(fingers: np.ndarray, palm_up_hint: np.ndarray, side: float) -> np.ndarray:
    """Hand frame R_H (N,3,3): x_H = fingers direction (wrist to palm centre);
    z_H chosen so that the palm normal (-side * z_H) is as close as possible to
    ``-palm_up_hint`` (palm down for an up hint): z_H = side * hint orthogonalised."""
    xh = normalize(fingers)
    hint = np.broadcast_to(palm_up_hint, xh.shape) * side
    zh = normalize(hint - np.sum(hint * xh, axis=-1, keepdims=True) * xh)
    yh = cross3(zh, xh)
    return np.stack([xh, yh, zh], axis=-1)


def wrist_angles_from_frames(forearm0_rot: np.ndarray, hand_rot: np.ndarray, side: float):
    """Pronation and wrist angles such that ``R_H = R_F0 Rx(-side p) Ry(side f) Rz(d)``.

    Returns (pronation (N,), wrist_angles (N,2) = (flexion, deviation), forearm_rot F
    (N,3,3)), rad."""
    rel = np.einsum("nji,njk->nik", forearm0_rot, hand_rot)
    eul = euler_xyz(rel)  # intrinsic x, then y, then z
    pronation = -side * eul[:, 0]
    wrist = np.stack([side * eul[:, 1], eul[:, 2]], axis=-1)
    forearm = forearm0_rot @ rot_x(-side * pronation)
    return pronation, wrist, forearm


def forearm_hand_frames(forearm0_rot: np.ndarray, pronation: np.ndarray, wrist_angles: np.ndarray, side: float):
    """Forward kinematics of pronation and wrist: returns (R_F, R_H) (N,3,3)."""
    rf = forearm0_rot @ rot_x(-side * pronation)
    rh = rf @ rot_y(side * wrist_angles[:, 0]) @ rot_z(wrist_angles[:, 1])
    return rf, rh


def elbow_swivel_direction(trunk_rot: np.ndarray, side: float, outward: float = 0.35, back: float = 0.15) -> np.ndarray:
    """Preferred elbow direction (N,3): down in the thorax frame, slightly outward (to the
    arm side) and back -- the natural 'elbow low and slightly out' rule."""
    local = normalize(np.array([side * outward, -back, -1.0]))
    return apply(trunk_rot, local)


def solve_arm(subject, shoulder: np.ndarray, hand: np.ndarray, fingers: np.ndarray,
              palm_up_hint: np.ndarray, swivel_dir: np.ndarray, swivel_angle=0.0,
              with_wrist: bool = True) -> dict:
    """Arm posture that puts the palm centre at ``hand`` (N,3) with the fingers along
    ``fingers`` (N,3) and the palm facing away from ``palm_up_hint``.

    Two-link IK GH -> elbow -> wrist (the wrist target is ``hand - hand_length x_H``),
    then pronation and wrist angles from the relative forearm-hand rotation.
    Returns dict: elbow, wrist, hand (reached palm centre), upper_arm_rot, forearm0_rot,
    hand_rot, elbow_flexion and (with_wrist, the costly part) forearm_rot, pronation,
    wrist_angles.
    """
    side = subject.side_sign
    rh = hand_frame(fingers, palm_up_hint, side)
    wrist_target = hand - subject.hand_length * rh[:, :, 0]
    elbow, wrist, _ = two_link_ik(shoulder, wrist_target, subject.upper_arm_length, subject.forearm_length,
                                  swivel_dir, swivel_angle)
    ra, rf0, flexion = arm_frames(shoulder, elbow, wrist)
    out = {"elbow": elbow, "wrist": wrist, "hand": wrist + subject.hand_length * rh[:, :, 0],
           "upper_arm_rot": ra, "forearm0_rot": rf0, "hand_rot": rh, "elbow_flexion": flexion}
    if with_wrist:
        out["pronation"], out["wrist_angles"], out["forearm_rot"] = wrist_angles_from_frames(rf0, rh, side)
    return out
