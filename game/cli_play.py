"""Play an exercise session: interactive, or --headless with the scripted virtual patient.

    python main.py play --headless --exercise rectangle --subject S1 --profile paper --out DIR
    python main.py play                      # interactive window (mouse = hand target, Space held = lean)
    python main.py play --source replay DIR  # follow a recording; --source lsl for live streams
    python main.py play --headless --device exoskeleton --exercise rectangle --profile paper --out DIR
                                             # the patient in the exoskeleton, optical tracker

Headless runs as fast as possible (SDL dummy video and audio drivers, PyBullet DIRECT),
saves screenshots into DIR/screens/ every --screenshot-every seconds of play and at each
compensatory verdict, writes DIR/session.json, DIR/tracking.csv and DIR/report/, prints
where, and exits 0; a progress bar goes to stderr (--quiet: none). Without --out every
session gets a new folder ``sessions/<date>_<time>-<exercise>`` in the patient's data
folder (the guest's without --patient); --out DIR holding a session is refused unless
--overwrite. --duration SECONDS sets the play's length (calibration comes before it;
default the patient's session length, else the level's or the scripted patient's).
--tolerance-cm, --fraction-outside and --time-outside-s set the therapist's thresholds
for this session (the patient's settings file keeps its own).
"""
from __future__ import annotations

import argparse
import os
import sys

from game.i18n import LANGUAGES


def default_args() -> list[str]:
    """The argv of ``python main.py`` without arguments: a whole headless paper session."""
    return ["play", "--headless", "--exercise", "rectangle", "--subject", "S1", "--profile", "paper"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--headless", action="store_true",
                   help="no window: play the whole session with the scripted virtual patient, as fast as possible")
    p.add_argument("--exercise", default="rectangle", help="level name (levels/*.toml) or a level file")
    p.add_argument("--subject", default="S1", help="virtual patient S1..S5 (default S1)")
    p.add_argument("--subject-file", metavar="FILE", default=None, help="virtual patient from a subject TOML file")
    p.add_argument("--profile", default="paper",
                   help="virtual patient's behaviour: proper, compensatory, transition, static-lean, paper, "
                        "demo (135 s: proper, transition, compensatory), rest (rest:S), reverse, stop-and-go, fidget")
    p.add_argument("--seed", type=int, default=0, help="random seed of the virtual patient (default 0)")
    p.add_argument("--arm", choices=("right", "left"), default=None, help="arm side (default: the subject's)")
    p.add_argument("--sensor-file", metavar="FILE", default=None, help="sensor model TOML for the virtual patient")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="session folder (default: a new folder under the patient's data folder); a live "
                        "(--source lsl) session records what it receives into DIR/sensors unless --record")
    p.add_argument("--overwrite", action="store_true", help="--out DIR may hold an earlier session: replace it")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="end the play after S seconds (default: the patient's session length, else the level's)")
    p.add_argument("--tolerance-cm", type=float, default=None, metavar="CM",
                   help="this session's shoulder tolerance radius, cm (settings: tolerance_m)")
    p.add_argument("--fraction-outside", type=float, default=None, metavar="F",
                   help="this session's allowed share of a cycle outside, 0..1 (0.2 = 20 %%)")
    p.add_argument("--time-outside-s", type=float, default=None, metavar="S",
                   help="this session's allowed time outside during a reach, s")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--data-dir", metavar="D", default=None,
                   help="patients' settings and history (default ~/.local/share/rehab-game)")
    p.add_argument("--patient", metavar="NAME", default=None, help="patient whose settings and history are used")
    p.add_argument("--no-3d", action="store_true", help="switch the 3-D view off")
    p.add_argument("--scripted", action="store_true",
                   help="interactive with --source sim: watch the scripted patient (--profile) instead of "
                        "moving it with the mouse")
    p.add_argument("--lang", choices=LANGUAGES, default=None,
                   help="language of the screens and the report (default: the patient's setting, else en)")
    p.add_argument("--large-text", action="store_true", help="large text and high contrast (also a patient setting)")
    p.add_argument("--fullscreen", action="store_true", help="interactive: fullscreen (the window is resizable)")
    p.add_argument("--hand-smoothing", type=float, default=None, metavar="S",
                   help="interactive: lag of the mouse-driven hand behind a steadily moving mouse (default 0.1 s; "
                        "its acceleration and jerk stay bounded, so corners are rounded)")
    p.add_argument("--screenshot-every", type=float, default=10.0, metavar="S",
                   help="headless: a screenshot every S seconds of play (default 10)")
    from tracking.sources.select import add_device_argument, add_source_arguments

    add_source_arguments(p)
    add_device_argument(p)


