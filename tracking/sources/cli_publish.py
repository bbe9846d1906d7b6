"""publish: the device emulator: the virtual patient's sensors as live LSL streams, in real time.

    python main.py publish --subject S1 --profile paper [--duration S] --out DIR [--faults FILE]
        [--session ID] [--source-id PREFIX] [--device-session ID] [--not-before T] [--wait S]
        [--device end-effector|exoskeleton] [--dataset COMB]

Publishes the streams of docs/lsl-streams.md (IMU, EndEffector, and a Markers stream with
"session-start" / "session-end"), named ``<session>-<stream>`` with source ids
``<session>/<stream>``; receivers select them with ``--lsl-source-id <session>``. With
``--device exoskeleton --dataset NAME`` it publishes the exoskeleton's encoders and the two
cameras instead. The truth of the session goes to DIR/truth/ (``tracking.truth.end_effector``; the
exoskeleton's to DIR/optical_truth/, ``tracking.truth.optical``) and DIR/publish.json says the
session id, the faults and, when publishing ends, what was injected. Sample times of the
receivers equal the truth's times (the session-start marker carries the clock origin).

Device identity (docs/lsl-streams.md, "Reconnection and device identity"): the streams
announce ``rehab/session`` = the session id, so an emulator restarted with the same
``--session`` is the same device to a receiver (accepted after a reconnect). Another
device under the same stream names, as a stray second emulator on the lab network would
be: ``--device-session OTHER`` (same names and source ids, another ``rehab/session``) or
``--source-id OTHER`` (another source id prefix); a receiver's stream guard refuses it.
The host name is the machine's (liblsl's), it cannot be set. ``--not-before T`` creates
the outlets only at time T (s since the epoch): a device that is switched on then (a
restart scripted ahead of time, by the tests and ``main.py chaos``).
"""
from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from dataclasses import asdict
from pathlib import Path

from tracking.hal import stream_key
from tracking.io.atomic import SHARED, write_json_atomic
from tracking.sources.select import add_device_argument, add_sim_arguments, open_simulated_exoskeleton
from tracking.truth.end_effector import write_truth
from tracking.truth.optical import write_optical_truth


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_sim_arguments(p)
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="session length in s (default: the profile's)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for the truth and publish.json")
    p.add_argument("--faults", metavar="FILE", default=None,
                   help="inject the sensor faults of FILE (TOML, see tracking/sources/faults.py)")
    p.add_argument("--session", default=None, metavar="ID",
                   help="session id: prefix of the stream names and source ids (default: random)")
    p.add_argument("--source-id", default=None, metavar="PREFIX",
                   help="source ids <PREFIX>/<stream> instead of <session>/<stream> (another device's)")
    p.add_argument("--device-session", default=None, metavar="ID",
                   help="the rehab/session id the streams announce (default: the session id); another id makes "
                        "this emulator another device under the same stream names (refused after a reconnect)")
    p.add_argument("--not-before", type=float, default=None, metavar="T",
                   help="create the outlets only at time T (s since the epoch, time.time()): a device switched on then")
    add_device_argument(p, dataset=True)
    p.add_argument("--wait", type=float, default=10.0, metavar="S",
                   help="wait up to S s for a receiver on every stream before starting (default 10; 0: start now)")


def fault_dict(fault) -> dict:
    """A Fault as JSON-safe fields (an open end as null)."""
    return {k: (None if isinstance(v, float) and v == float("inf") else v) for k, v in asdict(fault).items()}


def first_samples(source, horizon_s: float = 2.0) -> list:
    """The first sample of every stream key of ``source`` within ``horizon_s`` of sensor
    time (to declare the outlets, with the camera frame sizes, before publishing)."""
    seen: dict[str, object] = {}
    t_first = None
    for s in source:
        seen.setdefault(stream_key(s), s)
        t_first = s.t if t_first is None else t_first
        if s.t - t_first > horizon_s:
            break
    return list(seen.values())


