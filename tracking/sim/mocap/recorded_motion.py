"""Recorded arm motion as the virtual patient's ``PatientMotion`` (docs/real-motion.md).

Trials of one arm (marker files of one layout, ``marker_map``) play in sequence: a lead-in
rest holding the first pose, each trial, a rest between trials carrying the last pose into
the next first one segment by segment (minimum jerk, rigid: ``rest_blend``), a rest at the
end. Every quantity is built from
landmark trajectories:

- GH centre: a functional fit over all trials (SCoRE, Ehrig et al. 2006, J Biomech
  39:2798): the point fixed in both the acromion cluster and the upper-arm cluster, by
  linear least squares; Rab et al.'s (2002) offset below the acromion is the fallback when
  the trials do not rotate the humerus enough to determine it;
- elbow centre: midpoint of the epicondyles; wrist centre: midpoint of the styloids (both
  rebuilt from the static trial through the upper-arm and forearm clusters);
- hand (the point that traces the path): centroid of the hand cluster;
- frames: upper arm A from GH to elbow with z_A along the epicondyle axis (lateral for a
  right arm, medial for a left one, as ``tracking.body.arm_ik.arm_frames``); forearm before
  pronation F0 (x_F elbow to wrist, z_F0 = z_A); hand H from the hand cluster; thorax from
  the two acromion clusters and the sternum; shoulder girdle from the acromion cluster;
  thorax and girdle are the identity in the static trial (upright by definition).

Laboratory to robot frame R: x from the other acromion to the moving arm's (made
horizontal; x points to the patient's right), z the laboratory vertical, y = z x x
(forward); translated so that the GH centre at the start of the first trial is
``MotionOptions.nominal_shoulder``. Trajectories are low-pass filtered (zero-phase
Butterworth, 4th order, ``cutoff_hz``) and interpolated by quintic splines, so the sensor
models may differentiate them numerically.

Compensation on real motion (``MotionOptions.lean_m``): on the chosen trials, the trunk
leans forward about a hip axis ``hip_below_shoulder_m`` below the shoulder so that the GH
centre moves by ``lean_m`` (minimum-jerk ramps over the first and last ``lean_ramp``
fraction of the trial); the hand keeps its recorded path, the elbow is re-solved by
two-link IK on the recorded segment lengths in the recorded swivel plane. Every trial is
labelled by the paper's rule on its true shoulder (``RecordedMotion.cycles``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import make_interp_spline
from scipy.signal import butter, filtfilt

from tracking.paths import minimum_jerk
from tracking.geometry.rotations import skew
from tracking.body import arm_ik
from tracking.body.subject import WINTER, Subject
from tracking.sim.kinematics import BodyKinematics
from tracking.truth.cycles import Cycle
from tracking.sim.mocap.rest_blend import rigid_blend
from tracking.sim.mocap.trials import Trials, fit_gh, lab_to_robot, load_trials, trial_channels

# channels: points (lab, then R) from which evaluate() builds the kinematics
CHANNELS = ("gh", "elbow", "lep", "mep", "wrist", "spr", "spu", "hand", "hand_x", "hand_y",
            "acromion", "scap_x", "scap_y", "other_acromion", "sternum")
TRUNK_CHANNELS = ("gh", "acromion", "scap_x", "scap_y", "other_acromion", "sternum")


@dataclass(frozen=True)
class MotionOptions:
    """How recorded trials become a session. Times s, lengths m.

    lead_in_s: rest before the first trial (the tracker's calibration posture);
    rest_s: rest between trials (blend of the last pose into the next); tail_s: rest after
    the last. cutoff_hz: low-pass of the landmarks. max_gap_s: longest marker gap bridged.
    nominal_shoulder: (3,) R, where the GH centre at the start of the first trial goes
    (default: where S1 sits at the table, x mirrored for a left arm; docs/virtual-patient.md).
    lean_m: added trunk lean at the shoulder (0 = none) on the trials ``lean_trials``
    ("odd": 1st, 3rd, ...; "even"; "all"); lean_ramp: fraction of a trial for each ramp.
    hip_below_shoulder_m: the lean's pivot below the shoulder. radius: the truth rule's
    tolerance and fraction_outside its allowed share (the paper's 10 cm / 20 %). mirror: play the recorded arm as the other
    arm, reflected in the patient's midsagittal plane (x -> -x in R; e.g. a left arm in the
    right-arm exoskeleton). subject_name, height_m: the ``Subject`` the exoskeleton is fitted
    to (segment lengths from the recording; height default: from them by Winter's fractions).
    rigid_humerus: the upper arm one rigid body turning about the GH centre
    (``trial_channels``), else each landmark on its own skin cluster.
    """

    lead_in_s: float = 4.0
    rest_s: float = 2.0
    tail_s: float = 2.0
    cutoff_hz: float = 6.0
    max_gap_s: float = 0.25
    nominal_shoulder: tuple[float, float, float] | None = None
    lean_m: float = 0.0
    lean_trials: str = "odd"
    lean_ramp: float = 0.2
    hip_below_shoulder_m: float = 0.48
    radius: float = 0.10
    fraction_outside: float = 0.20
    mirror: bool = False
    subject_name: str = "recorded"
    height_m: float | None = None
    rigid_humerus: bool = True

    def __post_init__(self) -> None:
        for name in ("lead_in_s", "rest_s", "tail_s", "lean_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and 0 <= v <= 600):
                raise ValueError(f"MotionOptions.{name}: expected 0..600, got {v!r}")
        if not 0.5 <= self.cutoff_hz <= 40:
            raise ValueError(f"MotionOptions.cutoff_hz: expected 0.5..40 Hz, got {self.cutoff_hz!r}")
        if self.lean_trials not in ("odd", "even", "all"):
            raise ValueError(f"MotionOptions.lean_trials: expected 'odd', 'even' or 'all', got {self.lean_trials!r}")
        if not 0 < self.lean_ramp <= 0.5:
            raise ValueError(f"MotionOptions.lean_ramp: expected 0 < ramp <= 0.5, got {self.lean_ramp!r}")
        if not self.lean_m < self.hip_below_shoulder_m:
            raise ValueError("MotionOptions.lean_m: must be smaller than hip_below_shoulder_m")

    def leans(self, k: int) -> bool:
        """Whether trial k (0-based) gets the added lean."""
        return self.lean_m > 0 and (self.lean_trials == "all" or (k % 2 == 0) == (self.lean_trials == "odd"))


# ----------------------------------------------------------------------------- small math

def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _orth(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """v made orthogonal to the unit ``axis`` and normalised (rows)."""
    return _unit(v - np.sum(v * axis, axis=-1, keepdims=True) * axis)


def frame_from_points(origin: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """(N, 3, 3) frame with x towards px and y towards py (Gram-Schmidt), columns the axes."""
    x = _unit(px - origin)
    y = _orth(py - origin, x)
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def two_link_elbow(shoulder, wrist, l1, l2, hint) -> np.ndarray:
    """Elbow (N, 3) at l1 from ``shoulder`` and l2 from ``wrist``, on the side of ``hint``
    (the recorded elbow): the circle of solutions' point closest to it."""
    d_vec = wrist - shoulder
    d = np.linalg.norm(d_vec, axis=-1)
    d = np.clip(d, np.abs(l1 - l2) + 1e-6, l1 + l2 - 1e-6)
    u = d_vec / np.linalg.norm(d_vec, axis=-1, keepdims=True)
    a = (l1 ** 2 - l2 ** 2 + d ** 2) / (2 * d)
    r = np.sqrt(np.maximum(l1 ** 2 - a ** 2, 0.0))
    perp = _orth(hint - shoulder, u)
    return shoulder + a[:, None] * u + r[:, None] * perp


def _rotate_about_x(points: np.ndarray, pivot: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """points (N, 3) rotated by angle (N,) rad about the x axis through ``pivot`` (+ = y to z)."""
    c, s = np.cos(angle), np.sin(angle)
    q = points - pivot
    return pivot + np.stack([q[:, 0], c * q[:, 1] - s * q[:, 2], s * q[:, 1] + c * q[:, 2]], axis=-1)


def _minimum_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, 3, 3) the smallest rotations taking unit vectors a to b (Rodrigues)."""
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    k = skew(v)
    return np.eye(3) + k + (k @ k) / (1.0 + c)[:, None, None]


# ----------------------------------------------------------------------------- the motion

def _hold(a: dict, n: int) -> dict:
    return {k: np.repeat(a[k][None], n, axis=0) for k in CHANNELS}


def add_lean(ch: dict, s: np.ndarray, opts: MotionOptions, nominal: np.ndarray) -> dict:
    """The channels (R frame) of one trial with the trunk leaned forward by the profile
    s (F,) 0..1 times ``opts.lean_m`` at the shoulder; the hand path kept, the elbow
    re-solved (module docstring)."""
    d = opts.hip_below_shoulder_m
    angle = -2.0 * np.arcsin(opts.lean_m / (2.0 * d)) * s  # about +x: negative tips the trunk forward (+y)
    pivot = nominal - np.array([0.0, 0.0, d])
    out = dict(ch)
    for k in TRUNK_CHANNELS:
        out[k] = _rotate_about_x(ch[k], pivot, angle)
    l1 = np.linalg.norm(ch["elbow"] - ch["gh"], axis=1)
    l2 = np.linalg.norm(ch["wrist"] - ch["elbow"], axis=1)
    out["elbow"] = two_link_elbow(out["gh"], ch["wrist"], l1, l2, ch["elbow"])
    turn = _minimum_rotation(_unit(ch["elbow"] - ch["gh"]), _unit(out["elbow"] - out["gh"]))
    for k in ("lep", "mep"):
        out[k] = out["elbow"] + np.einsum("fij,fj->fi", turn, ch[k] - ch["elbow"])
    return out


class RecordedMotion:
    """Recorded trials as a ``PatientMotion`` (robot frame R, m, s, rad; module docstring).

    trials: ``load_trials``' result. options: ``MotionOptions``. Attributes: duration (s),
    arm_side, nominal_shoulder (3,), gh_method (how the GH centre was found), trial_spans
    [(t_start, t_end)] s, source_files.
    """

    def __init__(self, trials: Trials, options: MotionOptions | None = None):
        self.options = opts = options or MotionOptions()
        recorded_sign = 1.0 if trials.side == "right" else -1.0
        self.side_sign = -recorded_sign if opts.mirror else recorded_sign
        self.arm_side = "right" if self.side_sign > 0 else "left"
        self.recorded_side = trials.side
        self.source_files = [t.source for t in trials.trials]
        rate = trials.trials[0].rate_hz
        gh_static, self.gh_method = fit_gh(trials, opts.max_gap_s)
        m = lab_to_robot(trials.static, trials.markers, trials.marker_map.up_axis)
        lab = [trial_channels(t, trials, gh_static, opts.max_gap_s, opts.rigid_humerus) for t in trials.trials]
        origin = np.mean(lab[0]["gh"][:10], axis=0)
        self.nominal_shoulder = np.asarray(opts.nominal_shoulder if opts.nominal_shoulder is not None
                                           else (0.056 * self.side_sign, -0.19, 0.92), dtype=float)
        if opts.mirror:
            m = np.diag([-1.0, 1.0, 1.0]) @ m
        to_r = lambda x: (x - origin) @ m.T + self.nominal_shoulder
        per_trial = [{k: to_r(c[k]) for k in CHANNELS} for c in lab]
        lean = [np.zeros(len(c["gh"])) for c in per_trial]
        for k, c in enumerate(per_trial):
            if opts.leans(k):
                n = len(c["gh"])
                tau = np.linspace(0.0, 1.0, n)
                lean[k] = np.minimum(minimum_jerk(tau / opts.lean_ramp), minimum_jerk((1.0 - tau) / opts.lean_ramp))
                per_trial[k] = add_lean(c, lean[k], opts, self.nominal_shoulder)
        # the static pose's thorax frame in R: the identity by definition (module docstring)
        st = trial_channels(trials.static, trials, gh_static, opts.max_gap_s, opts.rigid_humerus)
        self._trunk_static = np.eye(3)
        self._trunk_static = self._trunk({k: np.nanmean(to_r(st[k]), axis=0)[None] for k in CHANNELS})[0]
        pieces, comp, phase, spans = [], [], [], []
        n_lead, n_rest, n_tail = (max(int(round(x * rate)), 2) for x in (opts.lead_in_s, opts.rest_s, opts.tail_s))
        first = {k: per_trial[0][k][0] for k in CHANNELS}
        pieces.append(_hold(first, n_lead))
        comp.append(np.zeros(n_lead))
        phase.append(np.zeros(n_lead))
        n = n_lead
        for k, c in enumerate(per_trial):
            f = len(c["gh"])
            spans.append((n / rate, (n + f) / rate))
            pieces.append(c)
            comp.append(lean[k])
            phase.append(k + np.arange(f) / f)
            n += f
            last = {key: c[key][-1] for key in CHANNELS}
            if k + 1 < len(per_trial):
                nxt = {key: per_trial[k + 1][key][0] for key in CHANNELS}
                pieces.append(rigid_blend(last, nxt, n_rest))
                n_gap = n_rest
            else:
                pieces.append(_hold(last, n_tail))
                n_gap = n_tail
            comp.append(np.zeros(n_gap))
            phase.append(np.full(n_gap, k + 1.0))
            n += n_gap
        data = np.concatenate([np.concatenate([p[k] for p in pieces]) for k in CHANNELS], axis=1)  # (T, 3C)
        b, a = butter(4, opts.cutoff_hz / (0.5 * rate))
        data = filtfilt(b, a, data, axis=0)
        self._t = np.arange(len(data)) / rate
        self.duration = float(self._t[-1])
        self._spline = make_interp_spline(self._t, data, k=5)
        self._comp = np.concatenate(comp)
        self._phase = np.concatenate(phase)
        self.trial_spans = spans
        self.leaned = [opts.leans(k) for k in range(len(per_trial))]
        self._cycles: list[Cycle] | None = None

    def _trunk(self, c: dict) -> np.ndarray:
        """Thorax frame (N, 3, 3) from both acromions and the sternum: x to the patient's
        right, z from the sternum towards mid-acromion, relative to the static trial's."""
        x = _unit((c["acromion"] - c["other_acromion"]) * self.side_sign)
        z = _orth(0.5 * (c["acromion"] + c["other_acromion"]) - c["sternum"], x)
        return np.stack([x, np.cross(z, x), z], axis=-1) @ self._trunk_static.T

    def _channels(self, t) -> dict[str, np.ndarray]:
        tt = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        v = self._spline(tt)
        return {k: v[:, 3 * i:3 * i + 3] for i, k in enumerate(CHANNELS)}

    def evaluate(self, t) -> BodyKinematics:
        """True kinematics at times t (N,), s (``tracking.sim.kinematics.BodyKinematics``)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        c = self._channels(t)
        side = self.side_sign
        xa = _unit(c["elbow"] - c["gh"])
        za = _orth(side * (c["lep"] - c["mep"]), xa)
        ra = np.stack([xa, np.cross(za, xa), za], axis=-1)
        xf = _unit(c["wrist"] - c["elbow"])
        zf = _orth(za, xf)
        rf0 = np.stack([xf, np.cross(zf, xf), zf], axis=-1)
        flexion = np.arctan2(np.sum(xf * ra[:, :, 1], axis=-1), np.sum(xf * xa, axis=-1))
        rh = frame_from_points(c["hand"], c["hand_x"], c["hand_y"])
        pronation, wrist_angles, rf = arm_ik.wrist_angles_from_frames(rf0, rh, side)
        trunk = self._trunk(c)
        scap = frame_from_points(c["acromion"], c["scap_x"], c["scap_y"])
        if self.options.mirror:  # points reflected by P = diag(-1, 1, 1) give P S diag(1, 1, -1): want P S P
            scap = scap @ np.diag([-1.0, 1.0, -1.0])
        trunk_angles = _trunk_angles(trunk, side)
        girdle = np.einsum("nji,njk->nik", trunk, scap)
        girdle_angles = np.stack([-side * np.arcsin(np.clip(-girdle[:, 2, 0], -1, 1)),
                                  side * np.arctan2(girdle[:, 1, 0], girdle[:, 0, 0])], axis=-1)
        idx = np.clip(np.round(np.clip(t, 0, self.duration) * (len(self._t) - 1) / max(self.duration, 1e-9)).astype(int),
                      0, len(self._t) - 1)
        return BodyKinematics(t=t, shoulder=c["gh"], elbow=c["elbow"], wrist=c["wrist"], hand=c["hand"],
                              trunk_rot=trunk, scapula_rot=scap, acromion=c["acromion"], upper_arm_rot=ra,
                              forearm_rot=rf, hand_rot=rh, trunk_angles=trunk_angles, girdle_angles=girdle_angles,
                              elbow_flexion=flexion, pronation=pronation, wrist_angles=wrist_angles,
                              phase=self._phase[idx], compensation=self._comp[idx])

    def cycles(self, radius: float | None = None) -> list[Cycle]:
        """One cycle per trial, labelled by the paper's rule on the true shoulder:
        "compensatory" when it is beyond ``radius`` (default ``MotionOptions.radius``) from
        the nominal shoulder for more than ``MotionOptions.fraction_outside`` of the trial,
        else "proper"; with that fraction and the maximum displacement, at the recording's
        frames. (An added lean does not make a trial compensatory by itself: a lean during
        a movement that carries the shoulder back may leave it inside.)"""
        r = self.options.radius if radius is None else radius
        if self._cycles is None or radius is not None:
            out = []
            for k, (t0, t1) in enumerate(self.trial_spans):
                tt = self._t[(self._t >= t0) & (self._t < t1)]
                disp = np.linalg.norm(self._channels(tt)["gh"] - self.nominal_shoulder, axis=1)
                frac = float(np.mean(disp > r))
                out.append(Cycle(index=k, t_start=float(t0), t_end=float(t1),
                                 label="compensatory" if frac > self.options.fraction_outside else "proper",
                                 fraction_outside=frac, max_displacement=float(disp.max())))
            if radius is not None:
                return out
            self._cycles = out
        return list(self._cycles)

    @property
    def subject(self) -> Subject:
        """The recorded person as a ``Subject``: segment lengths the medians over the session;
        the acromion (where the shoulder marker sits) relative to the GH centre as recorded in
        the set-up posture (the lead-in rest, R axes). The exoskeleton is fitted and its
        shoulder camera aimed with this Subject's body model: with the model's acromion
        instead, a recording whose acromion cluster sits medial of the GH centre (ADL001: 2 cm
        medial, the model 2.4 cm lateral) puts the marker out of the camera's view."""
        kin = self.evaluate(self._t[::10])
        upper = float(np.median(np.linalg.norm(kin.elbow - kin.shoulder, axis=1)))
        fore = float(np.median(np.linalg.norm(kin.wrist - kin.elbow, axis=1)))
        hand = float(np.median(np.linalg.norm(kin.hand - kin.wrist, axis=1)))
        height = self.options.height_m or float(np.clip((upper + fore) / (WINTER["upper_arm"] + WINTER["forearm"]),
                                                        1.2, 2.2))
        acromion = kin.acromion[0] - kin.shoulder[0]  # the lead-in pose (t = 0)
        return Subject(name=self.options.subject_name, height=height, arm_side=self.arm_side,
                       upper_arm_length=upper, forearm_length=fore, hand_length=float(np.clip(hand, 0.03, 0.15)),
                       acromion_lateral=float(self.side_sign * acromion[0]), acromion_forward=float(acromion[1]),
                       acromion_offset=float(acromion[2]))

    def summary(self) -> dict:
        labels = [c.label for c in self.cycles()]
        return {"motion_files": self.source_files, "arm_side": self.arm_side, "duration_s": self.duration,
                "gh_centre": self.gh_method, "nominal_shoulder": self.nominal_shoulder.tolist(),
                "cycles": {lab: labels.count(lab) for lab in ("proper", "compensatory")}}


def _trunk_angles(trunk: np.ndarray, side: float) -> np.ndarray:
    """(N, 3) (hip flexion, lateral bend, axial rotation), rad, inverting
    ``arm_ik.trunk_rotation``: R_T = Rx(-flexion) Ry(side bend) Rz(-side axial)."""
    a = np.arctan2(-trunk[:, 1, 2], trunk[:, 2, 2])
    b = np.arcsin(np.clip(trunk[:, 0, 2], -1.0, 1.0))
    c = np.arctan2(-trunk[:, 0, 1], trunk[:, 0, 0])
    return np.stack([-a, side * b, -side * c], axis=-1)


def load_recorded_motion(files: list[str | Path], static: str | Path | None = None,
                         marker_map: str | Path | None = None, arm_side: str | None = None,
                         options: MotionOptions | None = None) -> RecordedMotion:
    """``RecordedMotion`` of marker files (``load_trials`` then the motion)."""
    return RecordedMotion(load_trials(files, static, marker_map, arm_side), options)
