"""Results scene: the last session (cycles, verdicts, score, difficulty) and the patient's
history over sessions (score bars, share of proper cycles). Enter or Esc: back to start."""
from __future__ import annotations

import pygame

from game import hud
from game.scenes.base import Button, Scene, title


class ResultsScene(Scene):
    name = "results"

    def __init__(self, app):
        super().__init__(app)
        w, h = app.screen.get_size()
        self.buttons = [Button(pygame.Rect(w - 360, h - 100, 320, 70), "Continue", self.back, pygame.K_RETURN,
                               "Enter")]
        try:
            self.history = app.store.history(app.settings.name)
        except ValueError as exc:
            self.history, self.error = [], str(exc)
        else:
            self.error = ""

    def on_event(self, event) -> None:
        if event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE:
            self.back()

    def back(self) -> None:
        from game.scenes.start import StartScene

        self.app.set_scene(StartScene(self.app))

    def draw(self, surface: pygame.Surface) -> None:
        data = self.app.last_session
        title(surface, "Results", f"patient {self.app.settings.name}")
        if data is None:
            hud.text(surface, "no session yet", (60, 180), 48)
            self.draw_buttons(surface)
            return
        c = data["counts"]
        lines = [
            (f"{data['level']['title']}: {c['cycles']} cycles in {data['duration_s']:.0f} s", hud.TEXT),
            (f"proper {c['proper']}     compensatory {c['compensatory']}", hud.TEXT),
            (f"score {data['score']}", hud.YELLOW),
            (f"difficulty {data['difficulty']['before']} -> {data['difficulty']['after']}"
             + ("  (set by therapist)" if data["difficulty"]["override"] else ""), hud.MUTED),
        ]
        for i, (s, col) in enumerate(lines):
            hud.text(surface, s, (60, 150 + 62 * i), 50, col, bold=i == 2)
        if data["cycles"]:
            self._verdict_strip(surface, pygame.Rect(60, 420, 560, 60), data["cycles"])
        self._history_chart(surface, pygame.Rect(690, 150, 540, 380))
        hud.text(surface, f"report: {self.app.last_session_dir}/report/summary.png", (60, 520), 28, hud.MUTED)
        self.draw_buttons(surface)

    @staticmethod
    def _verdict_strip(surface, rect, cycles) -> None:
        """One cell a cycle: green tick-box proper, orange with a cross compensatory."""
        hud.text(surface, "cycles", (rect.left, rect.top - 34), 30, hud.MUTED)
        w = max(4, rect.width // max(1, len(cycles)))
        for i, cy in enumerate(cycles):
            r = pygame.Rect(rect.left + i * w, rect.top, w - 1, rect.height)
            comp = cy["verdict"] == "compensatory"
            pygame.draw.rect(surface, hud.ORANGE if comp else hud.GREEN, r)
            if comp:
                pygame.draw.line(surface, (0, 0, 0), r.topleft, r.bottomright, 2)

    def _history_chart(self, surface, rect) -> None:
        pygame.draw.rect(surface, hud.PANEL, rect, border_radius=12)
        hud.text(surface, "history: score (bars), proper % (dots), session # and difficulty",
                 (rect.left + 14, rect.top + 10), 26, hud.TEXT)
        hist = self.history[-12:]
        if not hist:
            hud.text(surface, self.error or "no earlier sessions", (rect.left + 14, rect.top + 60), 30, hud.MUTED)
            return
        top = max(1, max(h.get("score") or 0 for h in hist))
        inner = pygame.Rect(rect.left + 20, rect.top + 60, rect.width - 40, rect.height - 100)
        bw = inner.width // len(hist)
        for i, h in enumerate(hist):
            bh = int(inner.height * (h.get("score") or 0) / top)
            bar = pygame.Rect(inner.left + i * bw + 4, inner.bottom - bh, bw - 8, bh)
            pygame.draw.rect(surface, hud.YELLOW, bar)
            share = h.get("proper_share")
            if share is not None:
                pygame.draw.circle(surface, hud.GREEN, (bar.centerx, inner.bottom - int(inner.height * share)), 7)
            hud.text(surface, f"#{len(self.history) - len(hist) + i + 1} d{h.get('difficulty', '?')}",
                     (bar.centerx, inner.bottom + 6), 24, hud.MUTED, "midtop")
