"""Pause scene: the game time stands still (the session is not advanced); P / Space
resumes, Esc ends the session."""
from __future__ import annotations

import pygame

from game import hud
from game.i18n import N_, _
from game.scenes.base import Button, Scene


class PauseScene(Scene):
    name = "pause"

    def __init__(self, app, play_scene):
        super().__init__(app)
        self.play = play_scene
        self.frozen: pygame.Surface | None = None
        w, h = app.screen.get_size()
        self.buttons = [
            Button(pygame.Rect(w // 2 - 320, h // 2 + 40, 300, 70), N_("Continue"), self.resume, pygame.K_p, "P"),
            Button(pygame.Rect(w // 2 + 20, h // 2 + 40, 300, 70), N_("End session"), self.end, pygame.K_ESCAPE, "Esc"),
        ]

    def on_event(self, event) -> None:
        if event.type == pygame.KEYDOWN and event.key == pygame.K_SPACE:
            self.resume()

    def resume(self) -> None:
        self.app.set_scene(self.play)

    def end(self) -> None:
        self.app.set_scene(self.play)
        self.play.end()

    def update(self, dt_ms: int) -> None:
        # the runner is not advanced: its clock offset grows with the paused time
        self.app.runner_t0_ms += dt_ms

    def draw(self, surface: pygame.Surface) -> None:
        if self.frozen is None:  # the play screen as it stood, drawn once (no 3-D rendering while paused)
            self.play.draw(surface)
            shade = pygame.Surface(surface.get_size(), pygame.SRCALPHA)
            shade.fill((0, 0, 0, 170))
            surface.blit(shade, (0, 0))
            self.frozen = surface.copy()
        surface.blit(self.frozen, (0, 0))
        w, h = surface.get_size()
        hud.text(surface, _("PAUSED"), (w // 2, h // 2 - 90), 110, hud.TEXT, "center", bold=True)
        self.draw_buttons(surface)
