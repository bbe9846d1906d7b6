"""Rebuild a session's report (PNG figures and one-page summary) from its files.

    python main.py report DIR

reads DIR/session.json and DIR/tracking.csv and writes DIR/report/*.png.
"""
from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", metavar="DIR", help="session folder (with session.json and tracking.csv)")


def run(args: argparse.Namespace) -> int:
    from game.report import build_report

    paths = build_report(args.dir)
    print(f"report: {len(paths)} figures -> {paths[0].parent}")
    return 0
