"""simulate: record a simulated session (the device's sensor samples, and the ground truth).

    python main.py simulate --subject S1 --profile paper --out DIR [--duration S] [--seed N]
        [--subject-file F] [--sensor-file F] [--level rectangle] [--arm left|right]
    python main.py simulate --device exoskeleton --dataset COMB --subject S1 --out DIR
        [--duration S] [--seed N]

End-effector (default): writes a recording (``tracking.sources.recorder``: DIR/header.json,
DIR/imu.csv, DIR/robot.csv) and the truth beside it (``tracking.truth.end_effector``:
DIR/truth/samples.csv, DIR/truth/cycles.csv, DIR/truth/header.json).
Exoskeleton: records the simulated exoskeleton (DIR/exo.csv, DIR/camera_r0.{csv,bin},
DIR/camera_r1.{csv,bin}) and its optical truth (``tracking.truth.optical``:
DIR/optical_truth/). Either way a progress bar of the session time goes to stderr (none with
--quiet) and then it prints a one-line summary.
"""
from __future__ import annotations

import argparse
import time

from tracking.sources.registry import open_simulated
from tracking.sources.select import (add_device_argument, add_motion_arguments, add_sim_arguments,
                                     motion_source_options, open_simulated_exoskeleton)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_sim_arguments(p)
    add_device_argument(p, dataset=True)
    add_motion_arguments(p)
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="end the session after S seconds (default: the profile's whole length, or the exoskeleton "
                        "dataset's); the first S seconds are those of the whole session with the same seed")
    p.add_argument("--out", required=True, metavar="DIR", help="recording folder to create (must not hold one)")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")


def summary_line(source, counts: dict, wall_s: float) -> str:
    """One line: duration, samples per stream, cycles by label, median shoulder displacement."""
    from tracking.truth.cycles import cycle_label_counts

    tr = source.truth
    labels = ", ".join(f"{k} {v}" for k, v in cycle_label_counts(tr.cycles).items()) or "none"
    samples = ", ".join(f"{k} {v}" for k, v in counts.items())
    dur = float(tr.t[-1] - tr.t[0]) if len(tr.t) else 0.0
    disp = 100.0 * float(sorted(tr.shoulder_displacement)[len(tr.t) // 2]) if len(tr.t) else float("nan")
    return (f"simulated {dur:.1f} s ({source.info.name}, {source.info.arm_side} arm): samples {samples}; "
            f"cycles {len(tr.cycles)} ({labels}); median shoulder displacement {disp:.1f} cm; "
            f"{dur / max(wall_s, 1e-9):.0f}x real time")


def exo_summary_line(source, counts: dict, wall_s: float) -> str:
    """One line: duration, dataset, samples per stream, the true GH angles' ranges, speed."""
    import numpy as np

    tr = source.truth
    dur = len(tr.t_exo) / source.info.rates["exo"]
    lo, hi = np.degrees(tr.gh.min(axis=0)), np.degrees(tr.gh.max(axis=0))
    gh = ", ".join(f"{n} {a:.0f}..{b:.0f}" for n, a, b in zip(("alpha", "beta", "gamma"), lo, hi))
    samples = ", ".join(f"{k} {v}" for k, v in counts.items())
    task = f"dataset {source.dataset.name}" if source.dataset is not None else "exercise"
    return (f"simulated {dur:.1f} s exoskeleton session ({source.info.name}, {task}): "
            f"samples {samples}; true GH range {gh} deg; {dur / max(wall_s, 1e-9):.1f}x real time")


def run_exoskeleton(args: argparse.Namespace) -> int:
    from tracking.sources.progress import ProgressSource
    from tracking.sources.recorder import record
    from tracking.truth.optical import write_optical_truth

    t0 = time.perf_counter()
    if args.seed < 0:
        raise ValueError(f"--seed: expected a non-negative integer, got {args.seed}")
    if args.motion:
        source = open_simulated("exoskeleton-motion", seed=args.seed, **motion_source_options(args))
    else:
        source = open_simulated_exoskeleton(args)
    meta = source.truth_meta()
    names = source.info.exo_joints
    try:
        shown = ProgressSource(source, len(source.truth.t_exo) / source.info.rates["exo"], "simulate", args.quiet)
        result = record(shown, args.out, truth_writer=lambda out: write_optical_truth(source.truth, out, names, meta))
    finally:
        source.close()
    print(exo_summary_line(source, result["samples"], time.perf_counter() - t0))
    return 0


def run(args: argparse.Namespace) -> int:
    if getattr(args, "device", "end-effector") == "exoskeleton":
        return run_exoskeleton(args)
    from tracking.sources.progress import ProgressSource
    from tracking.sources.recorder import record
    from tracking.truth.end_effector import write_truth

    t0 = time.perf_counter()
    if args.seed < 0:
        raise ValueError(f"--seed: expected a non-negative integer, got {args.seed}")
    if args.motion:
        source = open_simulated("end-effector-motion", seed=args.seed, sensors=args.sensor_file,
                                **motion_source_options(args))
    else:
        source = open_simulated("end-effector", subject=args.subject_file or args.subject, profile=args.profile,
                                level=args.level, seed=args.seed, sensors=args.sensor_file, duration=args.duration,
                                arm_side=args.arm)
    try:
        t = source.truth.t
        shown = ProgressSource(source, float(t[-1] - t[0]) if len(t) else None, "simulate", args.quiet)
        result = record(shown, args.out, truth_writer=lambda out: write_truth(source.truth, out))
    finally:
        source.close()
    print(summary_line(source, result["samples"], time.perf_counter() - t0))
    return 0
