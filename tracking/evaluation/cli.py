"""Regenerate the papers' tables and figures: ``python main.py evaluate STUDY ...``.

Studies: ``inertial`` (the inertial-robotic paper on the virtual patient), ``broad`` (the
heading-offset method on a real BROAD trial), ``optical`` (the optical-exoskeleton paper).
Each study is a module with ``add_arguments(parser)`` and ``run(args)``; modules are imported
only when their study runs, so a missing one gives a clear message instead of breaking the
other studies. A study's ``run`` prints its figures as one JSON object on stdout (and writes
them to its ``--json FILE``); this command shows a short human-readable summary of them
instead (``summary_lines``); the JSON goes to the study's ``--json FILE`` only. Whatever else
the study prints (its closing line, the logs on stderr) passes through.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import json
import math

STUDIES: dict[str, tuple[str, str]] = {
    "inertial": ("tracking.evaluation.inertial.command", "inertial-robotic tracking on the virtual patient (Tables 1-3, Fig. 12)"),
    "broad": ("tracking.evaluation.broad", "heading offset on a real BROAD trial (IMU + optical reference)"),
    "acceptance": ("tracking.evaluation.acceptance", "the self-calibrating inertial tracker's acceptance matrix (issue 12)"),
    "slack": ("tracking.evaluation.inertial.slack", "rope-slack bursts against the verdicts (issue 11, case 6)"),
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
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        rc = int(args._study(args) or 0)
    figures, rest = split_figures(printed.getvalue())
    if figures is not None:
        print("\n".join([f"evaluate {args.study}:"] + summary_lines(figures)))
        print(f"  (all figures as JSON in {args.json})" if getattr(args, "json", None)
              else "  (all figures as JSON with --json FILE)")
    if rest.strip():
        print(rest.strip())
    return rc


def split_figures(text: str) -> tuple[dict | None, str]:
    """(the JSON object at the start of a study's output, the text after it), or (None,
    the whole text) when the output does not start with one."""
    start = text.lstrip()
    try:
        figures, end = json.JSONDecoder().raw_decode(start)
    except json.JSONDecodeError:
        return None, text
    return (figures, start[end:]) if isinstance(figures, dict) else (None, text)


SUMMARY_LINES = 24  # at most this many figures in the summary; the rest are in --json FILE


def summary_lines(figures: dict, limit: int = SUMMARY_LINES) -> list[str]:
    """One indented line "name / sub-name: value" per number, text or flag of the
    figures (nested objects flattened, numbers to 3 significant digits, lists by their
    length; figures without a value (null) left out), at most ``limit`` lines and a last
    one saying how many more there are and how many had no value."""
    flat: list[tuple[str, str]] = []
    empty = 0

    def walk(prefix: str, v) -> None:
        nonlocal empty
        if v is None:
            empty += 1
        elif isinstance(v, dict):
            for k, x in v.items():
                walk(f"{prefix} / {k}" if prefix else str(k), x)
        elif isinstance(v, (bool, str)):
            flat.append((prefix, str(v)))
        elif isinstance(v, (int, float)):
            flat.append((prefix, _number(v)))
        elif isinstance(v, list):
            flat.append((prefix, f"{len(v)} values"))

    walk("", figures)
    width = max((len(k) for k, _ in flat[:limit]), default=0)
    lines = [f"  {k:<{width}}  {v}" for k, v in flat[:limit]]
    more = [f"{len(flat) - limit} more figures"] if len(flat) > limit else []
    more += [f"{empty} without a value"] if empty else []
    if more:
        lines.append(f"  ... {', '.join(more)}")
    return lines


def _number(v: float) -> str:
    if isinstance(v, int) or not math.isfinite(v):
        return str(v)
    return f"{v:.3g}"
