"""Choosing a sensor source from the command line: ``--source sim | replay PATH | lsl``.

Used by ``play``, ``record`` and ``evaluate``: ``add_source_arguments(parser)`` adds the
options, ``open_source(args.source, args)`` returns the SensorSource. Simulation
options are read from ``args`` where the command defines them (subject, subject_file,
profile, level or exercise, seed, sensor_file, duration, arm, device), with the
simulator's defaults otherwise. ``device`` (``add_device_argument``: ``--device
end-effector | exoskeleton``) chooses the simulated robot: the cable robot with the
upper-arm IMU or the exoskeleton with two RGB-D cameras, the same scripted patient
playing the level; both are opened by name (``tracking.sources.registry``).
A replay or LSL source reports its own device (asking it for the other one is an error).
``--faults FILE`` wraps any source in a ``FaultySource``, ``--record DIR`` (outermost) in a
``TeeSource`` recording what the consumer gets. ``replay FILE.xdf`` reads an XDF file
(``tracking.sources.xdf_replay.XdfSource``; ``--lsl-name``/``--lsl-source-id`` pick a
session), ``--record FILE.xdf`` records one.
"""
from __future__ import annotations

import argparse
from typing import Sequence

from tracking.hal import ROBOT_KINDS
from tracking.sources.registry import open_simulated
from tracking.stream_guard import MAX_OUTAGE_S

SOURCE_KINDS = ("sim", "replay", "lsl")
DEFAULT_DEVICE = "end-effector"


def add_source_arguments(p: argparse.ArgumentParser, default: str = "sim", record_option: bool = True,
                         max_outage_s: float = MAX_OUTAGE_S) -> None:
    """The source options; max_outage_s: the default of ``--lsl-max-outage`` (a command
    that nobody waits through an outage for, ``evaluate``, gives a shorter one)."""
    p.add_argument("--source", nargs="+", default=[default], metavar="KIND",
                   help="sensor source: sim (the virtual patient), replay PATH (a recording folder or an XDF file), "
                        f"lsl (live LSL streams); default {default}")
    p.add_argument("--lsl-name", metavar="PREFIX", default=None,
                   help="lsl: use only streams whose name starts with PREFIX")
    p.add_argument("--lsl-source-id", metavar="PREFIX", default=None,
                   help="lsl: use only streams whose source id starts with PREFIX (the emulator's session id)")
    p.add_argument("--lsl-timeout", type=float, default=10.0, metavar="S",
                   help="lsl: seconds to wait for the streams (default 10)")
    p.add_argument("--lsl-max-outage", type=float, default=max_outage_s, metavar="S",
                   help=f"lsl: seconds a lost device may take to come back (the game waits, reconnecting) before "
                        f"the session ends for a fault (default {max_outage_s:g})")
    p.add_argument("--faults", metavar="FILE", default=None,
                   help="inject the sensor faults listed in FILE (TOML, see tracking/sources/faults.py)")
    if record_option:
        p.add_argument("--record", metavar="DIR", default=None,
                       help="also record the sensor samples to the recording folder DIR while they are used "
                            "(docs/recording-format.md; survives a crash up to its last second), or to DIR.xdf "
                            "(docs/exchange-formats.md)")


def add_sim_arguments(p: argparse.ArgumentParser) -> None:
    """The virtual patient's options (subject, profile, level, arm, seed, sensors): one
    definition for every command that can run the simulated source (simulate, record,
    publish, play), without ``--duration`` and ``--out`` (each command words those itself)."""
    p.add_argument("--subject", default="S1", help="shipped subject S1..S5 (default S1)")
    p.add_argument("--subject-file", metavar="FILE", help="subject TOML file (overrides --subject)")
    p.add_argument("--profile", default="paper",
                   help="behaviour: proper, compensatory, transition, static-lean, paper (default), demo, "
                        "rest (rest:S for S seconds), reverse, stop-and-go, fidget")
    p.add_argument("--level", default="rectangle", help="level name or TOML file (default rectangle)")
    p.add_argument("--arm", choices=("right", "left"), default=None, help="arm side (default: the subject's)")
    p.add_argument("--seed", type=int, default=0, help="random seed of patient and sensors (default 0)")
    p.add_argument("--sensor-file", metavar="FILE",
                   help="sensor TOML file (see assets/sensors/default.toml; every field optional)")


