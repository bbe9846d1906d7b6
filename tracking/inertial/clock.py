"""Telling a sensor clock that jumped from a few stray time stamps.

A sample whose time is far (more than ``jump_s``, 5 s) from where its stream's clock should
be is either a stray (a corrupt stamp, a short glitch: reject it and carry on) or the first
of a clock that jumped for good (a device restarted: start again from the new clock).
``JumpConfirmation`` decides: jumped samples are rejected until they have spanned
``confirm_s`` (0.5 s) of their own, consistent, time; then the jump is confirmed. Normal
samples in between (``forget_after`` of them) make it forget a pending jump.
"""
from __future__ import annotations


class JumpConfirmation:
    """``jumped(t)`` for a sample found far off: True when the jump is now confirmed (the
    caller restarts at t), False to reject the sample. ``normal()`` for every other sample."""

    def __init__(self, jump_s: float = 5.0, confirm_s: float = 0.5, forget_after: int = 25):
        self.jump_s = float(jump_s)
        self.confirm_s = float(confirm_s)
        self.forget_after = int(forget_after)
        self.reset()

    def reset(self) -> None:
        self._t_first: float | None = None  # first stamp of the pending jumped clock
        self._t_newest: float | None = None
        self._normal = 0

    @property
    def pending(self) -> bool:
        return self._t_first is not None

    def jumped(self, t: float) -> bool:
        if self._t_first is None or abs(t - self._t_newest) > self.jump_s:
            self._t_first = self._t_newest = t  # a new candidate clock
        else:
            self._t_newest = max(self._t_newest, t)
        self._normal = 0
        if self._t_newest - self._t_first >= self.confirm_s:
            self.reset()
            return True
        return False

    def normal(self) -> None:
        if self._t_first is not None:
            self._normal += 1
            if self._normal >= self.forget_after:
                self.reset()
