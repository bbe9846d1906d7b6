"""``python main.py evaluate optical``: the optical-exoskeleton paper's evaluation
(``tracking.evaluation.optical.study``), or one recording against its optical truth
(``tracking.evaluation.optical.recording``).

    python main.py evaluate optical --out DIR [--json FILE] [--quick]
    python main.py evaluate optical --source replay DIR [--method default|paper|exoskeleton-angles]
        [--truth DIR] [--calibration FILE|sim] [--json FILE]

With ``--source replay DIR`` instead of ``--out``: one recording (``simulate --device
exoskeleton``, ``record``, ``publish --device exoskeleton``) through the online tracker of
``--method`` (``tracking.state.make_tracker``), compared with its optical truth
(``tracking.truth.optical``, DIR/optical_truth/ or ``--truth``); prints the figures as JSON.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tracking.evaluation import metrics as M


def add_arguments(p: argparse.ArgumentParser) -> None:
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--out", help="output folder of the full evaluation (the paper's tables and figures)")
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
    p.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> int:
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

            result = evaluate(Path(args.out), args.subject, args.seed, args.quick, log=log)
    text = M.to_json(result.as_dict())
    if args.json:
        Path(args.json).write_text(text)
    print(text)
    return 0
