"""Command line of the rehabilitation training game.

    python main.py play --headless --exercise rectangle --subject S1 --profile paper --out DIR
    python main.py play --headless --device exoskeleton --exercise rectangle --out DIR
    python main.py simulate --subject S1 --profile paper --out DIR
    python main.py simulate --device exoskeleton --dataset COMB --out DIR
    python main.py evaluate inertial --out DIR [--json FILE]
    python main.py evaluate optical --out DIR [--json FILE]
    python main.py evaluate optical --source replay DIR [--json FILE]
    python main.py reprocess RECORDINGS_DIR --out DIR [--jobs N] [--scheduler ADDRESS]
    python main.py export c3d SESSION_DIR --out FILE.c3d
    python main.py export bids SESSION_DIR --out BIDS_ROOT [--subject ID]
    python main.py bench --json
    python main.py chaos --runs N --seed S [--out DIR] [--jobs J] [--json FILE] [--only K]

Each subcommand lives in its subsystem's module, which provides ``add_arguments(parser)``
and ``run(args) -> int``. Only the module of the command given is imported (each pulls in
its subsystem: scipy, the trackers, the simulation), so a command starts without the
others' imports and ``--help`` lists the commands without importing any; heavy imports
(pybullet, pygame) happen inside ``run``.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

# subcommand -> (module, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "play": ("game.cli_play", "play an exercise session (interactive, or --headless)"),
    "simulate": ("tracking.sources.cli_simulate", "record a simulated session: sensors and ground truth"),
    "record": ("tracking.sources.cli_record", "record any sensor source to a folder"),
    "publish": ("tracking.sources.cli_publish", "publish the virtual patient's sensors as live LSL streams"),
    "evaluate": ("tracking.evaluation.cli", "regenerate the papers' tables and figures"),
    "reprocess": ("tracking.evaluation.cohort", "run the tracker and the cycle judge over many recordings (Dask)"),
    "report": ("game.cli_report", "rebuild a session's report from its files"),
    "export": ("game.export.cli_export", "export a session to C3D or a BIDS motion dataset"),
    "bench": ("bench", "measure speed and memory; prints JSON figures"),
    "chaos": ("chaos.cli", "play N sessions under random fault schedules and check the invariants"),
}


def command_of(argv: list[str]) -> str | None:
    """The subcommand argv asks for (its first word, the top level having no option but
    --help), or None."""
    return argv[0] if argv and argv[0] in SUBCOMMANDS else None


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The command line; ``command``'s module is imported and its options added, the other
    subcommands are listed by name and help only (default: every module, as for a full
    listing of options)."""
    parser = argparse.ArgumentParser(
        prog="main.py",
        description="Training game with biofeedback for upper-limb rehabilitation robots.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        if command is not None and name != command:
            sub.add_parser(name, help=help_text, description=help_text)  # never parsed: command is another
            continue
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=help_text, description=(module.__doc__ or help_text).strip().splitlines()[0])
        module.add_arguments(p)
        p.set_defaults(_run=module.run, _parser=p)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    if argv is None:
        argv = sys.argv[1:]
    if not argv:
        # The embedded default job: a whole headless session of the scripted virtual patient.
        from game.cli_play import default_args
        argv = default_args()
        print("main.py: no command given, running: main.py " + " ".join(argv), file=sys.stderr)
    # an empty name when no command is given: the listing imports no subcommand module
    parser = build_parser(command_of(argv) or "")
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        # Name the subcommand's own usage, not the top-level one.
        getattr(args, "_parser", parser).error(f"unrecognized arguments: {' '.join(unknown)}")
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except (ValueError, FileNotFoundError) as exc:
        # Bad input: say what and where, without a traceback.
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
