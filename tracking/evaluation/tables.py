"""The one table writer of the evaluations: a header and rows, as markdown or CSV.

Cells are written as ``str(cell)`` in markdown (callers format floats where a study wants
fixed decimals) and by the ``csv`` module in CSV files.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence


@dataclass(frozen=True)
class Table:
    """A table: column names and rows of cells (one cell per column)."""

    header: Sequence[str]
    rows: Sequence[Sequence]

    def markdown(self) -> str:
        """The table in markdown, one line per row, ending with a newline."""
        lines = ["| " + " | ".join(self.header) + " |", "|" + "|".join("---" for _ in self.header) + "|"]
        lines += ["| " + " | ".join(str(x) for x in row) + " |" for row in self.rows]
        return "\n".join(lines) + "\n"

    def write_csv(self, path: Path, header: Sequence[str] | None = None) -> None:
        """The table as a CSV file; ``header``: column names for the file (machine-readable
        names where the markdown's are prose), default the table's."""
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(list(header if header is not None else self.header))
            w.writerows(self.rows)
