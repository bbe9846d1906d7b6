"""Scene protocol and the few widgets the scenes share (pygame).

A scene handles events (``handle``), advances in fixed steps (``update(dt_ms)``) and
draws (``draw(surface)``, never changing state). Buttons react to a mouse click and to
their key, so everything works with keyboard or mouse alone.
"""
from __future__ import annotations

from dataclasses import dataclass

import pygame

from game import hud


class Scene:
    name = "scene"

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
        return self.key is not None and event.type == pygame.KEYDOWN and event.key == self.key

    def draw(self, surface: pygame.Surface) -> None:
        pygame.draw.rect(surface, hud.PANEL, self.rect, border_radius=12)
        pygame.draw.rect(surface, hud.MUTED, self.rect, width=2, border_radius=12)
        label = f"{self.label}  [{self.key_label}]" if self.key_label else self.label
        hud.text(surface, label, self.rect.center, 34, hud.TEXT, "center")


def title(surface: pygame.Surface, s: str, subtitle: str = "") -> None:
    surface.fill(hud.BG)
    hud.text(surface, s, (40, 28), 64, hud.TEXT, bold=True)
    if subtitle:
        hud.text(surface, subtitle, (40, 88), 34, hud.MUTED)


def message(surface: pygame.Surface, s: str, error: bool, y: int = 640) -> None:
    if not s:
        return
    colour = hud.RED if error else hud.GREEN
    r = pygame.Rect(30, y, surface.get_width() - 60, 50)
    pygame.draw.rect(surface, colour, r, border_radius=10)
    hud.text(surface, s if len(s) < 110 else s[:107] + "...", (r.left + 16, r.centery), 30, (0, 0, 0) if not error
             else hud.TEXT, "midleft", bold=True)


def edit_text(typing: str, event, max_len: int) -> tuple[str | None, str | None]:
    """One key press in a one-line text field: (new field text or None when the edit ends,
    the submitted text when RETURN was pressed, else None). ESC cancels, BACKSPACE deletes,
    printable characters are appended up to max_len."""
    if event.type != pygame.KEYDOWN:
        return typing, None
    if event.key == pygame.K_ESCAPE:
        return None, None
    if event.key == pygame.K_RETURN:
        return None, typing.strip()
    if event.key == pygame.K_BACKSPACE:
        return typing[:-1], None
    if event.unicode and event.unicode.isprintable() and len(typing) < max_len:
        return typing + event.unicode, None
    return typing, None
