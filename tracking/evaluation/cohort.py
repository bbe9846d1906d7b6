"""Cohort reprocessing: the tracker and the cycle judge over many recordings, on Dask.

    python main.py reprocess DIR_OR_FILES... --out DIR [--method M] [--exercise LEVEL]
                             [--jobs N | --serial] [--scheduler ADDRESS] [--quiet] [--json]

Each argument is a recording (a folder with a recording header, ``docs/recording-format.md``,
or an ``.xdf`` file) or a folder searched (recursively, in name order) for them. Every
recording is reprocessed on its own (``tracking.evaluation.reprocess.reprocess_recording``):
on a local Dask cluster of ``--jobs`` worker processes (default: the machine's cores, one
thread each), or on an existing Dask cluster (``--scheduler tcp://host:8786``; the workers
need this package installed and the recordings at the same paths), or in this process one
by one (``--serial``). A recording that fails is tried once more (Dask ``retries=1``); if
it fails again its error is reported on one line and the others go on.

Written to ``--out DIR`` (docs/reprocess.md): ``recordings/<NNN>_<name>.json``, one summary
per recording (or its error); ``cycles.csv``, the cohort table of the per-cycle metrics
(``COHORT_COLUMNS``, rows in the order of the recordings, floats by ``repr``); and
``cohort.json``, the run's summary. The files do not depend on how the work was spread:
running on N workers writes exactly what running one by one writes. Exit status 0 when
every recording was reprocessed, 1 when one failed, 2 on bad arguments.
"""
from __future__ import annotations

import argparse
import csv
import json
import logging
import os
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Sequence

from tracking.evaluation.reprocess import COHORT_COLUMNS, RecordingResult, reprocess_recording

RECORDING_HEADER = "header.json"  # tracking.sources.recorder.HEADER_FILE: what marks a recording folder


@dataclass(frozen=True)
class Outcome:
    """One recording's outcome: its result, or the error (one line) after the retry."""

    recording: str
    result: RecordingResult | None
    error: str | None


def find_recordings(paths: Sequence[str]) -> list[str]:
    """The recordings named by ``paths`` (module docstring), in the order given, each
    folder's in name order; a path that is none raises ValueError naming it."""
    out: list[str] = []
    for p in map(Path, paths):
        if p.is_file() and p.suffix.lower() == ".xdf":
            out.append(str(p))
        elif p.is_dir() and (p / RECORDING_HEADER).is_file():
            out.append(str(p))
        elif p.is_dir():
            found = sorted(str(q.parent) for q in p.rglob(RECORDING_HEADER)
                           if q.parent.name not in ("truth", "optical_truth") and _is_recording(q.parent))
            found += sorted(str(q) for q in p.rglob("*") if q.suffix.lower() == ".xdf" and q.is_file())
            if not found:
                raise ValueError(f"{p}: holds no recording (folders with {RECORDING_HEADER}, .xdf files)")
            out.extend(sorted(found))
        else:
            raise ValueError(f"{p}: not a recording folder, an .xdf file or a folder of them")
    return out


def _is_recording(folder: Path) -> bool:
    try:
        return json.loads((folder / RECORDING_HEADER).read_text(encoding="utf-8")).get("format") == "rehab-recording"
    except (OSError, ValueError, AttributeError):
        return True  # a broken header is still a recording (its error is reported)


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split()) or type(e).__name__
    return text if isinstance(e, (ValueError, OSError)) else f"{type(e).__name__}: {text}"


def run_serial(recordings: Sequence[str], method: str, level: str | None) -> Iterator[tuple[int, Outcome]]:
    """(index, outcome) of each recording in order, reprocessed in this process, a failed
    one tried once more."""
    for i, rec in enumerate(recordings):
        error = None
        for _ in range(2):
            try:
                yield i, Outcome(rec, reprocess_recording(rec, method, level), None)
                break
            except Exception as e:  # noqa: BLE001 -- any failure of one recording is reported, the others go on
                error = _one_line(e)
        else:
            yield i, Outcome(rec, None, error)


# The monitoring a Dask cluster does for its interactive dashboard, off or slowed down in the
# local cluster of reprocess: the workers' statistical profiler (a stack sample every 10 ms
# of the task's thread), the event-loop health tick (20 ms), the system monitor (0.5 s), the
# memory monitor (0.1 s) and work stealing (tasks are queued on the scheduler and handed out
# as workers free up, so there is nothing to steal). Measured idle on two workers, they took
# ~15 % of a core, which a worker on every core has to give up (docs/reprocess.md).
LOCAL_CLUSTER_CONFIG: dict[str, object] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.scheduler.work-stealing": False,
}


def local_cluster(jobs: int):
    """A started local Dask cluster (``distributed.LocalCluster``; close it, or use it as a
    context manager) of ``jobs`` single-threaded worker processes, no dashboard, its
    monitoring reduced (``LOCAL_CLUSTER_CONFIG``, taken by the scheduler and the worker
    processes as they start)."""
    import dask
    from distributed import LocalCluster

    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        # quiet: the workers' shutdown notices and heartbeat failures while the cluster closes are
        # no news to the user; a recording's own error is reported by this command
        return LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None,
                            silence_logs=logging.CRITICAL)


