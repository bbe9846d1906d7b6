"""Behaviour profiles of the virtual patient: how much the trunk and shoulder girdle carry
the hand over time, and the parameters of the natural variation.

The compensation level lambda(t) in [0, 1] is piecewise constant over the profile's
segments and ramps with a minimum-jerk blend (C2) through "transition" segments. The
shoulder's displacement from its nominal (upright) position is (``tracking.sim.patient``)

    d(t) = (1 - lambda) * [sat(sway(t)) + excursions(t)] + lambda * comp(t)

- sway: a slow postural offset, a small synergy with the hand (``sway_gain`` x the hand's
  offset from the path centre) and faster noise, softly saturated at ``sway_limit``
  (tanh on the magnitude, smooth); healthy subjects move the shoulder ~4 cm
  (Cirstea and Levin 2000, cited by Passon et al. 2020 section 3.4);
- excursions: now and then (``excursion_rate`` per cycle) a brief sin^4 bump towards
  the hand's target over ``excursion_duration`` s, sized so that the displacement peaks
  at ``excursion_peak`` (11 cm), taking the shoulder briefly above 10 cm ("even healthy subjects sometimes temporarily exceed this limit");
- comp: a lean of ``comp_lean`` m towards the path centre (or along ``comp_lean_dir``;
  varying per cycle by ``comp_lean_sd``) plus ``comp_gain`` x the hand's horizontal offset
  from the path centre (the trunk and girdle carry the hand towards the target), plus
  noise, with the shoulder kept >= ``comp_keep_away`` x arm length from the palm
  horizontally (smoothly): mean ~14 cm, 10-30 cm (Passon et al. 2020, Fig. 7, section 4.3).

Centre-out reaching (a non-cyclic path) starts every reach from a home position near the
body, so there the lean goes along ``reach_lean_dir`` (forward and medially: trunk flexion
with a lateral bend/turn away from the arm) and keeps ``reach_keep_away`` x arm length from
the palm, and the hand's offset against the lean (a target nearer the body) does not pull
the trunk back: every compensatory reach keeps the shoulder beyond 13 cm for > 3 s, every
proper reach stays within 7 cm but for < 0.5 s (S1-S5, seeds 0-2).

Beyond proper laps (issue 15): a segment's ``pace`` (1 forward, 0 hand parked, -1 the wrong
way), ``activity`` (scale of the natural variation) and ``fidget`` (radius of small hand
circles) blend in over ``blend_s``: profiles ``rest`` (``rest:S`` for a rest of S s),
``reverse``, ``stop-and-go``, ``fidget``. The truth's cycles are forward laps only
(``tracking.sim.patient``).

Cycle time: ``proper_cycle_time`` (4.6 s) blended to ``comp_cycle_time`` (5.4 s) with
lambda (Passon et al. 2020, section 4.3), times (1 + e(t)), e a smooth random function
with standard deviation ``cycle_time_sd`` limited to +-``cycle_time_max``.
"""
from __future__ import annotations

from dataclasses import dataclass

LABELS = ("proper", "transition", "compensatory")


@dataclass(frozen=True)
class Segment:
    """A stretch of the session: label, duration s, compensation level at its start and
    end (equal except in transitions).

    How the patient moves in it (each blended from the previous segment's value over the
    profile's ``blend_s``, minimum jerk, so the motion stays C2):
    pace: multiplies the pace along the path: 1 forward, 0 hand parked, -1 the wrong way.
    activity: multiplies the natural variation (fast sway, hand orientation, elbow swivel):
    1 moving, small at rest.
    fidget: m, radius of small circles the hand makes where it is (0: none).
    """

    label: str
    duration: float
    lam_start: float
    lam_end: float
    pace: float = 1.0
    activity: float = 1.0
    fidget: float = 0.0


