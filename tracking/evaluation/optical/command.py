"""``python main.py evaluate optical``: the optical-exoskeleton paper's evaluation
(``tracking.evaluation.optical.study``), or one recording against its optical truth
(``tracking.evaluation.optical.recording``).

    python main.py evaluate optical --out DIR [--json FILE] [--quick]
    python main.py evaluate optical --source replay DIR [--method default|paper|exoskeleton-angles]
        [--truth DIR] [--calibration FILE|sim] [--json FILE]
    python main.py evaluate optical --motion FILES_OR_DIR... [--arm left|right] [--json FILE]
        [--gh-calibration functional|design] [--calibration-trials K]

With ``--source replay DIR`` instead of ``--out``: one recording (``simulate --device
exoskeleton``, ``record``, ``publish --device exoskeleton``) through the online tracker of
``--method`` (``tracking.state.make_tracker``), compared with its optical truth
(``tracking.truth.optical``, DIR/optical_truth/ or ``--truth``); prints the figures as JSON.
With ``--motion``: recorded human motion in the simulated exoskeleton, every method, one
session per arm (``tracking.evaluation.optical.motion``, docs/real-motion.md).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tracking.evaluation import metrics as M


def add_arguments(p: argparse.ArgumentParser) -> None:
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--out", help="output folder of the full evaluation (the paper's tables and figures)")
    what.add_argument("--motion", nargs="+", metavar="FILE", default=None,
                      help="recorded human motion (marker files or folders) in the simulated exoskeleton, every "
                           "method, one session per arm (docs/real-motion.md)")
    what.add_argument("--source", nargs="+", metavar="KIND",
                      help="replay DIR: evaluate one recording (simulate --device exoskeleton, record, publish) "
                           "against its optical truth instead of the full evaluation")
    p.add_argument("--json", default=None, help="also write the summary figures to this JSON file")
    from tracking.state import TRACKERS

    p.add_argument("--method", choices=sorted(TRACKERS["exoskeleton"]), default="default",
                   help="--source: the tracker variant (make_tracker): default (improved pipeline), paper, "
                        "exoskeleton-angles (encoders only)")
    p.add_argument("--truth", metavar="DIR", default=None,
                   help="--source: the optical truth to compare with (DIR/optical_truth/, as publish --device "
                        "exoskeleton --out DIR writes it); default: the recording's own")
    p.add_argument("--calibration", metavar="FILE", default=None,
                   help="--source: the tracker's calibration (OpticalCalibration JSON), or 'sim': calibrate as the "
                        "full evaluation does (calibration object and CAL movement of the truth's simulated subject "
                        "and seed); default: the source's design values")
    p.add_argument("--quick", action="store_true", help="short datasets (300 samples) for a smoke run")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p.add_argument("--subject", default="S1", help="virtual subject (S1..S5 or a TOML file)")
    from tracking.sources.select import add_motion_arguments

    add_motion_arguments(p, files=False)
    p.add_argument("--arm", choices=("right", "left"), default=None,
                   help="--motion: only the trials of this arm (default: one session per arm the trials move); "
                        "the full evaluation: the subject's arm in the exoskeleton (default right)")
    p.add_argument("--gh-calibration", choices=("functional", "design"), default="functional",
                   help="--motion: the GH centre in m0: fitted functionally over the session's calibration part "
                        "(default), or the design value of the body model")
    p.add_argument("--calibration-trials", type=int, default=1, metavar="K",
                   help="--motion: the calibration part is the session's first K trials (default 1)")
    p.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> int:
    if args.motion:
        return run_motion(args)
    if args.source is not None:
        from tracking.evaluation.optical.recording import evaluate_recording
        from tracking.sources.select import parse_source_spec

        kind, path = parse_source_spec(args.source)
        if kind != "replay":
            raise ValueError(f"evaluate optical --source {kind}: only 'replay DIR' is supported (record a live "
                             f"session first: record --source lsl --out DIR, with the truth of publish --out)")
        result = evaluate_recording(path, args.method, args.truth, args.calibration)
    else:
        from tqdm import tqdm

        from tracking.evaluation.optical.study import evaluate

        # one step a log line: the calibration, each Table 2 movement, the rendered drift check
        with tqdm(desc="evaluate optical", unit="step", disable=args.quiet, leave=False) as bar:
            def log(message: str) -> None:
                bar.write(message, file=sys.stderr)
                bar.update()

            subject = args.subject
            if args.arm is not None:
                from tracking.body.subject import load_subject

                subject = load_subject(args.subject, args.arm)
            result = evaluate(Path(args.out), subject, args.seed, args.quick, log=log)
    text = M.to_json(result.as_dict())
    if args.json:
        Path(args.json).write_text(text)
    print(text)
    return 0


def run_motion(args: argparse.Namespace) -> int:
    """``--motion``: one session per arm the trials move, every method over its frames."""
    from tracking.evaluation.inertial.sessions import motion_name
    from tracking.evaluation.optical.motion import as_json, evaluate_session
    from tracking.sources.registry import motion_groups, open_simulated
    from tracking.sources.select import motion_source_options

    sessions = []
    for side, files in motion_groups(args.motion, args.motion_static, args.motion_map, args.arm).items():
        source = open_simulated("exoskeleton-motion", seed=args.seed, **motion_source_options(args, files, side))
        try:
            name = f"{motion_name(files)} {side}" + (" (mirrored to the right)" if side == "left" else "")
            print(f"evaluate optical --motion: {name}, {source.motion.duration:.0f} s", file=sys.stderr)
            sessions.append(evaluate_session(source, name, gh_calibration=args.gh_calibration,
                                             calibration_trials=args.calibration_trials))
        finally:
            source.close()
    text = M.to_json(as_json(sessions))
    if args.json:
        Path(args.json).write_text(text)
    print(text)
    return 0