"""A short movement through the simulated exoskeleton source and the trackers, against
the simulation's truth."""
import numpy as np
import pytest

from tracking.hal import CameraFrame, ExoSample, ListSource
from tracking.optical.pose_chain import arm_errors, refer_to_acromion
from tracking.state import DEGRADED, make_tracker


@pytest.fixture(scope="module")
def run():
    from tracking.sim.exo_source import SimulatedExoSource

    src = SimulatedExoSource("SFE", samples=45, seed=1)
    samples = list(src)
    yield src, samples
    src.close()


def test_source_streams_are_time_ordered_and_typed(run):
    src, samples = run
    assert src.info.robot_kind == "exoskeleton" and src.info.cameras == ("r0", "r1")
    t = [s.t for s in samples]
    assert t == sorted(t)
    frames = [s for s in samples if isinstance(s, CameraFrame)]
    exo = [s for s in samples if isinstance(s, ExoSample)]
    assert len(frames) == 90 and len(exo) == 45
    f = frames[0]
    assert f.rgb.shape == (128, 128, 3) and f.rgb.dtype == np.uint8 and f.depth.dtype == np.float32
    assert exo[0].joints.shape == (len(src.info.exo_joints),)
    assert 0.05 <= np.min(f.depth[f.depth > 0]) and np.max(f.depth) <= 0.3


def _history_errors(src, trk, samples):
    for s in samples:
        trk.push(s)
    tr = src.truth
    H = trk.history
    idx = [i for i, h in enumerate(H) if h.T_arm_E is not None]
    dp, da = arm_errors(refer_to_acromion(tr.markers["m0"][idx], tr.joints["arm"][idx]),
                        refer_to_acromion(np.stack([H[i].T_m0_E for i in idx]), np.stack([H[i].T_arm_E for i in idx])))
    gh = np.stack([H[i].gh for i in idx])
    return idx, dp, da, gh


def test_improved_tracker_follows_the_truth(run):
    src, samples = run
    cal = src.design.with_(T_cam_link=dict(src.truth.cam_link))
    trk = make_tracker(src.info, calibration=cal, keep_history=True)
    idx, dp, da, gh = _history_errors(src, trk, samples)
    assert len(idx) >= 40
    assert np.sqrt(np.mean(dp ** 2)) < 2e-3 and np.degrees(np.sqrt(np.mean(da ** 2))) < 1.0
    assert np.degrees(np.max(np.abs(gh - src.truth.gh[idx]))) < 3.0
    st = trk.state
    assert st.usable and np.linalg.norm(st.shoulder - src.truth.kin.shoulder[-1]) < 3e-3
    assert np.isclose(np.linalg.norm(st.upper_arm_quat), 1.0)
    trk.close()


def test_exoskeleton_angles_are_clearly_worse_than_the_optical_estimate(run):
    src, samples = run
    trk = make_tracker(src.info, method="exoskeleton-angles", keep_history=True)
    for s in samples:
        trk.push(s)
    tr = src.truth
    T_arm = np.stack([h.T_arm_E for h in trk.history])
    _, da = arm_errors(refer_to_acromion(tr.exo_markers["m0"], tr.exo_joints["arm"]),
                       refer_to_acromion(np.stack([h.T_m0_E for h in trk.history]), T_arm))
    assert np.degrees(np.sqrt(np.mean(da ** 2))) > 2.0
    trk.close()


def test_unseen_marker_is_flagged_never_a_wrong_pose(run):
    src, samples = run
    blank = []
    for s in samples[:90]:
        if isinstance(s, CameraFrame) and s.camera_id == "r1" and s.t > 0.2:
            s = CameraFrame(s.t, s.camera_id, np.full_like(s.rgb, 200), s.depth)
        blank.append(s)
    trk = make_tracker(src.info, method="paper")
    states = [st for st in map(trk.push, ListSource(src.info, blank)) if st is not None]
    late = [st for st in states if st.t > 0.2]
    assert late and all("marker_m1_unseen" in st.flags and st.status == DEGRADED for st in late)
    assert all(st.upper_arm_quat is None and st.gh_angles is None and st.shoulder is not None for st in late)
    # the elbow then comes from the encoders alone (coarse, but it keeps the palm on the forearm)
    i_late = [int(np.argmin(np.abs(src.truth.t - st.t))) for st in late]
    e_elbow = [np.linalg.norm(st.elbow - src.truth.kin.elbow[i]) for st, i in zip(late, i_late)]
    assert 2e-3 < np.median(e_elbow) < 0.04
    trk.close()


def test_tracker_rejects_a_source_of_the_wrong_kind():
    from tracking.hal import SourceInfo
    from tracking.optical.tracker import OpticalTracker

    with pytest.raises(ValueError, match="exoskeleton"):
        OpticalTracker(SourceInfo("end-effector", "right", {"imu": 100.0}))


