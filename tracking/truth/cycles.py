"""The cycle table of a truth: one labelled motion cycle a line (``cycles.csv`` of both truth kinds)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tracking.io.table import read_table

CYCLE_COLUMNS = ("index", "t_start", "t_end", "label", "fraction_outside", "max_displacement")


@dataclass(frozen=True)
class Cycle:
    """One motion cycle of the truth: [t_start, t_end) s, behaviour label ("proper",
    "compensatory" or "transition") and the truth verdict of the therapist's rule
    applied to the true shoulder (fraction of the cycle outside the tolerance)."""

    index: int
    t_start: float
    t_end: float
    label: str
    fraction_outside: float
    max_displacement: float


def rule_cycle(index: int, t: np.ndarray, displacement: np.ndarray, t_start: float, t_end: float,
               radius: float, fraction_allowed: float) -> Cycle | None:
    """The truth of the cycle [t_start, t_end) s by the therapist's rule (Sec. 3.4 of
    Passon et al. 2020) applied to the true shoulder: "compensatory" when the true
    displacement (``displacement`` (N,) m from the true nominal shoulder at times t (N,) s)
    exceeds ``radius`` m for more than ``fraction_allowed`` of the cycle's time, else
    "proper". For a session without a scripted cycle table (the live patient). None when
    no truth sample lies in the cycle."""
    m = (t >= t_start) & (t < t_end)
    if not m.any():
        return None
    outside = float(np.mean(displacement[m] > radius))
    return Cycle(index=index, t_start=float(t_start), t_end=float(t_end),
                 label="compensatory" if outside > fraction_allowed else "proper",
                 fraction_outside=outside, max_displacement=float(displacement[m].max()))


def write_cycles(path: Path, cycles: list[Cycle]) -> None:
    """The cycle table as CSV (``CYCLE_COLUMNS``; floats by repr); shared by both truth kinds."""
    with open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(CYCLE_COLUMNS) + "\n")
        for c in cycles:
            f.write(f"{c.index},{c.t_start!r},{c.t_end!r},{c.label},{c.fraction_outside!r},{c.max_displacement!r}\n")


def read_cycles(path: Path) -> list[Cycle]:
    """The cycle table written by ``write_cycles``; errors name the file, the line and the field."""
    if not path.is_file():
        raise FileNotFoundError(f"truth file {path}: no such file")
    cols = read_table(path, ("index", "t_start", "t_end", "fraction_outside", "max_displacement"),
                      integer=("index",), text=("label",), torn="raise")
    return [Cycle(int(i), float(a), float(b), str(label), float(f), float(d))
            for i, a, b, label, f, d in zip(cols["index"], cols["t_start"], cols["t_end"], cols["label"],
                                            cols["fraction_outside"], cols["max_displacement"])]


def cycle_label_counts(cycles: list[Cycle]) -> dict[str, int]:
    """Number of cycles per behaviour label."""
    out: dict[str, int] = {}
    for c in cycles:
        out[c.label] = out.get(c.label, 0) + 1
    return out
