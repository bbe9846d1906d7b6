"""The scripted virtual patient: a smooth, deterministic whole-session motion.

``make_patient_motion(subject, profile, level, seed)`` returns a ``PatientMotion`` (contract
in ``tracking.sim.kinematics``) whose ``evaluate(t)`` gives the true kinematics at any times
(vectorised, C2 or smoother in time, so sensor models may differentiate numerically).

How the motion is made (docs/virtual-patient.md):

1. phase phi(t) (cycles of the path) = integral of the pace 1/T(t), T blending the proper
   and compensatory cycle times with the compensation level lambda(t), times a smooth random
   factor (cycle time +-10 %); a quintic spline, integrated exactly;
2. hand target = path(phi) + a smooth random offset in phase (landmarks of each cycle move
   by ~1-2 cm);
3. shoulder displacement d(t) from the profile (``tracking.sim.profiles``), turned into
   trunk (flexion, lateral bend, axial rotation) and girdle (elevation, protraction)
   angles by a weighted least-norm inverse of the girdle Jacobian plus two Gauss-Newton
   corrections on the exact forward kinematics;
4. the arm by analytic two-link IK with a swivel rule; hand orientation palm down along
   the forearm with small natural variation; pronation and wrist angles follow.

All random functions are quintic splines through random knots (C4), the compensation
blends are minimum-jerk (C2); the start is from rest at the nominal posture (t <= 0).
Robot frame R, metres, seconds, radians.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline

from tracking.level import Level, Placement, load_level
from tracking.paths import minimum_jerk
from tracking.body import arm_ik
from tracking.sim.kinematics import BodyKinematics
from tracking.truth.cycles import Cycle
from tracking.sim.profiles import Profile, get_profile
from tracking.body.subject import Subject, load_subject

TRUTH_RATE = 100.0  # Hz, grid on which cycles() applies the truth rule
PAD = 30.0  # s, the motion is defined this long beyond ``duration`` (then it holds)
# least-norm weights of (flexion, bend, axial, elevation, protraction): stiffer joints
# contribute less to the shoulder displacement
GIRDLE_WEIGHTS = np.array([1.0, 3.0, 1.2, 5.0, 0.4])


class SmoothRandom:
    """A smooth (quintic spline, C4) random function of one variable through knots every
    ``spacing`` on [x0, x1] with values N(0, sd^2) per dimension, optionally limited to
    +-``limit`` (tanh). Evaluation clips x to [x0, x1]."""

    def __init__(self, rng: np.random.Generator, x0: float, x1: float, spacing: float, sd, dims: int = 1,
                 limit: float | None = None, mean=0.0):
        n = max(int(np.ceil((x1 - x0) / spacing)) + 1, 7)
        self.x = np.linspace(x0, x0 + (n - 1) * spacing, n)
        vals = rng.standard_normal((n, dims)) * np.asarray(sd, dtype=float)
        if limit is not None:
            vals = limit * np.tanh(vals / limit)
        self.spline = make_interp_spline(self.x, vals + mean, k=5)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.spline(np.clip(x, self.x[0], self.x[-1]))


def compensation_level(profile: Profile, t: np.ndarray) -> np.ndarray:
    """lambda(t) in [0, 1]: constant over segments, minimum-jerk ramps (C2) in between."""
    ends = np.cumsum([s.duration for s in profile.segments])
    starts = ends - np.array([s.duration for s in profile.segments])
    i = np.clip(np.searchsorted(ends, t, side="right"), 0, len(ends) - 1)
    a = np.array([s.lam_start for s in profile.segments])[i]
    b = np.array([s.lam_end for s in profile.segments])[i]
    tau = (t - starts[i]) / np.array([s.duration for s in profile.segments])[i]
    return a + (b - a) * minimum_jerk(tau)


def segment_blend(profile: Profile, t: np.ndarray, field: str) -> np.ndarray:
    """A segment field (``pace``, ``activity``, ``fidget``) over time: each segment's value,
    blended in from the previous segment's over its first ``blend_s`` (at most its length)
    by minimum jerk (C2). Constant fields give exactly their value."""
    segs = profile.segments
    dur = np.array([s.duration for s in segs])
    ends = np.cumsum(dur)
    starts = ends - dur
    vals = np.array([getattr(s, field) for s in segs], dtype=float)
    prev = np.concatenate([vals[:1], vals[:-1]])
    i = np.clip(np.searchsorted(ends, t, side="right"), 0, len(ends) - 1)
    blend = np.minimum(profile.blend_s, dur)[i]
    return prev[i] + (vals[i] - prev[i]) * minimum_jerk((t - starts[i]) / blend)


def soft_saturate(v: np.ndarray, limit: float) -> np.ndarray:
    """Vectors v (N,3) with their magnitude r mapped to limit*tanh(r/limit) (smooth)."""
    r = np.linalg.norm(v, axis=-1, keepdims=True)
    safe = np.maximum(r, 1e-12)
    return v * np.where(r < 1e-9, 1.0, limit * np.tanh(safe / limit) / safe)


def sin4_bump(x: np.ndarray) -> np.ndarray:
    """sin^4(pi x) on [0, 1], 0 outside: a bump with 3 continuous derivatives."""
    return np.where((x > 0.0) & (x < 1.0), np.sin(np.pi * np.clip(x, 0.0, 1.0)) ** 4, 0.0)


@dataclass
class _Excursions:
    centres: np.ndarray  # (K,) s
    vectors: np.ndarray  # (K, 3) m (amplitude x direction)
    duration: float

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Sum of the (non-overlapping) bumps at times t (N,): (N, 3) m."""
        if len(self.centres) == 0:
            return np.zeros((len(t), 3))
        i = np.searchsorted(self.centres, t)
        lo = np.clip(i - 1, 0, len(self.centres) - 1)
        hi = np.clip(i, 0, len(self.centres) - 1)
        j = np.where(np.abs(t - self.centres[lo]) <= np.abs(t - self.centres[hi]), lo, hi)
        x = (t - self.centres[j]) / self.duration + 0.5
        return sin4_bump(x)[:, None] * self.vectors[j]


