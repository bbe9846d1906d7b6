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

``.truth`` (``OpticalTruth``) holds the ground truth; it never enters ``info``.
``info.params`` carries what the device and its set-up know by design: the camera
intrinsics, the exoskeleton base position, the design camera mounts and marker fixations
(``tracking.optical.calibration.OpticalCalibration.to_params``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from tracking.geometry.camera import CameraIntrinsics
from tracking.geometry.exoskeleton_links import CAMERA_LINKS, UPPER_ARM_LINK
from tracking.geometry.marker_geometry import DEFAULT_MARKER, MarkerGeometry
from tracking.geometry.se3 import inv_T, make_T
from tracking.hal import CameraFrame, ExoSample, SourceInfo
from tracking.optical.calibration import OpticalCalibration
from tracking.sim.cameras import PERFECT_COLOR, PERFECT_DEPTH, ColorNoise, DepthNoise, SimCamera
from tracking.sim.exoskeleton import JOINT_NAMES, ExoFit, fit_exoskeleton, follow_arm, quantise
from tracking.sim.kinematics import BodyKinematics, PatientMotion
from tracking.sim.markers import joint_frames, marker_poses, true_mounts
from tracking.sim.optical_movements import (RATE_HZ, get_dataset, hip_position, movement, rest_kinematics,
                                            working_kinematics)
from tracking.sim.truth import gh_angles_yxz
from tracking.truth.cycles import Cycle

CAMERAS = ("r0", "r1")


@dataclass
class OpticalTruth:
    """Ground truth at the camera frames' times (arrays over frames, robot frame R = E).

    t: (N,) s. kin: BodyKinematics. gh: (N, 3) rad, true GH angles (YXZ).
    markers: {"m0", "m1"} -> (N, 4, 4) T_m^E. joints: {"G", "elw", "arm"} -> (N, 4, 4).
    cameras: {"r0", "r1"} -> (N, 4, 4) T_r^E. q: (N, 9) true exoskeleton joints.
    mounts: T_G_m0, T_elw_m1, T_arm_m1 (4, 4). cam_link: true T_r^l (4, 4).
    t_exo, q_exo: encoder sample times and true joint values. fit: the exoskeleton fit.
    exo_markers, exo_joints: markers and joint CSs at the encoder sample times.
    cycles: the labelled cycle table of an exercise-driven session (``kinematics.Cycle``;
    empty for a dataset). nominal_shoulder: (3,) m, the upright GH centre.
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


class SimulatedExoSource:
    """The virtual patient in the exoskeleton performing one dataset (Table 2) or one
    exercise (a ``PatientMotion``).

    dataset: "SAbAd", "SFE", "SIR", "COMB" or "CAL" (default "COMB" without ``motion``).
    motion: a PatientMotion to perform instead (``exercise_exo_source``); its subject is
    the ``subject`` (a motion with a ``subject`` attribute gives it; a different one given
    here is an error); the hip sits at ``motion.hip`` or, without one, under the motion's
    nominal shoulder as in the fitting posture. subject: a Subject or a name ("S1".."S5";
    default S1). samples: number of encoder samples (default: the dataset's; for a motion
    every encoder sample whose frame lies within ``motion.duration``).
    camera_offset_s: exposure time of each frame after its encoder sample, s, in
    [0, 1/66.6). depth_noise, color_noise: sensor fault models (tracking.sim.cameras).
    marker_shift: optional {"m0" or "m1": (3,) m} shift of a marker on the body, in the
    GH CS (m0) or elbow CS (m1), applied to the rendered marker (section 3.5's drift).
    parallel_render: render r1 in a forked worker process while this one renders r0 (the
    same images as serial rendering, tested). None (default) decides per iteration with
    ``can_render_in_parallel``: on where a second core is free for it and forking is safe.
    TinyRenderer is ~60 % of the loop, so this is what keeps the whole optical loop well
    above real time (``python main.py bench --only optical``).
    """

    def __init__(self, dataset: str | None = None, subject=None, samples: int | None = None, seed: int = 0,
                 camera_offset_s: float = 0.5 / RATE_HZ, depth_noise: DepthNoise = DepthNoise(),
                 color_noise: ColorNoise = ColorNoise(), intrinsics: CameraIntrinsics = CameraIntrinsics(),
                 geometry: MarkerGeometry = DEFAULT_MARKER, marker_shift: dict | None = None,
                 parallel_render: bool | None = None, motion: PatientMotion | None = None):
        from tracking.body.subject import Subject, load_subject

        self.seed = int(seed)
        self.parallel_render = parallel_render
        self._workers: set = set()  # render workers of the iterations running now
        self.render_timeout_s = 60.0  # s a render worker may stay silent before it is stopped

        if motion is not None and dataset is not None:
            raise ValueError(f"simulated exoskeleton: give a dataset ({dataset!r}) or a motion, not both")
        motion_subject = getattr(motion, "subject", None)
        if subject is None:
            subject = motion_subject if motion_subject is not None else "S1"
        self.subject = subject if isinstance(subject, Subject) else load_subject(subject)
        if motion_subject is not None and getattr(motion_subject, "name", None) != self.subject.name:
            raise ValueError(f"simulated exoskeleton: subject {self.subject.name!r} is not the motion's subject "
                             f"{getattr(motion_subject, 'name', motion_subject)!r}")
        if self.subject.arm_side != "right":
            raise ValueError(f"simulated exoskeleton: only the right arm is modelled, subject "
                             f"{self.subject.name!r} has arm_side {self.subject.arm_side!r}")
        if motion is not None and getattr(motion, "arm_side", "right") != "right":
            raise ValueError(f"simulated exoskeleton: only the right arm is modelled, the motion has arm_side "
                             f"{motion.arm_side!r}")
        if not 0.0 <= camera_offset_s < 1.0 / RATE_HZ:
            raise ValueError(f"camera_offset_s: expected a value in [0, {1.0 / RATE_HZ:.4f}) s, got {camera_offset_s}")
        self.motion = motion
        self.dataset = get_dataset(dataset or "COMB") if motion is None else None
        s = self.subject
        if motion is None:
            n = samples if samples is not None else self.dataset.samples
            hip = hip_position(s)
        else:
            n = samples if samples is not None else int(np.floor((motion.duration - camera_offset_s) * RATE_HZ)) + 1
            hip = motion_hip(motion, s)
        if n < 2:
            raise ValueError(f"simulated exoskeleton: samples: expected at least 2 encoder samples, got {n}")
        self.intr = intrinsics
        self.geometry = geometry
        t_exo = np.arange(n) / RATE_HZ
        t_cam = t_exo + camera_offset_s
        kin_exo, _ = self._kinematics(t_exo)
        kin_cam, gh_cam = self._kinematics(t_cam)
        rest = rest_kinematics(s, hip)
        rest_markers = marker_poses(rest, s.upper_arm_length)
        work = working_kinematics(s, hip)
        fit = fit_exoskeleton(rest, s.upper_arm_length, s.forearm_length, work,
                              marker_poses(work, s.upper_arm_length))
        q_exo, _ = follow_arm(fit, kin_exo)
        q_cam, _ = follow_arm(fit, kin_cam, q_init=q_exo)
        self.encoders = quantise(q_exo)
        mounts = true_mounts(rest, s.upper_arm_length)
        markers = marker_poses(kin_cam, s.upper_arm_length)
        joints = joint_frames(kin_cam)
        links = fit.link_poses(q_cam, upto=UPPER_ARM_LINK)
        cams = {c: links[CAMERA_LINKS[c]] @ fit.T_cam_link_true[c] for c in CAMERAS}
        nominal = rest.shoulder[0].copy()
        cycles = [] if motion is None else list(motion.cycles())
        self.truth = OpticalTruth(t_cam, kin_cam, gh_cam, markers, joints, cams, q_cam, mounts,
                                  dict(fit.T_cam_link_true), t_exo, q_exo, fit,
                                  marker_poses(kin_exo, s.upper_arm_length), joint_frames(kin_exo),
                                  cycles=cycles, nominal_shoulder=nominal)
        self.rendered_markers = dict(markers)
        for name, shift in (marker_shift or {}).items():
            frame = joints["G"] if name == "m0" else joints["elw"]
            d = np.einsum("nij,j->ni", frame[:, :3, :3], np.asarray(shift, float))
            T = markers[name].copy()
            T[:, :3, 3] += d
            self.rendered_markers[name] = T
        # the forearm and hand are tape-measured at set-up, like the upper arm on the cable robot
        self.design = design_calibration(fit, mounts, rest_markers, joint_frames(rest), s.forearm_length)
        params = intrinsics.to_params()
        params.update(self.design.to_params())
        if np.isfinite(s.hand_length):
            params["cuff_to_palm_m"] = float(s.hand_length)  # the game's palm: wrist + this along the forearm
        params.update(path_centre_params(motion))
        self.info = SourceInfo("exoskeleton", "right", {"exo": RATE_HZ, "camera": RATE_HZ},
                               name=f"simulated-exo:{self.driver_name}:{s.name}", exo_joints=JOINT_NAMES,
                               cameras=CAMERAS, params=params,
                               nominal_shoulder=tuple(float(v) for v in nominal))
        self.cameras = {c: SimCamera(intrinsics, depth_noise, color_noise, seed=seed * 10 + i)
                        for i, c in enumerate(CAMERAS)}
        self._scene = None
        self._camera_scenes = {}
        self._part_poses = None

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
        """Body kinematics at times t (N,) s and the true GH angles (N, 3) rad (YXZ)."""
        if self.motion is None:
            return movement(self.subject, self.dataset, t)
        kin = self.motion.evaluate(t)
        return kin, gh_angles_yxz(kin.scapula_rot, kin.upper_arm_rot, "right")

    def markers_in_view(self, margin_px: float = 1.0) -> dict[str, np.ndarray]:
        """Geometric coverage, from the truth (no rendering, occlusion not counted):
        {"m0", "m1"} -> (N,) bool, whether all four disks of the marker (as rendered) lie
        inside its camera's image (r0 for m0, r1 for m1) with ``margin_px`` px to spare
        beyond the disk's radius, within the sensing range and with the face towards the
        camera, at each frame."""
        tr, intr = self.truth, self.intr
        out = {}
        for cam, m in (("r0", "m0"), ("r1", "m1")):
            rel = inv_T(tr.cameras[cam]) @ self.rendered_markers[m]  # T_m^C (N, 4, 4)
            P = np.einsum("nij,kj->nki", rel[:, :3, :3], self.geometry.model_points()) + rel[:, None, :3, 3]
            z = P[..., 2]
            with np.errstate(divide="ignore", invalid="ignore"):
                uv = intr.project(P)
                lo = intr.f * self.geometry.disk_radius / z + margin_px - 0.5
            inside = ((uv[..., 0] >= lo) & (uv[..., 0] <= intr.width - 1 - lo)
                      & (uv[..., 1] >= lo) & (uv[..., 1] <= intr.height - 1 - lo)
                      & (z > intr.depth_min) & (z < intr.depth_max))
            out[m] = inside.all(axis=1) & (rel[:, 2, 2] < 0.0)  # plate normal z_m towards the camera
        return out

    def scene(self):
        """The reference world (``OpticalScene``: one client with everything, the exoskeleton
        from its URDF); used for the calibration object and as the reference render."""
        if self._scene is None:
            from tracking.sim.optical_scene import OpticalScene

            self._scene = OpticalScene(self.subject, self.truth.fit, self.geometry)
        return self._scene

    def camera_scene(self, camera_id: str):
        """The world of one camera (``CameraScene``): the parts that enter its view in this
        sequence, nearest first, posed from ``part_poses``, each hidden in the frames where
        it is out of the view (same images as ``scene()``)."""
        if camera_id not in self._camera_scenes:
            from tracking.sim.cameras import FAR, NEAR
            from tracking.sim.optical_scene import CameraScene, part_shapes, part_visibility, visible_parts

            poses = self.part_poses()
            T_cam = self.truth.cameras[camera_id]
            seen = part_visibility(T_cam, poses, part_shapes(self.subject, self.geometry), self.intr, NEAR, FAR)
            parts = visible_parts(T_cam, poses, seen)
            self._camera_scenes[camera_id] = CameraScene(parts, poses, self.subject, self.geometry, visible=seen)
        return self._camera_scenes[camera_id]

    def part_poses(self) -> dict[str, np.ndarray]:
        """World poses (N, 4, 4) of every rendered part at the frames' times: body parts,
        exoskeleton bars (true joint values), markers as rendered (with ``marker_shift``)."""
        if self._part_poses is None:
            from tracking.sim.optical_scene import body_part_poses, exo_part_poses

            tr = self.truth
            self._part_poses = {**exo_part_poses(tr.fit, tr.q), **body_part_poses(tr.kin, self.subject),
                                **self.rendered_markers}
        return self._part_poses

    def render_true(self, camera_id: str, i: int, reference: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free RGB (H, W, 3) uint8 and metric depth (H, W) m of one camera at frame i,
        from its ``camera_scene`` or (``reference``) from the reference ``scene()``."""
        T = self.truth.cameras[camera_id][i]
        if reference:
            sc = self.scene()
            sc.set_pose(self.truth.kin, i, self.rendered_markers, self.truth.q[i])
            return self.cameras[camera_id].render_true(sc.client, T)
        sc = self.camera_scene(camera_id)
        sc.set_frame(i)
        return self.cameras[camera_id].render_true(sc.client, T)

    def render_frame(self, i: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """RGB and depth of both cameras at frame i."""
        return {c: self.render_camera(c, i) for c in CAMERAS}

    def render_camera(self, camera_id: str, i: int) -> tuple[np.ndarray, np.ndarray]:
        """RGB and depth of one camera at frame i (each camera has its own noise stream, so
        the images do not depend on which process renders them)."""
        sc = self.camera_scene(camera_id)
        sc.set_frame(i)
        return self.cameras[camera_id].render(sc.client, self.truth.cameras[camera_id][i])

    def __iter__(self) -> Iterator:
        """The samples in time order; every iteration yields the same ones (the cameras'
        noise streams restart from their seeds, whichever process renders them)."""
        import dataclasses

        tr = self.truth
        n = len(tr.t_exo)
        self.cameras = {c: dataclasses.replace(cam) for c, cam in self.cameras.items()}
        parallel = can_render_in_parallel() if self.parallel_render is None else self.parallel_render
        worker = _RenderWorker(self, "r1", n, self.render_timeout_s) if parallel else None
        if worker is not None:
            self._workers.add(worker)
        try:
            for i in range(n):
                yield ExoSample(float(tr.t_exo[i]), self.encoders[i].copy())
                if worker is not None:
                    rgb0, d0 = self.render_camera("r0", i)
                    rgb1, d1 = worker.frame(i)
                    yield CameraFrame(float(tr.t[i]), "r0", rgb0, d0)
                    yield CameraFrame(float(tr.t[i]), "r1", rgb1, d1)
                else:
                    for c, (rgb, depth) in self.render_frame(i).items():
                        yield CameraFrame(float(tr.t[i]), c, rgb, depth)
        finally:
            if worker is not None:
                worker.stop()
                self._workers.discard(worker)

    def calibration_object_frames(self, camera_id: str, n: int = 20, distance: float = 0.15):
        """Frames of the calibration object (a marker of the same design) held by a fixture
        at a known pose T_obj^l in the camera's link frame, ``distance`` m in front of the
        camera's design pose, facing it; the patient is out of the device. Returns
        (list of CameraFrame, T_obj^l (4, 4))."""
        fit = self.truth.fit
        link = CAMERA_LINKS[camera_id]
        T_obj_cam = make_T(np.diag([1.0, -1.0, -1.0]), np.array([0.0, 0.0, distance]))
        T_obj_link = fit.T_cam_link_nominal[camera_id] @ T_obj_cam
        q0 = fit.q_full(np.zeros((1, 5)), np.zeros(1), np.zeros(1))
        T_link = fit.link_poses(q0)[link][0]
        sc = self.scene()
        sc.set_exo(q0[0])
        sc.show_calibration_object(T_link @ T_obj_link)
        T_cam = T_link @ fit.T_cam_link_true[camera_id]
        frames = []
        for k in range(n):
            rgb, depth = self.cameras[camera_id].render(sc.client, T_cam)
            frames.append(CameraFrame(k / RATE_HZ, camera_id, rgb, depth))
        sc.show_calibration_object(None)
        return frames, T_obj_link

    def close(self) -> None:
        for worker in list(self._workers):
            worker.stop()
        self._workers.clear()
        if self._scene is not None:
            self._scene.close()
            self._scene = None
        for sc in self._camera_scenes.values():
            sc.close()
        self._camera_scenes = {}


def can_render_in_parallel(cpus: int | None = None, python_threads: int | None = None,
                           daemon: bool | None = None) -> bool:
    """Whether a render worker should be forked: at least two CPUs usable by this process,
    only the main Python thread running (forking beside other threads can copy their locks
    held) and not inside a daemonic process (which may not have children). The arguments
    default to this process's own figures."""
    import multiprocessing as mp
    import os
    import threading

    if cpus is None:
        cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if python_threads is None:
        python_threads = threading.active_count()
    if daemon is None:
        daemon = mp.current_process().daemon
    return cpus >= 2 and python_threads == 1 and not daemon and "fork" in mp.get_all_start_methods()


class _RenderWorker:
    """One camera rendered in a forked process (its own PyBullet client) while the
    iteration renders the other: the two TinyRenderer images of a frame in parallel, one
    worker per iteration. Frames come through a one-way pipe whose write end only the
    worker holds, so a worker that dies, even in the middle of a frame, ends the stream
    (EOF) instead of leaving it waiting; one that is alive but silent for ``timeout_s`` is
    stopped and reported. The pipe's buffer keeps the worker about a frame ahead."""

    def __init__(self, source: SimulatedExoSource, camera_id: str, n: int, timeout_s: float = 60.0):
        import multiprocessing as mp

        ctx = mp.get_context("fork")
        self.camera_id, self.timeout_s = camera_id, timeout_s
        self.frames, sink = ctx.Pipe(duplex=False)
        self.process = ctx.Process(target=_render_worker, args=(source, camera_id, n, sink, self.frames),
                                   daemon=True)
        self.process.start()
        sink.close()

    def frame(self, i: int):
        """RGB and depth of frame i; raises RuntimeError if the worker failed, died or stalled."""
        import time

        where = f"simulated exoskeleton: the {self.camera_id} render worker"
        if self.frames is None:
            raise RuntimeError(f"{where} was stopped (the source was closed) before frame {i}")
        deadline = time.monotonic() + self.timeout_s
        while not self.frames.poll(0.5):
            if not self.process.is_alive():
                break  # its pipe end is closed: recv reports EOF
            if time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"{where} sent nothing for {self.timeout_s:g} s (frame {i}); stopped it")
        try:
            item = self.frames.recv()
        except (EOFError, OSError):
            self.process.join(timeout=1.0)
            raise RuntimeError(f"{where} exited (exit code {self.process.exitcode}) before frame {i}") from None
        if isinstance(item, str):
            raise RuntimeError(f"{where} failed at frame {i}:\n{item}")
        return item

    def stop(self) -> None:
        """Close the pipe and end the worker: SIGTERM, then SIGKILL if it is still alive after
        a second (a worker blocked on its full pipe when the consumer stopped early)."""
        if self.frames is not None:
            self.frames.close()
            self.frames = None
        if self.process.is_alive():
            self.process.terminate()
        self.process.join(timeout=1.0)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(timeout=5)


def _render_worker(source: SimulatedExoSource, camera_id: str, n: int, sink, parent_end) -> None:
    import signal
    import traceback

    # the parent's signal handlers are inherited by the fork: pygame (SDL) turns SIGTERM into
    # a quit event, so the worker would ignore ``terminate()`` and block the parent's exit
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C goes to the parent, which stops us

    parent_end.close()  # only the parent reads
    source._scene = None  # the parent's PyBullet clients are not ours: make new ones
    source._camera_scenes = {}
    source.parallel_render = False
    source._workers = set()
    try:
        for i in range(n):
            sink.send(source.render_camera(camera_id, i))
    except (BrokenPipeError, OSError):  # the parent stopped reading: done
        return
    except Exception:  # the parent raises it with the frame number
        sink.send(traceback.format_exc())


def motion_hip(motion: PatientMotion, subject) -> np.ndarray:
    """The hip pivot (3,) m in R of a patient motion: its ``hip`` (the level's placement of
    a scripted patient) or, without one, where the fitting posture puts the GH centre on
    the motion's nominal shoulder (the trunk is upright there: a translation)."""
    hip = getattr(motion, "hip", None)
    if hip is not None:
        return np.asarray(hip, dtype=float).copy()
    ref = hip_position(subject)
    return ref + np.asarray(motion.nominal_shoulder, dtype=float) - rest_kinematics(subject, ref).shoulder[0]


def path_centre_params(motion) -> dict[str, float]:
    """``path_centre_{x,y,z}_m`` (R, m) of a motion's exercise path, as the set-up measures
    it (``tracking.sim.source.setup_geometry``); none without a path."""
    centre = getattr(getattr(motion, "path", None), "centre", None)
    if centre is None:
        return {}
    return {f"path_centre_{a}_m": float(v) for a, v in zip("xyz", np.asarray(centre, dtype=float))}


def exercise_exo_source(subject="S1", profile: str = "paper", level="rectangle", seed: int = 0,
                        duration: float | None = None, **kw) -> SimulatedExoSource:
    """The scripted virtual patient (``tracking.sim.patient.make_patient_motion``: the
    behaviour profiles and levels of the cable-robot ``SimulatedSource``) playing an
    exercise in the exoskeleton. subject: name, TOML path or Subject; duration: s (default
    the profile's); seed: the patient's variation and the cameras' noise; ``kw``: as
    ``SimulatedExoSource`` (samples, noise models, parallel_render, ...)."""
    from tracking.sim.patient import make_patient_motion
    from tracking.body.subject import Subject, load_subject

    subj = subject if isinstance(subject, Subject) else load_subject(subject)
    motion = make_patient_motion(subj, profile, level, seed, duration)
    return SimulatedExoSource(subject=subj, seed=seed, motion=motion, **kw)


def dataset_exo_source(dataset: str = "COMB", subject="S1", seed: int = 0, samples: int | None = None,
                       duration: float | None = None, ideal_cameras: bool = False, marker_shift: dict | None = None,
                       parallel_render: bool | None = None) -> SimulatedExoSource:
    """The virtual patient in the exoskeleton performing a movement dataset of Table 2
    (``SimulatedExoSource``). samples: encoder samples, or ``duration`` s of them at 66.6 Hz
    (default the dataset's length). ideal_cameras: noise-free cameras (the article's V-REP
    sensors, ``PERFECT_DEPTH`` / ``PERFECT_COLOR``) instead of the default noise models.
    marker_shift, parallel_render: as ``SimulatedExoSource``."""
    if samples is not None and duration is not None:
        raise ValueError("simulated exoskeleton: give samples or duration, not both")
    if duration is not None:
        samples = max(2, int(round(duration * RATE_HZ)))
    noise = {"depth_noise": PERFECT_DEPTH, "color_noise": PERFECT_COLOR} if ideal_cameras else {}
    return SimulatedExoSource(dataset, subject, samples=samples, seed=seed, marker_shift=marker_shift,
                              parallel_render=parallel_render, **noise)


def calibration_object_frames(source: SimulatedExoSource, camera_id: str, n: int = 20):
    """``source.calibration_object_frames(camera_id, n)``."""
    return source.calibration_object_frames(camera_id, n)
