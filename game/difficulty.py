"""Difficulty: what it changes in a level, and how it adapts between sessions.

Difficulty d is an integer 1..10; d = 5 plays the level as written. Higher d asks for a
faster pace and a narrower path band:

    target cycle duration x (1 + 0.06 (5 - d))      (d = 10: 0.70 x, d = 1: 1.24 x)
    path tolerance band   x (1 + 0.10 (5 - d))      (d = 10: 0.50 x, d = 1: 1.40 x)

The shoulder-compensation thresholds are therapeutic and never change with difficulty.

Between sessions the difficulty follows the success rate (share of cycles that were
proper and followed the path, ``success_rate``): >= 0.8 one step up, < 0.5 one step down,
else unchanged. A therapist override (``difficulty_override``) freezes it.
"""
from __future__ import annotations

NEUTRAL = 5
D_MIN, D_MAX = 1, 10
UP_AT, DOWN_BELOW = 0.8, 0.5
ACCURACY_FOR_SUCCESS = 0.5  # path accuracy score: the hand's mean distance from the path within half the band


def pace_factor(d: int) -> float:
    """Multiplier of the level's target cycle duration."""
    return 1.0 + 0.06 * (NEUTRAL - d)


def band_factor(d: int) -> float:
    """Multiplier of the level's path tolerance band."""
    return 1.0 + 0.10 * (NEUTRAL - d)


def success_rate(cycles: list[dict]) -> float | None:
    """Share of the judged cycles (unjudged ones left out) that were proper with path
    accuracy >= ACCURACY_FOR_SUCCESS, or None when there were none. Each cycle is a session record (``verdict``, ``accuracy``)."""
    cycles = [c for c in cycles if c["verdict"] != "unjudged"]  # not seen: neither success nor failure
    if not cycles:
        return None
    ok = [c["verdict"] == "proper" and (c.get("accuracy") or 0.0) >= ACCURACY_FOR_SUCCESS for c in cycles]
    return sum(ok) / len(ok)


def next_difficulty(current: int, rate: float | None, override: bool) -> int:
    """The difficulty of the next session."""
    if override or rate is None:
        return current
    if rate >= UP_AT:
        return min(D_MAX, current + 1)
    if rate < DOWN_BELOW:
        return max(D_MIN, current - 1)
    return current