def run_dask(recordings: Sequence[str], method: str, level: str | None, jobs: int,
             scheduler: str | None) -> Iterator[tuple[int, Outcome]]:
    """(index, outcome) of each recording as it completes, on a local cluster of ``jobs``
    single-threaded worker processes or on the Dask scheduler at ``scheduler``; each task
    is retried once by Dask."""
    from distributed import Client, as_completed

    cluster = None
    if scheduler is None:
        cluster = local_cluster(jobs)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        futures = {client.submit(reprocess_recording, rec, method, level, key=f"reprocess-{i}-{Path(rec).name}",
                                 retries=1, pure=False): i for i, rec in enumerate(recordings)}
        for future in as_completed(futures):
            i = futures[future]
            try:
                yield i, Outcome(recordings[i], future.result(), None)
            except Exception as e:  # noqa: BLE001 -- the task's own error, after its retry
                yield i, Outcome(recordings[i], None, _one_line(e))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def summary_name(index: int, recording: str) -> str:
    """The summary file of the index-th recording: ``NNN_<name>.json`` (the folder or file
    name, reduced to letters, digits, ``-``, ``_`` and ``.``)."""
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(recording).name) or "recording"
    return f"{index:03d}_{name}.json"


def write_cohort(out: Path, outcomes: Sequence[Outcome], method: str) -> dict:
    """Write the summaries, the cohort table and cohort.json (module docstring); returns
    the cohort summary."""
    folder = out / "recordings"
    folder.mkdir(parents=True, exist_ok=True)
    for i, o in enumerate(outcomes):
        data = o.result.summary() if o.result is not None else {"recording": o.recording, "error": o.error}
        (folder / summary_name(i, o.recording)).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    with open(out / "cycles.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(COHORT_COLUMNS)
        for o in outcomes:
            if o.result is not None:
                w.writerows([[repr(c) if isinstance(c, float) else c for c in row] for row in o.result.cycle_rows()])
    done = [o.result for o in outcomes if o.result is not None]
    verdicts: dict[str, int] = {}
    for r in done:
        for v in r.verdicts:
            verdicts[v.verdict] = verdicts.get(v.verdict, 0) + 1
    cohort = {"method": method, "recordings": len(outcomes), "reprocessed": len(done),
              "failed": [{"recording": o.recording, "error": o.error} for o in outcomes if o.result is None],
              "cycles": sum(len(r.verdicts) for r in done), "verdict_counts": dict(sorted(verdicts.items())),
              "recorded_s": sum(r.duration_s for r in done)}
    (out / "cohort.json").write_text(json.dumps(cohort, indent=2) + "\n", encoding="utf-8")
    return cohort


def reprocess_cohort(recordings: Sequence[str], out: str | os.PathLike, method: str = "default",
                     level: str | None = None, jobs: int | None = None, scheduler: str | None = None,
                     serial: bool = False, progress: Callable[[int, Outcome], None] | None = None) -> dict:
    """Reprocess ``recordings`` (paths) and write the cohort to ``out``; returns the
    cohort summary (``write_cohort``) with ``wall_s``. progress(index, outcome) is called
    as each recording completes."""
    jobs = jobs or os.cpu_count() or 1
    t0 = time.perf_counter()
    runs = run_serial(recordings, method, level) if serial else run_dask(recordings, method, level, jobs, scheduler)
    outcomes: list[Outcome | None] = [None] * len(recordings)
    for i, outcome in runs:
        outcomes[i] = outcome
        if progress is not None:
            progress(i, outcome)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cohort = write_cohort(out, outcomes, method)
    cohort["wall_s"] = time.perf_counter() - t0
    return cohort


# -- the command ------------------------------------------------------------------------------

def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("paths", nargs="+", metavar="DIR_OR_FILES", help="recordings, or folders holding recordings")
    p.add_argument("--out", required=True, metavar="DIR", help="where the summaries and the cohort table go")
    p.add_argument("--method", default="default", help="tracker method (as play/evaluate --method; default: default)")
    p.add_argument("--exercise", default=None, metavar="LEVEL",
                   help="the exercise that segments the cycles of recordings without truth (default: rectangle; "
                        "a simulated recording's truth names its own)")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--jobs", type=int, default=None, metavar="N",
                     help="worker processes of the local Dask cluster (default: the number of cores)")
    how.add_argument("--serial", action="store_true", help="no Dask: one recording after the other in this process")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler (tcp://host:8786) instead of a local cluster")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the cohort summary as JSON")


def run(args: argparse.Namespace) -> int:
    if args.jobs is not None and args.jobs < 1:
        print(f"reprocess: --jobs: expected a positive number of workers, got {args.jobs}", file=sys.stderr)
        return 2
    if args.serial and args.scheduler:
        print("reprocess: --serial runs in this process: it takes no --scheduler", file=sys.stderr)
        return 2
    try:
        recordings = find_recordings(args.paths)
    except ValueError as e:
        print(f"reprocess: {e}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        print(f"reprocess: --out {out}: exists and is not a folder", file=sys.stderr)
        return 2
    from tqdm import tqdm

    bar = tqdm(total=len(recordings), desc="reprocess", unit="rec", file=sys.stderr, disable=args.quiet)

    def progress(i: int, o: Outcome) -> None:
        if o.error is not None:
            bar.write(f"reprocess: {o.recording}: error: {o.error}", file=sys.stderr)
        bar.update(1)

    try:
        cohort = reprocess_cohort(recordings, out, args.method, args.exercise, args.jobs, args.scheduler,
                                  args.serial, progress)
    finally:
        bar.close()
    if args.json:
        print(json.dumps(cohort, indent=2))
    else:
        counts = ", ".join(f"{n} {k}" for k, n in cohort["verdict_counts"].items()) or "no cycles"
        print(f"reprocess: {cohort['reprocessed']}/{cohort['recordings']} recordings, {cohort['cycles']} cycles "
              f"({counts}), {cohort['recorded_s']:.0f} s recorded in {cohort['wall_s']:.1f} s; "
              f"table {out / 'cycles.csv'}")
    return 0 if not cohort["failed"] else 1
