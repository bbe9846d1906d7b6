"""What the player does now: the pointer over the window and the lean key, read from the
current input state each game step, never reconstructed from key events.

A key event can go missing for a scene: a Shift released while the pause scene is
shown reaches the pause scene, not the play scene, and a flag set from the key-down
would stay on. The state SDL keeps (``pygame.key.get_mods``, ``pygame.mouse.get_pos``)
is updated by every event of the window whatever scene handles it, so reading it each
step leaves nothing to stick.
"""
from __future__ import annotations

from typing import Protocol

import pygame


class PlayerInput(Protocol):
    """The player's input now: ``pointer`` the pointer in window pixels (None when it is
    outside the window), ``lean`` whether the lean key (Shift) is held."""

    def pointer(self) -> tuple[int, int] | None: ...

    def lean(self) -> bool: ...


class PygameInput:
    """The input state of the pygame window."""

    def pointer(self) -> tuple[int, int] | None:
        return pygame.mouse.get_pos() if pygame.mouse.get_focused() else None

    def lean(self) -> bool:
        return bool(pygame.key.get_mods() & pygame.KMOD_SHIFT)
