"""Fixed-timestep game loop with an injected integer-millisecond clock.

The game state advances in fixed steps of ``step_ms`` milliseconds of game time, however
long a frame takes; drawing happens once a frame and never changes state. Time is kept
in integer milliseconds so that tests can drive the loop exactly with a ``ManualClock``.

Real time (interactive play): the clock is the monotonic wall clock; each frame runs as
many steps as the elapsed time holds (at most ``max_steps_per_frame``, so a stalled frame
does not snowball), then draws. As fast as possible (headless): ``run_steps`` advances the
game time step by step without looking at any clock.
"""
from __future__ import annotations

import time
from typing import Callable, Protocol


class Clock(Protocol):
    def now_ms(self) -> int: ...


class MonotonicClock:
    """Wall-clock milliseconds (monotonic)."""

    def now_ms(self) -> int:
        return time.monotonic_ns() // 1_000_000


class ManualClock:
    """A clock that moves only when told to (tests, headless runs)."""

    def __init__(self, start_ms: int = 0):
        self.ms = int(start_ms)

    def now_ms(self) -> int:
        return self.ms

    def advance(self, ms: int) -> None:
        if ms < 0:
            raise ValueError(f"ManualClock.advance: expected ms >= 0, got {ms}")
        self.ms += int(ms)


class FixedStepLoop:
    """Accumulates clock time and runs ``update(step_ms)`` in fixed steps.

    game_ms: game time, integer ms, advanced only by steps. frame(update, draw) returns
    the number of steps it ran.
    """

    def __init__(self, clock: Clock, step_ms: int = 10, max_steps_per_frame: int = 10):
        if not isinstance(step_ms, int) or step_ms <= 0:
            raise ValueError(f"FixedStepLoop.step_ms: expected a positive integer of ms, got {step_ms!r}")
        self.clock = clock
        self.step_ms = step_ms
        self.max_steps_per_frame = max_steps_per_frame
        self.game_ms = 0
        self._last_ms: int | None = None
        self._acc_ms = 0
        self.paused = False

    def reset_timing(self) -> None:
        """Forget the elapsed wall time (after a pause or a blocking dialog)."""
        self._last_ms = None
        self._acc_ms = 0

    def frame(self, update: Callable[[int], None], draw: Callable[[], None] | None = None) -> int:
        now = self.clock.now_ms()
        elapsed = 0 if self._last_ms is None else max(0, now - self._last_ms)
        self._last_ms = now
        steps = 0
        if not self.paused:
            self._acc_ms = min(self._acc_ms + elapsed, self.max_steps_per_frame * self.step_ms)
            while self._acc_ms >= self.step_ms:
                update(self.step_ms)
                self.game_ms += self.step_ms
                self._acc_ms -= self.step_ms
                steps += 1
        if draw is not None:
            draw()
        return steps

    def run_steps(self, n: int, update: Callable[[int], None]) -> None:
        """Advance ``n`` steps at once, ignoring the clock (headless, as fast as possible)."""
        for _ in range(n):
            update(self.step_ms)
            self.game_ms += self.step_ms
