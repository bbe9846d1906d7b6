"""The 3-D view: the PyBullet scene rendered into the game window.

A PyBullet ``p.DIRECT`` client holds the patient's body model, the table, the suitcase and
the path (``game.avatar_body.PatientBody``). Each refresh poses the avatar from the
TrackingState (``game.avatar``) and renders it with PyBullet's TinyRenderer; the robot
(the cable robot's two ropes from their outlets to the forearm cuffs) is drawn on top by
projecting its 3-D points with the same camera matrices (``project``).

Rendering takes several milliseconds and holds the interpreter, so by default it runs in
a worker process (``mode="process"``): the game sends what the avatar is posed from (the
estimated shoulder, elbow and palm; the worker solves the pose), keeps drawing its frames,
and shows the newest finished image; refreshes are limited to ``max_hz``. That keeps the
game's own frames short whatever the renderer costs. ``mode="inline"`` renders in the
game's process (fallback, and tests). Headless screenshots wait for a fresh image.
``--no-3d`` switches the view off.
"""
from __future__ import annotations

import multiprocessing as mp
import time
from dataclasses import replace

import numpy as np
import pygame

from game import hud
from game.i18n import _
from game.avatar import AvatarPoser
from game.exercise import palm_estimate
from game.settings import DEFAULT_CUFF_TO_PALM_M
from tracking.rope_geometry import DEFAULT_OUTLET_PROXIMAL_M, DEFAULT_OUTLET_WRIST_M, outlet_positions

ROPE = (30, 30, 30)
FOV_DEG = 45.0


def project(points: np.ndarray, view: list[float], proj: list[float], size: tuple[int, int]) -> np.ndarray:
    """Pixel coordinates (N, 2) of points (N, 3) m, for PyBullet's column-major view and
    projection matrices; NaN behind the camera."""
    v = np.asarray(view, dtype=float).reshape(4, 4).T
    p = np.asarray(proj, dtype=float).reshape(4, 4).T
    pts = np.atleast_2d(points)
    clip = (p @ v @ np.c_[pts, np.ones(len(pts))].T).T
    w = clip[:, 3:4]
    ok = w > 1e-9
    ndc = np.where(ok, clip[:, :3] / np.where(ok, w, 1.0), np.nan)
    return np.stack([(ndc[:, 0] + 1) * 0.5 * size[0], (1 - ndc[:, 1]) * 0.5 * size[1]], axis=1)


def scene_placement(subject, level, path_centre: np.ndarray, hip: np.ndarray, nominal: np.ndarray):
    """``level.place(subject)`` moved so that its path is the session's (centre
    ``path_centre`` (3,) m) and the avatar sits at ``hip`` (3,) m."""
    placement = level.place(subject)
    shift = np.asarray(path_centre, dtype=float) - placement.path.centre
    off = level.geometry.get("centre_offset", [0.0, 0.0])
    base = np.asarray(path_centre, dtype=float) - np.array([subject.side_sign * off[0], off[1], 0.0])
    return replace(placement, table_centre=placement.table_centre + shift, box_centre=placement.box_centre + shift,
                   path=level.make_path(base, subject.side_sign), hip=np.asarray(hip, dtype=float),
                   nominal_shoulder=np.asarray(nominal, dtype=float))


class Renderer:
    """The PyBullet side: body, scene and camera; ``render(pose, w, h)`` -> (rgb bytes,
    view, proj). Lives in the worker process (or inline)."""

    def __init__(self, subject, level_source: str, path_centre, hip, nominal, eye, target):
        import pybullet as p

        from tracking.level import load_level
        from game.avatar_body import PatientBody

        self.p = p
        self.client = p.connect(p.DIRECT)
        level = load_level(level_source)
        placement = scene_placement(subject, level, path_centre, hip, nominal)
        self.body = PatientBody(subject, placement, client=self.client)
        # the avatar is posed here, beside the renderer: in the worker its inverse kinematics
        # (a few ms) stay out of the game's frames
        self.poser = AvatarPoser(subject, nominal)
        self.eye, self.target = list(map(float, eye)), list(map(float, target))

    def render(self, aim: tuple, w: int, h: int):
        """aim: (shoulder, elbow, palm), each (3,) m in R or None (``AvatarPoser.pose``)."""
        p = self.p
        self.body.pose(self.poser.pose(*aim), 0)
        view = p.computeViewMatrix(self.eye, self.target, [0, 0, 1])
        proj = p.computeProjectionMatrixFOV(FOV_DEG, w / h, 0.05, 10.0)
        img = p.getCameraImage(w, h, view, proj, renderer=p.ER_TINY_RENDERER, shadow=0,
                               flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self.client)
        rgba = np.reshape(np.asarray(img[2], dtype=np.uint8), (h, w, 4))
        return np.ascontiguousarray(rgba[:, :, :3]).tobytes(), list(view), list(proj)

    def close(self) -> None:
        self.body.close()
        self.p.disconnect(self.client)