def exo_declaration_samples(sim) -> list:
    """One sample per stream of a simulated exoskeleton source (the first encoder reading, blank
    frames of the cameras' size), to declare the outlets without iterating it: an
    iteration renders every frame (and forks a render worker), about a second of start-up
    for nothing."""
    import numpy as np

    from tracking.hal import CameraFrame, ExoSample

    tr = sim.truth
    h, w = sim.intr.height, sim.intr.width
    return [ExoSample(float(tr.t_exo[0]), sim.encoders[0].copy())] + [
        CameraFrame(float(tr.t[0]), c, np.zeros((h, w, 3), np.uint8), np.zeros((h, w), np.float32))
        for c in sim.info.cameras]


def run(args: argparse.Namespace) -> int:
    from tracking.sources.faults import FaultySource, load_faults
    from tracking.sources.lsl_publish import LslPublisher, publish_realtime, timed_samples
    from tracking.sources.registry import open_simulated

    if args.seed < 0:
        raise ValueError(f"--seed: expected a non-negative integer, got {args.seed}")
    out = Path(args.out)
    faults, fault_seed = load_faults(args.faults) if args.faults else ([], 0)
    out.mkdir(parents=True, exist_ok=True)
    if args.device == "exoskeleton":
        sim = open_simulated_exoskeleton(args)
        write_optical_truth(sim.truth, out, sim.info.exo_joints, sim.truth_meta())
        duration = float(sim.truth.t_exo[-1])
    else:
        sim = open_simulated("end-effector", subject=args.subject_file or args.subject, profile=args.profile,
                             level=args.level, seed=args.seed, sensors=args.sensor_file, duration=args.duration,
                             arm_side=args.arm)
        write_truth(sim.truth, out)
        duration = float(sim.truth.t[-1])
    faulty = FaultySource(sim, faults, fault_seed) if faults else None
    source = sim if faulty is None else faulty
    if args.not_before is not None:
        time.sleep(max(0.0, args.not_before - time.time()))
    publisher = LslPublisher(sim.info, session=args.session, source_prefix=args.source_id,
                             device_session=args.device_session)
    for sample in exo_declaration_samples(sim) if args.device == "exoskeleton" else first_samples(source):
        publisher.declare(sample)
    record = {"format": "rehab-publish", "version": 1, "session": publisher.session,
              "source_id_prefix": args.source_id or publisher.session,
              "device_session": args.device_session or publisher.session,
              "source": sim.info.to_dict(), "faults_file": args.faults,
              "faults": [fault_dict(f) for f in faults], "fault_seed": fault_seed}
    write_json_atomic(out / "publish.json", record, mode=SHARED)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    print(f"publish: session {publisher.session}: {sim.info.name}; waiting up to {args.wait:g} s for receivers",
          flush=True)
    if args.wait > 0:
        publisher.wait_for_consumers(args.wait)
    t0 = publisher.pylsl.local_clock() + 0.2
    print(f"publish: session {publisher.session} started ({duration:.1f} s)", flush=True)
    try:
        result = publish_realtime(timed_samples(sim) if faulty is None else faulty.timed(), publisher, t0, stop=stop)
    except KeyboardInterrupt:
        result = {"pushed": None, "worst_late_s": None, "interrupted": True}
    finally:
        publisher.close()
        source.close()
    record.update({"clock_origin_local": t0, "result": result,
                   "injected": [list(x) for x in ([] if faulty is None else faulty.injected)]})
    write_json_atomic(out / "publish.json", record, mode=SHARED)
    n_faults = len(record["injected"])
    print(f"publish: session {publisher.session} done: {result['pushed']} samples pushed, "
          f"worst lateness {1000 * (result['worst_late_s'] or 0):.1f} ms, {n_faults} faults injected; truth in {out}",
          file=sys.stdout, flush=True)
    return 0
