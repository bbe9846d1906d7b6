"""Error measures of the evaluations: small pure functions over arrays.

Positions m, angles rad inside; the ``*_cm`` / ``*_deg`` helpers convert at the edge.
"""
from __future__ import annotations

import math
import os
from typing import Iterable, Sequence

import numpy as np

from tracking.geometry.rotations import quat_conj, quat_mul, quat_yaw, wrap_angle


def position_error(est: np.ndarray, true: np.ndarray) -> np.ndarray:
    """Euclidean distance (N,) between estimated and true positions (N, 3); NaN where
    the estimate is missing (NaN rows)."""
    return np.linalg.norm(np.asarray(est, dtype=float) - np.asarray(true, dtype=float), axis=-1)


def angle_error(est: np.ndarray, true: np.ndarray) -> np.ndarray:
    """Absolute difference of angles (rad), wrapped to [0, pi]."""
    return np.abs(wrap_angle(np.asarray(est, dtype=float) - np.asarray(true, dtype=float)))


def true_heading_offset(quat_RS: np.ndarray, quat_IS: np.ndarray) -> np.ndarray:
    """The true heading offset (rad) between the 6-D reference frame I and R: the yaw of
    q_RI = q_RS q_IS^-1 (true sensor orientation in R, estimated sensor orientation in I)."""
    return quat_yaw(quat_mul(quat_RS, quat_conj(quat_IS)))


def labels_at(t: np.ndarray, cycles: Sequence) -> np.ndarray:
    """Behaviour label of the cycle each time falls in ('' outside every cycle)."""
    t = np.asarray(t, dtype=float)
    out = np.full(len(t), "", dtype=object)
    for c in cycles:
        out[(t >= c.t_start) & (t < c.t_end)] = c.label
    return out


def cycle_index_at(t: np.ndarray, cycles: Sequence) -> np.ndarray:
    """Index of the cycle each time falls in (-1 outside every cycle)."""
    t = np.asarray(t, dtype=float)
    out = np.full(len(t), -1, dtype=int)
    for k, c in enumerate(cycles):
        out[(t >= c.t_start) & (t < c.t_end)] = k
    return out


def nanmedian(x) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.median(x)) if len(x) else float("nan")


def nanmax(x) -> float:
    """Largest finite value, NaN (without a warning) when there is none."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.max(x)) if len(x) else float("nan")


def nanpercentile(x, q: float) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.percentile(x, q)) if len(x) else float("nan")


def per_cycle_medians(t: np.ndarray, values: np.ndarray, cycles: Sequence) -> np.ndarray:
    """Median of ``values`` within each cycle (NaN where the cycle has no finite value)."""
    idx = cycle_index_at(t, cycles)
    v = np.asarray(values, dtype=float)
    return np.array([nanmedian(v[idx == k]) for k in range(len(cycles))])


def unwrap_finite(x: np.ndarray) -> np.ndarray:
    """np.unwrap (rad) over the finite values, NaN kept where they are."""
    x = np.asarray(x, dtype=float)
    out = np.full_like(x, np.nan)
    m = np.isfinite(x)
    out[m] = np.unwrap(x[m])
    return out


def match_cycles(judged: Sequence, truth: Sequence, min_overlap: float = 0.5) -> list[tuple[int, int]]:
    """Pairs (truth index, judged index): each truth cycle with the judged cycle that
    overlaps it most in time, if that overlap covers at least ``min_overlap`` of the
    truth cycle. Objects need ``t_start`` and ``t_end``."""
    pairs = []
    js = np.array([[j.t_start, j.t_end] for j in judged]) if len(judged) else np.zeros((0, 2))
    for i, c in enumerate(truth):
        if not len(js):
            break
        ov = np.minimum(js[:, 1], c.t_end) - np.maximum(js[:, 0], c.t_start)
        k = int(np.argmax(ov))
        if ov[k] >= min_overlap * (c.t_end - c.t_start):
            pairs.append((i, k))
    return pairs


def confusion(pairs: Iterable[tuple[str, str]], classes=("proper", "compensatory")) -> dict:
    """Nested counts {truth: {verdict: n}} over (truth label, verdict) pairs; other
    labels/verdicts are ignored."""
    out = {a: {b: 0 for b in classes} for a in classes}
    for a, b in pairs:
        if a in out and b in out[a]:
            out[a][b] += 1
    return out


def cm(x: float) -> float:
    return round(100.0 * x, 2) if math.isfinite(x) else float("nan")


def deg(x: float) -> float:
    return round(math.degrees(x), 2) if math.isfinite(x) else float("nan")


def json_ready(obj):
    """``obj`` with every value JSON can hold strictly: numpy scalars as Python numbers,
    numpy arrays, tuples and sets as lists, dict keys as strings, and non-finite floats
    (NaN, +-inf) as None (JSON null). Raises TypeError naming the type of anything else."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, os.PathLike):
        return str(obj)
    raise TypeError(f"to_json: cannot write a {type(obj).__name__} as JSON: {obj!r:.80}")


def to_json(obj, indent: int | None = 2) -> str:
    """Strict JSON text of ``obj`` (``json_ready``): NaN/inf become null, never the
    non-standard ``NaN``/``Infinity`` tokens (``allow_nan=False`` guards it)."""
    import json

    return json.dumps(json_ready(obj), indent=indent, allow_nan=False)
