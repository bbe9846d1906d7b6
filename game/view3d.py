"""The 3-D view: the PyBullet scene rendered into the game window.

A private ``p.DIRECT`` PyBullet client holds the patient's body model, the table, the
suitcase and the path (``tracking.sim.body.PatientBody``). Each refresh poses the avatar
from the TrackingState (``game.avatar``) and renders with PyBullet's TinyRenderer; the
robot (the cable robot's two ropes from their outlets to the forearm cuffs) is drawn on
top by projecting its 3-D points with the same camera matrices.

Rendering costs several milliseconds, so the view refreshes at most ``max_hz`` times a
second and at a resolution that keeps the frame within budget (``render_scale`` is
lowered when a render takes longer than ``budget_ms``); between refreshes the last
image is shown. ``--no-3d`` switches the view off.
"""
from __future__ import annotations

import time

import numpy as np
import pygame

from game import hud
from game.avatar import AvatarPoser
from game.exercise import palm_estimate

ROPE = (30, 30, 30)


def project(points: np.ndarray, view: list[float], proj: list[float], size: tuple[int, int]) -> np.ndarray:
    """Pixel coordinates (N, 2) of points (N, 3) m, for PyBullet's column-major view and
    projection matrices; NaN behind the camera."""
    v = np.asarray(view, dtype=float).reshape(4, 4).T
    p = np.asarray(proj, dtype=float).reshape(4, 4).T
    pts = np.atleast_2d(points)
    clip = (p @ v @ np.c_[pts, np.ones(len(pts))].T).T
    w = clip[:, 3:4]
    ndc = np.where(w > 1e-9, clip[:, :3] / np.where(w > 1e-9, w, 1.0), np.nan)
    return np.stack([(ndc[:, 0] + 1) * 0.5 * size[0], (1 - ndc[:, 1]) * 0.5 * size[1]], axis=1)


