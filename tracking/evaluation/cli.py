"""Regenerate the papers' tables and figures: ``python main.py evaluate STUDY ...``.

Studies: ``inertial`` (the inertial-robotic paper on the virtual patient), ``broad`` (the
heading-offset method on a real BROAD trial), ``optical`` (the optical-exoskeleton paper).
Each study is a module with ``add_arguments(parser)`` and ``run(args)``; modules are imported
only when their study runs, so a missing one gives a clear message instead of breaking the
other studies.
"""
from __future__ import annotations

import argparse
import importlib

STUDIES: dict[str, tuple[str, str]] = {
    "inertial": ("tracking.evaluation.inertial.command", "inertial-robotic tracking on the virtual patient (Tables 1-3, Fig. 12)"),
    "broad": ("tracking.evaluation.broad", "heading offset on a real BROAD trial (IMU + optical reference)"),
    "optical": ("tracking.evaluation.optical.command", "optical-exoskeleton tracking (the optical paper's tables)"),
}


def _load(module_name: str):
    """The study's module, or the reason it cannot be imported (a string)."""
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as e:
        if e.name and module_name.startswith(e.name):
            return "is not available in this installation"
        return f"cannot be imported ({e})"
    except Exception as e:  # a broken study must not break the other commands
        return f"cannot be imported ({type(e).__name__}: {e})"


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="study", metavar="STUDY")
    for name, (module_name, help_text) in STUDIES.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        module = _load(module_name)
        if isinstance(module, str):
            sp.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
            sp.set_defaults(_study=None, _study_module=module_name, _study_error=module)
        else:
            module.add_arguments(sp)
            sp.set_defaults(_study=module.run, _study_module=module_name)


def run(args: argparse.Namespace) -> int:
    if not getattr(args, "study", None):
        raise ValueError(f"evaluate: name a study, one of {sorted(STUDIES)}")
    if args._study is None:
        raise ValueError(f"evaluate {args.study}: the study's module {args._study_module} {args._study_error}")
    return int(args._study(args) or 0)
