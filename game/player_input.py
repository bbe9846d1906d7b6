"""What the player does now: the pointer over the window and the lean key, read from the
current input state each game step, never reconstructed from key events.

A key event can go missing for a scene: a Shift released while the pause scene is
shown reaches the pause scene, not the play scene, and a flag set from the key-down
would stay on. The state SDL keeps (``pygame.key.get_mods``, ``pygame.mouse.get_pos``)
is updated by every event of the window whatever scene handles it, so reading it each
step leaves nothing to stick.
"""
from __future__ import annotations

from typing import Callable, Protocol

import pygame


class PlayerInput(Protocol):
    """The player's input now: ``pointer`` the pointer in the pixels the scenes draw in
    (None when it is outside the window), ``lean`` whether the lean key (Shift) is held."""

    def pointer(self) -> tuple[int, int] | None: ...

    def lean(self) -> bool: ...


class PygameInput:
    """The input state of the pygame window; to_canvas: window pixels -> the pixels the
    scenes draw in (``game.window.ScaledWindow.to_canvas``), None: the same."""

    def __init__(self, to_canvas: Callable[[tuple[int, int]], tuple[int, int]] | None = None):
        self.to_canvas = to_canvas

    def pointer(self) -> tuple[int, int] | None:
        if not pygame.mouse.get_focused():
            return None
        pos = pygame.mouse.get_pos()
        return pos if self.to_canvas is None else self.to_canvas(pos)

    def lean(self) -> bool:
        return bool(pygame.key.get_mods() & pygame.KMOD_SHIFT)
