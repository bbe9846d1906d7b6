"""record: record any sensor source (sim, a replay, live LSL streams) to a recording folder.

    python main.py record --source lsl --out DIR [--duration S] [--lsl-source-id ID]
    python main.py record --source sim --subject S1 --profile proper --duration 60 --out DIR
    python main.py record --source replay OLD_DIR --out DIR

The folder is in the format of docs/recording-format.md (replay it with
``--source replay DIR``); ``--out FILE.xdf`` writes an XDF file instead (docs/exchange-formats.md); a simulated source's truth is written beside it (DIR/truth/, or DIR/optical_truth/ for
the exoskeleton).
Writes are streamed: killed at any moment, the recording reads back up to its last second.
"""
from __future__ import annotations

import argparse
import sys
import time

from tracking.sources.select import add_sim_arguments, add_source_arguments


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_source_arguments(p, default="lsl", record_option=False)
    add_sim_arguments(p)
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="record at most S seconds of sensor time (default: until the source ends)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="recording folder to create (must not hold one), or FILE.xdf: an XDF file "
                        "(docs/exchange-formats.md; without the simulation's truth)")


def run(args: argparse.Namespace) -> int:
    from tracking.hal import StreamState, live_source
    from tracking.sources.recorder import record, streams_stopped_early
    from tracking.sources.select import open_source

    if args.duration is not None and not args.duration > 0:
        raise ValueError(f"--duration: expected a positive number of seconds, got {args.duration}")
    wall = time.perf_counter()
    source = open_source(args.source, args)
    truth_writer = None
    xdf = str(args.out).lower().endswith(".xdf")  # one file: the truth has no folder to go to
    if source.truth is not None and not xdf:  # a simulation, or a replay of one: either kind
        from tracking.truth.folder import write_source_truth

        truth_writer = lambda out: write_source_truth(source.truth, out, source.info.exo_joints)  # noqa: E731
    try:
        result = record(source, args.out, truth_writer=truth_writer, duration=args.duration)
    except KeyboardInterrupt:
        result = None
    finally:
        source.close()
    wall = time.perf_counter() - wall
    if result is None:
        print(f"recording stopped; {args.out} holds what was recorded")
        return 0
    spans = result.get("spans", {})
    per_stream = ", ".join(
        f"{k} {n} samples" + (f" over {spans[k][1] - spans[k][0]:.1f} s ({spans[k][0]:.2f}-{spans[k][1]:.2f} s)"
                              if k in spans else "")
        for k, n in result["samples"].items()) or "no samples"
    span = 0.0 if not spans else max(b for _, b in spans.values()) - min(a for a, _ in spans.values())
    live = live_source(source)
    lost = [] if live is None else [f"{e.stream} {e.status} at {e.t:.2f} s" for e in live.events
                                    if e.status is StreamState.LOST]
    health = {} if live is None else {k: str(v) for k, v in live.health().items()}
    print(f"recorded {span:.1f} s of {source.info.robot_kind} sensors ({source.info.name}) to {args.out}: "
          f"{per_stream}; {wall:.1f} s wall" + (f"; stream events: {', '.join(lost)}" if lost else "")
          + (f"; health at end {health}" if health else ""))
    for key, early in streams_stopped_early(spans).items():
        print(f"warning: stream {key} stopped early: its last sample at {spans[key][1]:.2f} s is {early:.1f} s "
              f"before the recording's end", file=sys.stderr)
    return 0
