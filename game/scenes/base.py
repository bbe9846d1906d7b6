"""Scene protocol and the few widgets the scenes share (pygame).

A scene handles events (``handle``), advances in fixed steps (``update(dt_ms)``) and
draws (``draw(surface)``, never changing state). Buttons react to a mouse click and to
their key, so everything works with keyboard or mouse alone.
"""
from __future__ import annotations

from dataclasses import dataclass

import pygame

from game import hud
from game.i18n import _


class Scene:
    name = "scene"
    animated = False  # drawn at the full frame rate; a still scene is drawn less often (idle)

    def __init__(self, app):
        self.app = app
        self.buttons: list[Button] = []

    def handle(self, event: pygame.event.Event) -> None:
        for b in self.buttons:
            if b.hit(event):
                b.action()
                return
        self.on_event(event)

    def on_event(self, event: pygame.event.Event) -> None:
        pass

    def update(self, dt_ms: int) -> None:
        pass

    def draw(self, surface: pygame.Surface) -> None:
        pass

    def draw_buttons(self, surface: pygame.Surface) -> None:
        for b in self.buttons:
            b.draw(surface)


@dataclass
class Button:
    rect: pygame.Rect
    label: str
    action: callable
    key: int | None = None
    key_label: str = ""

    def hit(self, event: pygame.event.Event) -> bool:
        if event.type == pygame.MOUSEBUTTONDOWN and event.button == 1 and self.rect.collidepoint(event.pos):
            return True
        if self.key is None or event.type != pygame.KEYDOWN:
            return False
        return event.key in ENTER_KEYS if self.key in ENTER_KEYS else event.key == self.key

    def draw(self, surface: pygame.Surface) -> None:
        pygame.draw.rect(surface, hud.PANEL, self.rect, border_radius=12)
        pygame.draw.rect(surface, hud.MUTED, self.rect, width=2, border_radius=12)
        label = f"{_(self.label)}  [{_(self.key_label)}]" if self.key_label else _(self.label)
        hud.fit_text(surface, label, self.rect.center, self.rect.width - 16, 34, hud.TEXT, "center")


def title(surface: pygame.Surface, s: str, subtitle: str = "") -> None:
    surface.fill(hud.BG)
    w = surface.get_width() - 80
    hud.fit_text(surface, s, (40, 28), w, 64, hud.TEXT, bold=True)
    if subtitle:
        hud.fit_text(surface, subtitle, (40, 88), w, 34, hud.MUTED)


def message(surface: pygame.Surface, s: str, error: bool, y: int = 640) -> None:
    if not s:
        return
    colour = hud.RED if error else hud.GREEN
    r = pygame.Rect(30, y, surface.get_width() - 60, 50)
    pygame.draw.rect(surface, colour, r, border_radius=10)
    hud.fit_text(surface, s, (r.left + 16, r.centery), r.width - 32, 30, (0, 0, 0) if not error else hud.TEXT,
                 "midleft", bold=True)


ENTER_KEYS = (pygame.K_RETURN, pygame.K_KP_ENTER)  # the keypad's Enter works like Enter


def edit_text(typing: str, event, max_len: int) -> tuple[str | None, str | None]:
    """One key press in a one-line text field: (new field text or None when the edit ends,
    the submitted text when RETURN was pressed, else None). ESC cancels, BACKSPACE deletes,
    printable characters are appended up to max_len."""
    if event.type != pygame.KEYDOWN:
        return typing, None
    if event.key == pygame.K_ESCAPE:
        return None, None
    if event.key in ENTER_KEYS:
        return None, typing.strip()
    if event.key == pygame.K_BACKSPACE:
        return typing[:-1], None
    if event.unicode and event.unicode.isprintable() and len(typing) < max_len:
        return typing + event.unicode, None
    return typing, None
