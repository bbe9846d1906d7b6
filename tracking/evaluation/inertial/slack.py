"""Rope-slack bursts against the verdicts: ``python main.py evaluate slack`` (issue 11, case 6).

    python main.py evaluate slack --sizes-cm 0,3,5,8,20 --ropes both,proximal,wrist \\
        --subjects S1,S2,S3 --seeds 0,1,2 [--profile demo] [--every-s 12] [--burst-s 0.3,1.0] --json FILE

Each run is one simulated session (the sensor model's own slack switched off) with a fault
schedule of rope-slack bursts (``tracking.sources.faults``, kind ``rope_slack``: the rope pays
out ``size`` of excess length, the cuff moves along the rope): start times with gaps of
``every_s`` x U(0.5, 1.5) from 5 s on, each burst U(burst_s) long, on the rope the mode names
(``both`` ropes at once, ``proximal``, ``wrist``, or ``mixed``: each burst on a random one
of the three). The schedule is drawn from the run's seed, subject and mode (never fitted to
one). Size 0 is the slack-free session: its flagged share is the false alarms. The default
tracker runs online with ``CycleJudge`` on its states (as ``evaluate inertial``).

Per run: bursts, bursts flagged (at least one robot state inside the burst rejected, i.e.
published without an elbow), their mean coverage (share of the burst's states rejected),
labelled cycles judged, judged wrong (verdict against the truth's label), unjudged, and the
share of robot states rejected outside every burst (+- 0.2 s) after the first 5 s. Totals
per size and rope mode.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tracking.evaluation import metrics as M

LABELS = ("proper", "compensatory")
ROPES = {"both": -1, "proximal": 1, "wrist": 0}
MARGIN_S = 0.2  # a state this close to a burst is not a false alarm
SETTLE_S = 5.0  # false alarms count from here


@dataclass(frozen=True)
class SlackRun:
    """One session's slack schedule and what to run it with (size m, burst_s (lo, hi) s)."""

    subject: str
    seed: int
    size: float
    ropes: str
    profile: str = "demo"
    level: str = "rectangle"
    every_s: float = 12.0
    burst_s: tuple[float, float] = (0.3, 1.0)
    duration: float | None = None


def burst_schedule(run: SlackRun, session_s: float) -> list[tuple[float, float, int]]:
    """(start s, end s, rope) of the run's bursts: a seeded draw (seed, subject, mode)."""
    key = zlib.crc32(f"{run.seed}/{run.subject}/{run.ropes}".encode())
    rng = np.random.default_rng(key)
    out = []
    t0 = 5.0 + rng.uniform(0.0, run.every_s)
    while t0 < session_s - run.burst_s[1] - 1.0:
        rope = ROPES[run.ropes] if run.ropes in ROPES else int(rng.integers(-1, 2))
        out.append((t0, t0 + float(rng.uniform(*run.burst_s)), rope))
        t0 += run.every_s * float(rng.uniform(0.5, 1.5))
    return out


def _fault_file(bursts, size: float, path: Path) -> None:
    lines = ["seed = 0"]
    for t0, t1, rope in bursts:
        lines += ["[[fault]]", 'kind = "rope_slack"', 'stream = "robot"', f"start = {t0!r}", f"end = {t1!r}",
                  f"value = {size!r}", f"rope = {rope}"]
    path.write_text("\n".join(lines) + "\n")


def evaluate_run(run: SlackRun) -> dict:
    """The figures of one run (module docstring)."""
    from tracking.compensation import CompensationThresholds, CycleJudge
    from tracking.evaluation.inertial.sessions import SessionSpec, open_session
    from tracking.inertial.tracker import make_inertial_tracker
    from tracking.tracker_config import TrackerConfig

    with tempfile.TemporaryDirectory() as tmp:
        sensors = Path(tmp) / "sensors.toml"
        sensors.write_text("[robot.slack]\nenabled = false\n")
        base = SessionSpec(subject=run.subject, profile=run.profile, level=run.level, seed=run.seed,
                           sensor_file=str(sensors), duration=run.duration, sensitivity=False)
        session = open_session(base)  # the clean session, for its length
        t_end = max(s.t for s in session.samples)
        bursts = burst_schedule(run, t_end) if run.size > 0 else []
        if bursts:
            faults = Path(tmp) / "faults.toml"
            _fault_file(bursts, run.size, faults)
            from dataclasses import replace

            session = open_session(replace(base, faults=str(faults)))
    tracker = make_inertial_tracker(session.info, TrackerConfig.from_source(session.info))
    judge = CycleJudge(CompensationThresholds(), session.path)
    t, rejected, verdicts = [], [], []
    for s in session.samples:
        st = tracker.push(s)
        if st is None:
            continue
        t.append(st.t)
        rejected.append(st.elbow is None and "rope_slack" in st.flags)
        if (v := judge.push(st)) is not None:
            verdicts.append(v)
    t, rejected = np.array(t), np.array(rejected)
    inside = [(t >= a) & (t < b) for a, b, _ in bursts]
    near = np.zeros(len(t), bool)
    for a, b, _ in bursts:
        near |= (t >= a - MARGIN_S) & (t < b + MARGIN_S)
    clean = ~near & (t >= SETTLE_S)
    cycles = [c for c in session.truth.cycles if c.label in LABELS]
    pairs = M.match_cycles(verdicts, cycles)
    judged = [(cycles[i], verdicts[k]) for i, k in pairs if verdicts[k].verdict in LABELS]
    wrong = [(c.label, v.verdict, round(v.t_start, 1)) for c, v in judged if v.verdict != c.label]
    unjudged = [verdicts[k] for _, k in pairs if verdicts[k].verdict not in LABELS]
    return {"subject": run.subject, "seed": run.seed, "size_cm": round(run.size * 100, 2), "ropes": run.ropes,
            "bursts": len(bursts), "flagged": int(sum(bool(rejected[m].any()) for m in inside)),
            "coverage": round(float(np.mean([rejected[m].mean() for m in inside if m.any()])), 3) if bursts else None,
            "missed_at": [round(a, 2) for (a, _, _), m in zip(bursts, inside) if not rejected[m].any()],
            "cycles": len(cycles), "judged": len(judged), "wrong": len(wrong), "wrong_cycles": wrong,
            "unjudged": len(cycles) - len(judged), "unjudged_reasons": sorted({v.reason for v in unjudged}),
            "false_flag_share": round(float(rejected[clean].mean()), 5) if clean.any() else None}