def test_parallel_rendering_gives_the_same_stream():
    from tracking.sim.exo_source import ExoSimConfig, SimulatedExoSource

    serial = list(SimulatedExoSource("SIR", samples=6, seed=4))
    parallel = list(SimulatedExoSource("SIR", samples=6, seed=4, config=ExoSimConfig(parallel_render=True)))
    assert [(type(s), s.t) for s in serial] == [(type(s), s.t) for s in parallel]
    for a, b in zip(serial, parallel):
        if isinstance(a, CameraFrame):
            assert a.camera_id == b.camera_id and np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth, b.depth)


def test_render_worker_is_forked_only_where_it_is_safe_and_useful():
    from tracking.sim.fork_worker import can_fork_worker

    assert can_fork_worker(cpus=2, python_threads=1, daemon=False)
    assert not can_fork_worker(cpus=1, python_threads=1, daemon=False)
    assert not can_fork_worker(cpus=4, python_threads=3, daemon=False)  # e.g. an LSL resolver running
    assert not can_fork_worker(cpus=4, python_threads=1, daemon=True)  # a pool worker may not fork


def _failing_render(camera_id, frame, exit_code=None):
    from tracking.sim.exo_renderer import ExoRenderer

    original = ExoRenderer.render_camera

    def render(self, cam, i):
        if cam == camera_id and i == frame:
            if exit_code is not None:
                import os
                os._exit(exit_code)
            raise MemoryError("renderer out of memory")
        return original(self, cam, i)
    return render


@pytest.mark.parametrize("exit_code, message", [(None, "(?s)failed at frame 3:.*MemoryError"),
                                                (7, "exited \\(exit code 7\\) before frame [0-2]")])
def test_a_failing_render_worker_raises_instead_of_hanging(monkeypatch, exit_code, message):
    from tracking.sim.exo_renderer import ExoRenderer
    from tracking.sim.exo_source import ExoSimConfig, SimulatedExoSource

    frame = 3 if exit_code is None else 2
    monkeypatch.setattr(ExoRenderer, "render_camera", _failing_render("r1", frame, exit_code))
    src = SimulatedExoSource("SIR", samples=6, seed=4, config=ExoSimConfig(parallel_render=True))
    got = []
    with pytest.raises(RuntimeError, match=message):
        for s in src:
            got.append(s)
    delivered = sum(isinstance(s, CameraFrame) and s.camera_id == "r1" for s in got)
    # a worker that raised has sent every frame before; one killed outright may lose those in flight
    assert delivered == frame if exit_code is None else delivered <= frame
    assert not src._workers  # stopped
    src.close()


@pytest.mark.parametrize("parallel", [False, True])
def test_every_iteration_of_the_source_yields_the_same_samples(parallel):
    from tracking.sim.calibration_fixture import calibration_object_frames
    from tracking.sim.exo_source import ExoSimConfig, SimulatedExoSource

    src = SimulatedExoSource("SFE", samples=4, seed=2, config=ExoSimConfig(parallel_render=parallel))
    first = list(src)
    calibration_object_frames(src, "r0", n=2)  # other renders in between do not move the stream
    second = list(src)
    src.close()
    assert len(first) == len(second) == 12
    for a, b in zip(first, second):
        if isinstance(a, CameraFrame):
            assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth, b.depth)
        else:
            assert a.t == b.t and np.array_equal(a.joints, b.joints)


def _blank_camera(samples, camera_id, t_from):
    """The samples with camera ``camera_id``'s frames from ``t_from`` on blanked (the marker out of view)."""
    out = []
    for s in samples:
        if isinstance(s, CameraFrame) and s.camera_id == camera_id and s.t >= t_from:
            s = CameraFrame(s.t, s.camera_id, np.full_like(s.rgb, 255), s.depth)
        out.append(s)
    return out


def test_lost_acromion_marker_is_held_briefly_then_the_gh_centre_comes_from_m1(run):
    from tracking.optical.tracker import M0_HOLD_S

    src, samples = run
    cal = src.design.with_(T_cam_link=dict(src.truth.cam_link))
    trk = make_tracker(src.info, calibration=cal, keep_history=True)
    t_lost = 0.3
    states = [st for st in map(trk.push, _blank_camera(samples, "r0", t_lost)) if st is not None]
    truth_sh = src.truth.kin.shoulder
    held = [st for st in states if t_lost <= st.t <= t_lost + M0_HOLD_S - 0.02]
    later = [st for st in states if st.t > t_lost + M0_HOLD_S + 0.02]
    assert held and later
    assert all("marker_m0_unseen" in st.flags and st.status == DEGRADED for st in held + later)
    assert all(st.gh_angles is not None for st in held)  # still referred to the held m0
    assert all(st.gh_angles is None for st in later)  # no acromion reference: no GH angles
    i_later = [int(np.argmin(np.abs(src.truth.t - st.t))) for st in later]
    err = [np.linalg.norm(st.shoulder - truth_sh[i]) for st, i in zip(later, i_later)]
    assert all(st.usable for st in later) and max(err) < 4e-3  # the GH centre carried by m1
    trk.close()


