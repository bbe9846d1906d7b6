"""A source passed through unchanged, with a progress bar of its samples' time on stderr.

Long recordings (``simulate``, a whole paper session or an exoskeleton session with its
cameras) take a minute or more; the bar says how far they are (tqdm, seconds of sensor
time since the first sample against the session's length).
"""
from __future__ import annotations

from typing import Iterator

from tracking.hal import HasTruth, Sample, SourceInfo, SourceTruth


class ProgressSource:
    """``source`` with a progress bar: total_s s of sensor time expected, desc the bar's
    label; quiet: no bar. A source of its own (``tracking.hal.HasTruth``) with the wrapped
    source's ``info`` and ``truth``; never live (it is iterated)."""

    def __init__(self, source: HasTruth, total_s: float | None, desc: str, quiet: bool = False):
        self.source = source
        self.info: SourceInfo = source.info
        self.total_s = total_s
        self.desc = desc
        self.quiet = quiet

    @property
    def truth(self) -> SourceTruth | None:
        """The wrapped source's truth (the bar changes no sample)."""
        return self.source.truth

    def __iter__(self) -> Iterator[Sample]:
        from tqdm import tqdm

        total = None if self.total_s is None else round(self.total_s)
        with tqdm(total=total, unit="s", desc=self.desc, disable=self.quiet, leave=False, dynamic_ncols=True) as bar:
            t0 = None
            for sample in self.source:
                t0 = sample.t if t0 is None else t0
                ahead = int(sample.t - t0) - bar.n  # whole seconds only: one refresh a second at most
                if ahead > 0:
                    bar.update(ahead)
                yield sample

    def close(self) -> None:
        self.source.close()
