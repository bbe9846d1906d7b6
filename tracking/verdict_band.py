"""A verdict the estimate's uncertainty could turn is not given (docs/inertial.md,
"Compensation detection").

The estimated displacement is within ``CompensationThresholds.uncertainty`` u of the true one
for the bias that dominates a cycle (the calibrated nominal shoulder, the heading): a
shoulder error of norm <= u moves the displacement by <= u (triangle inequality). A true
displacement d - e beyond the radius r is the estimate d beyond r + e, and the therapist's
rule is monotone in the radius (a larger one never finds more outside), so the rule at the
two ends r +- u decides whether one verdict holds for every error in [-u, u]; where it does
not, the cycle is unjudged with the range it could have had. u = 0 is the plain rule.
"""
from __future__ import annotations

from typing import Callable

from tracking import reasons
from tracking.reasons import Reason


def verdict_within(compensatory_at: Callable[[float], bool | None], radius: float,
                   uncertainty: float) -> bool | None:
    """True (compensatory) when the rule says so at radius + uncertainty, False (proper) when
    it says proper at radius - uncertainty (not below 0), else None (the error could turn it).
    compensatory_at(r): the rule with radius r (m): True, False, or None where it cannot tell
    (a stretch cut by a loss of the estimate). radius, uncertainty: m."""
    if compensatory_at(radius + uncertainty) is True:
        return True
    if compensatory_at(max(radius - uncertainty, 0.0)) is False:
        return False
    return None


def near_share_reason(share_at: Callable[[float], float], radius: float, uncertainty: float,
                      allowed: float) -> Reason:
    """Why a cyclic verdict is withheld: the share of the cycle outside at the radius and at
    its two ends (share_at(r): 0..1 of the usable time beyond r m); allowed: 0..1."""
    return Reason(reasons.NEAR_TOLERANCE_SHARE,
                  {"radius_cm": 100 * radius, "outside_pct": 100 * share_at(radius),
                   "low_pct": 100 * share_at(radius + uncertainty),
                   "high_pct": 100 * share_at(max(radius - uncertainty, 0.0)),
                   "uncertainty_cm": 100 * uncertainty, "allowed_pct": 100 * allowed})


def near_stretch_reason(longest_at: Callable[[float], float], possible_at: Callable[[float], float],
                        radius: float, uncertainty: float, allowed_s: float) -> Reason:
    """Why a non-cyclic verdict is withheld: the longest stretch outside (s) at the radius,
    the longest sure one at radius + uncertainty, the longest possible one (joined with
    stretches without an estimate) at radius - uncertainty."""
    return Reason(reasons.NEAR_TOLERANCE_STRETCH,
                  {"radius_cm": 100 * radius, "longest_s": longest_at(radius),
                   "low_s": longest_at(radius + uncertainty),
                   "high_s": possible_at(max(radius - uncertainty, 0.0)),
                   "uncertainty_cm": 100 * uncertainty, "allowed_s": allowed_s})