def config_from_args(args: argparse.Namespace):
    from game.app import PlayConfig

    if args.duration is not None and not args.duration > 0:
        raise ValueError(f"--duration: expected a positive number of seconds, got {args.duration}")
    if args.hand_smoothing is not None and not args.hand_smoothing > 0:
        raise ValueError(f"--hand-smoothing: expected a positive number of seconds, got {args.hand_smoothing}")
    if not args.screenshot_every > 0:
        raise ValueError(f"--screenshot-every: expected a positive number of seconds, got {args.screenshot_every}")
    extra = {k: getattr(args, k) for k in ("lsl_name", "lsl_source_id", "lsl_timeout", "lsl_max_outage", "faults", "record",
                                          "device")
             if hasattr(args, k)}
    return PlayConfig(exercise=args.exercise, subject=args.subject, subject_file=args.subject_file,
                      profile=args.profile, seed=args.seed, arm=args.arm, sensor_file=args.sensor_file,
                      source=list(args.source), duration=args.duration, out=args.out, data_dir=args.data_dir,
                      patient=args.patient, headless=args.headless, view3d=not args.no_3d, scripted=args.scripted,
                      screenshot_every_s=args.screenshot_every, extra=extra, overwrite=args.overwrite,
                      overrides=threshold_overrides(args), quiet=args.quiet, lang=args.lang,
                      large_text=args.large_text, fullscreen=args.fullscreen,
                      hand_smoothing_s=args.hand_smoothing)


def threshold_overrides(args: argparse.Namespace) -> dict:
    """Settings field -> SI value of the thresholds given on the command line; a value
    outside the settings' range is refused naming the option and the range in its units."""
    from game.settings import NUMERIC_RANGES

    out = {}
    for option, value, key, scale in (("--tolerance-cm", args.tolerance_cm, "tolerance_m", 0.01),
                                      ("--fraction-outside", args.fraction_outside, "fraction_outside", 1.0),
                                      ("--time-outside-s", args.time_outside_s, "time_outside_s", 1.0)):
        if value is None:
            continue
        lo, hi = NUMERIC_RANGES[key]
        if not lo <= value * scale <= hi:
            raise ValueError(f"{option}: {value:g} is outside the allowed range [{lo / scale:g}, {hi / scale:g}]")
        out[key] = value * scale
    return out


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    config = config_from_args(args)
    if config.headless:
        os.environ["SDL_VIDEODRIVER"] = "dummy"
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        from game.headless import run_headless
        from game.endings import fault_line, session_exit_status

        data, folder = run_headless(config)
        if session_exit_status(data):
            print(fault_line(data, folder), file=sys.stderr)
            return session_exit_status(data)
        c = data["counts"]
        line = (f"play: {data['level']['name']} {c['cycles']} cycles ({c['proper']} proper, "
                f"{c['compensatory']} compensatory" + (f", {c['unjudged']} not judged" if c.get("unjudged") else "")
                + f"), score {data['score']}, "
                f"{len(data['screens'])} screenshots, {len(data['audio_cues'])} audio cues -> {folder}")
        if "agreement" in c:
            a = c["agreement"]
            line += f"; verdict = truth in {a['correct']}/{a['judged_against_truth']}"
        print(line)
        return 0
    from game.interactive import run_interactive

    return run_interactive(config)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run(argparse.ArgumentParser().parse_args()))