class ScriptedPatient:
    """A PatientMotion: see the module docstring. Build with ``make_patient_motion``."""

    def __init__(self, subject: Subject, profile: Profile, level: Level, seed: int = 0,
                 duration: float | None = None):
        self.subject, self.profile, self.level, self.seed = subject, profile, level, int(seed)
        if duration is not None and not (isinstance(duration, (int, float)) and duration > 0):
            raise ValueError(f"patient motion: duration: expected a positive number of seconds, got {duration!r}")
        self.duration = float(profile.duration if duration is None else duration)
        self.arm_side = subject.arm_side
        self.side = subject.side_sign
        self.placement: Placement = level.place(subject)
        self.path = self.placement.path
        self.hip = self.placement.hip
        self.nominal_shoulder = self.placement.nominal_shoulder.copy()
        # one random stream per (seed, subject): subjects differ, arm sides mirror
        rng = np.random.default_rng([self.seed, zlib.crc32(subject.name.encode("utf-8"))])
        # the random ingredients always span the whole profile (or the longer session), so a
        # shorter ``duration`` ends the same session early instead of drawing another one
        self._t_range = (-2.0, max(self.duration, profile.duration) + PAD)
        self._build_phase(rng)
        self._build_path_variation(rng)
        self._build_posture(rng)
        self._excursions = _Excursions(np.zeros(0), np.zeros((0, 3)), profile.excursion_duration)
        self._laps = self._forward_laps()
        self._excursions = self._build_excursions(rng)
        self._truth = None

    def _build_phase(self, rng) -> None:
        """1. phase: the exact integral of a quintic pace spline (cycles per second)."""
        p = self.profile
        t0, t1 = self._t_range
        # the profile's cycle times are for the paper's rectangle at the level's pace 4.6 s;
        # other levels scale them by their target pace
        pace_scale = self.level.cycle_time / p.proper_cycle_time
        jitter = SmoothRandom(rng, t0, t1, p.proper_cycle_time, p.cycle_time_sd, limit=p.cycle_time_max)
        grid = np.arange(t0, t1 + 0.05, 0.05)
        lam = compensation_level(p, grid)
        period = pace_scale * (p.proper_cycle_time + lam * (p.comp_cycle_time - p.proper_cycle_time))
        ramp = minimum_jerk(grid / p.start_ramp) * segment_blend(p, grid, "pace")  # parked: 0, wrong way: < 0
        self._pace: BSpline = make_interp_spline(grid, ramp * (1.0 + jitter(grid)[:, 0]) / period, k=5)
        self._phase_spline: BSpline = self._pace.antiderivative()
        self._phase0 = float(self._phase_spline(0.0))
        self._t_range = (grid[0], grid[-1])

    def _build_path_variation(self, rng) -> None:
        """2. a smooth random offset of the hand target in phase, knots at the path's
        landmarks of every cycle (table coordinates u = side * x, v, z)."""
        p = self.profile
        ph = self._phase(np.arange(*self._t_range, 1.0))
        n_cycles = int(np.ceil(self._phase(np.array([self._t_range[1]]))[0])) + 2
        first = min(-1, int(np.floor(ph.min() + 1e-6)) - 1)  # laps the wrong way go below 0
        knots = (np.arange(first, n_cycles + 1)[:, None] + self.path.key_phases()[None, :]).ravel()
        vals = rng.standard_normal((len(knots), 3)) * np.array([p.path_jitter, p.path_jitter, 0.3 * p.path_jitter])
        vals = p.path_jitter_max * np.tanh(vals / p.path_jitter_max)
        self._path_offset = make_interp_spline(knots, vals, k=5)
        self._path_knots = (knots[0], knots[-1])

    def _build_posture(self, rng) -> None:
        """3./4. random ingredients of the shoulder displacement, hand orientation and
        elbow swivel (local coords u = side * x), the lean direction and the girdle inverse."""
        p, s = self.profile, self.subject
        t0, t1 = self._t_range
        self._sway_offset = SmoothRandom(rng, t0, t1, 8.0, [p.sway_offset_sd, p.sway_offset_sd, 0.3 * p.sway_offset_sd], 3)
        self._sway_noise = SmoothRandom(rng, t0, t1, 0.7, [p.sway_noise_sd, p.sway_noise_sd, 0.5 * p.sway_noise_sd], 3)
        self._comp_lean = SmoothRandom(rng, t0, t1, p.comp_cycle_time, p.comp_lean_sd, 1,
                                       limit=2.5 * p.comp_lean_sd, mean=p.comp_lean)
        self._comp_noise = SmoothRandom(rng, t0, t1, 0.7, [p.comp_noise_sd, p.comp_noise_sd, 0.5 * p.comp_noise_sd], 3)
        wrist_sd, wrist_max = np.deg2rad(p.wrist_sd_deg), np.deg2rad(3 * p.wrist_sd_deg)
        self._wrist_noise = SmoothRandom(rng, t0, t1, 1.0, wrist_sd, 3, limit=wrist_max)
        self._palm_noise = SmoothRandom(rng, t0, t1, 1.3, wrist_sd, 2, limit=wrist_max)
        self._swivel_noise = SmoothRandom(rng, t0, t1, 1.5, np.deg2rad(p.swivel_sd_deg), 1,
                                          limit=np.deg2rad(3 * p.swivel_sd_deg))
        centre = self.path.centre
        self._reaching = not bool(getattr(self.path, "cyclic", True))
        if self._reaching and p.reach_lean_dir is not None:
            # reaching from a home near the body: the trunk flexes forward and bends / turns
            # medially, so the shoulder clears the hand when the target lies near the body
            lean_dir = self._local_to_r(np.asarray(p.reach_lean_dir, dtype=float))
        elif p.comp_lean_dir is None:
            lean_dir = np.array([centre[0] - self.nominal_shoulder[0], centre[1] - self.nominal_shoulder[1], 0.0])
        else:
            lean_dir = self._local_to_r(np.asarray(p.comp_lean_dir, dtype=float))
        self._lean_dir = lean_dir / np.linalg.norm(lean_dir)
        self._mean_reach = float(np.linalg.norm((centre - self.nominal_shoulder)[:2]))
        # centre-out reaching (non-cyclic) starts every reach from a home position near the
        # body: the leaning patient flexes the elbow more there (reach_keep_away)
        keep = p.reach_keep_away if self._reaching else p.comp_keep_away
        self._keep_away = keep * (s.upper_arm_length + s.forearm_length + s.hand_length)
        jac = arm_ik.girdle_jacobian(s)
        winv = np.diag(1.0 / GIRDLE_WEIGHTS)
        self._girdle_inverse = winv @ jac.T @ np.linalg.inv(jac @ winv @ jac.T)  # (5, 3)

    def _build_excursions(self, rng) -> _Excursions:
        """Brief excursions of the proper movement: with probability excursion_rate per
        cycle (never in two cycles in a row) a bump towards the hand's target (or along the
        sway when that already points there), sized so that the displacement peaks at
        ~excursion_peak, amplitude at most excursion_max."""
        p = self.profile
        centres, vectors, last = [], [], -10
        for k, (t_a, t_b) in enumerate(self._laps):
            if rng.random() < p.excursion_rate and k - last >= 2:
                tc = t_a + rng.uniform(0.25, 0.75) * (t_b - t_a)
                base = self._proper_sway(np.array([tc]))[0]
                u = self._hand_at(np.array([tc]))[0] - self.nominal_shoulder
                u[2] = 0.0
                u /= np.linalg.norm(u)
                if base @ u > 0.5 * np.linalg.norm(base) and np.linalg.norm(base) > 0.02:
                    u = base / np.linalg.norm(base)
                peak = p.excursion_peak * rng.uniform(0.97, 1.08)
                su = base @ u
                amp = min(-su + np.sqrt(su**2 - base @ base + peak**2), p.excursion_max)  # |base + amp u| = peak
                centres.append(tc)
                vectors.append(amp * u)
                last = k
        if not centres:
            return _Excursions(np.zeros(0), np.zeros((0, 3)), p.excursion_duration)
        return _Excursions(np.array(centres), np.array(vectors), p.excursion_duration)

    # ---- time laws -----------------------------------------------------------------------
    def _phase(self, t: np.ndarray) -> np.ndarray:
        return self._phase_spline(np.clip(t, *self._t_range)) - self._phase0

    def _forward_laps(self) -> np.ndarray:
        """The laps travelled forward up to duration + PAD: (K, 2) start and end times, s.

        A lap runs from the phase crossing an integer k upwards (or t = 0 at k = 0) to its
        next crossing of k + 1 upwards, with no crossing between: laps the wrong way, and
        the stretch from where the hand turned back forward to the next integer, are no
        laps; a rest within a lap leaves it one lap."""
        grid = np.arange(0.0, self._t_range[1], 0.01)
        ph = self._phase(grid)
        fl = np.floor(ph)
        i = np.flatnonzero(fl[1:] != fl[:-1])
        up = fl[i + 1] > fl[i]
        k = np.where(up, fl[i + 1], fl[i])  # the integer crossed
        t = grid[i] + (grid[i + 1] - grid[i]) / (ph[i + 1] - ph[i]) * (k - ph[i])
        for _ in range(4):  # Newton on the exact phase
            pace = self._pace(t)
            rate = np.where(up, np.maximum(pace, 1e-6), np.minimum(pace, -1e-6))
            t = np.clip(t - (self._phase(t) - k) / rate, 0.0, None)
        t = np.concatenate([[0.0], t])  # the session starts at phase 0
        k = np.concatenate([[0.0], k])
        up = np.concatenate([[True], up])
        lap = up[:-1] & up[1:] & (k[1:] == k[:-1] + 1)
        return np.column_stack([t[:-1][lap], t[1:][lap]])

    def _hand_at(self, t: np.ndarray) -> np.ndarray:
        """The hand's target at times t (N,): along the path, plus a fidgeting hand's small
        circles (profile segments' ``fidget``), m, R."""
        hand = self._hand_target(self._phase(t))
        r = segment_blend(self.profile, t, "fidget")
        if np.any(r):
            w = 2.0 * np.pi / self.profile.fidget_period
            hand = hand + self._local_to_r(np.column_stack([r * np.cos(w * t), r * np.sin(w * t), 0.0 * t]))
        return hand

    def _local_to_r(self, v: np.ndarray) -> np.ndarray:
        out = v.copy()
        out[..., 0] *= self.side
        return out

    def _hand_target(self, phase: np.ndarray) -> np.ndarray:
        off = self._path_offset(np.clip(phase, *self._path_knots))
        return self.path.point_at(phase) + self._local_to_r(off)

    def _proper_sway(self, t: np.ndarray, hand: np.ndarray | None = None) -> np.ndarray:
        p = self.profile
        if hand is None:
            hand = self._hand_at(t)
        rel = hand - self.path.centre
        rel[:, 2] = 0.0
        act = segment_blend(p, t, "activity")[:, None]
        raw = self._local_to_r(act * (self._sway_offset(t) + self._sway_noise(t))) + p.sway_gain * rel
        return soft_saturate(raw, p.sway_limit)

    def displacement_target(self, t: np.ndarray, hand: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """Desired shoulder displacement d(t) (N,3), m, R (profiles module docstring)."""
        p = self.profile
        proper = self._proper_sway(t, hand) + self._excursions(t)
        rel = hand - self.path.centre
        rel[:, 2] = 0.0
        if self._reaching:
            # reaching: the trunk stays flexed forward through the reach; it goes further
            # with the hand out to a target, but does not recline when the target lies
            # nearer the body (the hand comes back by the elbow): the part of the hand's
            # offset against the lean is dropped, smoothly (softplus-like, C-infinity)
            along = rel @ self._lean_dir
            k = 0.02
            keep = 0.5 * (along + np.sqrt(along**2 + k**2)) - along  # ~max(0, -along)
            rel = rel + keep[:, None] * self._lean_dir
        act = segment_blend(p, t, "activity")[:, None]
        comp = self._comp_lean(t) * self._lean_dir + p.comp_gain * rel + self._local_to_r(act * self._comp_noise(t))
        # a leaning patient keeps the hand at a working distance (elbow not jammed): the
        # shoulder stays >= keep_away from the hand horizontally (smooth, radially)
        # (less when the target is near, more when it is far: the elbow still works a little)
        v = self.nominal_shoulder + comp - hand
        v[:, 2] = 0.0
        r = np.linalg.norm(v, axis=1)
        reach = np.linalg.norm((hand - self.nominal_shoulder)[:, :2], axis=1) - self._mean_reach
        r_min = self._keep_away + p.comp_keep_gain * reach
        r_new = r_min + arm_ik.smooth_clamp(r - r_min, 0.0, np.inf, knee=0.03)
        comp = comp + v * (r_new / r - 1.0)[:, None]
        start = minimum_jerk(t / p.start_ramp)[:, None]
        return start * ((1.0 - lam)[:, None] * proper + lam[:, None] * comp)

    # ---- PatientMotion -------------------------------------------------------------------
    def evaluate(self, t) -> BodyKinematics:
        """True kinematics at times t (any shape; flattened to (N,)), s."""
        t = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        s, side, p = self.subject, self.side, self.profile
        phase = self._phase(t)
        lam = compensation_level(p, t)
        act = segment_blend(p, t, "activity")[:, None]  # the natural variation, less at rest
        hand = self._hand_at(t)
        d = self.displacement_target(t, hand, lam)

        # trunk and girdle angles for the displacement: least-norm + Gauss-Newton
        ang = d @ self._girdle_inverse.T
        for _ in range(2):
            gp = arm_ik.girdle_points(s, self.hip, ang[:, :3], ang[:, 3:])
            ang = ang + (d - (gp["shoulder"] - self.nominal_shoulder)) @ self._girdle_inverse.T
        gp = arm_ik.girdle_points(s, self.hip, ang[:, :3], ang[:, 3:])
        shoulder = gp["shoulder"]

        # arm: pass 1 with the fingers pointing away from the shoulder, pass 2 along the forearm
        swivel_dir = arm_ik.elbow_swivel_direction(gp["trunk_rot"], side)
        swivel = side * act[:, 0] * self._swivel_noise(t)[:, 0]
        palm_n = act * self._palm_noise(t)
        hint = arm_ik.normalize(np.stack([side * palm_n[:, 0], palm_n[:, 1], np.ones_like(t)], axis=-1))
        f1 = hand - shoulder
        f1[:, 2] = 0.0
        arm1 = arm_ik.solve_arm(s, shoulder, hand, f1, hint, swivel_dir, swivel, with_wrist=False)
        xf = arm1["forearm0_rot"][:, :, 0]
        f2 = arm_ik.normalize(xf * np.array([1.0, 1.0, 0.5])) + self._local_to_r(act * self._wrist_noise(t))
        arm = arm_ik.solve_arm(s, shoulder, hand, f2, hint, swivel_dir, swivel)

        return BodyKinematics(
            t=t, shoulder=shoulder, elbow=arm["elbow"], wrist=arm["wrist"], hand=arm["hand"],
            trunk_rot=gp["trunk_rot"], scapula_rot=gp["scapula_rot"], acromion=gp["acromion"],
            upper_arm_rot=arm["upper_arm_rot"], forearm_rot=arm["forearm_rot"], hand_rot=arm["hand_rot"],
            trunk_angles=ang[:, :3], girdle_angles=ang[:, 3:], elbow_flexion=arm["elbow_flexion"],
            pronation=arm["pronation"], wrist_angles=arm["wrist_angles"], phase=phase, compensation=lam)

    def truth_grid(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, shoulder displacement |S - S_nom| (m), compensation) at TRUTH_RATE over
        [0, duration] (cached)."""
        if self._truth is None:
            t = np.arange(0.0, self.duration, 1.0 / TRUTH_RATE)
            disp, lam = np.empty(len(t)), np.empty(len(t))
            for i in range(0, len(t), 20000):  # block by block: the memory of one block's kinematics
                k = self.evaluate(t[i:i + 20000])
                disp[i:i + 20000] = np.linalg.norm(k.shoulder - self.nominal_shoulder, axis=1)
                lam[i:i + 20000] = k.compensation
            self._truth = (t, disp, lam)
        return self._truth

    def laps(self) -> np.ndarray:
        """The complete cycles in [0, duration]: (K, 2) start and end times, s (forward laps,
        ``_forward_laps``)."""
        return self._laps[self._laps[:, 1] <= self.duration + 1e-9]

    def fractions_outside(self, radius: float) -> np.ndarray:
        """Per complete cycle, the fraction of the cycle's time with |S - S_nom| > radius."""
        t, disp, _ = self.truth_grid()
        idx = np.searchsorted(t, self.laps())
        out = disp > radius
        return np.array([out[i:j].mean() for i, j in idx])

    def summary(self) -> dict:
        """Plain description for headers and one-line summaries (SI units)."""
        labels = [c.label for c in self.cycles()]
        return {"subject": self.subject.to_dict(), "profile": self.profile.name, "level": self.level.name,
                "seed": self.seed, "duration_s": self.duration, "arm_side": self.arm_side,
                "nominal_shoulder": [float(v) for v in self.nominal_shoulder],
                "cycles": {lab: labels.count(lab) for lab in ("proper", "transition", "compensatory")}}

    def cycles(self, radius: float = 0.10) -> list[Cycle]:
        """The complete cycles in [0, duration] with label (from the compensation level:
        proper when below 0.02 throughout, compensatory when above 0.98 throughout,
        else transition) and the truth rule's fraction outside ``radius`` and the max
        displacement, from the true shoulder on a 100 Hz grid."""
        t, disp, lam = self.truth_grid()
        b = self.laps()
        idx = np.searchsorted(t, b)
        out = []
        for k, (i, j) in enumerate(idx):
            lk = lam[i:j]
            label = "proper" if lk.max() < 0.02 else "compensatory" if lk.min() > 0.98 else "transition"
            out.append(Cycle(index=k, t_start=float(b[k, 0]), t_end=float(b[k, 1]), label=label,
                             fraction_outside=float(np.mean(disp[i:j] > radius)),
                             max_displacement=float(disp[i:j].max())))
        return out


def make_patient_motion(subject: Subject | str, profile: Profile | str, level: Level | str = "rectangle",
                        seed: int = 0, duration: float | None = None) -> ScriptedPatient:
    """The virtual patient for a subject (Subject or name/file), a behaviour profile (name
    or Profile, see tracking.sim.profiles) and a level (Level or name/file).

    duration: s, the session length (default: the profile's own). Shorter ends the session
    early (the first 70 s of ``paper`` are proper movement); longer holds the last
    segment's behaviour."""
    subj = load_subject(subject) if isinstance(subject, str) else subject
    lvl = load_level(level) if isinstance(level, str) else level
    return ScriptedPatient(subj, get_profile(profile), lvl, seed, duration)
