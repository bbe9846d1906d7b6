"""Rebuild a session's report, or write a patient's progress report over sessions.

    python main.py report DIR
    python main.py report --patient NAME [--data-dir D]

DIR: reads DIR/session.json and DIR/tracking.csv and writes DIR/report/ (PNG figures,
the summary page as PNG and report.pdf, cycles.csv). --patient: writes the patient's
progress report (a summary page per kept session and the progress page) as
``progress_report.pdf`` and the progress figure as ``progress.png`` into the patient's
folder (``<data dir>/patients/<safe name>/report/``) and prints the PDF's path. A
progress bar over the sessions goes to stderr unless --quiet.
"""
from __future__ import annotations

import argparse
import sys


def add_arguments(p: argparse.ArgumentParser) -> None:
    from game.i18n import LANGUAGES

    p.add_argument("dir", metavar="DIR", nargs="?", default=None,
                   help="session folder (with session.json and tracking.csv)")
    p.add_argument("--patient", metavar="NAME", default=None, help="the patient's progress report over sessions")
    p.add_argument("--data-dir", metavar="D", default=None,
                   help="patients' settings and history (default ~/.local/share/rehab-game)")
    p.add_argument("--lang", choices=LANGUAGES, default=None,
                   help="language of the report (default: the language set for the session's or the patient's "
                        "patient)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from game.i18n import set_language

    if (args.dir is None) == (args.patient is None):
        raise ValueError("report: give either a session folder DIR or --patient NAME")
    if args.dir is not None:
        from game.report import build_report
        from game.session import read_session

        set_language(args.lang or read_session(args.dir)["settings"].get("language", "en"))

        paths = build_report(args.dir)
        print(f"report: {len(paths)} files -> {paths[0].parent}")
        return 0
    from tqdm import tqdm

    from game.progress import build_patient_report
    from game.settings import SettingsStore, default_data_dir

    store = SettingsStore(args.data_dir or default_data_dir())
    set_language(args.lang or store.load(args.patient).language)
    pdf, missing = build_patient_report(
        store, args.patient, each=lambda records: tqdm(records, desc="report", unit="session", disable=args.quiet,
                                                       leave=False))
    for m in missing:
        print(f"warning: left out {m}", file=sys.stderr)
    print(f"report: progress of {args.patient} -> {pdf}")
    return 0
