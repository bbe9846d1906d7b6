"""A growing-then-compacting sample buffer: O(1) appends, contiguous time-ordered views.

Rows are written into arrays of twice the capacity; when the end is reached the newest
``capacity`` rows are moved to the front (an amortised copy), so ``view`` never copies.
"""
from __future__ import annotations

import numpy as np


class SampleBuffer:
    """Time-stamped rows of several fields. ``fields``: name -> per-row shape (tuple)."""

    def __init__(self, capacity: int, fields: dict[str, tuple[int, ...]]):
        if capacity < 2:
            raise ValueError(f"SampleBuffer: capacity must be >= 2, got {capacity}")
        self.capacity = int(capacity)
        self.t = np.empty(2 * self.capacity)
        self.data = {k: np.empty((2 * self.capacity,) + tuple(s)) for k, s in fields.items()}
        self.n = 0  # rows in use: [0, n)
        self.start = 0  # first valid row

    def __len__(self) -> int:
        return self.n - self.start

    def clear(self) -> None:
        self.n = self.start = 0

    def _make_room(self, k: int) -> None:
        """Move the newest rows to the front when k more would not fit: with the k new
        ones, the newest ``capacity`` stay."""
        if self.n + k > len(self.t):
            keep = self.capacity - k
            lo = self.n - keep
            self.t[:keep] = self.t[lo:self.n]
            for arr in self.data.values():
                arr[:keep] = arr[lo:self.n]
            self.n = keep
            self.start = 0

    def append_row(self, t: float) -> int:
        """Reserve the next row for time t and return its index (write fields there)."""
        self._make_room(1)
        i = self.n
        self.t[i] = t
        self.n += 1
        if self.n - self.start > self.capacity:
            self.start = self.n - self.capacity
        return i

    def append_rows(self, t: np.ndarray) -> slice:
        """Reserve the next len(t) rows (at most ``capacity``) for times t and return their
        slice (write fields there): what len(t) ``append_row`` calls leave, in one step."""
        k = len(t)
        if k > self.capacity:
            raise ValueError(f"SampleBuffer: {k} rows at once, capacity {self.capacity}")
        self._make_room(k)
        i = self.n
        self.t[i:i + k] = t
        self.n += k
        if self.n - self.start > self.capacity:
            self.start = self.n - self.capacity
        return slice(i, i + k)

    @property
    def last_t(self) -> float | None:
        return float(self.t[self.n - 1]) if self.n > self.start else None

    def since(self, t0: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Views of the rows with time >= t0 (oldest first)."""
        tt = self.t[self.start:self.n]
        i = self.start + int(np.searchsorted(tt, t0, side="left"))
        return self.t[i:self.n], {k: v[i:self.n] for k, v in self.data.items()}
