"""Calibration before play: set the nominal shoulder, then wait until tracking converged.

Step 1, "hold": the patient sits upright and holds still for ``hold_s``. The nominal
shoulder position is the one the device measured at calibration when it reports one
(``SourceInfo.nominal_shoulder``: for the cable robot the therapist holds a rope end on
the acromion, Sec. 4.1 of Passon et al. 2020), else the median of the tracker's shoulder
estimates during the hold (trackers that see the shoulder, e.g. cameras).
Step 2, "move": the patient keeps moving along the path until the tracker reports OK
(the inertial tracker needs motion to find its heading); progress is the tracker's
``convergence`` (0..1).

Times in s, positions in m (robot frame).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tracking.state import OK, TrackingState

HOLD_S = 3.0


@dataclass
class Calibration:
    nominal_from_device: np.ndarray | None
    hold_s: float = HOLD_S
    step: str = "hold"  # "hold" -> "move" -> "done"
    t_start: float | None = None
    nominal: np.ndarray | None = None
    progress: float = 0.0
    t_move: float | None = None  # when step 2 ("move") began, s
    t_last: float | None = None
    _samples: list = field(default_factory=list)

    def update(self, state: TrackingState) -> None:
        if self.t_start is None:
            self.t_start = state.t
        self.t_last = state.t
        if self.step == "hold":
            if state.shoulder is not None and state.status != "lost":
                self._samples.append(np.asarray(state.shoulder, dtype=float))
            self.progress = min(1.0, (state.t - self.t_start) / self.hold_s)
            if state.t - self.t_start >= self.hold_s:
                if self.nominal_from_device is not None:
                    self.nominal = np.asarray(self.nominal_from_device, dtype=float)
                elif self._samples:
                    self.nominal = np.median(np.asarray(self._samples), axis=0)
                if self.nominal is not None:
                    self.step = "move"
                    self.t_move = state.t
        if self.step == "move":
            self.progress = 1.0 if state.status == OK else float(np.clip(state.convergence, 0.0, 0.99))
            if state.status == OK:
                self.step = "done"

    @property
    def moving_s(self) -> float:
        """Seconds spent in step 2 so far (0 before it)."""
        return 0.0 if self.t_move is None or self.t_last is None else self.t_last - self.t_move

    @property
    def done(self) -> bool:
        return self.step == "done"
