"""The invariants every chaos run must keep, as pure functions over what the run left
(``chaos.output.RunOutput``): each returns the ``Violation``s it finds, none when it holds.

- ``crash``: the game ended by itself (no hang, no signal) without a traceback on stderr
  or in the session's error.log (where the game keeps an error that ended the session),
  and with exit status 0 unless the schedule holds a fault that breaks the device for good
  (a clock jumped by 1e9 s and never back): every other fault is one a session outlasts
  (the sessions are shorter than the 120 s a stream may be lost), so a non-zero exit
  ("error: array must not contain infs or NaNs") is the game giving up on it (a device
  outage longer than ``MAX_OUTAGE_S`` may end it too);
- ``record``: there is a session.json, of the session format;
- ``verdicts``: no judged cycle (proper or compensatory) disagrees with the truth label
  of its cycle (proper or compensatory; transition cycles and cycles without a truth
  are not compared): in simulation the label session.json keeps beside each verdict
  (``truth_label``), live the one behaviour the device played all session;
- ``silent_end``: a session with less play than planned says ``complete: false`` and a
  ``reason``; a session cut short always gives a reason;
- ``exit_status``: the exit status says how the session ended: 0 for a complete one,
  non-zero for one cut short (issue 11: ``play`` exits non-zero when a fault ended it);
- ``foreign``: a live game never tracks or judges a foreign device's data: while a stream
  is connected to an outlet other than the one it first connected to (the pinned device;
  session.json's ``stream_events`` say who each connection is, ``identity``), every
  tracking state is "lost" (after ``FOREIGN_GRACE_S``: the game waits for its device) and
  no cycle is judged;
- ``outage``: a live session outlasts every device outage shorter than the longest the
  game waits for (``MAX_OUTAGE_S``, issue 11): after the device was off, stopped or
  replaced for less than that, the session still plays its whole length;
- ``emulator``: no emulator process failed by itself (a traceback, an exit it was not
  asked for): a harness failure, reported so that no run passes on a dead device.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

from chaos.output import RunOutput
from tracking.stream_guard import MAX_OUTAGE_S  # the longest device outage a live session waits through

FORMAT = "rehab-game-session/1"
JUDGED = ("proper", "compensatory")
PLAY_TOLERANCE_S = 1.0  # play may end this much before the planned length and still be whole
FOREIGN_GRACE_S = 1.0   # s after a foreign connection a tracker may still track (its device's last samples)
IDENTITY_FIELDS = ("name", "source_id", "hostname", "device_session")  # not uid: new on every restart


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
        found.append(Violation("crash", f"traceback: {last_line(out.stderr)}"))
    elif "Traceback (most recent call last)" in out.error_log:
        found.append(Violation("crash", f"an error ended the session: {last_line(out.error_log)}"))
    elif out.returncode is not None and out.returncode > 0 and not may_end(out):
        found.append(Violation("crash", f"exit status {out.returncode} under faults it should outlast: "
                                        f"{last_line(out.stderr)}"))
    return found


def may_end(out: RunOutput) -> bool:
    """Whether the run met a fault a session may end for: one that never ends, or a device
    outage longer than the game waits for."""
    return bool(out.lasting_faults) or any(length >= MAX_OUTAGE_S for _, length in out.outages)


def last_line(text: str) -> str:
    """The last non-empty line of a process's output (its error), shortened."""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return lines[-1][:200] if lines else "(no output on stderr)"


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


def foreign_periods(events: list[dict]) -> list[tuple[str, float, float, str]]:
    """(stream, t_from, t_to s, who) for each time a stream was connected to another outlet
    than the first one it connected to; ``events``: session.json's stream_events in their
    order (a connection lasts until the stream's next event; the last one to +inf)."""
    pinned: dict[str, tuple] = {}
    open_: dict[str, tuple[float, str]] = {}
    periods = []
    for e in events:
        stream, t = str(e.get("stream")), float(e.get("t", 0.0))
        if stream in open_:
            t0, who = open_.pop(stream)
            periods.append((stream, t0, t, who))
        ident = e.get("identity")
        if e.get("status") == "ok" and isinstance(ident, dict):
            key = tuple(ident.get(k) for k in IDENTITY_FIELDS)
            if pinned.setdefault(stream, key) != key:
                open_[stream] = (t, ", ".join(f"{k} {v}" for k, v, w in zip(IDENTITY_FIELDS, key, pinned[stream])
                                              if v != w))
    periods += [(stream, t0, math.inf, who) for stream, (t0, who) in open_.items()]
    return periods


def foreign(out: RunOutput) -> list[Violation]:
    periods = foreign_periods((out.session or {}).get("stream_events") or [])
    tracked: set[float] = set()
    judged: set[int] = set()
    for _, t0, t1, _ in periods:
        tracked |= {t for t, status in out.states if t0 + FOREIGN_GRACE_S <= t < t1 and status != "lost"}
        judged |= {c.get("index") for c in out.session.get("cycles") or [] if c.get("verdict") in JUDGED
                   and min(t1, c.get("t_end", 0.0)) - max(t0, c.get("t_start", 0.0)) > 0.0}
    if not (tracked or judged):
        return []
    whom = "; ".join(dict.fromkeys(f"{who} from {t0:.1f} s" for _, t0, _, who in periods))
    return [Violation("foreign", f"tracked another device: {len(tracked)} states not lost, {len(judged)} cycles "
                                 f"judged while connected to {whom}")]


def outage(out: RunOutput) -> list[Violation]:
    s = out.session
    if s is None or not out.outages or may_end(out):
        return []
    played = s.get("duration_s") if isinstance(s.get("duration_s"), (int, float)) else 0.0
    if s.get("complete") is not False and played >= out.planned_play_s - PLAY_TOLERANCE_S:
        return []
    how = f"complete: false ({s.get('reason')})" if s.get("complete") is False else \
        f"{played:.1f} s of the planned {out.planned_play_s:g} s played"
    return [Violation("outage", f"the session ended short, {how}, after device outages it must outlast: "
                                + "; ".join(what for what, _ in out.outages))]


def emulator(out: RunOutput) -> list[Violation]:
    return [Violation("emulator", e) for e in out.emulator_errors]


INVARIANTS: tuple[Callable[[RunOutput], list[Violation]], ...] = (crash, record, verdicts, silent_end, exit_status,
                                                                   foreign, outage, emulator)


def check(out: RunOutput) -> list[Violation]:
    """Every invariant's violations for one run, in the order of ``INVARIANTS``."""
    return [v for inv in INVARIANTS for v in inv(out)]


def cycle_counts(out: RunOutput) -> tuple[int, int]:
    """(judged, unjudged) cycles of the run's session (0, 0 without one)."""
    cycles = (out.session or {}).get("cycles") or []
    judged = sum(c.get("verdict") in JUDGED for c in cycles)
    return judged, len(cycles) - judged