def add_motion_arguments(p: argparse.ArgumentParser, files: bool = True) -> None:
    """Recorded human motion instead of the scripted patient (docs/real-motion.md): one
    definition for simulate and evaluate (``files``: also ``--motion`` itself, for a
    command that words it in its own option group). ``--arm`` (from
    ``add_sim_arguments``) picks the moving arm when the files hold both."""
    if files:
        p.add_argument("--motion", nargs="+", metavar="FILE", default=None,
                       help="marker files (Vicon Nexus CSV, OpenSim TRC, C3D) or folders of them, played in sequence")
    p.add_argument("--motion-map", metavar="MAP", default=None,
                   help="marker map (TOML, see assets/motion_maps/ue_adl.toml); default: the shipped map that fits")
    p.add_argument("--motion-static", metavar="FILE", default=None,
                   help="static trial with the landmarks (default: the one *_static.* beside the trials)")
    p.add_argument("--lean-cm", type=float, default=0.0, metavar="CM",
                   help="add a forward trunk lean of CM at the shoulder to the --lean-trials (labelled compensatory)")
    p.add_argument("--lean-trials", choices=("odd", "even", "all"), default="odd",
                   help="which trials get --lean-cm (default odd: the 1st, 3rd, ...)")


def motion_source_options(args: argparse.Namespace, files: list[str] | None = None, arm_side: str | None = None,
                          mirror: bool = False) -> dict:
    """The keyword arguments of the "end-effector-motion" / "exoskeleton-motion" sources
    for ``args`` (``add_motion_arguments``); ``files`` and ``arm_side`` override theirs."""
    from tracking.sources.registry import motion_options

    return {"files": list(files if files is not None else args.motion), "static": args.motion_static,
            "marker_map": args.motion_map, "arm_side": arm_side or getattr(args, "arm", None),
            "options": motion_options(lean_m=args.lean_cm / 100.0, lean_trials=args.lean_trials, mirror=mirror)}


def add_device_argument(p: argparse.ArgumentParser, dataset: bool = False) -> None:
    """``--device``: the simulated robot, one definition for play, simulate and publish;
    with ``dataset`` also ``--dataset`` (a Table 2 movement instead of the level)."""
    p.add_argument("--device", choices=ROBOT_KINDS, default=DEFAULT_DEVICE,
                   help="simulated robot: end-effector: cable robot + upper-arm IMU (default); exoskeleton: encoders "
                        "+ two RGB-D cameras (renders 2 x 66.6 frames/s: about 2x real time); a replay or lsl "
                        "source reports its own device")
    if dataset:
        p.add_argument("--dataset", default=None,
                       help="exoskeleton: perform a movement dataset of the optical paper's Table 2 (SAbAd, SFE, SIR, "
                            "COMB, or CAL) instead of playing the level")


def parse_source_spec(spec: str | Sequence[str]) -> tuple[str, str | None]:
    """("sim"|"replay"|"lsl", path or None) from "replay PATH", ["replay", PATH], "sim"..."""
    parts = spec.split(maxsplit=1) if isinstance(spec, str) else list(spec)
    if not parts or parts[0] not in SOURCE_KINDS:
        raise ValueError(f"--source: expected one of {', '.join(SOURCE_KINDS)} (replay with a PATH), got {spec!r}")
    kind = parts[0]
    if kind == "replay":
        if len(parts) != 2:
            raise ValueError(f"--source replay: expected exactly one recording folder, got {parts[1:]}")
        return kind, parts[1]
    if len(parts) != 1:
        raise ValueError(f"--source {kind}: takes no path, got {parts[1:]}")
    return kind, None


