"""Busy scene: work that takes longer than a frame (opening the source, building the 3-D
scene) runs in a background thread while the window keeps drawing a progress display, so
the game never freezes between scenes. The session's clock stands still meanwhile (as in
the pause), then the next scene follows; an error returns to the start scene with its
message (bad input: ValueError, OSError; anything else is raised)."""
from __future__ import annotations

import threading
from typing import Callable

import pygame

from game import hud
from game.i18n import _, number
from game.scenes.base import Scene, title


class BusyScene(Scene):
    name = "busy"
    animated = True

    def __init__(self, app, work: Callable[[], None], then: Callable[[], Scene], headline: str, detail: str = ""):
        super().__init__(app)
        self.then, self.headline, self.detail = then, headline, detail
        self.elapsed_ms = 0
        self.error: Exception | None = None
        self._thread = threading.Thread(target=self._run, args=(work,), name="busy", daemon=True)
        self._thread.start()

    def _run(self, work) -> None:
        try:
            work()
        except Exception as exc:  # handed to the main thread (update)
            self.error = exc

    @property
    def done(self) -> bool:
        return not self._thread.is_alive()

    def update(self, dt_ms: int) -> None:
        self.elapsed_ms += dt_ms
        if self.app.runner is not None:
            self.app.runner_t0_ms += dt_ms  # the session's time stands still while busy
        if not self.done:
            return
        if self.error is not None:
            from game.scenes.start import StartScene

            if not isinstance(self.error, (ValueError, OSError)):
                raise self.error  # a bug, not bad input: as loud as without the thread
            scene = StartScene(self.app)
            scene.msg, scene.msg_error = str(self.error), True
            self.app.set_scene(scene)
            return
        self.app.set_scene(self.then())

    def draw(self, surface: pygame.Surface) -> None:
        title(surface, self.headline, self.detail)
        w, h = surface.get_size()
        bar = pygame.Rect(140, h // 2, w - 280, 48)
        pygame.draw.rect(surface, hud.PANEL, bar, border_radius=10)
        # an indeterminate bar: a block sweeping to and fro, so that the screen visibly lives
        phase = (self.elapsed_ms / 1500.0) % 2.0
        x = phase if phase <= 1.0 else 2.0 - phase
        block = pygame.Rect(0, bar.top, bar.width // 4, bar.height)
        block.left = bar.left + int(x * (bar.width - block.width))
        pygame.draw.rect(surface, hud.YELLOW, block, border_radius=10)
        pygame.draw.rect(surface, hud.MUTED, bar, 3, border_radius=10)
        hud.text(surface, _("please wait ... {t} s").format(t=number(self.elapsed_ms / 1000.0, 0)),
                 (bar.left, bar.bottom + 20), 36, hud.TEXT)
