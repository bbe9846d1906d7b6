"""Simulated exoskeleton source: the virtual patient in the Armeo-like exoskeleton, with
the two RGB-D cameras of Cortes et al. (Appendix A 3(b)).

The body moves by one of two drivers, rendered the same way:

- a movement dataset of Table 2 (``tracking.sim.optical_movements``: SAbAd, SFE, SIR,
  COMB, CAL), the hip at ``hip_position(subject)``; or
- a ``PatientMotion`` (``motion=``; ``exercise_exo_source`` builds the foundation's
  scripted patient, ``tracking.sim.patient.make_patient_motion``, for a profile and a
  level), in the level's robot frame: the exoskeleton is fitted to the patient seated
  where the level's placement puts the hip, so the path, the table and the truth need
  no transformation. ``truth.cycles`` then holds the patient's labelled cycles and
  ``info.params`` the path centre ``path_centre_{x,y,z}_m`` the set-up measured.

In both cases the exoskeleton follows the arm (``fit_exoskeleton``, ``follow_arm``) and
the true GH angles are those of the body (YXZ, ``tracking.sim.truth.gh_angles_yxz``; for
a dataset equal to its GH-angle profile).

Yields, merged in time order, ``ExoSample``s (encoder readings, ``SourceInfo.exo_joints``
order) at 66.6 Hz and ``CameraFrame``s of r0 and r1 at the same rate. The cameras are
not synchronised with the encoders: each frame's exposure (its time stamp ``t``) lies
``camera_offset_s`` after the encoder sample (default half a period, 7.5 ms), as with
free-running USB cameras. The scene is rendered at the frame's time with the true
exoskeleton posture and the true (as-built) camera mounts.

Either arm: a left-arm session is simulated as the sagittal mirror image of the right-arm
one (``tracking.geometry.mirror``): the body's kinematics mirrored to a right arm, the
exoskeleton fitted and its posture solved there, then every pose of the truth mirrored
back (``mirror_truth``: M T M) and the device is the mirrored chain
(``tracking.sim.exoskeleton.mirror_chain``, its own URDF); the same design of marker sits
at the mirrored poses. The encoders read the right arm's joint values.

``.truth`` (``OpticalTruth``) holds the ground truth; it never enters ``info``.
``info.params`` carries what the device and its set-up know by design: the camera
intrinsics, the exoskeleton base position, the design camera mounts and marker fixations
(``tracking.geometry.optical_calibration.OpticalCalibration.to_params``).

The parts: ``ExoSimConfig`` (how the device senses and renders), ``ExoRenderer`` (the
session's scenes and images, ``tracking.sim.exo_renderer``), ``RenderWorker`` (r1 in a
forked process, ``tracking.sim.exo_render_worker``) and the calibration fixture
(``tracking.sim.calibration_fixture``). ``dataset_exo_source`` and ``exercise_exo_source``
build the two kinds of session (the sources registry's "exoskeleton-dataset" and
"exoskeleton").
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from tracking.body.subject import Subject, load_subject
from tracking.geometry.camera import CameraIntrinsics
from tracking.geometry.exoskeleton_links import CAMERA_LINKS, UPPER_ARM_LINK
from tracking.geometry.marker_geometry import DEFAULT_MARKER, MarkerGeometry
from tracking.geometry.mirror import mirror_points, mirror_poses
from tracking.geometry.optical_calibration import OpticalCalibration
from tracking.geometry.se3 import inv_T
from tracking.hal import CameraFrame, ExoSample, SourceInfo
from tracking.sim.cameras import PERFECT_COLOR, PERFECT_DEPTH, ColorNoise, DepthNoise
from tracking.sim.exo_render_worker import RenderWorker
from tracking.sim.fork_worker import can_fork_worker
from tracking.sim.exo_renderer import CAMERAS, ExoRenderer
from tracking.sim.exoskeleton import JOINT_NAMES, ExoFit, fit_exoskeleton, follow_arm, quantise
from tracking.sim.kinematics import BodyKinematics, PatientMotion, mirror_kinematics
from tracking.sim.marker_mounts import joint_frames, marker_poses, true_mounts
from tracking.sim.optical_movements import (RATE_HZ, get_dataset, hip_position, movement, rest_kinematics,
                                            working_kinematics)
from tracking.sim.truth import gh_angles_yxz
from tracking.truth.cycles import Cycle


@dataclass
class OpticalTruth:
    """Ground truth at the camera frames' times (arrays over frames, robot frame R = E).

    t: (N,) s. kin: BodyKinematics. gh: (N, 3) rad, true GH angles (YXZ).
    markers: {"m0", "m1"} -> (N, 4, 4) T_m^E. joints: {"G", "elw", "arm"} -> (N, 4, 4).
    cameras: {"r0", "r1"} -> (N, 4, 4) T_r^E. q: (N, 9) true exoskeleton joints.
    mounts: T_G_m0, T_elw_m1, T_arm_m1 (4, 4). cam_link: true T_r^l (4, 4).
    t_exo, q_exo: encoder sample times and true joint values. fit: the exoskeleton fit.
    exo_markers, exo_joints: markers and joint CSs at the encoder sample times.
    cycles: the labelled cycle table of an exercise-driven session
    (``tracking.truth.cycles.Cycle``; empty for a dataset). nominal_shoulder: (3,) m, the
    upright GH centre.
    """

    t: np.ndarray
    kin: BodyKinematics
    gh: np.ndarray
    markers: dict
    joints: dict
    cameras: dict
    q: np.ndarray
    mounts: dict
    cam_link: dict
    t_exo: np.ndarray
    q_exo: np.ndarray
    fit: ExoFit
    exo_markers: dict
    exo_joints: dict
    cycles: list[Cycle] = field(default_factory=list)
    nominal_shoulder: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def T_arm_m0(self) -> np.ndarray:
        """True arm pose in the m0 frame (Eq. 10), (N, 4, 4)."""
        return inv_T(self.markers["m0"]) @ self.joints["arm"]

    @property
    def shoulder(self) -> np.ndarray:  # tracking.hal.SourceTruth: the true GH centre (N, 3) m in R
        return self.kin.shoulder


def design_calibration(fit: ExoFit, mounts: dict, rest_markers: dict, rest_joints: dict,
                       forearm_length: float | None = None) -> OpticalCalibration:
    """What the set-up knows by design: nominal camera mounts, the marker fixations (the
    paper's assumption of known T_G^m0 and T_elw^m1), and for the exoskeleton-angle
    baseline the fitting-posture relation of link l5 to the arm."""

    q0 = fit.q_full(np.zeros((1, 5)), np.zeros(1), np.zeros(1))
    T_l5 = fit.link_poses(q0)[UPPER_ARM_LINK][0]
    return OpticalCalibration(
        T_cam_link={k: v.copy() for k, v in fit.T_cam_link_nominal.items()},
        T_G_m0=mounts["T_G_m0"], T_elw_m1=mounts["T_elw_m1"], T_arm_m1=mounts["T_arm_m1"],
        T_arm_l5=inv_T(T_l5) @ rest_joints["arm"][0], T_G_E_rest=rest_joints["G"][0],
        T_m0_E_rest=rest_markers["m0"][0], exo_base=fit.base.copy(), forearm_length=forearm_length)


def mirror_fit(fit: ExoFit) -> ExoFit:
    """The fit of the mirrored device (``tracking.geometry.mirror``): base M p, cuff and
    camera mounts M T M, the other arm side's chain."""
    return ExoFit(mirror_points(fit.base), fit.lengths, mirror_poses(fit.T_ucuff), mirror_poses(fit.T_fcuff),
                  {k: mirror_poses(v) for k, v in fit.T_cam_link_nominal.items()},
                  {k: mirror_poses(v) for k, v in fit.T_cam_link_true.items()},
                  arm_side="left" if fit.arm_side == "right" else "right")


def _mirror_frames(frames: dict) -> dict:
    return {k: mirror_poses(v) for k, v in frames.items()}


def mirror_truth(tr: OpticalTruth) -> OpticalTruth:
    """The truth of the mirror-image session: every pose M T M, positions M p, the body's
    kinematics mirrored (``mirror_kinematics``); times, GH angles (a mirrored arm has equal
    angles), joint values and cycles unchanged."""
    return OpticalTruth(tr.t, mirror_kinematics(tr.kin), tr.gh, _mirror_frames(tr.markers), _mirror_frames(tr.joints),
                        _mirror_frames(tr.cameras), tr.q, _mirror_frames(tr.mounts), _mirror_frames(tr.cam_link),
                        tr.t_exo, tr.q_exo, mirror_fit(tr.fit), _mirror_frames(tr.exo_markers),
                        _mirror_frames(tr.exo_joints), cycles=list(tr.cycles),
                        nominal_shoulder=mirror_points(tr.nominal_shoulder))


@dataclass(frozen=True)
class ExoSimConfig:
    """How the simulated exoskeleton senses and renders (not what the patient does).

    camera_offset_s: exposure time of each frame after its encoder sample, s, in
    [0, 1/66.6). depth_noise, color_noise: the cameras' fault models (tracking.sim.cameras).
    intrinsics: the cameras' model. geometry: the marker design. marker_shift: optional
    {"m0" or "m1": (3,) m} shift of a marker on the body, in the GH CS (m0) or elbow CS
    (m1), applied to the rendered marker (section 3.5's drift). parallel_render: render r1
    in a forked worker process while this one renders r0 (the same images as serial
    rendering, tested); None decides per iteration with ``can_fork_worker``: on where
    a second core is free for it and forking is safe. render_timeout_s: s a render worker
    may stay silent before it is stopped and reported. windowed_render: render each image
    only around the markers (``tracking.sim.exo_renderer.marker_windows``; the trackers'
    results are those of whole images, tested), else the whole scene.
    """

    camera_offset_s: float = 0.5 / RATE_HZ
    depth_noise: DepthNoise = DepthNoise()
    color_noise: ColorNoise = ColorNoise()
    intrinsics: CameraIntrinsics = CameraIntrinsics()
    geometry: MarkerGeometry = DEFAULT_MARKER
    marker_shift: dict | None = None
    parallel_render: bool | None = None
    render_timeout_s: float = 60.0
    windowed_render: bool = True

    def __post_init__(self) -> None:
        if not 0.0 <= self.camera_offset_s < 1.0 / RATE_HZ:
            raise ValueError(f"camera_offset_s: expected a value in [0, {1.0 / RATE_HZ:.4f}) s, "
                             f"got {self.camera_offset_s}")
        if not self.render_timeout_s > 0:
            raise ValueError(f"render_timeout_s: expected a positive number of seconds, got {self.render_timeout_s}")


class SimulatedExoSource:
    """The virtual patient in the exoskeleton performing one dataset (Table 2) or one
    exercise (a ``PatientMotion``): its encoder samples and camera frames, and its truth.

    dataset: "SAbAd", "SFE", "SIR", "COMB" or "CAL" (default "COMB" without ``motion``).
    motion: a PatientMotion to perform instead (``exercise_exo_source``); its subject is
    the ``subject`` (a motion with a ``subject`` attribute gives it; a different one given
    here is an error); the hip sits at ``motion.hip`` or, without one, under the motion's
    nominal shoulder as in the fitting posture. subject: a Subject or a name ("S1".."S5";
    default S1). samples: number of encoder samples (default: the dataset's; for a motion
    every encoder sample whose frame lies within ``motion.duration``). seed: the cameras'
    noise streams. config: sensing and rendering (``ExoSimConfig``).
    The images come from ``renderer`` (``ExoRenderer``), r1's from a forked
    ``RenderWorker`` where ``config.parallel_render`` says so (``python main.py bench
    --only optical``).
    """

    def __init__(self, dataset: str | None = None, subject=None, samples: int | None = None, seed: int = 0,
                 config: ExoSimConfig = ExoSimConfig(), motion: PatientMotion | None = None):
        if motion is not None and dataset is not None:
            raise ValueError(f"simulated exoskeleton: give a dataset ({dataset!r}) or a motion, not both")
        self.config = config
        self.seed = int(seed)
        self.motion = motion
        self.subject = _session_subject(subject, motion)
        self.dataset = get_dataset(dataset or "COMB") if motion is None else None
        self._workers: set = set()  # render workers of the iterations running now
        s = self.subject
        self.arm_side = s.arm_side
        self._right = s.with_side("right")  # the subject of the right-arm (mirror-image) simulation
        if motion is None:
            n = samples if samples is not None else self.dataset.samples
            hip = hip_position(s)
        else:
            n = samples if samples is not None else int(np.floor((motion.duration - config.camera_offset_s)
                                                                 * RATE_HZ)) + 1
            hip = motion_hip(motion, s)
        if n < 2:
            raise ValueError(f"simulated exoskeleton: samples: expected at least 2 encoder samples, got {n}")
        self.intr = config.intrinsics
        self.geometry = config.geometry
        rest = rest_kinematics(self._right, hip)  # (hip is already in the right-arm image)
        truth, self.encoders = self._simulate(rest, hip, np.arange(n) / RATE_HZ, config.camera_offset_s)
        rest_markers, rest_joints = marker_poses(rest, s.upper_arm_length), joint_frames(rest)
        if self.arm_side == "left":
            truth = mirror_truth(truth)
            rest_markers, rest_joints = _mirror_frames(rest_markers), _mirror_frames(rest_joints)
        self.truth = truth
        self.rendered_markers = shifted_markers(self.truth.markers, self.truth.joints, config.marker_shift)
        # the forearm and hand are tape-measured at set-up, like the upper arm on the cable robot
        self.design = design_calibration(self.truth.fit, self.truth.mounts, rest_markers, rest_joints,
                                         s.forearm_length)
        params = self.intr.to_params()
        params.update(self.design.to_params())
        if np.isfinite(s.hand_length):
            params["cuff_to_palm_m"] = float(s.hand_length)  # the game's palm: wrist + this along the forearm
        params.update(path_centre_params(motion))
        self.info = SourceInfo("exoskeleton", self.arm_side, {"exo": RATE_HZ, "camera": RATE_HZ},
                               name=f"simulated-exo:{self.driver_name}:{s.name}", exo_joints=JOINT_NAMES,
                               cameras=CAMERAS, params=params,
                               nominal_shoulder=tuple(float(v) for v in self.truth.nominal_shoulder))
        self.renderer = ExoRenderer(s, self.truth, self.rendered_markers, self.geometry, self.intr,
                                    config.depth_noise, config.color_noise, seed, config.windowed_render)

    def _simulate(self, rest: BodyKinematics, hip: np.ndarray, t_exo: np.ndarray, camera_offset_s: float):
        """(OpticalTruth, quantised encoder readings (N, 9)) of encoder times t_exo (N,) s,
        the body seated with its hip at ``hip`` (3,) m (fitting posture ``rest``), of the
        right arm (for a left-arm session its mirror image)."""
        s = self._right
        t_cam = t_exo + camera_offset_s
        kin_exo, _ = self._kinematics(t_exo)
        kin_cam, gh_cam = self._kinematics(t_cam)
        work = working_kinematics(s, hip)
        fit = fit_exoskeleton(rest, s.upper_arm_length, s.forearm_length, work,
                              marker_poses(work, s.upper_arm_length))
        q_exo, _ = follow_arm(fit, kin_exo)
        q_cam, _ = follow_arm(fit, kin_cam, q_init=q_exo)
        links = fit.link_poses(q_cam, upto=UPPER_ARM_LINK)
        cams = {c: links[CAMERA_LINKS[c]] @ fit.T_cam_link_true[c] for c in CAMERAS}
        truth = OpticalTruth(t_cam, kin_cam, gh_cam, marker_poses(kin_cam, s.upper_arm_length),
                             joint_frames(kin_cam), cams, q_cam, true_mounts(rest, s.upper_arm_length),
                             dict(fit.T_cam_link_true), t_exo, q_exo, fit,
                             marker_poses(kin_exo, s.upper_arm_length), joint_frames(kin_exo),
                             cycles=[] if self.motion is None else list(self.motion.cycles()),
                             nominal_shoulder=rest.shoulder[0].copy())
        return truth, quantise(q_exo)

    def truth_meta(self) -> dict:
        """The meta written with this session's optical truth (``tracking.truth.optical``):
        subject, dataset (None for an exercise session), seed, source name, sample count."""
        dataset = self.dataset
        return {"subject": self.subject.name, "dataset": None if dataset is None else dataset.name,
                "seed": self.seed, "source": self.info.name, "samples": int(len(self.truth.t_exo))}

    @property
    def driver_name(self) -> str:
        """What moves the body: the dataset's name, or "profile/level" of a scripted patient."""
        if self.motion is None:
            return self.dataset.name
        profile = getattr(getattr(self.motion, "profile", None), "name", None)
        level = getattr(getattr(self.motion, "level", None), "name", None)
        return f"{profile}/{level}" if profile and level else type(self.motion).__name__

    def _kinematics(self, t: np.ndarray) -> tuple[BodyKinematics, np.ndarray]:
        """Body kinematics at times t (N,) s, as a right arm (a left arm's mirror image), and
        the true GH angles (N, 3) rad (YXZ; a mirrored arm has equal angles)."""
        if self.motion is None:
            return movement(self._right, self.dataset, t)
        kin = self.motion.evaluate(t)
        if self.arm_side == "left":
            kin = mirror_kinematics(kin)
        return kin, gh_angles_yxz(kin.scapula_rot, kin.upper_arm_rot, "right")

    def __iter__(self) -> Iterator:
        """The samples in time order; every iteration yields the same ones (the cameras'
        noise streams restart from their seeds, whichever process renders them)."""
        tr, renderer = self.truth, self.renderer
        n = len(tr.t_exo)
        renderer.restart_noise()
        parallel = can_fork_worker() if self.config.parallel_render is None else self.config.parallel_render
        worker = RenderWorker(renderer, "r1", n, self.config.render_timeout_s) if parallel else None
        if worker is not None:
            self._workers.add(worker)
        try:
            for i in range(n):
                yield ExoSample(float(tr.t_exo[i]), self.encoders[i].copy())
                if worker is not None:
                    rgb0, d0 = renderer.render_camera("r0", i)
                    rgb1, d1 = worker.frame(i)
                    yield CameraFrame(float(tr.t[i]), "r0", rgb0, d0)
                    yield CameraFrame(float(tr.t[i]), "r1", rgb1, d1)
                else:
                    for c, (rgb, depth) in renderer.render_frame(i).items():
                        yield CameraFrame(float(tr.t[i]), c, rgb, depth)
        finally:
            if worker is not None:
                worker.stop()
                self._workers.discard(worker)

    def close(self) -> None:
        for worker in list(self._workers):
            worker.stop()
        self._workers.clear()
        self.renderer.close()


def _session_subject(subject, motion: PatientMotion | None):
    """The Subject of a session: ``subject`` (a Subject or a name), else the motion's, else
    S1; refused when it differs from the motion's or its arm side from the motion's."""
    motion_subject = getattr(motion, "subject", None)
    if subject is None:
        subject = motion_subject if motion_subject is not None else "S1"
    subj = subject if isinstance(subject, Subject) else load_subject(subject)
    if motion_subject is not None and getattr(motion_subject, "name", None) != subj.name:
        raise ValueError(f"simulated exoskeleton: subject {subj.name!r} is not the motion's subject "
                         f"{getattr(motion_subject, 'name', motion_subject)!r}")
    if motion is not None and motion.arm_side != subj.arm_side:
        raise ValueError(f"simulated exoskeleton: the motion moves the {motion.arm_side} arm, subject "
                         f"{subj.name!r} has arm_side {subj.arm_side!r}")
    return subj


def shifted_markers(markers: dict, joints: dict, marker_shift: dict | None) -> dict:
    """The markers as rendered: ``markers`` ({"m0", "m1"} -> (N, 4, 4)) with each marker of
    ``marker_shift`` moved by its (3,) m, given in the GH CS (m0) or elbow CS (m1)."""
    out = dict(markers)
    for name, shift in (marker_shift or {}).items():
        frame = joints["G"] if name == "m0" else joints["elw"]
        d = np.einsum("nij,j->ni", frame[:, :3, :3], np.asarray(shift, float))
        T = markers[name].copy()
        T[:, :3, 3] += d
        out[name] = T
    return out


def motion_hip(motion: PatientMotion, subject) -> np.ndarray:
    """The hip pivot (3,) m in R of a patient motion, as a right arm (a left arm's mirror
    image): its ``hip`` (the level's placement of a scripted patient) or, without one,
    where the fitting posture puts the GH centre on the motion's nominal shoulder (the
    trunk is upright there: a translation)."""
    hip = getattr(motion, "hip", None)
    left = subject.arm_side == "left"
    if hip is not None:
        return mirror_points(hip) if left else np.asarray(hip, dtype=float).copy()
    right = subject.with_side("right")
    ref = hip_position(right)
    nominal = np.asarray(motion.nominal_shoulder, dtype=float)
    return ref + (mirror_points(nominal) if left else nominal) - rest_kinematics(right, ref).shoulder[0]


def path_centre_params(motion) -> dict[str, float]:
    """``path_centre_{x,y,z}_m`` (R, m) of a motion's exercise path, as the set-up measures
    it (``tracking.sim.source.setup_geometry``); none without a path."""
    centre = getattr(getattr(motion, "path", None), "centre", None)
    if centre is None:
        return {}
    return {f"path_centre_{a}_m": float(v) for a, v in zip("xyz", np.asarray(centre, dtype=float))}


def exercise_exo_source(subject="S1", profile: str = "paper", level="rectangle", seed: int = 0,
                        duration: float | None = None, samples: int | None = None,
                        config: ExoSimConfig = ExoSimConfig(), arm_side: str | None = None) -> SimulatedExoSource:
    """The scripted virtual patient (``tracking.sim.patient.make_patient_motion``: the
    behaviour profiles and levels of the cable-robot ``SimulatedSource``) playing an
    exercise in the exoskeleton. subject: name, TOML path or Subject; duration: s (default
    the profile's); seed: the patient's variation and the cameras' noise; samples, config:
    as ``SimulatedExoSource``; arm_side: "right" or "left" (default the subject's)."""
    from tracking.sim.patient import make_patient_motion

    subj = _subject_on_side(subject, arm_side)
    motion = make_patient_motion(subj, profile, level, seed, duration)
    return SimulatedExoSource(subject=subj, samples=samples, seed=seed, config=config, motion=motion)


def dataset_exo_source(dataset: str = "COMB", subject="S1", seed: int = 0, samples: int | None = None,
                       duration: float | None = None, ideal_cameras: bool = False, marker_shift: dict | None = None,
                       parallel_render: bool | None = None, windowed_render: bool = False,
                       arm_side: str | None = None) -> SimulatedExoSource:
    """The virtual patient in the exoskeleton performing a movement dataset of Table 2
    (``SimulatedExoSource``). samples: encoder samples, or ``duration`` s of them at 66.6 Hz
    (default the dataset's length). ideal_cameras: noise-free cameras (the article's V-REP
    sensors, ``PERFECT_DEPTH`` / ``PERFECT_COLOR``) instead of the default noise models.
    marker_shift, parallel_render, windowed_render: as ``ExoSimConfig``; the datasets are the
    evaluation's, so they render whole images by default (its figures to the last digit;
    windows give them to ~1e-4 relative: the renderer's float rounding of a sub-window).
    arm_side: "right" or "left" (default the subject's)."""
    if samples is not None and duration is not None:
        raise ValueError("simulated exoskeleton: give samples or duration, not both")
    if duration is not None:
        samples = max(2, int(round(duration * RATE_HZ)))
    noise = {"depth_noise": PERFECT_DEPTH, "color_noise": PERFECT_COLOR} if ideal_cameras else {}
    config = ExoSimConfig(marker_shift=marker_shift, parallel_render=parallel_render,
                          windowed_render=windowed_render, **noise)
    return SimulatedExoSource(dataset, _subject_on_side(subject, arm_side), samples=samples, seed=seed, config=config)


def _subject_on_side(subject, arm_side: str | None) -> Subject:
    """``subject`` (a Subject, a name or a TOML path) with ``arm_side`` when given."""
    subj = subject if isinstance(subject, Subject) else load_subject(subject)
    return subj if arm_side is None else subj.with_side(arm_side)
