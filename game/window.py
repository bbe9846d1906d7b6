"""The game window of any size: the scenes draw on a canvas of the drawn size (1280x720),
which is scaled into the window keeping its aspect (letterboxed, black bars) whenever the
window is presented; mouse positions come back in canvas pixels.

SDL's own scaling (``pygame.SCALED``) scales by whole factors only: a window smaller than
the canvas, or between two factors, showed the canvas cropped (seen under Xvfb with a window
resized to 800x700), so the game scales itself.
"""
from __future__ import annotations

import pygame


def letterbox(window: tuple[int, int], canvas: tuple[int, int]) -> pygame.Rect:
    """The largest rect of the canvas's aspect centred in a window of size ``window`` (px)."""
    ww, wh = window
    cw, ch = canvas
    scale = min(ww / cw, wh / ch)
    w, h = max(1, round(cw * scale)), max(1, round(ch * scale))
    return pygame.Rect((ww - w) // 2, (wh - h) // 2, w, h)


def to_canvas(pos: tuple[int, int], window: tuple[int, int], canvas: tuple[int, int]) -> tuple[int, int]:
    """A window position (px) in canvas pixels (outside the letterboxed picture: beyond the
    canvas's edges, as the pointer is)."""
    box = letterbox(window, canvas)
    return (int((pos[0] - box.left) * canvas[0] / box.width), int((pos[1] - box.top) * canvas[1] / box.height))


MOUSE_EVENTS = (pygame.MOUSEBUTTONDOWN, pygame.MOUSEBUTTONUP, pygame.MOUSEMOTION)


class ScaledWindow:
    """The display window and the canvas the scenes draw on (``canvas``, of ``size``)."""

    def __init__(self, size: tuple[int, int], flags: int):
        self.size = tuple(size)
        self.window = pygame.display.set_mode(self.size, flags)
        self.canvas = pygame.Surface(self.size).convert()

    def to_canvas(self, pos: tuple[int, int]) -> tuple[int, int]:
        return to_canvas(pos, self.window.get_size(), self.size)

    def event(self, event: pygame.event.Event) -> pygame.event.Event:
        """``event`` with its mouse position in canvas pixels; after a resize the window's
        new surface is taken."""
        if event.type == pygame.VIDEORESIZE:
            self.window = pygame.display.get_surface()
        if event.type in MOUSE_EVENTS:
            return pygame.event.Event(event.type, {**event.dict, "pos": self.to_canvas(event.pos)})
        return event

    def present(self) -> None:
        """Show the canvas: as it is when the window has its size, else scaled into it."""
        if self.window.get_size() == self.size:
            self.window.blit(self.canvas, (0, 0))
        else:
            box = letterbox(self.window.get_size(), self.size)
            self.window.fill((0, 0, 0))
            self.window.blit(pygame.transform.smoothscale(self.canvas, box.size), box.topleft)
        pygame.display.flip()
