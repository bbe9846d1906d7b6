"""The rest between two recorded trials: the last pose of one carried into the first pose of
the next, segment by segment, rigidly (docs/real-motion.md).

A pose is a dict channel -> (3,) point (R frame, m). The points belong to a chain of
segments (``SEGMENTS``): each segment turns about its origin, a point of its parent (the GH
centre is a point of the shoulder girdle and the origin of the upper arm, the elbow a
point of the upper arm and the origin of the forearm, ...), so joint centres stay shared.
With s(t) the minimum-jerk profile 0 -> 1 over the rest and, per segment, R_ab the
rotation that best takes the segment's vectors from its origin in pose a onto those in
pose b (least squares, Kabsch), the segment at s is

    p(s) = o(s) + R_ab^s [(1 - s) (p_a - o_a) + s R_ab^T (p_b - o_b)]

with R_ab^s the slerp from the identity (rotation vector scaled by s) and o(s) the origin as
its parent carries it; the roots (``ROOTS``: the acromion, the other acromion, the sternum)
move on straight lines. p(0) = p_a and p(1) = p_b exactly; in between each vector keeps
its length up to the linear blend of the two poses' own (non-rigid) differences. A linear
blend of every point instead cuts the chord of every rotation: the upper arm of ADL001 turns
by up to ~80 deg between a reach's end and the next one's start and shortened from 289 to
257 mm mid-rest.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from tracking.paths import minimum_jerk

# (origin, points riding on the segment), parents before children
SEGMENTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("acromion", ("scap_x", "scap_y", "gh")),   # shoulder girdle, about the acromion
    ("gh", ("elbow", "lep", "mep")),             # upper arm, about the GH centre
    ("elbow", ("wrist", "spr", "spu")),          # forearm, about the elbow centre
    ("wrist", ("hand", "hand_x", "hand_y")),     # hand, about the wrist centre
)
ROOTS = ("acromion", "other_acromion", "sternum")


def segment_rotation(a_rel: np.ndarray, b_rel: np.ndarray) -> Rotation:
    """The rotation R (least squares) with b_rel ~= R a_rel, for (K, 3) vectors from the
    segment's origin in two poses (K >= 2 not parallel)."""
    rot, _ = Rotation.align_vectors(b_rel, a_rel)
    return rot


def rigid_blend(a: dict, b: dict, n: int) -> dict:
    """n frames (channel -> (n, 3)) from pose a to pose b, minimum jerk, segment by segment
    rigidly (module docstring). Every channel of a and b must be a root or on a segment."""
    missing = set(a) - set(ROOTS) - {k for _, points in SEGMENTS for k in points}
    if missing:
        raise ValueError(f"rigid_blend: channels {sorted(missing)} are neither a root nor on a segment")
    s = minimum_jerk(np.linspace(0.0, 1.0, n))
    out = {k: a[k] + s[:, None] * (b[k] - a[k]) for k in ROOTS}
    for origin, points in SEGMENTS:
        a_rel = np.stack([a[k] - a[origin] for k in points])
        b_rel = np.stack([b[k] - b[origin] for k in points])
        r_ab = segment_rotation(a_rel, b_rel)
        b_back = r_ab.inv().apply(b_rel)  # pose b's vectors in pose a's orientation
        turn = Rotation.from_rotvec(s[:, None] * r_ab.as_rotvec()[None])  # slerp I -> R_ab
        for i, k in enumerate(points):
            local = (1.0 - s)[:, None] * a_rel[i] + s[:, None] * b_back[i]
            out[k] = out[origin] + turn.apply(local)
    return out
