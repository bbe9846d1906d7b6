"""The rope-slack test's reference (``tracking.inertial.slack``, Eq. S2) with the sums behind
its line kept as rows come and go.

The reference holds the clean samples of the last ``reference_s`` (0.5 s: ~13 robot rows
of [x, y, z, d, wx, wy, wz] m, the implied shoulder, the cuff distance and the wrist cuff).
Per robot sample the test evaluates the least-squares line through the first four columns
at the sample's time; refitted from the rows, that is O(rows x columns) of Python floats a
sample, the slack test's largest part. The line needs only n, sum(tau), sum(tau^2) and per
column sum(v), sum(tau v) (tau: time from an origin): kept here as rows are added and
dropped, O(columns) a sample. The same line (least squares at the same times: equal up to
rounding); the sums are recomputed from the rows every ``REBASE_EVERY`` additions, times
and values taken from the oldest row's then, so tau stays within a second or two, the values
within what the arm moves in that time, and the rounding of the sums' differences (the
slope's covariance is a difference of sums) stays near 1e-13 m at the arm's speeds. Rows with a non-finite value among the four (before the heading is known, x and y
are NaN) stay out of the sums; while the reference holds one, the line is fitted from the
rows (``slack.line_prediction``: per column over its finite rows), as before.
"""
from __future__ import annotations

import math

REBASE_EVERY = 25  # additions between two recomputations of the sums from the rows
LINE_COLUMNS = 4  # the columns of the whole reference's line: the implied shoulder x, y, z, the cuff distance


class ReferenceLine:
    """The reference rows: ``t`` (times s, oldest first) and ``s`` (rows of 7 floats, m), and
    the sums of the line through their first ``LINE_COLUMNS`` columns."""

    def __init__(self):
        self.t: list[float] = []
        self.s: list[list[float]] = []
        self._rebase()

    def __len__(self) -> int:
        return len(self.t)

    def _rebase(self) -> None:
        """The sums from the rows, tau from the oldest row's time."""
        self._origin = self.t[0] if self.t else 0.0
        first = self.s[0][:LINE_COLUMNS] if self.s else [0.0] * LINE_COLUMNS
        self._v0 = first if math.isfinite(sum(first)) else [0.0] * LINE_COLUMNS
        self._bad = 0  # rows left out of the sums (a non-finite value among the columns)
        self._n = 0
        self._st = self._stt = 0.0
        self._sv = [0.0] * LINE_COLUMNS
        self._stv = [0.0] * LINE_COLUMNS
        self._added = 0
        for t, row in zip(self.t, self.s):
            self._enter(t, row, 1.0)

    def _enter(self, t: float, row: list[float], sign: float) -> None:
        """Add (sign 1) or remove (sign -1) one row's terms (the four columns unrolled: this
        runs twice a robot sample)."""
        v0 = self._v0
        a, b, c, d = row[0] - v0[0], row[1] - v0[1], row[2] - v0[2], row[3] - v0[3]
        if not math.isfinite(a + b + c + d):
            self._bad += 1 if sign > 0 else -1
            return
        tau = t - self._origin
        self._n += 1 if sign > 0 else -1
        self._st += sign * tau
        self._stt += sign * tau * tau
        sv, stv, w = self._sv, self._stv, sign * tau
        sv[0] += sign * a
        sv[1] += sign * b
        sv[2] += sign * c
        sv[3] += sign * d
        stv[0] += w * a
        stv[1] += w * b
        stv[2] += w * c
        stv[3] += w * d

    def add(self, t: float, row: list[float], keep_s: float) -> bool:
        """Append the row (7 floats, m) at t s and drop the rows older than t - keep_s s
        (False, nothing changed: t not after the newest row)."""
        if self.t and t <= self.t[-1]:
            return False
        self.t.append(t)
        self.s.append(row)
        if len(self.t) == 1:
            self._rebase()  # times and values from the first row's
        else:
            self._enter(t, row, 1.0)
        while self.t[0] < t - keep_s:
            self._enter(self.t.pop(0), self.s.pop(0), -1.0)
        self._added += 1
        if self._added >= REBASE_EVERY:
            self._rebase()
        return True

    def line_at(self, t_eval: float) -> list[float] | None:
        """The line through the first ``LINE_COLUMNS`` columns evaluated at t_eval s (Eq.
        S2: mean(v) + slope (t_eval - mean(t)), slope = sum(dt v) / sum(dt^2)); None while a
        row is left out of the sums (fit from the rows then)."""
        n = self._n
        if self._bad or n < 2:
            return None
        tm = self._st / n
        var = self._stt - tm * self._st  # sum((tau - tm)^2)
        x = t_eval - self._origin - tm
        out = []
        for sv, stv, v0 in zip(self._sv, self._stv, self._v0):
            vm = sv / n
            out.append(v0 + (vm + (stv - tm * sv) / var * x if var > 0 else vm))
        return out

    def hand_line_at(self, t_eval: float, span_s: float) -> list[float] | None:
        """The line through the last three columns (the wrist cuff x, y, z) of the rows no
        older than span_s s before the newest, at t_eval s (the same least squares as
        ``line_at``, from the rows: two or three of them); None with fewer than two rows or
        a non-finite value among them."""
        tt, rows = self.t, self.s
        k = len(tt) - 1
        oldest = tt[-1] - span_s
        while k > 0 and tt[k - 1] >= oldest:
            k -= 1
        n = len(tt) - k
        if n < 2:
            return None
        st = stt = sx = sy = sz = stx = sty = stz = 0.0
        for i in range(k, len(tt)):
            tau = tt[i] - t_eval
            row = rows[i]
            x, y, z = row[4], row[5], row[6]
            st += tau
            stt += tau * tau
            sx += x
            sy += y
            sz += z
            stx += tau * x
            sty += tau * y
            stz += tau * z
        if not math.isfinite(sx + sy + sz + stx + sty + stz):
            return None
        tm = st / n
        var = stt - tm * st
        if not var > 0:
            return [sx / n, sy / n, sz / n]
        # mean(v) + slope (0 - mean(tau)), tau = t - t_eval
        return [s / n - (sv - tm * s) / var * tm for s, sv in ((sx, stx), (sy, sty), (sz, stz))]