def totals(rows: list[dict]) -> dict:
    """Sums over runs of one size and mode; bursts flagged as a share."""
    b = sum(r["bursts"] for r in rows)
    f = sum(r["flagged"] for r in rows)
    ff = [r["false_flag_share"] for r in rows if r["false_flag_share"] is not None]
    return {"runs": len(rows), "bursts": b, "flagged": f, "flagged_share": round(f / b, 3) if b else None,
            "judged": sum(r["judged"] for r in rows), "wrong": sum(r["wrong"] for r in rows),
            "unjudged": sum(r["unjudged"] for r in rows), "false_flag_share_mean": round(float(np.mean(ff)), 5) if ff else None,
            "false_flag_share_max": round(float(np.max(ff)), 5) if ff else None}


def _report(rows: list[dict], row: dict, json_path: str | None) -> dict:
    """Add one run's row; the report so far (written to json_path after every run, so a
    long measurement's partial results survive)."""
    rows.append(row)
    groups: dict[str, list] = {}
    for r in rows:
        groups.setdefault(f"{r['size_cm']:g}cm/{r['ropes']}", []).append(r)
    report = {"totals": {k: totals(v) for k, v in groups.items()}, "runs": rows}
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(M.to_json(report) + "\n")
    return report


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--sizes-cm", default="0,3,5,8,20", help="comma-separated burst sizes (excess rope), cm; 0: no slack")
    p.add_argument("--ropes", default="both,proximal,wrist", help=f"comma-separated rope modes of {sorted(ROPES) + ['mixed']}")
    p.add_argument("--subjects", default="S1,S2,S3", help="comma-separated subjects")
    p.add_argument("--seeds", default="0,1", help="comma-separated session seeds")
    p.add_argument("--profile", default="demo", help="the virtual patient's profile (default demo, 135 s)")
    p.add_argument("--level", default="rectangle")
    p.add_argument("--every-s", type=float, default=12.0, help="mean time between bursts, s")
    p.add_argument("--burst-s", default="0.3,1.0", help="burst length range lo,hi, s")
    p.add_argument("--duration", type=float, default=None, help="cut each session, s")
    p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", metavar="FILE", help="also write the figures to FILE")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    lo, hi = (float(x) for x in args.burst_s.split(","))
    sizes = [float(x) / 100.0 for x in args.sizes_cm.split(",") if x.strip()]
    modes = [m.strip() for m in args.ropes.split(",") if m.strip()]
    for m in modes:
        if m not in ROPES and m != "mixed":
            raise ValueError(f"evaluate slack --ropes: unknown mode {m!r}, expected some of {sorted(ROPES) + ['mixed']}")
    runs = [SlackRun(subj.strip(), int(seed), size, mode if size > 0 else "none", args.profile, args.level,
                     args.every_s, (lo, hi), args.duration)
            for size in sizes for mode in (modes if size > 0 else ["none"])
            for subj in args.subjects.split(",") for seed in args.seeds.split(",")]
    t0 = time.perf_counter()
    rows: list[dict] = []
    with tqdm(total=len(runs), desc="evaluate slack", unit="run", disable=args.quiet, leave=False) as bar:
        if args.jobs > 1:
            import multiprocessing as mp

            with mp.get_context("fork").Pool(args.jobs) as pool:
                for r in pool.imap(evaluate_run, runs):
                    report = _report(rows, r, args.json)
                    bar.update()
        else:
            for run_ in runs:
                report = _report(rows, evaluate_run(run_), args.json)
                bar.update()
    print(M.to_json(report))
    for k, v in report["totals"].items():
        print(f"{k}: {v['flagged']}/{v['bursts']} bursts flagged, {v['wrong']} of {v['judged']} judged cycles wrong, "
              f"{v['unjudged']} unjudged; false flags {v['false_flag_share_mean']} (max {v['false_flag_share_max']})",
              file=sys.stderr)
    print(f"evaluate slack: {len(rows)} runs in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0