@dataclass(frozen=True)
class Profile:
    """A behaviour profile (segments in time order plus variation parameters; SI units)."""

    name: str
    segments: tuple[Segment, ...]
    proper_cycle_time: float = 4.6
    comp_cycle_time: float = 5.4
    cycle_time_sd: float = 0.05
    cycle_time_max: float = 0.10
    start_ramp: float = 1.5          # s from rest to full pace at the start
    blend_s: float = 1.5             # s over which a segment's pace, activity and fidget blend in
    fidget_period: float = 2.4       # s per small circle of a fidgeting hand
    path_jitter: float = 0.008       # m, sd of the path's landmark positions per cycle
    path_jitter_max: float = 0.018   # m, limit of the same
    sway_offset_sd: float = 0.032   # m, slow postural offset (per horizontal axis)
    sway_noise_sd: float = 0.008     # m, faster sway noise
    sway_gain: float = 0.10          # shoulder follows the hand by this fraction (proper)
    sway_limit: float = 0.055        # m, soft saturation of the proper sway
    excursion_rate: float = 0.2      # brief excursions per cycle (proper)
    excursion_peak: float = 0.11     # m, shoulder displacement at the excursion's peak
    excursion_duration: float = 1.0  # s
    excursion_max: float = 0.07      # m, limit of the bump's amplitude (keeps accelerations < 3 m/s^2)
    comp_lean: float = 0.18          # m, lean towards the path centre when compensating
    comp_lean_dir: tuple[float, float, float] | None = None  # lean direction (u = side*x, y, z); None: to the path centre
    comp_lean_sd: float = 0.008      # m, per-cycle variation of the lean
    comp_gain: float = 0.70          # shoulder follows the hand by this fraction (compensating)
    comp_noise_sd: float = 0.006     # m
    comp_keep_away: float = 0.40     # horizontal shoulder-palm distance kept >= this x arm length
    comp_keep_gain: float = 0.3      # ... plus this x the target's extra reach beyond the path centre's
    reach_keep_away: float = 0.25    # the same for centre-out reaching (home near the body, elbow flexed more)
    reach_lean_dir: tuple[float, float, float] | None = (-0.55, 0.83, -0.1)  # reaching: forward and medial (u, y, z)
    wrist_sd_deg: float = 4.0        # natural variation of the hand's orientation
    swivel_sd_deg: float = 5.0       # natural variation of the elbow swivel

    @property
    def duration(self) -> float:
        return float(sum(s.duration for s in self.segments))


def _cycles(n: float, lam: float) -> float:
    """Duration (s) of n cycles at compensation level lam (nominal cycle times)."""
    return n * (4.6 + lam * (5.4 - 4.6))


REST_ACTIVITY = 0.15  # natural variation left while the patient rests (breathing, small shifts)


def rest_profile(rest_s: float = 60.0, before_s: float = 60.0, after_s: float = 60.0) -> Profile:
    """Proper laps, a rest of ``rest_s`` s with the hand parked (wherever the lap stopped),
    then proper laps again. The truth has no cycle in the rest (the lap it interrupts
    is one cycle)."""
    if not (isinstance(rest_s, (int, float)) and 0 <= rest_s <= 3600):
        raise ValueError(f"rest profile: rest length: expected 0..3600 s, got {rest_s!r}")
    segs = [Segment("proper", before_s, 0.0, 0.0)]
    if rest_s > 0:
        segs.append(Segment("proper", float(rest_s), 0.0, 0.0, pace=0.0, activity=REST_ACTIVITY))
    segs.append(Segment("proper", after_s, 0.0, 0.0))
    return Profile("rest" if rest_s == 60.0 else f"rest:{rest_s:g}", tuple(segs))


def reverse_profile(wrong_laps: int = 10, laps: int = 8) -> Profile:
    """``wrong_laps`` laps the wrong way round (warm-up; the hand turns about half a lap
    beyond the last), then ``laps`` proper laps (and part of one more): none of the
    wrong-way laps, nor the part back to the path's start, is a cycle."""
    return Profile("reverse", (Segment("proper", _cycles(wrong_laps + 0.5, 0.0), 0.0, 0.0, pace=-1.0),
                               Segment("proper", _cycles(laps + 1.0, 0.0), 0.0, 0.0)))


