"""An Armeo-Spring-like exoskeleton: kinematic chain, URDF, fitting to a patient, and
the cuff-constrained posture that follows the simulated arm.

No kinematic table of the Armeo Spring is published; this chain is our own assumption,
shaped after the device (Cortes et al. section 3.2.2: revolute joints with encoders and
prismatic length adjustments). Right arm as tabulated; the left arm's chain is its mirror
image in the robot frame's sagittal plane (``mirror_chain``, ``tracking.geometry.mirror``:
the same joint values give link frames M T M). Base frame axes = robot frame axes (x right,
y forward, z up); at all joint values 0 the device is in its fitting posture (humerus
hanging, elbow at 90 deg, forearm forward).

==  ===========  =========  ======  =====================  ==============================
 #  joint        type       parent  origin in parent (m)   axis (joint frame)
==  ===========  =========  ======  =====================  ==============================
 1  sh_abd1      revolute   base    (0, 0, 0)              z: shoulder abduction, part 1
 2  sh_abd2      revolute   l1      (0.055, 0, 0)          z: shoulder abduction, part 2
 3  sh_flex      revolute   l2      (0, 0, -0.205)         x: shoulder flexion (elevation)
 4  sh_rot       revolute   l3      (0, 0, 0)              -z: rotation about the arm bar
 5  ua_length    prismatic  l4      (0, 0, 0)              -z: upper-arm length (per patient)
 6  elbow        revolute   l5      (0, 0, 0)              x: elbow flexion
 7  fa_length    prismatic  l6      (0, 0, 0)              y: forearm length (per patient)
 8  fa_rot       revolute   l7      (0, 0, 0)              y: forearm pronation/supination
 9  wrist        revolute   l8      (0, 0.03, 0)           x: wrist flexion
==  ===========  =========  ======  =====================  ==============================

Fitting to a patient (``fit_exoskeleton``): the base is placed at GH + (0.015, -0.02, 0.22)
m of the fitting posture: the first vertical axis passes 2.5 cm from the GH centre, the
flexion axis runs 7 cm lateral, 2 cm behind and 1.5 cm above it, and the bars run 7 cm lateral of the humerus and forearm; the
upper-arm length is set so the exoskeleton's elbow axis sits 1.2 cm above and 2 cm
behind the patient's (axes parallel but not aligned: the kinematic mismatch). Cuffs: one
on the upper-arm bar (link l5) at 60 % of the humerus, one on the forearm bar (l7) at 75 %
of the forearm. Camera r0 sits on the base link l0 above the acromion marker, camera r1
on link l5 (the paper's l8: the link near the elbow) 15 cm from the upper-arm marker.

Posture (``follow_arm``): the five revolute joints sh_abd1..elbow minimise, per sample,
the cuff residuals (damped Newton, vectorised over all samples, each sample iterated
to convergence so the posture is as smooth as the arm): upper-arm cuff
position (perpendicular to the humerus stiff, 2 mm; along it the cuff slides, 10 mm),
orientation (2 deg; roll about the humerus 3.5 deg, soft tissue), forearm cuff position
(4 mm perpendicular, 30 mm sliding). fa_rot and wrist copy the patient's pronation and
wrist flexion. Encoders: 4096 counts per turn; length scales read to 1 mm.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tracking.geometry.exoskeleton_links import CAMERA_LINKS, UPPER_ARM_LINK, urdf_path
from tracking.geometry.mirror import mirror_points, mirror_revolute_axis
from tracking.geometry.rotations import rot_axis, rot_x, rot_z, vee
from tracking.geometry.se3 import inv_T, make_T

ENCODER_COUNTS = 4096
LENGTH_RESOLUTION = 0.001


@dataclass(frozen=True)
class Joint:
    name: str
    kind: str  # "revolute" or "prismatic"
    parent: str
    child: str
    origin: tuple[float, float, float]
    axis: tuple[float, float, float]


CHAIN: tuple[Joint, ...] = (
    Joint("sh_abd1", "revolute", "l0", "l1", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    Joint("sh_abd2", "revolute", "l1", "l2", (0.055, 0.0, 0.0), (0.0, 0.0, 1.0)),
    Joint("sh_flex", "revolute", "l2", "l3", (0.0, 0.0, -0.205), (1.0, 0.0, 0.0)),
    Joint("sh_rot", "revolute", "l3", "l4", (0.0, 0.0, 0.0), (0.0, 0.0, -1.0)),
    Joint("ua_length", "prismatic", "l4", "l5", (0.0, 0.0, 0.0), (0.0, 0.0, -1.0)),
    Joint("elbow", "revolute", "l5", "l6", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
    Joint("fa_length", "prismatic", "l6", "l7", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    Joint("fa_rot", "revolute", "l7", "l8", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    Joint("wrist", "revolute", "l8", "l9", (0.0, 0.03, 0.0), (1.0, 0.0, 0.0)),
)
JOINT_NAMES = tuple(j.name for j in CHAIN)
LINK_NAMES = ("l0",) + tuple(j.child for j in CHAIN)
FREE = (0, 1, 2, 3, 5)  # joints solved by the cuff constraints
FOREARM_LINK = "l7"



def mirror_chain(chain: tuple[Joint, ...]) -> tuple[Joint, ...]:
    """The chain's mirror image in the sagittal plane: origins M o, revolute axes -M a,
    prismatic axes M a (``tracking.geometry.mirror``)."""
    def axis(j):
        return mirror_revolute_axis(j.axis) if j.kind == "revolute" else mirror_points(j.axis)

    return tuple(Joint(j.name, j.kind, j.parent, j.child, tuple(float(v) for v in mirror_points(j.origin)),
                       tuple(float(v) + 0.0 for v in axis(j))) for j in chain)


CHAINS = {"right": CHAIN, "left": mirror_chain(CHAIN)}
# joint origins in the parent, axes, per arm side
_ORIGINS = {side: tuple(make_T(np.eye(3), np.array(j.origin)) for j in c) for side, c in CHAINS.items()}
_AXES = {side: tuple(np.array(j.axis, float) for j in c) for side, c in CHAINS.items()}

BASE_OFFSET = np.array([0.015, -0.02, 0.22])  # base - GH centre in the fitting posture
ELBOW_MISALIGN_UP = 0.012
R0_DISTANCE, R1_DISTANCE = 0.16, 0.15  # m, camera to marker in the working posture
UA_CUFF_FRACTION = 0.6
FA_CUFF_FRACTION = 0.75


def fk(q: np.ndarray, upto: str = "l9", arm_side: str = "right") -> dict[str, np.ndarray]:
    """Forward kinematics in the base frame: link frames T_l^base (N, 4, 4) for every link
    up to ``upto``, joint values q (N, 9) (rad / m), of the ``arm_side`` chain."""
    q = np.atleast_2d(np.asarray(q, float))
    N = q.shape[0]
    T = {"l0": np.broadcast_to(np.eye(4), (N, 4, 4))}
    axes, origins = _AXES[arm_side], _ORIGINS[arm_side]
    for i, j in enumerate(CHAINS[arm_side]):
        Jt = np.zeros((N, 4, 4))
        Jt[:, 3, 3] = 1.0
        if j.kind == "revolute":
            Jt[:, :3, :3] = rot_axis(axes[i], q[:, i])
        else:
            Jt[:, :3, :3] = np.eye(3)
            Jt[:, :3, 3] = q[:, i, None] * axes[i]
        T[j.child] = T[j.parent] @ origins[i] @ Jt
        if j.child == upto:
            break
    return T


@dataclass
class ExoFit:
    """The exoskeleton fitted to one patient. base: (3,) base position in R, m.
    lengths: (ua_length, fa_length) m. T_ucuff_l5, T_fcuff_l7: cuff frames in their links.
    T_cam_link_nominal / _true: camera mounts by design and as built (mount error).
    arm_side: the chain (``CHAINS``) the links follow."""

    base: np.ndarray
    lengths: tuple[float, float]
    T_ucuff: np.ndarray
    T_fcuff: np.ndarray
    T_cam_link_nominal: dict[str, np.ndarray]
    T_cam_link_true: dict[str, np.ndarray] = field(default_factory=dict)
    arm_side: str = "right"

    @property
    def T_base(self) -> np.ndarray:
        return make_T(np.eye(3), self.base)

    def q_full(self, q_free: np.ndarray, pronation: np.ndarray, wrist: np.ndarray) -> np.ndarray:
        """Full joint vector (N, 9) from the solved joints (N, 5) and the copied ones."""
        N = q_free.shape[0]
        q = np.zeros((N, 9))
        q[:, list(FREE)] = q_free
        q[:, 4] = self.lengths[0]
        q[:, 6] = self.lengths[1]
        q[:, 7] = pronation
        q[:, 8] = wrist
        return q

    def link_poses(self, q: np.ndarray, upto: str = "l9") -> dict[str, np.ndarray]:
        """Link frames in R (N, 4, 4)."""
        return {k: self.T_base @ v for k, v in fk(q, upto, self.arm_side).items()}


def upper_cuff_human(kin, fraction: float = UA_CUFF_FRACTION, length: float | None = None) -> np.ndarray:
    """Upper-arm cuff frame on the patient (N, 4, 4): on the humerus axis at ``fraction`` of
    its length, axes of the segment frame A."""
    L = np.linalg.norm(kin.elbow - kin.shoulder, axis=-1)[:, None] if length is None else length
    return make_T(kin.upper_arm_rot, kin.shoulder + fraction * L * kin.upper_arm_rot[:, :, 0])


def forearm_cuff_human(kin, fraction: float = FA_CUFF_FRACTION) -> np.ndarray:
    """Forearm cuff point on the patient (N, 3) at ``fraction`` from elbow to wrist."""
    return kin.elbow + fraction * (kin.wrist - kin.elbow)


def _mount_error(seed: int, trans: float, rot_deg: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    d = rng.normal(size=3)
    return make_T(rot_axis(axis, np.radians(rot_deg)), trans * d / np.linalg.norm(d))


def camera_poses_at_rest(rest, markers) -> dict[str, np.ndarray]:
    """Design poses (4, 4) of r0 and r1 in R at the fitting posture: r0 0.16 m above the
    acromion marker looking down; r1 0.15 m in front of the upper-arm marker looking at it.
    ``markers``: {"m0": T (1,4,4), "m1": T (1,4,4)} marker poses at rest."""
    T0 = markers["m0"][0]
    T1 = markers["m1"][0]
    R0 = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])  # columns x_C, y_C, z_C
    cam0 = make_T(R0, T0[:3, 3] + np.array([0.0, 0.0, R0_DISTANCE]))
    RM = T1[:3, :3]
    R1 = np.stack([RM[:, 0], -RM[:, 1], -RM[:, 2]], -1)
    cam1 = make_T(R1, T1[:3, 3] + R1_DISTANCE * RM[:, 2])
    return {"r0": cam0, "r1": cam1}


def fit_exoskeleton(rest, upper_arm_length: float, forearm_length: float, working=None, working_markers=None,
                    mount_seed: int = 7, mount_trans: float = 0.002, mount_rot_deg: float = 1.0) -> ExoFit:
    """Fit the device to the patient in the fitting posture ``rest`` (BodyKinematics, one
    sample): base placement, length scales, cuff frames; then the camera mounts, set up
    so that each camera sees its marker centred in the working posture ``working`` (one
    sample, markers ``working_markers``; default: the fitting posture), by design, and
    as built with a mounting error of ``mount_trans`` m and ``mount_rot_deg`` deg."""
    base = rest.shoulder[0] + BASE_OFFSET
    j3_z = base[2] + CHAIN[1].origin[2] + CHAIN[2].origin[2]
    ua = round((j3_z - (rest.elbow[0, 2] + ELBOW_MISALIGN_UP)) / LENGTH_RESOLUTION) * LENGTH_RESOLUTION
    fa = round((0.85 * forearm_length) / LENGTH_RESOLUTION) * LENGTH_RESOLUTION
    fit = ExoFit(base, (ua, fa), np.eye(4), np.eye(4), {})
    q0 = fit.q_full(np.zeros((1, 5)), np.zeros(1), np.zeros(1))
    links = fit.link_poses(q0)
    fit.T_ucuff = (inv_T(links[UPPER_ARM_LINK]) @ upper_cuff_human(rest))[0]
    fcuff = forearm_cuff_human(rest)
    fit.T_fcuff = (inv_T(links[FOREARM_LINK]) @ make_T(np.eye(3), fcuff))[0]
    if working is None:
        from tracking.sim.marker_mounts import marker_poses

        working, working_markers = rest, marker_poses(rest, upper_arm_length)
    qw, _ = follow_arm(fit, working)
    links = fit.link_poses(qw)
    cams = camera_poses_at_rest(working, working_markers)
    for i, (cam, link) in enumerate(CAMERA_LINKS.items()):
        nominal = (inv_T(links[link]) @ cams[cam])[0]
        fit.T_cam_link_nominal[cam] = nominal
        fit.T_cam_link_true[cam] = nominal @ _mount_error(mount_seed + i, mount_trans, mount_rot_deg)
    return fit


# stiffness scales of the cuff residuals (m, rad)
W_UA_PERP, W_UA_SLIDE, W_UA_ROT, W_UA_ROLL = 0.002, 0.01, np.radians(2.0), np.radians(3.5)
W_FA_PERP, W_FA_SLIDE = 0.004, 0.03


def cuff_residuals(fit: ExoFit, q: np.ndarray, ucuff: np.ndarray, fcuff: np.ndarray) -> np.ndarray:
    """Weighted cuff residuals (N, 9) of joint values q (N, 9) against the patient's cuff
    frames ucuff (N, 4, 4) and forearm cuff points fcuff (N, 3)."""
    links = fit.link_poses(q, upto=FOREARM_LINK)
    Tu = links[UPPER_ARM_LINK] @ fit.T_ucuff
    Rh = ucuff[:, :3, :3]
    dp = np.einsum("nji,nj->ni", Rh, Tu[:, :3, 3] - ucuff[:, :3, 3])  # in the humerus frame
    dr = vee(np.swapaxes(Rh, -1, -2) @ Tu[:, :3, :3])
    pf = (links[FOREARM_LINK] @ fit.T_fcuff)[:, :3, 3]
    # forearm axis of the patient, from the cuff frames: use the link's y axis direction
    fa_axis = links[FOREARM_LINK][:, :3, 1]
    df = pf - fcuff
    along = np.sum(df * fa_axis, -1, keepdims=True)
    perp = df - along * fa_axis
    return np.concatenate([
        dp[:, :1] / W_UA_SLIDE, dp[:, 1:] / W_UA_PERP,
        dr[:, :1] / W_UA_ROLL, dr[:, 1:] / W_UA_ROT,
        along / W_FA_SLIDE, perp / W_FA_PERP], -1)


def initial_guess(kin) -> np.ndarray:
    """Free joints (N, 5) that align the upper-arm bar with the humerus: yaw psi = abd1 + abd2
    and pitch theta (flex) from the humerus direction d = x_A, bar direction
    Rz(psi) Rx(theta) (0, 0, -1) = (-sin psi sin theta, cos psi sin theta, -cos theta);
    roll (sh_rot) turning the exoskeleton's elbow axis onto the patient's z_A; elbow =
    flexion - 90 deg (the fitting posture's zero); abd1 = 0."""
    d = kin.upper_arm_rot[:, :, 0]
    theta = np.arccos(np.clip(-d[:, 2], -1.0, 1.0))
    psi = np.arctan2(-d[:, 0], d[:, 1])
    R3 = rot_z(psi) @ rot_x(theta)
    v = np.einsum("nji,nj->ni", R3, kin.upper_arm_rot[:, :, 2])
    roll = np.arctan2(-v[:, 1], v[:, 0])
    return np.stack([np.zeros_like(psi), psi, theta, roll, kin.elbow_flexion - np.pi / 2], -1)


# ``follow_arm``'s solve. The cuff problem keeps a residual (the device's axes are not the
# patient's: a weighted residual norm of 2-60), and along the poorly determined split of the two
# vertical joints (smallest singular value of the weighted Jacobian 2-4 per rad against ~150) the
# residual's own curvature, S = sum_i r_i d2r_i, nearly cancels J^T J: Gauss-Newton then
# converges linearly at a rate near 1 (0.98 per iteration seen on the compensatory patient),
# and its damping, divided by 3.3 at every accepted step with no floor, underflowed to 0 after
# ~600 of them, so that the first rejected step could never raise it again (0 x 10): such a
# sample sat at a fixed point 1e-4..1e-2 deg short of the minimum until the 3000-iteration cap
# (seconds of CPU for one sample). The step is therefore Newton's, with the full Hessian
# J^T J + S (Nocedal & Wright 2006, eq. 10.5; S from second differences of the residuals),
# Levenberg-Marquardt-damped, wherever the damped Hessian is positive definite, else the
# Gauss-Newton one (far from a minimum J^T J + S can be indefinite, and Newton's step then
# heads for a saddle or another basin); the damping is kept within [LAMBDA_MIN, LAMBDA_MAX].
# The gradient J^T r (forward differences, JAC_STEP_RAD) is the one of before, so the minimum
# is the same; only the way there is shorter: 7-13 iterations median, at most 28, on COMB and
# the compensatory patient (Gauss-Newton: 9-44 median, hundreds to the cap on some samples). A sample is solved when its accepted step is below STEP_TOL_RAD on
# every joint (Newton's step measures the distance to the minimum; 1e-5 rad is 6e-4 deg, far
# below what the cameras resolve and the encoders' 0.09-deg count) or its damping has grown
# past LAMBDA_MAX (no step lowers the cost any more). MAX_ITERATIONS is a guard, 7x the worst
# sample seen; a sample that reaches it is reported (a RuntimeWarning), never silently kept.
STEP_TOL_RAD = 1e-5
LAMBDA_MIN, LAMBDA_MAX = 1e-12, 1e8
MAX_ITERATIONS = 200
JAC_STEP_RAD = 1e-6  # forward differences of the Jacobian: the gradient, hence the minimum
HESS_STEP_RAD = 1e-4  # second differences of S: the step only (roundoff ~1e-7 of S at this step)


def residual_derivatives(res, x: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Jacobian J (n, m, k) of residuals r (n, m) at points x (n, k) (forward differences,
    ``JAC_STEP_RAD``) and the second-order part of the cost's Hessian S = sum_i r_i d2r_i
    (n, k, k) (second differences, ``HESS_STEP_RAD``), from one call of ``res`` over all the
    perturbed points: ``res`` maps points (p n, k), perturbation-major, to residuals (p n, m)."""
    n, k = x.shape
    eye = np.eye(k)
    a, b = np.triu_indices(k)
    steps = np.concatenate([JAC_STEP_RAD * eye, HESS_STEP_RAD * eye, HESS_STEP_RAD * (eye[a] + eye[b])])
    R = res((x[None] + steps[:, None]).reshape(-1, k)).reshape(len(steps), n, -1)
    J = np.moveaxis((R[:k] - r) / JAC_STEP_RAD, 0, -1)
    single = R[k:2 * k]
    d2 = (R[2 * k:] - single[a] - single[b] + r) / HESS_STEP_RAD ** 2  # d2r / dx_a dx_b (pairs, n, m)
    S = np.zeros((n, k, k))
    S[:, a, b] = S[:, b, a] = np.einsum("pnm,nm->np", d2, r)
    return J, S


def damped_step(J: np.ndarray, S: np.ndarray, r: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Step (n, k) of the damped Newton system (J^T J + S + lam (I + diag J^T J)) dx = -J^T r,
    or of the Gauss-Newton one (without S) where that matrix is not positive definite."""
    k = J.shape[-1]
    JtJ = np.einsum("nik,nil->nkl", J, J)
    g = np.einsum("nik,ni->nk", J, r)
    damping = lam[:, None, None] * (np.eye(k) + np.eye(k) * np.diagonal(JtJ, axis1=1, axis2=2)[:, None, :])
    A = JtJ + S + damping
    newton = np.linalg.eigvalsh(A)[:, 0] > 0.0
    A = np.where(newton[:, None, None], A, JtJ + damping)
    return -np.linalg.solve(A, g[..., None])[..., 0]


def follow_arm(fit: ExoFit, kin, iterations: int = MAX_ITERATIONS,
               q_init: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Exoskeleton posture (N, 9) that best satisfies the cuffs for the arm ``kin``
    (BodyKinematics), and the final weighted residual norms (N,). Damped Newton
    (``damped_step``), vectorised over samples, from ``initial_guess`` (or the free joints
    of ``q_init`` (N, 9)); each sample iterates until converged (``STEP_TOL_RAD``), at most
    ``iterations`` times (a RuntimeWarning names the samples that were not)."""
    ucuff = upper_cuff_human(kin)
    fcuff = forearm_cuff_human(kin)
    pronation, wrist = np.asarray(kin.pronation, float), np.asarray(kin.wrist_angles, float)[:, 0]
    N = len(kin.t)
    x = initial_guess(kin) if q_init is None else np.asarray(q_init, float)[:, list(FREE)].copy()
    lam = np.full(N, 1e-3)

    def res(xx, i):
        return cuff_residuals(fit, fit.q_full(xx, pronation[i], wrist[i]), ucuff[i], fcuff[i])

    everyone = np.arange(N)
    r = res(x, everyone)
    cost = np.sum(r ** 2, -1)
    active = everyone
    for _ in range(iterations):
        if active.size == 0:
            break
        xa, ra, la = x[active], r[active], lam[active]
        J, S = residual_derivatives(lambda xs: res(xs, np.tile(active, len(xs) // active.size)), xa, ra)
        dx = damped_step(J, S, ra, la)
        r_new = res(xa + dx, active)
        c_new = np.sum(r_new ** 2, -1)
        better = c_new < cost[active]
        x[active] = np.where(better[:, None], xa + dx, xa)
        r[active] = np.where(better[:, None], r_new, ra)
        cost[active] = np.where(better, c_new, cost[active])
        lam[active] = np.where(better, np.maximum(la * 0.3, LAMBDA_MIN), la * 10.0)
        solved = (better & (np.max(np.abs(dx), -1) < STEP_TOL_RAD)) | (lam[active] > LAMBDA_MAX)
        active = active[~solved]
    if active.size:
        warnings.warn(f"exoskeleton posture: {active.size} of {N} samples not converged in {iterations} "
                      f"iterations (first at index {active[0]})", RuntimeWarning, stacklevel=2)
    return fit.q_full(x, pronation, wrist), np.sqrt(cost)


def quantise(q: np.ndarray) -> np.ndarray:
    """Encoder readings (N, 9): revolute joints to 2 pi / ENCODER_COUNTS, lengths to
    LENGTH_RESOLUTION."""
    out = np.array(q, float)
    for i, j in enumerate(CHAIN):
        step = 2 * np.pi / ENCODER_COUNTS if j.kind == "revolute" else LENGTH_RESOLUTION
        out[..., i] = np.round(out[..., i] / step) * step
    return out


# ---- URDF ---------------------------------------------------------------------------

_GREY = "0.22 0.24 0.27 1"
_VISUALS = {
    "l0": [("box", (0.05, 0.05, 0.05), (0.0, 0.0, 0.03))],
    "l1": [("box", (0.075, 0.025, 0.02), (0.0275, 0.0, 0.0))],
    "l2": [("box", (0.02, 0.02, 0.205), (0.0, 0.0, -0.1025))],
    "l3": [("box", (0.03, 0.03, 0.03), (0.0, 0.0, 0.0))],
    "l4": [("box", (0.02, 0.02, 0.14), (0.0, 0.0, -0.07))],
    "l5": [("box", (0.018, 0.018, 0.12), (0.0, 0.0, 0.06))],
    "l6": [("box", (0.018, 0.12, 0.018), (0.0, 0.06, 0.0))],
    "l7": [("box", (0.016, 0.08, 0.016), (0.0, -0.04, 0.0))],
    "l8": [("box", (0.02, 0.02, 0.02), (0.0, 0.0, 0.0))],
    "l9": [("box", (0.03, 0.06, 0.03), (0.0, 0.03, -0.02))],
}


def link_visuals(arm_side: str = "right") -> dict[str, list]:
    """The visual bars of each link ({link: [(kind, size, origin)]}): the table's, with the
    origins mirrored for the left arm (a box is its own mirror image)."""
    if arm_side == "right":
        return _VISUALS
    return {link: [(kind, size, tuple(float(v) + 0.0 for v in mirror_points(xyz))) for kind, size, xyz in vis]
            for link, vis in _VISUALS.items()}


def urdf_text(arm_side: str = "right") -> str:
    """The URDF of the ``arm_side`` chain (base link l0 at the base frame; visual bars only)."""
    out = ['<?xml version="1.0"?>', '<robot name="armeo_like">',
           f'  <material name="grey"><color rgba="{_GREY}"/></material>']
    for link in LINK_NAMES:
        out.append(f'  <link name="{link}">')
        out.append('    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>')
        for kind, size, xyz in link_visuals(arm_side)[link]:
            out.append(f'    <visual><origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}"/>'
                       f'<geometry><box size="{size[0]} {size[1]} {size[2]}"/></geometry>'
                       f'<material name="grey"/></visual>')
        out.append('  </link>')
    for j in CHAINS[arm_side]:
        lim = '<limit lower="-3.2" upper="3.2" effort="10" velocity="10"/>' if j.kind == "revolute" \
            else '<limit lower="0" upper="0.6" effort="10" velocity="1"/>'
        out.append(f'  <joint name="{j.name}" type="{j.kind}"><parent link="{j.parent}"/><child link="{j.child}"/>'
                   f'<origin xyz="{j.origin[0]} {j.origin[1]} {j.origin[2]}" rpy="0 0 0"/>'
                   f'<axis xyz="{j.axis[0]} {j.axis[1]} {j.axis[2]}"/>{lim}</joint>')
    out.append('</robot>')
    return "\n".join(out) + "\n"


def write_urdf(path: Path | None = None, arm_side: str = "right") -> Path:
    """Write the URDF asset of an arm side (the shipped ones are generated by this
    function; default path ``urdf_path(arm_side)``)."""
    path = urdf_path(arm_side) if path is None else Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(urdf_text(arm_side))
    return path
