"""Choosing a sensor source from the command line: ``--source sim | replay PATH | lsl``.

Used by ``play``, ``record`` and ``evaluate``: ``add_source_arguments(parser)`` adds the
options, ``open_source(args.source, args)`` returns the SensorSource. Simulation
options are read from ``args`` where the command defines them (subject, subject_file,
profile, level or exercise, seed, sensor_file, duration, arm), with the simulator's
defaults otherwise. ``--faults FILE`` wraps any source in a ``FaultySource``, ``--record
DIR`` (outermost) in a ``TeeSource`` recording what the consumer gets.
"""
from __future__ import annotations

import argparse
from typing import Sequence

SOURCE_KINDS = ("sim", "replay", "lsl")


def add_source_arguments(p: argparse.ArgumentParser, default: str = "sim", record_option: bool = True) -> None:
    p.add_argument("--source", nargs="+", default=[default], metavar="KIND",
                   help="sensor source: sim (the virtual patient), replay PATH (a recording), "
                        f"lsl (live LSL streams); default {default}")
    p.add_argument("--lsl-name", metavar="PREFIX", default=None,
                   help="lsl: use only streams whose name starts with PREFIX")
    p.add_argument("--lsl-source-id", metavar="PREFIX", default=None,
                   help="lsl: use only streams whose source id starts with PREFIX (the emulator's session id)")
    p.add_argument("--lsl-timeout", type=float, default=10.0, metavar="S",
                   help="lsl: seconds to wait for the streams (default 10)")
    p.add_argument("--faults", metavar="FILE", default=None,
                   help="inject the sensor faults listed in FILE (TOML, see tracking/sources/faults.py)")
    if record_option:
        p.add_argument("--record", metavar="DIR", default=None,
                       help="also record the sensor samples to the recording folder DIR while they are used "
                            "(docs/recording-format.md; survives a crash up to its last second)")


def add_sim_arguments(p: argparse.ArgumentParser) -> None:
    """The virtual patient's options, exactly as ``simulate`` has them (one definition,
    ``tracking.sim.cli.add_patient_arguments``), without ``--duration`` and ``--out``
    (each command words those itself)."""
    from tracking.sim.cli import add_patient_arguments

    add_patient_arguments(p)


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
    if kind == "sim":
        from tracking.sources.simulated import SimulatedSource

        level = getattr(args, "level", None) or getattr(args, "exercise", None) or "rectangle"
        source = SimulatedSource(subject=getattr(args, "subject_file", None) or getattr(args, "subject", "S1"),
                                 profile=getattr(args, "profile", "paper"), level=level,
                                 seed=getattr(args, "seed", 0) or 0, sensors=getattr(args, "sensor_file", None),
                                 duration=getattr(args, "duration", None), arm_side=getattr(args, "arm", None))
    elif kind == "replay":
        from tracking.sources.replay import ReplaySource

        source = ReplaySource(path)
    else:
        from tracking.sources.lsl import LslSource

        source = LslSource(name=getattr(args, "lsl_name", None), source_id=getattr(args, "lsl_source_id", None),
                           timeout=getattr(args, "lsl_timeout", 10.0) or 10.0)
    faults_file = getattr(args, "faults", None)
    if faults_file:
        from tracking.sources.faults import FaultySource, load_faults

        faults, seed = load_faults(faults_file)
        source = FaultySource(source, faults, seed)
    record_dir = getattr(args, "record", None)
    if record_dir:
        from tracking.sources.recorder import TeeSource

        source = TeeSource(source, record_dir)
    return source
