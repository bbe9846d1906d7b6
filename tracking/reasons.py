"""Why the judge decided as it did, as codes with parameters, so the game can say it in the
patient's language (tracking must not import the game: docs/architecture.md).

A ``Reason`` is a code and its parameters (numbers, or flag names for ``why``). The
templates here are English and are also the msgids of the game's catalogue (as
``tracking.state.FLAG_MESSAGES`` are): the game renders a reason with ``render(reasons,
translate=_, number=game.i18n.number)``; session.json keeps the English text (stable) and
the codes (``to_dict``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

UNUSABLE = "unusable"  # too little of the cycle had a usable shoulder estimate
UNUSABLE_WHY = "unusable_why"  # the tracker flags present in most unusable states
OUTSIDE_SHARE_OVER = "outside_share_over"  # cyclic rule: beyond the radius too long a share
OUTSIDE_SHARE_WITHIN = "outside_share_within"
OUTSIDE_STRETCH_OVER = "outside_stretch_over"  # reaching rule: too long a stretch beyond it
OUTSIDE_STRETCH_WITHIN = "outside_stretch_within"
OUTSIDE_STRETCH_CUT = "outside_stretch_cut"  # reaching rule: a stretch beyond it ran into a loss of the estimate
IDLE_LEFT_OUT = "idle_left_out"  # idle stretches were not judged
OUTSIDE_CYCLE_SHORT = "outside_cycle_short"  # reaching rule: a cycle too short for it, with time outside
NEAR_TOLERANCE_SHARE = "near_tolerance_share"  # cyclic rule: the estimate's uncertainty could turn the verdict
NEAR_TOLERANCE_STRETCH = "near_tolerance_stretch"  # reaching rule: the same

# code -> English template (also the catalogue's msgid): placeholders are the parameters
TEMPLATES: dict[str, str] = {
    UNUSABLE: "shoulder estimate available for only {usable_pct}% of the cycle",
    UNUSABLE_WHY: "(why: {flags})",
    OUTSIDE_SHARE_OVER: "shoulder beyond {radius_cm} cm for {outside_pct}% of the cycle "
                        "(more than the allowed {allowed_pct}%; up to {max_cm} cm)",
    OUTSIDE_SHARE_WITHIN: "shoulder beyond {radius_cm} cm for {outside_pct}% of the cycle "
                          "(not more than the allowed {allowed_pct}%; up to {max_cm} cm)",
    OUTSIDE_STRETCH_OVER: "shoulder beyond {radius_cm} cm for {longest_s} s at a stretch "
                          "(longer than the allowed {allowed_s} s; up to {max_cm} cm)",
    OUTSIDE_STRETCH_WITHIN: "shoulder beyond {radius_cm} cm for {longest_s} s at a stretch "
                            "(not longer than the allowed {allowed_s} s; up to {max_cm} cm)",
    OUTSIDE_STRETCH_CUT: "shoulder beyond {radius_cm} cm for {longest_s} s at a stretch, then no estimate for "
                         "{lost_s} s: the stretch may have been longer than the allowed {allowed_s} s",
    IDLE_LEFT_OUT: "{idle_s} s idle left out",
    OUTSIDE_CYCLE_SHORT: "shoulder beyond {radius_cm} cm for {longest_s} s of a cycle of only {cycle_s} s: "
                         "too short to tell a stretch longer than the allowed {allowed_s} s",
    NEAR_TOLERANCE_SHARE: "shoulder beyond {radius_cm} cm for {outside_pct}% of the cycle, "
                          "{low_pct}-{high_pct}% within the estimate's uncertainty of {uncertainty_cm} cm "
                          "(allowed {allowed_pct}%): too close to the tolerance to judge",
    NEAR_TOLERANCE_STRETCH: "shoulder beyond {radius_cm} cm for {longest_s} s at a stretch, {low_s}-{high_s} s "
                            "within the estimate's uncertainty of {uncertainty_cm} cm (allowed {allowed_s} s): "
                            "too close to the tolerance to judge",
}
# decimals of each numeric parameter as shown
DECIMALS: dict[str, int] = {"usable_pct": 0, "radius_cm": 0, "outside_pct": 0, "allowed_pct": 0, "max_cm": 1,
                            "longest_s": 1, "allowed_s": 1, "idle_s": 0, "lost_s": 1, "low_pct": 0, "high_pct": 0,
                            "uncertainty_cm": 1, "low_s": 1, "high_s": 1, "cycle_s": 1}


@dataclass(frozen=True)
class Reason:
    """code: one of TEMPLATES; params: name -> number (units in the name: pct, cm, s) or,
    for ``flags``, a tuple of tracker flag names (``tracking.state.FLAG_MESSAGES``)."""
    code: str
    params: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.code not in TEMPLATES:
            raise ValueError(f"reason code {self.code!r}: expected one of {sorted(TEMPLATES)}")

    def to_dict(self) -> dict:
        return {"code": self.code, "params": {k: list(v) if isinstance(v, tuple) else v
                                              for k, v in self.params.items()}}


def english_number(value: float, decimals: int) -> str:
    return f"{value:.{decimals}f}"


def render(reasons: tuple[Reason, ...] | list[Reason], translate: Callable[[str], str] = lambda s: s,
           number: Callable[[float, int], str] = english_number) -> str:
    """The reasons as one text: each template through ``translate`` (the game's catalogue;
    identity: English), numbers through ``number(value, decimals)``, flags as their
    messages; parts joined by "; ", a ``why`` part by a space."""
    from tracking.state import FLAG_MESSAGES

    out = ""
    for r in reasons:
        values = {}
        for k, v in r.params.items():
            if k == "flags":
                values[k] = "; ".join(translate(FLAG_MESSAGES.get(f, f)) for f in v)
            else:
                values[k] = number(float(v), DECIMALS[k])
        text = translate(TEMPLATES[r.code]).format(**values)
        out = text if not out else out + (" " if r.code == UNUSABLE_WHY else "; ") + text
    return out