class View3D:
    """size: (w, h) px of the view in the window."""

    def __init__(self, size: tuple[int, int], max_hz: float = 20.0, budget_ms: float = 8.0,
                 render_scale: float = 0.7):
        import pybullet as p

        self.p = p
        self.size = (int(size[0]), int(size[1]))
        self.max_hz = max_hz
        self.budget_ms = budget_ms
        self.render_scale = render_scale
        self.client = p.connect(p.DIRECT)
        self.body = None
        self.poser = None
        self.key = None
        self._image: pygame.Surface | None = None
        self._last_render = -1e9
        self.render_ms: list[float] = []
        self.robot_kind = "end-effector"
        self.outlets = None
        self.cuff_to_elbow = 0.07

    # -- scene --------------------------------------------------------------------------
    def reset(self) -> None:
        self._image = None
        self._last_render = -1e9

    def setup(self, subject, level, path_centre: np.ndarray, nominal: np.ndarray, robot_kind: str,
              cuff_to_elbow: float = 0.07) -> None:
        """Build the body, table, suitcase and path for this session (once per set-up)."""
        from tracking.sim.body import PatientBody
        from tracking.sim.sensor_config import RobotConfig

        key = (subject.name, subject.arm_side, level.name, tuple(np.round(path_centre, 4)), tuple(np.round(nominal, 4)))
        if key == self.key:
            return
        if self.body is not None:
            self.p.resetSimulation(physicsClientId=self.client)
        placement = level.place(subject)
        shift = np.asarray(path_centre, dtype=float) - placement.path.centre
        from dataclasses import replace

        placement = replace(placement, table_centre=placement.table_centre + shift,
                            box_centre=placement.box_centre + shift,
                            path=level.make_path(placement.path.centre + shift
                                                 - _offset(level, subject.side_sign), subject.side_sign),
                            hip=placement.hip + shift, nominal_shoulder=np.asarray(nominal, dtype=float))
        self.body = PatientBody(subject, placement, client=self.client)
        self.poser = AvatarPoser(subject, nominal)
        self.p.resetBasePositionAndOrientation(self.body.body, list(map(float, self.poser.hip)), [0, 0, 0, 1],
                                               physicsClientId=self.client)
        self.robot_kind = robot_kind
        self.cuff_to_elbow = cuff_to_elbow
        side = subject.side_sign
        mirror = np.array([side, 1.0, 1.0])
        cfg = RobotConfig()
        self.outlets = np.asarray(nominal) + np.array([cfg.outlet_wrist_m, cfg.outlet_proximal_m]) * mirror
        tgt = 0.5 * (np.asarray(path_centre) + np.asarray(nominal))
        self.target = tgt
        self.eye = tgt + np.array([1.35 * side, 0.75, 0.75])
        self.key = key
        self.reset()

    # -- drawing ---------------------------------------------------------------------------
    def surface(self, state, exercise, nominal, fresh: bool = False) -> pygame.Surface:
        """The view as a surface of ``size``; re-rendered when due (or ``fresh``)."""
        now = time.perf_counter()
        due = fresh or self._image is None or now - self._last_render >= 1.0 / self.max_hz
        if due and self.body is not None:
            t0 = time.perf_counter()
            self._image = self._render(state, exercise)
            ms = 1000 * (time.perf_counter() - t0)
            self.render_ms.append(ms)
            if ms > self.budget_ms and self.render_scale > 0.35:
                self.render_scale *= 0.85
            self._last_render = now
        if self._image is None:
            img = pygame.Surface(self.size)
            img.fill(hud.PANEL)
            hud.text(img, "3-D view", (self.size[0] // 2, self.size[1] // 2), 36, hud.MUTED, "center")
            return img
        return self._image

    def _render(self, state, exercise) -> pygame.Surface:
        p, c = self.p, self.client
        palm = None if exercise is None else exercise.hand
        shoulder = elbow = None
        if state is not None:
            elbow = state.elbow
            if state.usable:
                shoulder = state.shoulder
        if palm is None and state is not None:
            palm = palm_estimate(state.hand, state.elbow, 0.08)
        kin = self.poser.pose(shoulder, elbow, palm)
        self.body.pose(kin, 0)
        w = max(64, int(self.size[0] * self.render_scale))
        h = max(48, int(self.size[1] * self.render_scale))
        view = p.computeViewMatrix(list(map(float, self.eye)), list(map(float, self.target)), [0, 0, 1])
        proj = p.computeProjectionMatrixFOV(45, w / h, 0.05, 10.0)
        img = p.getCameraImage(w, h, view, proj, renderer=p.ER_TINY_RENDERER, shadow=0,
                               flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=c)
        rgb = np.reshape(np.asarray(img[2], dtype=np.uint8), (h, w, 4))[:, :, :3]
        surf = pygame.image.frombuffer(np.ascontiguousarray(rgb).tobytes(), (w, h), "RGB")
        surf = pygame.transform.scale(surf, self.size)
        if self.robot_kind == "end-effector" and state is not None and state.hand is not None and self.outlets is not None:
            wrist = np.asarray(state.hand)
            prox = wrist if state.elbow is None else np.asarray(state.elbow) + self.cuff_to_elbow * _unit(
                wrist - np.asarray(state.elbow))
            pts = project(np.vstack([self.outlets, wrist, prox]), view, proj, self.size)
            if np.all(np.isfinite(pts)):
                pygame.draw.line(surf, ROPE, pts[0], pts[2], 3)
                pygame.draw.line(surf, ROPE, pts[1], pts[3], 3)
                for q in pts[:2]:
                    pygame.draw.circle(surf, (90, 90, 90), q.astype(int), 9)
        hud.text(surf, "3-D view (what the tracker sees)", (8, 6), 26, (20, 20, 20))
        return surf

    def close(self) -> None:
        if self.client is not None:
            self.p.disconnect(self.client)
            self.client = None


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else v


def _offset(level, side: float) -> np.ndarray:
    off = level.geometry.get("centre_offset", [0.0, 0.0])
    return np.array([side * off[0], off[1], 0.0])
