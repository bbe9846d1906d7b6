"""Speed and memory figures of every subsystem, printed as one JSON object.

Each subsystem contributes a function ``bench_figures(quick: bool) -> dict`` in the
modules listed in BENCH_MODULES, in this order (the foundation's
``simulate_x_realtime`` first). Ratios to real time are simulated (sensor) seconds per
wall-clock second. Tests never assert on these figures; they are read by people.
"""
from __future__ import annotations

import argparse
import importlib
import json
import resource
import sys

BENCH_MODULES = [
    "tracking.sim.bench",
    "tracking.inertial.bench",
    "tracking.optical.bench",
    "game.bench",
    "tracking.sources.bench",
]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print the figures as one JSON object (the default output)")
    p.add_argument("--quick", action="store_true", help="shorter runs (less precise figures)")
    p.add_argument("--only", metavar="MODULE", action="append", default=None,
                   help="run only these modules of BENCH_MODULES (by last name, e.g. sim, inertial)")


def run(args: argparse.Namespace) -> int:
    figures: dict = {}
    for name in BENCH_MODULES:
        if args.only and name.split(".")[-2] not in args.only:
            continue
        module = importlib.import_module(name)
        figures.update(module.bench_figures(quick=args.quick))
        print(f"bench: {name} done", file=sys.stderr)
    figures["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)
    print(json.dumps(figures, indent=2))
    return 0
