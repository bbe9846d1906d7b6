"""The chaos test's report: a run's line names its schedule, its cycles and each broken
invariant; the summary counts the runs by invariant; the JSON record is strict JSON."""
import json

from chaos.output import RunOutput
from chaos.invariants import check
from chaos.report import RunResult, result_record, run_line, summary_lines
from chaos.schedule import draw_plan


def _result(index, cycles, stderr=""):
    plan = draw_plan(0, index)
    session = {"format": "rehab-game-session/1", "cycles": cycles, "complete": True, "reason": None,
               "duration_s": plan.play_s}
    out = RunOutput(index, plan.kind, plan.play_s, 0, stderr, session=session, wall_s=12.3, cpu_s=6.1)
    return RunResult(plan, out, check(out))


def test_a_run_line_says_what_was_drawn_and_what_broke():
    good = _result(1, [{"index": 1, "verdict": "proper", "truth_label": "proper"},
                       {"index": 2, "verdict": "unjudged", "truth_label": "proper"}])
    line = run_line(good)
    assert line.startswith("run    1 sim ") and good.plan.describe() in line
    assert "cycles 1 judged, 1 unjudged" in line and line.endswith("| 12s (6s cpu) | ok")
    bad = _result(2, [{"index": 1, "verdict": "compensatory", "truth_label": "proper", "t_start": 21.0,
                       "t_end": 25.6}])
    assert run_line(bad).endswith("| FAIL verdicts: 1 of 1 judged cycles wrong: cycle 1 (21.0-25.6 s) "
                                  "compensatory for proper")


def test_the_summary_counts_runs_by_broken_invariant_and_says_how_to_replay_one():
    ok = _result(1, [])
    wrong = _result(2, [{"index": 1, "verdict": "proper", "truth_label": "compensatory"}])
    crashed = _result(3, [], stderr="Traceback (most recent call last):\nIndexError: x\n")
    lines = summary_lines([ok, wrong, crashed], seed=0, wall_s=40.0, jobs=2)
    assert lines[0] == "chaos: seed 0, 3 runs (3 sim, 0 lsl): 1 ok, 2 FAIL"
    assert "  verdicts: 1 runs (2)" in lines and "  crash: 1 runs (3)" in lines
    assert lines[-1] == "  reproduce one: python main.py chaos --seed 0 --only K"


def test_a_run_record_is_strict_json_with_its_plan_and_violations():
    r = _result(2, [{"index": 1, "verdict": "proper", "truth_label": "compensatory"}])
    text = json.dumps(result_record(r), allow_nan=False)  # inf/nan fault values as text
    back = json.loads(text)
    assert back["index"] == 2 and back["ok"] is False and back["violations"][0]["invariant"] == "verdicts"
    assert len(back["plan"]["faults"]) == len(r.plan.faults) and back["cycles_judged"] == 1