def open_source(spec: str | Sequence[str], args: argparse.Namespace | None = None):
    """The SensorSource the spec names, configured from ``args``."""
    args = args or argparse.Namespace()
    kind, path = parse_source_spec(spec)
    device = getattr(args, "device", None) or DEFAULT_DEVICE
    if device not in ROBOT_KINDS:
        raise ValueError(f"--device: expected one of {', '.join(ROBOT_KINDS)}, got {device!r}")
    if kind == "sim" and device == "exoskeleton":
        source = open_simulated_exoskeleton(args)
    elif kind == "sim":
        level = getattr(args, "level", None) or getattr(args, "exercise", None) or "rectangle"
        subject = getattr(args, "subject_file", None) or getattr(args, "subject", "S1")
        source = open_simulated("end-effector", subject=subject, profile=getattr(args, "profile", "paper"),
                                level=level, seed=getattr(args, "seed", 0) or 0,
                                sensors=getattr(args, "sensor_file", None), duration=getattr(args, "duration", None),
                                arm_side=getattr(args, "arm", None))
    elif kind == "replay":
        if str(path).lower().endswith(".xdf"):
            from tracking.sources.xdf_replay import XdfSource

            source = XdfSource(path, name=getattr(args, "lsl_name", None), source_id=getattr(args, "lsl_source_id", None))
        else:
            from tracking.sources.replay import ReplaySource

            source = ReplaySource(path)
    else:
        from tracking.sources.lsl import LslSource

        source = LslSource(name=getattr(args, "lsl_name", None), source_id=getattr(args, "lsl_source_id", None),
                           timeout=getattr(args, "lsl_timeout", 10.0) or 10.0,
                           max_outage=getattr(args, "lsl_max_outage", MAX_OUTAGE_S))
    if kind != "sim" and device != DEFAULT_DEVICE and source.info.robot_kind != device:
        name = source.info.name
        source.close()
        raise ValueError(f"--device {device}: the {kind} source {name!r} reports the robot kind "
                         f"{source.info.robot_kind!r} (--device applies to --source sim)")
    faults_file = getattr(args, "faults", None)
    if faults_file:
        from tracking.sources.faults import FaultySource, load_faults

        faults, seed = load_faults(faults_file)
        source = FaultySource(source, faults, seed)
    record_dir = getattr(args, "record", None)
    if record_dir:
        from tracking.sources.recorder import tee_source

        source = tee_source(source, record_dir)
    return source


def open_simulated_exoskeleton(args: argparse.Namespace):
    """The simulated exoskeleton of ``args``: with ``dataset`` (``--dataset``, simulate and
    publish) the virtual patient performs that Table 2 movement ("exoskeleton-dataset", S s
    of ``duration``, default the dataset's length); without, the scripted patient of subject
    or subject_file, profile, level or exercise, seed and duration plays the level
    ("exoskeleton"). Options the exoskeleton model cannot honour are refused."""
    if getattr(args, "sensor_file", None):
        raise ValueError("--sensor-file: applies to the end-effector device only (the exoskeleton's sensor "
                         "models are the simulation's ExoSimConfig depth_noise / color_noise)")
    duration = getattr(args, "duration", None)
    if duration is not None and not (isinstance(duration, (int, float)) and duration > 0.1):
        raise ValueError(f"--duration: expected a number of seconds > 0.1, got {duration!r}")
    seed = getattr(args, "seed", 0) or 0
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"--seed: expected a non-negative integer, got {seed!r}")
    subject = getattr(args, "subject_file", None) or getattr(args, "subject", "S1")
    dataset = getattr(args, "dataset", None)
    if dataset:
        return open_simulated("exoskeleton-dataset", dataset, subject=subject, duration=duration, seed=seed,
                              arm_side=getattr(args, "arm", None))
    level = getattr(args, "level", None) or getattr(args, "exercise", None) or "rectangle"
    return open_simulated("exoskeleton", subject=subject, profile=getattr(args, "profile", "paper"), level=level,
                          seed=seed, duration=duration, arm_side=getattr(args, "arm", None))
