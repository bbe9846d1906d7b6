"""``python main.py evaluate inertial``: the inertial-robotic paper's evaluation on the virtual
patient (Passon et al. 2020, section 4.3).

    python main.py evaluate inertial --out DIR [--json FILE] [--subject-file F --sensor-file F]
                                     [--seed N] [--duration S] [--no-sensitivity] [--jobs N]
    python main.py evaluate inertial --source replay REC_DIR --out DIR [--faults FILE] ...
    python main.py evaluate inertial --source lsl --truth EMULATOR_DIR --out DIR ...
    python main.py evaluate inertial --motion FILES_OR_DIR... [--motion-map MAP] [--motion-static F]
                                     [--arm left|right] [--lean-cm CM --lean-trials odd|even|all] --out DIR

``--source sim`` (default) simulates the subjects; ``--source replay DIR`` evaluates one
recorded session (``simulate``, ``record`` or ``play --record``) against the truth stored
with it (``DIR/truth/``), to the same figures as the live run it recorded; ``--source lsl``
evaluates live streams (e.g. ``publish --out DIR``) against ``--truth DIR``. ``--faults
FILE`` injects sensor faults into any of them (``tracking.sources.faults``). ``--motion``
plays recorded human motion (docs/real-motion.md) instead of the scripted patient, one
session per arm the trials move; its cycles are the recording's repetitions.

Runs the subjects S1..S5 through the ``paper`` profile (>= 2 min proper, a transition,
>= 2 min compensatory) with the default sensor models, feeds every sample online to the
default (improved) tracker, the published variant and the conventional baseline, and
compares them with the simulation's truth:

- Table 1: shoulder position error (Euclidean, cm), medians over all subjects' samples,
  proper and compensatory cycles (the transition is excluded, as in the paper);
- Table 2: elbow-angle error (deg), the same way;
- Table 3: confusion of the compensation detection per subject (truth label, verdict of
  ``tracking.compensation.CycleJudge`` on the default tracker's online states);
- Figure 12: cycle-based medians over time of the estimated vs the true heading offset and
  of the shoulder errors (hybrid vs conventional), with violin plots; long-time stability
  (trend of the cycle medians);
- section 4.3.3: sensitivity to the sensor-to-elbow distance (+7.5 cm), the upper-arm length
  (+-2.5 cm) and the angular-rate cutoff (+-1 Hz), for the default tracker.

Hybrid errors count the states with status OK (heading converged); the conventional method
counts every state. Heading errors: the applied offset against the true offset between
the tracker's own 6-D frame and R. Outputs in DIR: ``*.md`` tables, ``*.csv``, ``fig12.png``,
``heading.png``, ``summary.json``; ``--json FILE`` writes the headline figures and ``per_subject`` (every subject's figures).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

from tracking.evaluation import metrics as M
from tracking.evaluation.inertial.report import write_outputs
from tracking.evaluation.inertial.runs import run_specs
from tracking.evaluation.inertial.sessions import SessionSpec
from tracking.evaluation.inertial.summary import summarise

SUBJECTS = ("S1", "S2", "S3", "S4", "S5")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the tables and figures")
    p.add_argument("--json", metavar="FILE", help="also write the headline figures and per_subject as JSON")
    p.add_argument("--subject-file", metavar="FILE", help="one custom subject (TOML) instead of S1..S5")
    p.add_argument("--sensor-file", metavar="FILE", help="sensor models (TOML) instead of the defaults")
    p.add_argument("--subjects", default=",".join(SUBJECTS), help="comma-separated shipped subjects (default S1..S5)")
    p.add_argument("--seed", type=int, default=0, help="session seed (default 0)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="cut each session (default: whole profile)")
    p.add_argument("--no-sensitivity", action="store_true", help="skip the section 4.3.3 variants")
    p.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes (default 2)")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    from tracking.sources.select import add_motion_arguments, add_source_arguments

    from tracking.evaluation.inertial.sessions import EVALUATE_MAX_OUTAGE_S

    add_source_arguments(p, default="sim", record_option=False, max_outage_s=EVALUATE_MAX_OUTAGE_S)
    add_motion_arguments(p)
    p.add_argument("--arm", choices=("right", "left"), default=None,
                   help="--motion: only the trials of this arm (default: one session per arm the trials move)")
    p.add_argument("--truth", metavar="DIR", default=None,
                   help="truth folder to compare with (DIR/truth/, as publish --out DIR writes it); default: the "
                        "recording's own (--source replay) or the simulation's (--source sim)")


def session_specs(args: argparse.Namespace) -> list[SessionSpec]:
    """The sessions the command line names: one recording or live session, one custom
    subject, or the shipped subjects."""
    for option, path in (("subject file", args.subject_file), ("sensor file", args.sensor_file),
                         ("fault file", args.faults)):
        if path and not Path(path).is_file():
            raise FileNotFoundError(f"{option} {path}: no such file")
    from tracking.sources.select import parse_source_spec

    kind, _ = parse_source_spec(args.source)
    base = SessionSpec(sensor_file=args.sensor_file, seed=args.seed, duration=args.duration,
                       sensitivity=not args.no_sensitivity, faults=args.faults, truth=args.truth)
    if kind != "sim":
        return [replace(base, source=tuple(args.source), lsl_name=args.lsl_name, lsl_source_id=args.lsl_source_id,
                        lsl_timeout=args.lsl_timeout, lsl_max_outage=args.lsl_max_outage)]
    if args.motion:
        from tracking.sources.registry import motion_groups

        groups = motion_groups(args.motion, args.motion_static, args.motion_map, args.arm)
        return [replace(base, motion=tuple(files), motion_static=args.motion_static, motion_map=args.motion_map,
                        arm=side, lean_m=args.lean_cm / 100.0, lean_trials=args.lean_trials)
                for side, files in groups.items()]
    if args.subject_file:
        return [replace(base, subject_file=args.subject_file)]
    return [replace(base, subject=s.strip()) for s in args.subjects.split(",") if s.strip()]


def run(args: argparse.Namespace) -> int:
    specs = session_specs(args)
    t0 = time.perf_counter()
    results = run_specs(specs, args.jobs, args.quiet)
    summary = summarise(results)
    out = Path(args.out)
    write_outputs(out, results, summary)
    # the headline figures, pooled, and every subject's beside them
    headline = M.to_json(summary.headline.as_dict()
                         | {"per_subject": {s: f.as_dict() for s, f in summary.details.per_subject.items()}})
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(headline + "\n")
    print(headline)
    print(f"evaluate inertial: {len(results)} subject{'' if len(results) == 1 else 's'} in "
          f"{time.perf_counter() - t0:.0f} s; tables in {out}/tables.md", file=sys.stderr)
    return 0