def _worker(conn) -> None:  # pragma: no cover (runs in the child process)
    import os

    try:
        os.nice(10)  # the game's own frames come first; the view refreshes when there is time
    except OSError:
        pass
    renderer = None
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            break
        kind = msg[0]
        if kind == "setup":
            if renderer is not None:
                renderer.close()
            try:
                renderer = Renderer(*msg[1])
                conn.send(("ready", None))
            except Exception as exc:  # report instead of dying silently
                renderer = None
                conn.send(("error", repr(exc)))
        elif kind == "render" and renderer is not None:
            req, aim, w, h = msg[1]
            t0 = time.perf_counter()
            data = renderer.render(aim, w, h)
            try:
                conn.send(("image", (req, w, h, *data, 1000 * (time.perf_counter() - t0))))
            except (BrokenPipeError, OSError):  # the game closed the view meanwhile
                break
        elif kind == "close":
            break
    if renderer is not None:
        renderer.close()


class View3D:
    """size: (w, h) px of the view in the window. mode: "process" or "inline"."""

    def __init__(self, size: tuple[int, int], max_hz: float = 20.0, render_scale: float = 0.75,
                 mode: str = "process"):
        self.size = (int(size[0]), int(size[1]))
        self.max_hz = max_hz
        self.render_scale = render_scale
        self.mode = mode
        self.render_ms: list[float] = []
        self.key = None
        self.hip = None  # (3,) m in R, the avatar's seat (``AvatarPoser.hip``)
        self._renderer = None
        self._conn = None
        self._proc = None
        self._image: pygame.Surface | None = None
        self._last_request = -1e9
        self._in_flight: dict[int, np.ndarray | None] = {}
        self._req = 0
        self.outlets = None
        self.robot_kind = "end-effector"
        self.cuff_to_elbow = 0.07
        self.error: str | None = None

    # -- set-up -----------------------------------------------------------------------------
    def reset(self) -> None:
        self._image = None
        self._last_request = -1e9

    def setup(self, subject, level, path_centre: np.ndarray, nominal: np.ndarray, robot_kind: str,
              cuff_to_elbow: float = 0.07) -> None:
        """Build body, table, suitcase and path for this session (again only when changed)."""
        nominal = np.asarray(nominal, dtype=float)
        key = (subject.name, subject.arm_side, level.source, tuple(np.round(path_centre, 4)), tuple(np.round(nominal, 4)))
        self.hip = AvatarPoser(subject, nominal).hip
        side = subject.side_sign
        self.outlets = outlet_positions(DEFAULT_OUTLET_WRIST_M, DEFAULT_OUTLET_PROXIMAL_M, nominal, subject.arm_side)
        self.target = 0.5 * (np.asarray(path_centre) + nominal)
        self.eye = self.target + np.array([1.35 * side, 0.75, 0.75])
        self.robot_kind = robot_kind
        self.cuff_to_elbow = cuff_to_elbow
        self.reset()
        if key == self.key:
            return
        args = (subject, level.source or level.name, np.asarray(path_centre, dtype=float), self.hip, nominal,
                self.eye, self.target)
        if self.mode == "process":
            try:
                self._start_worker()
                self._conn.send(("setup", args))
                kind, detail = self._conn.recv()
                if kind != "ready":
                    raise RuntimeError(detail)
            except Exception as exc:
                self.error = f"render process failed ({exc}); rendering inline"
                self._stop_worker()
                self.mode = "inline"
        if self.mode == "inline":
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = Renderer(*args)
        self.key = key

    def _start_worker(self) -> None:
        if self._proc is not None and self._proc.is_alive():
            return
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_worker, args=(child,), daemon=True, name="view3d-render")
        try:
            proc.start()
        except BaseException:
            parent.close()
            child.close()
            raise
        # only a started process is kept: _stop_worker joins it (joining one that never
        # started raises "can only join a started process", hiding why it did not start)
        self._proc, self._conn = proc, parent

    def _stop_worker(self) -> None:
        if self._conn is not None:
            try:
                self._conn.send(("close", None))
            except (OSError, BrokenPipeError):
                pass
            self._conn.close()
            self._conn = None
        if self._proc is not None:
            self._proc.join(timeout=2.0)
            if self._proc.is_alive():
                self._proc.terminate()
            self._proc = None

    # -- drawing ---------------------------------------------------------------------------
    def _aim(self, state, exercise) -> tuple:
        """What the avatar is posed from (``Renderer.render``): the estimated shoulder
        (when usable), elbow and palm."""
        palm = None if exercise is None else exercise.hand
        shoulder = elbow = None
        if state is not None:
            elbow = state.elbow
            if state.usable:
                shoulder = state.shoulder
            if palm is None:
                palm = palm_estimate(state.hand, state.elbow, DEFAULT_CUFF_TO_PALM_M)
        return tuple(None if v is None else np.asarray(v, dtype=float) for v in (shoulder, elbow, palm))

    def _ropes(self, state) -> np.ndarray | None:
        if self.robot_kind != "end-effector" or state is None or state.hand is None or self.outlets is None:
            return None
        wrist = np.asarray(state.hand, dtype=float)
        prox = wrist
        if state.elbow is not None:
            u = wrist - np.asarray(state.elbow, dtype=float)
            n = float(np.linalg.norm(u))
            if n > 1e-6:
                prox = np.asarray(state.elbow) + self.cuff_to_elbow * u / n
        return np.vstack([self.outlets, wrist, prox])

    def surface(self, state, exercise, nominal=None, fresh: bool = False) -> pygame.Surface:
        """The view (a surface of ``size``): the newest rendered image; a new render is
        requested when due (``fresh``: wait for an image of this very state)."""
        if self.key is None:
            return self._placeholder()
        now = time.perf_counter()
        w = max(64, int(self.size[0] * self.render_scale))
        h = max(48, int(self.size[1] * self.render_scale))
        if self.mode == "inline":
            if fresh or self._image is None or now - self._last_request >= 1.0 / self.max_hz:
                t0 = time.perf_counter()
                rgb, view, proj = self._renderer.render(self._aim(state, exercise), w, h)
                self.render_ms.append(1000 * (time.perf_counter() - t0))
                self._image = self._to_surface(rgb, w, h, view, proj, self._ropes(state))
                self._last_request = now
        else:
            self._collect(block=False)
            if fresh or (not self._in_flight and now - self._last_request >= 1.0 / self.max_hz):
                self._req += 1
                self._in_flight[self._req] = self._ropes(state)
                self._conn.send(("render", (self._req, self._aim(state, exercise), w, h)))
                self._last_request = now
                if fresh:
                    while self._req in self._in_flight:
                        self._collect(block=True)
        return self._image if self._image is not None else self._placeholder()

    def _collect(self, block: bool) -> None:
        while self._conn is not None and (block or self._conn.poll()):
            kind, payload = self._conn.recv()
            if kind != "image":
                continue
            req, w, h, rgb, view, proj, ms = payload
            ropes = self._in_flight.pop(req, None)
            self.render_ms.append(ms)
            self._image = self._to_surface(rgb, w, h, view, proj, ropes)
            if block:
                return

    def _to_surface(self, rgb: bytes, w: int, h: int, view, proj, ropes) -> pygame.Surface:
        surf = pygame.transform.scale(pygame.image.frombuffer(rgb, (w, h), "RGB"), self.size)
        if ropes is not None:
            pts = project(ropes, view, proj, self.size)
            if np.all(np.isfinite(pts)):
                pygame.draw.line(surf, ROPE, pts[0], pts[2], 3)
                pygame.draw.line(surf, ROPE, pts[1], pts[3], 3)
                for q in pts[:2]:
                    pygame.draw.circle(surf, (90, 90, 90), q.astype(int), 9)
        hud.label_plate(surf, _("3-D view: what the tracker sees"), (6, 6), 30, width=self.size[0] - 12)
        return surf

    def _placeholder(self) -> pygame.Surface:
        img = pygame.Surface(self.size)
        img.fill(hud.PANEL)
        hud.text(img, _("3-D view"), (self.size[0] // 2, self.size[1] // 2), 36, hud.MUTED, "center")
        return img

    def close(self) -> None:
        self._stop_worker()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.key = None
