"""export: a session folder to C3D or to a BIDS motion dataset (docs/exchange-formats.md).

    python main.py export c3d SESSION_DIR --out FILE.c3d
    python main.py export bids SESSION_DIR --out BIDS_ROOT [--subject ID]
"""
from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("format", choices=("c3d", "bids"), help="c3d: one C3D file; bids: a BIDS motion dataset")
    p.add_argument("session", metavar="SESSION_DIR", help="a session folder (session.json, tracking.csv)")
    p.add_argument("--out", required=True, metavar="PATH", help="c3d: the file to write; bids: the dataset's root")
    p.add_argument("--subject", default=None, metavar="ID",
                   help="bids: the pseudonymous subject label (letters and digits); default p + 8 hex digits "
                        "of a hash of the patient's name")


def run(args: argparse.Namespace) -> int:
    from game.export.session_data import load_session_data

    data = load_session_data(args.session)
    sensors = f"sensors from {data.recording}" if data.recording else "no sensor recording (points only)"
    if args.format == "c3d":
        if args.subject is not None:
            raise ValueError("--subject: applies to export bids only")
        from game.export.c3d import write_c3d

        path = write_c3d(data, args.out)
        print(f"export c3d: {len(data.points.t)} frames at {data.points.rate:g} Hz, {len(data.session['cycles'])} "
              f"cycles, {sensors} -> {path}")
        return 0
    from game.export.bids import write_bids

    result = write_bids(data, args.out, args.subject)
    print(f"export bids: sub-{result['subject']} run {result['run']}, {len(result['files'])} files, {sensors} "
          f"-> {args.out}")
    return 0
