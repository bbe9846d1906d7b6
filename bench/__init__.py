"""Speed and memory figures of every subsystem, printed as one JSON object.

Each subsystem contributes a function ``bench_figures(quick: bool) -> dict`` in a module
of this package, listed in BENCH_MODULES in the order they run (the foundation's
``simulate_x_realtime`` first). The bench sits above every layer (beside ``main.py``): it
times the simulation, the estimators, the sources and the game together. Ratios to real time are simulated (sensor) seconds per
wall-clock second. Tests never assert on these figures; they are read by people.
"""
from __future__ import annotations

import argparse
import importlib
import contextlib
import json
import os
import resource
import sys

# subsystem (the name ``--only`` takes) -> module
BENCH_MODULES = {
    "sim": "bench.sim",
    "inertial": "bench.inertial",
    "optical": "bench.optical",
    "exo-session": "bench.exo_session",
    "game": "bench.game",
    "sources": "bench.sources",
    "batch": "bench.batch",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print the figures as one JSON object (the default output)")
    p.add_argument("--quick", action="store_true", help="shorter runs (less precise figures)")
    p.add_argument("--only", metavar="MODULE", action="append", default=None,
                   help=f"run only these subsystems ({', '.join(BENCH_MODULES)})")


@contextlib.contextmanager
def _stdout_to_stderr():
    """Send everything written to stdout, by Python or by C extensions (pybullet's and
    pygame's banners), to stderr, so that stdout carries nothing but the JSON."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    figures: dict = {}
    with _stdout_to_stderr():
        for subsystem, name in BENCH_MODULES.items():
            if args.only and subsystem not in args.only:
                continue
            module = importlib.import_module(name)
            figures.update(module.bench_figures(quick=args.quick))
            print(f"bench: {name} done", file=sys.stderr)
    figures["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)
    print(json.dumps(figures, indent=2))
    return 0
