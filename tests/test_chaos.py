"""The chaos test end to end (``python main.py chaos``): whole sessions in processes of their
own, simulated and live over LSL loopback with the device emulator, judged by the
invariants. Real time for the live runs, so marked slow (CI runs them)."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _chaos(tmp_path, *options):
    out = tmp_path / "chaos.json"
    proc = subprocess.run([sys.executable, "main.py", "chaos", "--out", str(tmp_path / "runs"), "--json", str(out),
                           "--quiet", *options], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert out.exists(), proc.stderr[-2000:]
    return proc, json.loads(out.read_text())


def _failures(data):
    return [f"run {r['index']} ({r['kind']}, {r['schedule']}): " + "; ".join(
        f"{v['invariant']}: {v['detail']}" for v in r["violations"]) for r in data["runs"] if not r["ok"]]


@pytest.mark.slow
def test_calm_runs_keep_every_invariant_and_judge_cycles_against_the_truth(tmp_path):
    # no faults: the harness finds nothing wrong with sound sessions, and it did compare
    # verdicts (a live run's device truth was read, the simulated one's labels were there)
    proc, data = _chaos(tmp_path, "--calm", "--runs", "2", "--lsl-every", "2")
    assert [r["kind"] for r in data["runs"]] == ["lsl", "sim"]
    assert _failures(data) == [] and proc.returncode == 0, proc.stdout[-3000:]
    assert all(r["cycles_judged"] >= 1 and r["complete"] is True for r in data["runs"]), data["runs"]
    assert "2 runs (1 sim, 1 lsl): 2 ok, 0 FAIL" in proc.stdout


@pytest.mark.slow
def test_chaos_runs_keep_every_invariant(tmp_path):
    # the first three simulated runs of seed 0 under sensor faults, and its second live run,
    # whose device stalls (SIGSTOP) for 6.9 s: the shortest device event in real time (a
    # restart adds the emulator's start-up and the calibration again), so that CI's slow
    # job stays near a minute; restarts and foreign devices (1-2.5 min each) are for the
    # longer runs by hand (python main.py chaos --runs 200, docs/chaos.md)
    proc, data = _chaos(tmp_path, "--seed", "0", "--only", "1", "2", "3", "8", "--jobs", "2")
    assert [(r["index"], r["kind"]) for r in data["runs"]] == [(1, "sim"), (2, "sim"), (3, "sim"), (8, "lsl")]
    assert "stall" in data["runs"][3]["schedule"]
    failures = _failures(data)
    assert failures == [], "\n".join(failures)
    assert proc.returncode == 0
