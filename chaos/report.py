"""How chaos runs are reported: one line per run, the summary, the JSON record of a run."""
from __future__ import annotations

import math
import statistics
from dataclasses import asdict, dataclass
from pathlib import Path

from chaos.output import RunOutput
from chaos.invariants import Violation, cycle_counts
from chaos.schedule import RunPlan


@dataclass
class RunResult:
    """One run as reported: its plan, what it left and the violations found."""

    plan: RunPlan
    output: RunOutput
    violations: list[Violation]

    @property
    def ok(self) -> bool:
        return not self.violations


def run_line(r: RunResult) -> str:
    """run k, kind, session, faults drawn, cycles judged/unjudged, time, verdict."""
    p = r.plan
    judged, unjudged = cycle_counts(r.output)
    verdict = "ok" if r.ok else "FAIL " + "; ".join(str(v) for v in r.violations)
    return (f"run {p.index:4d} {p.kind:3s} {p.level}/{p.subject}/{p.profile} {p.play_s:g}s: {p.describe()} | "
            f"cycles {judged} judged, {unjudged} unjudged | {r.output.wall_s:.0f}s ({r.output.cpu_s:.0f}s cpu) | "
            f"{verdict}")


def summary_lines(results: list[RunResult], seed: int, wall_s: float, jobs: int) -> list[str]:
    """Runs ok and failed, the runs that broke each invariant, the times per run kind."""
    n_ok = sum(r.ok for r in results)
    kinds = {k: [r for r in results if r.plan.kind == k] for k in ("sim", "lsl")}
    lines = [f"chaos: seed {seed}, {len(results)} runs ({len(kinds['sim'])} sim, {len(kinds['lsl'])} lsl): "
             f"{n_ok} ok, {len(results) - n_ok} FAIL"]
    by_invariant: dict[str, list[int]] = {}
    for r in results:
        for name in dict.fromkeys(v.invariant for v in r.violations):
            by_invariant.setdefault(name, []).append(r.plan.index)
    for name, runs in by_invariant.items():
        shown = ", ".join(map(str, runs[:20])) + (", ..." if len(runs) > 20 else "")
        lines.append(f"  {name}: {len(runs)} runs ({shown})")
    for kind, rs in kinds.items():
        if rs:
            t = [r.output.wall_s for r in rs]
            cpu = [r.output.cpu_s for r in rs]
            lines.append(f"  {kind} run: wall time median {statistics.median(t):.1f} s, max {max(t):.1f} s; "
                         f"game cpu time median {statistics.median(cpu):.1f} s")
    lines.append(f"  total {wall_s:.0f} s wall with {jobs} jobs")
    if len(results) > n_ok:
        lines.append(f"  reproduce one: python main.py chaos --seed {seed} --only K")
    return lines


def _json_value(v):
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)  # "inf", "-inf", "nan": strict JSON has none
    if isinstance(v, dict):
        return {k: _json_value(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_value(x) for x in v]
    return v


def result_record(r: RunResult) -> dict:
    judged, unjudged = cycle_counts(r.output)
    o = r.output
    return _json_value({
        "index": r.plan.index, "kind": r.plan.kind, "ok": r.ok, "plan": asdict(r.plan),
        "schedule": r.plan.describe(), "violations": [asdict(v) for v in r.violations],
        "cycles_judged": judged, "cycles_unjudged": unjudged, "returncode": o.returncode, "timed_out": o.timed_out,
        "complete": None if o.session is None else o.session.get("complete"),
        "reason": None if o.session is None else o.session.get("reason"),
        "duration_s": None if o.session is None else o.session.get("duration_s"),
        "wall_s": o.wall_s, "cpu_s": o.cpu_s, "notes": o.notes,
        "folder": o.folder if Path(o.folder).exists() else None,  # removed: a passing run's, unless kept
    })