def test_a_lost_acromion_marker_keeps_its_orientation_and_moves_with_the_gh_centre_m1_carries(run):
    """While m0 is out of view the acromion keeps moving (reaching across: 4-5 cm): the
    bridged m0 keeps its last orientation, placed so that its GH centre is the one m1 carries."""
    from scipy.spatial.transform import Rotation

    from tracking.geometry.se3 import make_T

    src, _ = run
    trk = make_tracker(src.info, keep_history=True)
    last = make_T(Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix(), np.array([0.05, -0.2, 0.95]))
    trk.last_m0 = last
    trk.gh_in_m1.c = np.array([0.01, 0.2, -0.03])
    T_m1 = make_T(Rotation.from_rotvec([-0.4, 0.1, 0.2]).as_matrix(), np.array([0.1, -0.1, 0.8]))
    bridged = trk._bridged_m0(T_m1)
    np.testing.assert_allclose(bridged[:3, :3], last[:3, :3], atol=1e-15)
    gh_from_m1 = T_m1[:3, :3] @ trk.gh_in_m1.c + T_m1[:3, 3]
    np.testing.assert_allclose((bridged @ trk.cal.T_G_m0)[:3, 3], gh_from_m1, atol=1e-12)
    np.testing.assert_array_equal(trk._bridged_m0(None), last)  # no m1 either: the last pose held
    trk.close()


def test_no_marker_seen_gives_no_shoulder(run):
    from tracking.state import LOST

    src, samples = run
    trk = make_tracker(src.info, keep_history=True)
    blank = _blank_camera(_blank_camera(samples, "r0", 0.2), "r1", 0.2)
    late = [st for st in map(trk.push, blank) if st is not None and st.t > 0.5]
    assert late and all(st.status == LOST and st.shoulder is None and not st.usable for st in late)
    trk.close()


def test_wrist_and_gh_in_m1_analytic():
    from tracking.geometry.rotations import rot_z
    from tracking.geometry.se3 import make_T
    from tracking.geometry.optical_calibration import OpticalCalibration
    from tracking.optical.tracker import GhInMarker1, wrist_estimate

    links = {"l6": make_T(np.eye(3), np.array([0.1, 0.0, 0.0])), "l9": make_T(np.eye(3), np.array([0.1, 0.2, 0.0]))}
    assert np.allclose(wrist_estimate(links, np.array([0.0, 0.0, 1.0]), 0.25), [0.0, 0.25, 1.0])
    assert np.allclose(wrist_estimate(links, np.zeros(3), None), [0.1, 0.2, 0.0])
    eye = np.eye(4)
    T_elw = make_T(np.eye(3), np.array([0.0, 0.0, 0.06]))
    T_arm = make_T(np.eye(3), np.array([0.0, 0.0, -0.10]))  # midpoint: GH at z = -0.26 in m1
    cal = OpticalCalibration({}, eye, T_elw, T_arm, eye, eye, eye)
    g = GhInMarker1(cal)
    T_m1 = make_T(rot_z(0.5), np.array([0.3, 0.1, 0.2]))
    assert np.allclose(g.gh_centre(T_m1), T_m1[:3, :3] @ [0, 0, -0.26] + T_m1[:3, 3])
    true_c = np.array([0.01, -0.02, -0.25])
    for k in range(50):  # frames with both markers: converges to the observed fixed point
        T = make_T(rot_z(0.02 * k), np.array([0.3, 0.1 + 0.001 * k, 0.2]))
        g.update(T, T[:3, :3] @ true_c + T[:3, 3])
    assert np.allclose(g.c, true_c, atol=1e-12)


def test_a_stalled_render_worker_is_stopped_and_reported(monkeypatch):
    import time

    from tracking.sim.exo_renderer import ExoRenderer
    from tracking.sim.exo_source import ExoSimConfig, SimulatedExoSource

    original = ExoRenderer.render_camera

    def render(self, cam, i):
        if cam == "r1" and i == 2:
            time.sleep(30)  # alive but silent (a deadlock in the child)
        return original(self, cam, i)

    monkeypatch.setattr(ExoRenderer, "render_camera", render)
    src = SimulatedExoSource("SIR", samples=5, seed=4,
                             config=ExoSimConfig(parallel_render=True, render_timeout_s=1.0))
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match="sent nothing for 1 s \\(frame 2\\)"):
        list(src)
    assert time.monotonic() - t0 < 15 and not src._workers
    src.close()


def test_two_iterations_of_one_source_do_not_disturb_each_other():
    import gc

    from tracking.sim.exo_source import ExoSimConfig, SimulatedExoSource

    src = SimulatedExoSource("SFE", samples=5, seed=2, config=ExoSimConfig(parallel_render=True))
    first = iter(src)
    head = [next(first) for _ in range(4)]  # a paused iteration with its own worker
    second = iter(src)
    got = [next(second) for _ in range(3)]
    del first
    gc.collect()  # ends the first iteration and its worker only
    got += list(second)
    assert len(got) == 15 and [s.t for s in got[:4]] == [s.t for s in head]
    frames = [s for s in got if isinstance(s, CameraFrame) and s.camera_id == "r1"]
    assert len(frames) == 5 and all(f.rgb.shape == (128, 128, 3) for f in frames)
    src.close()
