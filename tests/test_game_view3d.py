"""The 3-D view: projection math, the avatar posed from a TrackingState, the render."""
import numpy as np
import pygame
import pytest

from game.avatar import AvatarPoser
from game.view3d import View3D, project
from tracking.level import load_level
from tracking.body import arm_ik
from tracking.body.subject import load_subject
from tracking.state import OK, TrackingState


def test_project_puts_the_camera_target_in_the_image_centre():
    import pybullet as p

    view = p.computeViewMatrix([1.0, -1.0, 1.5], [0.2, 0.3, 0.8], [0, 0, 1])
    proj = p.computeProjectionMatrixFOV(45, 4 / 3, 0.05, 10.0)
    px = project(np.array([[0.2, 0.3, 0.8], [0.2, 0.3, 1.0]]), view, proj, (400, 300))
    assert px[0] == pytest.approx([200, 150], abs=1e-3)  # PyBullet matrices are float32
    assert px[1, 1] < 150  # higher in the world = higher on screen
    behind = project(np.array([[3.0, -5.0, 3.0]]), view, proj, (400, 300))
    assert np.all(np.isnan(behind))


def test_avatar_shoulder_follows_the_estimate():
    s = load_subject("S3")
    nominal = np.array([0.05, -0.2, 0.95])
    poser = AvatarPoser(s, nominal)
    for d in ([0.0, 0.0, 0.0], [0.0, 0.08, -0.03], [0.04, 0.12, -0.05]):
        kin = poser.pose(nominal + d, None, nominal + [0.1, 0.4, -0.15])
        assert np.allclose(kin.shoulder[0], nominal + d, atol=5e-3)
        ang = np.concatenate([kin.trunk_angles[0], kin.girdle_angles[0]])
        gp = arm_ik.girdle_points(s, poser.hip, ang[None, :3], ang[None, 3:])
        assert np.allclose(gp["shoulder"][0], kin.shoulder[0])
        assert np.allclose(kin.hand[0], nominal + [0.1, 0.4, -0.15], atol=0.02)  # reachable: the palm gets there


def set_up_view(size, mode):
    """A View3D of S1 at the rectangle, set up; and the placement."""
    pygame.display.init()
    level = load_level("rectangle")
    s = load_subject("S1")
    pl = level.place(s)
    view = View3D(size, mode=mode)
    view.setup(s, level, pl.path.centre, pl.nominal_shoulder, "end-effector")
    return view, pl


def test_inline_render_shows_avatar_and_ropes():
    view, pl = set_up_view((440, 314), "inline")
    try:
        hand = pl.path.point_at(0.2)
        st = TrackingState(t=1.0, shoulder=pl.nominal_shoulder, elbow=hand - [0.05, 0.25, -0.05], hand=hand - [0, 0.08, 0],
                           nominal_shoulder=pl.nominal_shoulder, status=OK)
        img = pygame.surfarray.array3d(view.surface(st, None, fresh=True)).astype(int)
        assert img.shape == (440, 314, 3)
        shirt = np.all(np.abs(img - [51, 107, 184]) < 40, axis=-1)  # the body model's shirt colour
        assert shirt.sum() > 500
        rope = np.all(img < 45, axis=-1)  # the ropes drawn dark
        assert rope.sum() > 100
        assert view.render_ms and view.mode == "inline"
    finally:
        view.close()


def test_a_render_process_that_cannot_start_says_why_and_the_view_renders_inline(monkeypatch):
    """The worker's own error is reported (joining a process that never started used to
    raise "can only join a started process" instead)."""
    import multiprocessing.context

    def refused(self):
        raise OSError("no process for the renderer here")

    monkeypatch.setattr(multiprocessing.context.SpawnProcess, "start", refused)
    view, _ = set_up_view((160, 120), "process")
    try:
        assert view.mode == "inline" and "no process for the renderer here" in view.error
    finally:
        view.close()
