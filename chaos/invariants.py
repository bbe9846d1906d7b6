"""The invariants every chaos run must keep, as pure functions over what the run left
(``chaos.execute.RunOutput``): each returns the ``Violation``s it finds, none when it holds.

- ``crash``: the game ended by itself (no hang, no signal) without a traceback on stderr;
- ``record``: there is a session.json, of the session format;
- ``verdicts``: no judged cycle (proper or compensatory) disagrees with the truth label
  of its cycle (proper or compensatory; transition cycles and cycles without a truth
  are not compared): in simulation the label session.json keeps beside each verdict
  (``truth_label``), live the one behaviour the device played all session;
- ``silent_end``: a session with less play than planned says ``complete: false`` and a
  ``reason``; a session cut short always gives a reason;
- ``exit_status``: the exit status says how the session ended: 0 for a complete one,
  non-zero for one cut short (issue 11: ``play`` exits non-zero when a fault ended it);
- ``outage``: a live session outlasts every device outage shorter than the longest the
  game waits for (``MAX_OUTAGE_S``, issue 11): it never ends while the device is off,
  stopped or replaced for less than that;
- ``emulator``: no emulator process failed by itself (a traceback, an exit it was not
  asked for): a harness failure, reported so that no run passes on a dead device.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from chaos.execute import RunOutput

FORMAT = "rehab-game-session/1"
JUDGED = ("proper", "compensatory")
MAX_OUTAGE_S = 120.0    # the longest device outage a live session waits through (issue 11's default)
PLAY_TOLERANCE_S = 1.0  # play may end this much before the planned length and still be whole


@dataclass(frozen=True)
class Violation:
    invariant: str
    detail: str

    def __str__(self) -> str:
        return f"{self.invariant}: {self.detail}"


def crash(out: RunOutput) -> list[Violation]:
    found = []
    if out.timed_out:
        found.append(Violation("crash", "hang: the game did not end and was killed"))
    elif out.returncode is not None and out.returncode < 0:
        found.append(Violation("crash", f"the game died of signal {-out.returncode}"))
    if "Traceback (most recent call last)" in out.stderr:
        last = [line for line in out.stderr.strip().splitlines() if line.strip()][-1]
        found.append(Violation("crash", f"traceback: {last.strip()[:200]}"))
    return found


def record(out: RunOutput) -> list[Violation]:
    if out.session is None:
        return [Violation("record", out.session_error or "no session.json")]
    if out.session.get("format") != FORMAT or not isinstance(out.session.get("cycles"), list):
        return [Violation("record", f"session.json is not a {FORMAT} record with cycles")]
    return []


def truth_label(out: RunOutput, cycle: dict) -> str | None:
    """The truth a cycle's verdict is compared with: the live device's one label, else the
    simulation's label recorded beside the verdict; None when it has none."""
    return out.device_label if out.kind == "lsl" else cycle.get("truth_label")


def misjudged(out: RunOutput) -> list[dict]:
    """The judged cycles whose verdict is not their truth label (proper/compensatory)."""
    cycles = (out.session or {}).get("cycles") or []
    return [c for c in cycles if c.get("verdict") in JUDGED and truth_label(out, c) in JUDGED
            and c["verdict"] != truth_label(out, c)]


def verdicts(out: RunOutput) -> list[Violation]:
    wrong = misjudged(out)
    if not wrong:
        return []
    judged = sum(c.get("verdict") in JUDGED and truth_label(out, c) in JUDGED for c in out.session["cycles"])
    first = ", ".join(f"cycle {c.get('index')} ({_num(c.get('t_start'))}-{_num(c.get('t_end'))} s) "
                      f"{c['verdict']} for {truth_label(out, c)}" for c in wrong[:3])
    return [Violation("verdicts", f"{len(wrong)} of {judged} judged cycles wrong: {first}"
                                  + (", ..." if len(wrong) > 3 else ""))]


def _num(v) -> str:
    return f"{v:.1f}" if isinstance(v, (int, float)) else "?"


def silent_end(out: RunOutput) -> list[Violation]:
    s = out.session
    if s is None:
        return []
    complete, reason = s.get("complete"), s.get("reason")
    if complete is False:
        if not (isinstance(reason, str) and reason.strip()):
            return [Violation("silent_end", "complete: false without a reason")]
        return []
    if complete is not True:
        return [Violation("silent_end", f"session.json 'complete' is {complete!r}, not true or false")]
    played = s.get("duration_s")
    played = played if isinstance(played, (int, float)) else 0.0
    if played < out.planned_play_s - PLAY_TOLERANCE_S:
        return [Violation("silent_end", f"complete: true after {played:.1f} s of the planned {out.planned_play_s:g} s "
                                        f"of play ({len(s.get('cycles') or [])} cycles)")]
    return []


def exit_status(out: RunOutput) -> list[Violation]:
    s = out.session
    if s is None or out.returncode is None or out.returncode < 0:
        return []  # no record or no exit: the record and crash checks say so
    if s.get("complete") is True and out.returncode != 0:
        return [Violation("exit_status", f"exit status {out.returncode} for a complete session")]
    if s.get("complete") is False and out.returncode == 0:
        return [Violation("exit_status", f"exit status 0 for a session cut short ({s.get('reason')})")]
    return []


def outage(out: RunOutput) -> list[Violation]:
    if out.ended_in_outage is None or out.ended_in_outage[1] >= MAX_OUTAGE_S:
        return []
    what = out.ended_in_outage[0]
    reason = (out.session or {}).get("reason")
    return [Violation("outage", what + (f"; reason: {reason}" if reason else ""))]


def emulator(out: RunOutput) -> list[Violation]:
    return [Violation("emulator", e) for e in out.emulator_errors]


INVARIANTS: tuple[Callable[[RunOutput], list[Violation]], ...] = (crash, record, verdicts, silent_end, exit_status,
                                                                   outage, emulator)


def check(out: RunOutput) -> list[Violation]:
    """Every invariant's violations for one run, in the order of ``INVARIANTS``."""
    return [v for inv in INVARIANTS for v in inv(out)]


def cycle_counts(out: RunOutput) -> tuple[int, int]:
    """(judged, unjudged) cycles of the run's session (0, 0 without one)."""
    cycles = (out.session or {}).get("cycles") or []
    judged = sum(c.get("verdict") in JUDGED for c in cycles)
    return judged, len(cycles) - judged
