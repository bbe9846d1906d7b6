"""chaos: play N headless sessions under random fault schedules and check the invariants.

    python main.py chaos --runs N --seed S [--out DIR] [--jobs J] [--json FILE] [--only K ...]
        [--lsl-every M] [--calm] [--keep failed|all] [--quiet]

Run k of seed S has its own plan (``chaos.schedule``): a simulated session, or every M-th
run (default 8, from run 0) a session over LSL loopback from the device emulator, in real
time. Each plays in processes of its own (``chaos.execute``, ``chaos.live``) and is judged by
``chaos.invariants``. One line per run (run, kind, faults drawn, cycles judged/unjudged,
wall time, ok or FAIL with the broken invariants), then a summary; progress on stderr;
``--json FILE`` writes every run's plan and result. Exit status 0 when every run kept
every invariant, 1 otherwise. ``--only K`` replays run K alone, as it ran among the others.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from chaos.report import RunResult
    from chaos.schedule import RunPlan


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--runs", type=int, default=20, metavar="N", help="number of runs (default 20)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="chaos seed: every run's plan follows from it")
    p.add_argument("--only", type=int, nargs="+", default=None, metavar="K",
                   help="play only these runs (0-based), exactly as they run among the others; --runs is ignored")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="folder for the runs' folders (default: a new temporary folder)")
    p.add_argument("--jobs", type=int, default=2, metavar="J",
                   help="sim runs played at the same time (default 2); up to J + 1 lsl runs play beside them")
    p.add_argument("--json", metavar="FILE", default=None, help="write every run's plan and result as JSON")
    p.add_argument("--lsl-every", type=int, default=8, metavar="M",
                   help="every M-th run (from run 0) is live over LSL loopback with the device emulator, in real "
                        "time (default 8; 0: none)")
    p.add_argument("--calm", action="store_true",
                   help="no faults and no device events: the baseline the schedules are judged against")
    p.add_argument("--keep", choices=("failed", "all"), default="failed",
                   help="run folders kept: of the failed runs only (default) or all")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _check_args(args: argparse.Namespace) -> None:
    if args.runs < 1:
        raise ValueError(f"--runs: expected at least 1, got {args.runs}")
    if args.seed < 0:
        raise ValueError(f"--seed: expected a non-negative integer, got {args.seed}")
    if args.jobs < 1:
        raise ValueError(f"--jobs: expected at least 1, got {args.jobs}")
    if args.lsl_every < 0:
        raise ValueError(f"--lsl-every: expected 0 (no lsl runs) or more, got {args.lsl_every}")
    if args.only is not None and any(k < 0 for k in args.only):
        raise ValueError(f"--only: expected run indices 0 or more, got {args.only}")


def play_one(plan: RunPlan, root: Path, keep: str) -> RunResult:
    """Play and judge one run in ``root/run-K``; its folder goes unless kept."""
    from chaos import invariants
    from chaos.execute import run_sim
    from chaos.live import run_lsl
    from chaos.output import RunOutput
    from chaos.report import RunResult

    folder = root / f"run-{plan.index:04d}"
    if folder.exists():
        shutil.rmtree(folder)
    try:
        out = run_lsl(plan, folder) if plan.kind == "lsl" else run_sim(plan, folder)
    except Exception as exc:  # the harness itself failed: report it as the run's crash, go on
        out = RunOutput(plan.index, plan.kind, plan.play_s, None,
                                f"chaos harness error: {type(exc).__name__}: {exc}", folder=str(folder),
                                session_error=f"the run did not play ({type(exc).__name__}: {exc})")
    result = RunResult(plan, out, invariants.check(out))
    if result.ok and keep == "failed":
        shutil.rmtree(folder, ignore_errors=True)
    return result


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from chaos.report import result_record, run_line, summary_lines
    from chaos.schedule import draw_plan

    _check_args(args)
    indices = list(dict.fromkeys(args.only)) if args.only is not None else list(range(args.runs))
    plans = [draw_plan(args.seed, k, args.lsl_every, calm=args.calm) for k in indices]
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix=f"chaos-{args.seed}-"))
    root.mkdir(parents=True, exist_ok=True)
    print(f"chaos: {len(plans)} runs of seed {args.seed} in {root}", flush=True)
    start = time.monotonic()
    results: list[RunResult] = []
    bar = tqdm(total=len(plans), desc="chaos", unit="run", disable=args.quiet, file=sys.stderr, dynamic_ncols=True)
    # lsl runs mostly wait on the real-time clock (the game and its emulators use a few
    # tenths of a core): they play in J + 1 lanes of their own beside the J sim runs
    with ThreadPoolExecutor(max_workers=args.jobs) as sims, ThreadPoolExecutor(max_workers=args.jobs + 1) as lives:
        futures = [(lives if p.kind == "lsl" else sims).submit(play_one, p, root, args.keep) for p in plans]
        for fut in as_completed(futures):
            r = fut.result()
            results.append(r)
            bar.write(run_line(r), file=sys.stdout)
            bar.set_postfix_str(f"{sum(not x.ok for x in results)} FAIL", refresh=False)
            bar.update(1)
    bar.close()
    results.sort(key=lambda r: r.plan.index)
    wall = time.monotonic() - start
    lines = summary_lines(results, args.seed, wall, args.jobs)
    print("\n".join(lines))
    if args.json:
        Path(args.json).write_text(json.dumps({"seed": args.seed, "lsl_every": args.lsl_every, "calm": args.calm,
                                               "out": str(root), "wall_s": wall, "summary": lines,
                                               "runs": [result_record(r) for r in results]}, indent=2) + "\n")
    return 0 if all(r.ok for r in results) else 1
