"""Real-time state of the biofeedback indicator (Sec. 3.4, Figure 5 of Passon et al. 2020).

The shoulder is *outside* when its distance from the nominal position exceeds the
tolerance. The indicator's strong warning (orange background) is on while the shoulder
is outside and has been so, without a break, for longer than the allowed time ("if that
condition is fulfilled for longer than a short user-defined duration", Sec. 3.4). For
cyclic exercises the allowed time is the allowed fraction times the expected cycle
duration ("a percentage of the current cycle duration", Sec. 3.4): the game takes the
level's target cycle time at the session's difficulty, one number a session, never the last
cycle's length (a cycle with a long rest in it once set "warning after 64.6 s"); for
non-cyclic ones it is the therapist's allowed time. The time outside summed over the current cycle is kept for the display.

This is the display rule only; the verdict of a cycle is the compensation judge's
(``tracking.compensation``). Times in s, distances in m.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from game.i18n import _, number


def warning_delay_text(allowed_s: float) -> str:
    """The warning delay as the screen and the report both say it (one number, one wording)."""
    return _("warning after {value} s").format(value=number(allowed_s, 1))


def allowed_time(cyclic: bool, fraction: float, expected_cycle_s: float, time_outside_s: float) -> float:
    """Seconds outside after which the warning turns on."""
    return fraction * expected_cycle_s if cyclic else time_outside_s


@dataclass
class ShoulderFeedback:
    """Integrates time outside the tolerance from successive (t, displacement) updates.

    tolerance: m. allowed_s: s (see ``allowed_time``).
    """

    tolerance: float
    allowed_s: float
    gap_s: float = 0.5  # s: a dropout of the estimate up to this long does not end a stretch outside
    t_last: float | None = None
    t_seen: float | None = None  # time of the last usable displacement
    outside_since: float | None = None
    cycle_outside_s: float = 0.0
    displacement: np.ndarray | None = None

    def update(self, t: float, displacement: np.ndarray | None) -> None:
        """displacement: shoulder - nominal shoulder (3,) m, or None (no usable estimate).
        A dropout of at most ``gap_s`` (one unusable state: rope slack, a rejected sample)
        neither ends nor starts a stretch outside; a longer one ends it (nobody knows where
        the shoulder is)."""
        dt = 0.0 if self.t_last is None else max(0.0, t - self.t_last)
        was_outside = self.outside_since is not None
        self.t_last = t
        self.displacement = None if displacement is None else np.asarray(displacement, dtype=float)
        if was_outside:
            self.cycle_outside_s += dt
        if self.displacement is None:
            if self.t_seen is None or t - self.t_seen > self.gap_s:
                self.outside_since = None
            return
        self.t_seen = t
        if float(np.linalg.norm(self.displacement)) > self.tolerance:
            if self.outside_since is None:
                self.outside_since = t
        else:
            self.outside_since = None

    def new_cycle(self) -> None:
        self.cycle_outside_s = 0.0

    @property
    def distance(self) -> float | None:
        return None if self.displacement is None else float(np.linalg.norm(self.displacement))

    @property
    def inside(self) -> bool:
        return self.outside_since is None

    @property
    def continuous_outside_s(self) -> float:
        return 0.0 if self.outside_since is None or self.t_last is None else self.t_last - self.outside_since

    @property
    def warning(self) -> bool:
        """Orange background (Figure 5)."""
        return self.continuous_outside_s > self.allowed_s