def stop_and_go_profile(stops: int = 12, go_s: float = 7.0, stop_s: float = 4.0) -> Profile:
    """Proper laps interrupted mid-movement: ``go_s`` s of motion (about 1.5 laps, so the
    stops fall anywhere along the path), then ``stop_s`` s with the hand still, repeated."""
    segs = [Segment("proper", 30.0, 0.0, 0.0)]
    for _ in range(stops):
        segs += [Segment("proper", stop_s, 0.0, 0.0, pace=0.0, activity=REST_ACTIVITY),
                 Segment("proper", go_s, 0.0, 0.0)]
    return Profile("stop-and-go", tuple(segs))


def fidget_profile(fidget_s: float = 300.0, radius: float = 0.035) -> Profile:
    """Proper laps, then ``fidget_s`` s of small circles (``radius`` m) with the hand where
    the lap stopped, inside the tolerance, then proper laps again."""
    return Profile("fidget", (Segment("proper", 60.0, 0.0, 0.0),
                              Segment("proper", fidget_s, 0.0, 0.0, pace=0.0, fidget=radius),
                              Segment("proper", 60.0, 0.0, 0.0)))


PROFILES: dict[str, Profile] = {
    "proper": Profile("proper", (Segment("proper", 120.0, 0.0, 0.0),)),
    "compensatory": Profile("compensatory", (Segment("compensatory", 120.0, 1.0, 1.0),)),
    "transition": Profile("transition", (Segment("proper", 30.0, 0.0, 0.0),
                                          Segment("transition", 90.0, 0.0, 1.0),
                                          Segment("compensatory", 30.0, 1.0, 1.0))),
    # a compensatory posture held for minutes: trunk flexed and bent towards the other
    # side, shoulder ~15 cm from nominal (~11 cm forward, ~10 cm medially); the hand keeps
    # moving but the trunk no longer follows it
    "static-lean": Profile("static-lean", (Segment("proper", 20.0, 0.0, 0.0),
                                           Segment("transition", 10.0, 0.0, 1.0),
                                           Segment("compensatory", 210.0, 1.0, 1.0)),
                           comp_lean=0.15, comp_lean_dir=(-0.65, 0.75, -0.1), comp_gain=0.04,
                           comp_lean_sd=0.004, comp_noise_sd=0.004, comp_keep_away=0.25, comp_keep_gain=0.0),
    # the paper's trial (Passon et al. 2020, section 4.2/4.3): ~46 proper cycles, a slow
    # transition (~14 cycles), ~36 compensatory cycles; about 8 minutes
    "paper": Profile("paper", (Segment("proper", _cycles(46, 0.0), 0.0, 0.0),
                               Segment("transition", _cycles(14, 0.5), 0.0, 1.0),
                               Segment("compensatory", _cycles(36, 1.0), 1.0, 1.0))),
    # a short mixed session for demos and end-to-end tests (2 min 15 s): proper, a quick
    # transition, compensatory (the game's calibration takes the first ~20-60 s of it)
    "demo": Profile("demo", (Segment("proper", 60.0, 0.0, 0.0),
                             Segment("transition", 15.0, 0.0, 1.0),
                             Segment("compensatory", 60.0, 1.0, 1.0))),
    # what real patients also do (issue 15): rest with the hand parked, go the wrong way
    # round, pause mid-movement, fidget on the spot
    "rest": rest_profile(),
    "reverse": reverse_profile(),
    "stop-and-go": stop_and_go_profile(),
    "fidget": fidget_profile(),
}


def list_profiles() -> list[str]:
    return list(PROFILES)


def get_profile(profile: str | Profile) -> Profile:
    """A profile by name (see PROFILES), ``rest:S`` (a rest of S seconds) or the Profile itself."""
    if isinstance(profile, Profile):
        return profile
    if isinstance(profile, str) and profile.startswith("rest:"):
        try:
            rest_s = float(profile[5:])
        except ValueError:
            raise ValueError(f"profile {profile!r}: expected rest:SECONDS, e.g. rest:300") from None
        return rest_profile(rest_s)
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}: expected one of {list_profiles()}")
    return PROFILES[profile]
