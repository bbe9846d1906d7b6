"""One session of the game, without any drawing: source -> tracker -> calibration -> exercise.

``SessionRunner.advance_to(t)`` pulls every sample up to game time ``t`` (s since the
source's first sample) from the source (``game.feeds.PacedFeed``; a live source: what it
has now, ``game.feeds.LiveFeed``), pushes it into the tracker (from
``tracking.state.make_tracker``; the game never names a tracking method) and hands each
published ``TrackingState`` to the calibration, then to the exercise. Drawing reads the
runner and never changes it. In simulation, the source's ``truth`` (if any) is recorded
beside the estimates (CSV columns, the truth label of each cycle), never used by the game.

Times in s, positions in m (robot frame R).
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from game import difficulty as diff
from game import session as sess
from game.calibration_phase import Calibration
from game.events import GameEventSink
from game.exercise import CycleResult, Exercise, arm_length_estimate, session_path
from game.feeds import feed_for, outage_states, refused_state
from game.i18n import _, number
from game.settings import resolve_device_values
from tracking.hal import HasTruth, StreamState
from tracking.state import DEVICE_LOST, FLAG_MESSAGES, STREAM_REFUSED, Tracker, TrackingState, make_tracker
from tracking.truth.cycles import rule_cycle


def path_centre_from_info(info) -> np.ndarray | None:
    """The path centre measured at set-up, if the source reports it
    (``params`` ``path_centre_x_m``, ``path_centre_y_m``, ``path_centre_z_m``)."""
    keys = ("path_centre_x_m", "path_centre_y_m", "path_centre_z_m")
    if all(k in info.params for k in keys):
        return np.array([info.params[k] for k in keys], dtype=float)
    return None


# what session.json says until the session is closed (``SessionRunner.write_record``)
STOPPED_IN_CALIBRATION = "the game stopped during calibration"
STOPPED_BEFORE_FIRST_CYCLE = "the game stopped during play, before the first cycle was judged"
STOPPED_AFTER_CYCLE = "the game stopped during play, after cycle"


# -- how play ends ------------------------------------------------------------------------

class PlayEnd(Protocol):
    """When play ends. ``open_ended``: the player sees no cycle count or time left.
    ``short_of_plan``: why play ending now, with the source out of samples before
    ``done``, falls short of what was planned (session.json's ``reason``, ``complete:
    false``), or None when the source's end is a planned end of play."""

    open_ended: bool

    def done(self, exercise: Exercise) -> bool: ...

    def short_of_plan(self, exercise: Exercise) -> str | None: ...


def source_ended_reason(played_s: float, planned_s: float) -> str:
    """session.json's reason for a source that ran out after ``played_s`` of the planned
    ``planned_s`` s of play, in the session's language."""
    return _("the source ended after {played} s of the planned {planned} s of play").format(
        played=number(played_s, 1), planned=number(planned_s, 1))


class LevelEnd:
    """Play ends with the level: its number of cycles or its duration."""

    open_ended = False

    def done(self, exercise: Exercise) -> bool:
        return exercise.finished()

    def short_of_plan(self, exercise: Exercise) -> str | None:
        level = exercise.level
        if level.duration is None and level.cycles is None:
            return None  # an endless level plans no end
        if level.duration is not None:
            return source_ended_reason(exercise.elapsed(), level.duration)
        return _("the source ended after {played} s of play, after {done} of the level's {cycles} cycles").format(
            played=number(exercise.elapsed(), 1), done=len(exercise.results), cycles=level.cycles)


@dataclass(frozen=True)
class PlayFor:
    """Play ends after ``seconds`` s of play (after calibration), whatever the level says."""

    seconds: float
    open_ended = True

    def done(self, exercise: Exercise) -> bool:
        return exercise.elapsed() >= self.seconds

    def short_of_plan(self, exercise: Exercise) -> str | None:
        return source_ended_reason(exercise.elapsed(), self.seconds)


class UntilSourceEnds:
    """Play goes on until the source has no more samples (a scripted virtual patient's
    whole session sets the session's length)."""

    open_ended = True

    def done(self, exercise: Exercise) -> bool:
        return False

    def short_of_plan(self, exercise: Exercise) -> str | None:
        return None


@dataclass(frozen=True)
class UpToSourceEnd:
    """Play ends with ``end`` or with the source, whichever comes first, and both are
    planned: a replay plays what was recorded, so a recording shorter than the play
    length asked for ends play as planned; a live device ends its session by its
    session-end marker, as the player may end play (docs/game.md). A live device lost
    longer than its maximum outage ends the session for that fault all the same
    (``SessionRunner.fault``)."""

    end: PlayEnd

    @property
    def open_ended(self) -> bool:
        return self.end.open_ended

    def done(self, exercise: Exercise) -> bool:
        return self.end.done(exercise)

    def short_of_plan(self, exercise: Exercise) -> str | None:
        return None


# -- the session ----------------------------------------------------------------------------

class SessionRunner:
    """source: a sensor source (its ``truth``, if any, is recorded beside the estimates).
    settings: PatientSettings. level: tracking.level.Level.
    out_dir: where tracking.csv and session.json go (None: nothing written).
    tracker: an already made tracker (tests); default ``make_tracker(source.info, config)`` with
    the config of ``settings.tracker_config(source.info)``.
    end: when play ends (``LevelEnd`` (default), ``PlayFor``, ``UntilSourceEnds``).
    judge_factory: (path, settings) -> judge, default the compensation judge.
    source_meta: what to record about the source (kind, subject, profile, seed).
    game_events: where the game's events go (``game.events``; live play: the LSL
    ``rehab-game-events`` outlet), or None.
    The samples come through ``feed_for(source)``: polled when the source is live."""

    def __init__(self, source: HasTruth, settings, level, out_dir: str | Path | None = None,
                 tracker: Tracker | None = None, judge_factory=None, source_meta: dict | None = None,
                 hold_s: float | None = None, path_centre=None, end: PlayEnd = LevelEnd(),
                 game_events: GameEventSink | None = None):
        self.source = source
        self.info = source.info
        # what the therapist left open comes from the device (cuff_to_palm_m); recorded as used
        self.settings = resolve_device_values(settings, self.info)
        self.level = level
        self.tracker = tracker if tracker is not None else make_tracker(self.info, settings.tracker_config(self.info))
        self.judge_factory = judge_factory
        self.end = end
        self.path_centre = path_centre_from_info(self.info) if path_centre is None else np.asarray(path_centre)
        self.source_meta = dict(source_meta or {})
        self.truth = source.truth
        self.feed = feed_for(source, self.tracker.guard)
        self.state: TrackingState | None = None
        nominal = None if self.info.nominal_shoulder is None else np.asarray(self.info.nominal_shoulder)
        self.calibration = Calibration(nominal, arm_side=self.info.arm_side,
                                       **({} if hold_s is None else {"hold_s": hold_s}))
        self.exercise: Exercise | None = None
        self.events: list[tuple[str, Any]] = []  # ("verdict", CycleResult), ("play", t), ... since last read
        self.out_dir = None if out_dir is None else Path(out_dir)
        self.log = None if self.out_dir is None else sess.TrackingLog(self.out_dir / sess.CSV_NAME)
        self.t_game = 0.0
        self.t_play: float | None = None
        self.screens: list[dict] = []
        self.audio_cues: list[dict] = []  # the cues played (game.audio.AudioFeedback's log)
        self.created = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        self._truth_cache = None
        self.game_events = game_events
        self._warning = False
        self._stream_events_sent = 0
        self.record_errors: list[str] = []  # the session files close() could not write ("<file>: <error>")
        # the record on disk from the start: whatever ends the game, the folder says what it got to
        self.write_record(STOPPED_IN_CALIBRATION)

    # -- phases --------------------------------------------------------------------------
    @property
    def phase(self) -> str:
        if self.exercise is None:
            return "calibration"
        return "done" if self.finished else "play"

    @property
    def exhausted(self) -> bool:
        """The source has no more samples."""
        return self.feed.exhausted

    @property
    def t_first(self) -> float | None:
        """The first sample's time on the source's clock, s (game time 0)."""
        return self.feed.t_first

    @property
    def finished(self) -> bool:
        return self.exhausted or self._play_done()

    @property
    def fault(self) -> str | None:
        """Why the source ended for a fault (a live device lost longer than its maximum
        outage), None while it runs or when it ended normally."""
        return self.feed.end_reason if self.feed.exhausted else None

    def _play_done(self) -> bool:
        return self.exercise is not None and self.end.done(self.exercise)

    def start_play(self) -> None:
        """Calibration done: build the session's path and the exercise."""
        nominal = self.calibration.nominal
        if nominal is None:
            raise ValueError("SessionRunner.start_play: the nominal shoulder position is not set (calibrate first)")
        # without a measured path centre the path is placed from the shoulder, scaled by the arm
        arm = arm_length_estimate(self.settings, self.info) if self.path_centre is None else None
        path = session_path(self.level, nominal, self.info.arm_side, self.path_centre, arm)
        self.exercise = Exercise(self.level, path, self.settings, judge_factory=self.judge_factory)
        self.t_play = self.t_game
        self.events.append(("play", self.t_game))
        t = None if self.state is None else self.state.t
        self._publish("calibration-done", t, nominal_x=float(nominal[0]), nominal_y=float(nominal[1]),
                      nominal_z=float(nominal[2]))
        self._publish("cycle-start", t, cycle=1)
        self.write_record(STOPPED_BEFORE_FIRST_CYCLE)

    def _publish(self, kind: str, t: float | None, **fields) -> None:
        if self.game_events is not None:
            self.game_events.publish(kind, t, **fields)

    # -- time ----------------------------------------------------------------------------
    def advance_to(self, t_game: float) -> None:
        """Consume the samples up to game time t_game (s since the first sample), or, from
        a live source, what it has now; stop at the end of play."""
        self.t_game = t_game
        took = False
        for s in self.feed.take(t_game):  # a live feed gives the guard the streams' events first
            took = True
            gap = self.feed.outage_before(s)
            for lost in [] if gap is None or self.state is None else outage_states(max(gap[0], self.state.t), gap[1]):
                self._on_state(lost)
            st = self.tracker.push(s)
            if st is not None:
                self._on_state(self._retimed(st))
            if self._play_done():
                break
        else:  # all that came: say which live streams were lost or recovered meanwhile
            if took:
                self._say_refused(t_game)
            events = self.stream_events()
            for e in events[self._stream_events_sent:]:
                self._publish("stream-lost" if e["status"] == "lost" else "stream-recovered", e["t"],
                              stream=e["stream"])
            self._stream_events_sent = len(events)

    def _say_refused(self, t_game: float) -> None:
        """Samples came but the tracker has published nothing for longer than a stream's
        lost timeout because the guard refused every one of them (absurd stamps or values
        on every stream left): publish a ``stream_refused`` state now (``refused_state``),
        so that the HUD says which stream is refused and why instead of showing the last
        state, and nothing is judged meanwhile."""
        guard = self.tracker.guard
        t = self.feed.clock_now(t_game)
        if t is None:
            return
        refused = guard.refusing(t)
        t -= guard.clock_shift  # the session's clock (``_retimed``)
        last = self.state
        if refused and (last is None or t - last.t > guard.lost_timeout_s
                        or (STREAM_REFUSED in last.flags and t > last.t)):  # then one a game step
            self._on_state(refused_state(t, refused, guard.identity_flags()))

    def _retimed(self, st: TrackingState) -> TrackingState:
        """The state on the session's clock: after a clock jump the guard confirmed (the
        tracker's states carry the new clock) its time less the jumps
        (``StreamGuard.clock_shift``), so that calibration, play time, a level's duration,
        the cycles and tracking.csv go on where they were instead of jumping with it."""
        shift = self.tracker.guard.clock_shift
        return st if shift == 0.0 else dataclasses.replace(st, t=st.t - shift)

    def _on_state(self, st: TrackingState) -> None:
        nominal = self.calibration.nominal
        if nominal is not None and (st.nominal_shoulder is None or not np.array_equal(st.nominal_shoulder, nominal)):
            st = dataclasses.replace(st, nominal_shoulder=nominal)
        self.state = st
        if self.exercise is None:
            self.calibration.update(st)
            if self.calibration.done:
                self.start_play()
            cycle = 0
        else:
            for r in self.exercise.update(st):
                r = self._label(r)
                self.events.append(("verdict", r))
                self._publish("cycle-verdict", r.t_end, cycle=r.index, verdict=r.verdict,
                              fraction_outside=float(r.fraction_outside), max_displacement_m=float(r.max_displacement_m),
                              t_start=float(r.t_start), t_end=float(r.t_end))
                self._publish("cycle-start", r.t_end, cycle=r.index + 1)
                self.write_record(f"{STOPPED_AFTER_CYCLE} {r.index}")
            cycle = len(self.exercise.results) + 1
        fb = self.exercise.feedback if self.exercise is not None else None
        if bool(fb and fb.warning) != self._warning:
            self._warning = not self._warning
            self._publish("warning-on" if self._warning else "warning-off", st.t)
        if self.log is not None:
            d = st.shoulder_displacement if st.usable else None
            tol = self.settings.tolerance_m
            self.log.add(st, d, inside=(d is None or d <= tol), warning=bool(fb and fb.warning),
                         cycle=cycle, truth_shoulder=self._truth_at(st.t))

    def _truth_at(self, t: float) -> np.ndarray | None:
        if self.truth is None:
            return None
        if self._truth_cache is None or len(self._truth_cache[0]) != len(self.truth.t):  # a live truth grows
            self._truth_cache = (np.asarray(self.truth.t), np.asarray(self.truth.shoulder))
        tt, sh = self._truth_cache
        i = int(np.searchsorted(tt, t))
        if i <= 0:
            return sh[0]
        if i >= len(tt):
            return sh[-1]
        w = (t - tt[i - 1]) / (tt[i] - tt[i - 1])
        return sh[i - 1] + w * (sh[i] - sh[i - 1])

    def _label(self, r: CycleResult) -> CycleResult:
        """The cycle with its truth: the scripted truth cycle it overlaps, or, for a truth
        without a cycle table (the live patient), the therapist's rule on the true shoulder
        over the cycle's time with the session's thresholds."""
        if self.truth is None:
            return r
        if self.truth.cycles:
            c = sess.match_truth(r.t_start, r.t_end, self.truth.cycles)
        else:
            t = np.asarray(self.truth.t)
            d = np.linalg.norm(np.asarray(self.truth.shoulder) - np.asarray(self.truth.nominal_shoulder), axis=1)
            c = rule_cycle(r.index, t, d, r.t_start, r.t_end, self.settings.tolerance_m,
                           self.settings.fraction_outside)
        if c is None:
            return r
        labelled = self.exercise.with_truth(r, c)
        self.exercise.results[-1 if self.exercise.results[-1] is r else self.exercise.results.index(r)] = labelled
        return labelled

    def pop_events(self) -> list[tuple[str, Any]]:
        ev, self.events = self.events, []
        return ev

    # -- the record ------------------------------------------------------------------------
    def write_record(self, reason: str) -> None:
        """Rewrite session.json (atomically) as it stands, ``complete: false`` with
        ``reason``: what it says if the game stops before ``close`` (a crash, the display
        lost). Written when the session starts, when play starts and after every cycle."""
        if self.out_dir is not None:
            sess.write_json_atomic(self.out_dir / sess.JSON_NAME, self.summary(complete=False, reason=reason))

    def summary(self, complete: bool = True, reason: str | None = None) -> dict:
        """The content of session.json. complete: the session ended as the game meant it to
        (play over, or ended by the player in play); otherwise ``reason`` says how it was
        cut short, and the difficulty stays. A session without cycles says why
        (``game.session.no_cycles_reason``) when no other reason is given."""
        ex = self.exercise
        cycles = [r.to_dict() for r in ex.results] if ex is not None else []
        rate = diff.success_rate(cycles)
        before = int(self.settings.difficulty)
        after = diff.next_difficulty(before, rate, self.settings.difficulty_override) if complete else before
        data = {
            "format": sess.FORMAT,
            "created": self.created,
            "patient": self.settings.name,
            "settings": self.settings.to_dict(),
            "warning_delay_s": None if ex is None else ex.feedback.allowed_s,  # what the screen said
            "level": {"name": self.level.name, "title": self.level.title, "kind": self.level.kind,
                      "file": self.level.source, "cycle_time_s": self.level.cycle_time,
                      "target_cycle_s": None if ex is None else ex.target_cycle_s,
                      "path_band_m": None if ex is None else ex.band},
            "source": {**self.source_meta, "info": self.info.to_dict()},
            "nominal_shoulder": None if self.calibration.nominal is None else self.calibration.nominal.tolist(),
            "calibration_s": self.t_play,
            "calibration": self.calibration_record(),
            "body_calibration": None if self.state is None or self.state.body_calibration is None else self.state.body_calibration.to_dict(),
            "duration_s": 0.0 if ex is None else ex.elapsed(),
            "cycles": cycles,
            "counts": sess.counts(cycles),
            "score": 0 if ex is None else ex.score,
            "success_rate": rate,
            "difficulty": {"before": before, "after": after, "override": self.settings.difficulty_override},
            "screens": self.screens,
            "audio_cues": self.audio_cues,
            "stream_events": self.stream_events(),
            "stream_guard": self.tracker.guard.summary(),
            "clock": self.clock_record(),
            "complete": complete,
            "reason": reason,
        }
        if reason is None:
            data["reason"] = sess.no_cycles_reason(data)
        return data

    def calibration_record(self) -> dict:
        """How far the calibration got: step ("hold", "move", "done", "implausible",
        "expired"), progress 0..1, s spent holding still / moving (step 2), s of calibration
        without device outages and its bound, the last tracker status."""
        c = self.calibration
        held = 0.0 if c.t_start is None else ((c.t_move if c.t_move is not None else c.t_last) - c.t_start)
        return {"step": c.step, "progress": float(c.progress), "hold_s": float(held), "move_s": float(c.moving_s),
                "elapsed_s": float(c.elapsed_s), "max_s": float(c.max_s),
                "states": c.t_start is not None, "problem": c.problem,
                "nominal_from_device": c.nominal_from_device is not None,
                "last_status": None if self.state is None else self.state.status}

    def stream_events(self) -> list[dict]:
        """The live source's stream transitions (``tracking.hal.StreamStatus``: t s on the
        samples' clock, stream key, "ok"/"lost", and for a (re)connection the outlet's
        ``identity``: name, source_id, hostname, device_session, uid), [] for other sources."""
        return [{"t": float(e.t), "stream": str(e.stream), "status": str(e.status),
                 **({} if e.identity is None else {"identity": dataclasses.asdict(e.identity)})}
                for e in self.feed.stream_events()]

    def clock_record(self) -> dict | None:
        """A live source's clocks, so that the raw LSL time stamps can be recovered:
        ``origin_local_s`` (local_clock() of the session's time 0) and ``offsets``
        [{t_local_s, stream, offset_s}] (raw stamp = t + origin_local_s - offset_s); None
        for other sources."""
        return self.feed.clock_record()

    def stream_problems(self) -> list[str]:
        """HUD messages for live streams that are lost now ("IMU sensor lost", the
        tracker's wording, then "device lost, reconnecting"), [] when all are fine or the
        source is not live."""
        lost = [FLAG_MESSAGES.get(f"{k.split('_')[0]}_lost", f"{k} stream lost")
                for k, v in self.feed.health().items() if v is StreamState.LOST]
        return lost + [FLAG_MESSAGES[DEVICE_LOST]] if lost else []

    def close(self, reason: str | None = None) -> dict:
        """Write session.json (and flush tracking.csv); returns the summary. reason: how
        the session was cut short (``complete: false``), None when it ended normally;
        a live source that ended for a fault (the device lost too long) gives its own, and
        a source that ran out before the planned play (``PlayEnd.short_of_plan``) says so.
        Never raises for a file that cannot be written (a full disk): what was judged is
        in the summary returned, and ``record_errors`` says which file was not written."""
        if reason is None:
            reason = self.fault
        if reason is None and self.exhausted and self.exercise is not None and not self._play_done():
            reason = self.end.short_of_plan(self.exercise)  # the source ran out before the planned play
        data = self.summary(complete=reason is None, reason=reason)
        if self.log is not None:
            try:
                self.log.close()
            except OSError as exc:
                self.record_errors.append(f"{sess.CSV_NAME}: {exc}")
        if self.out_dir is not None:
            try:
                sess.write_json_atomic(self.out_dir / sess.JSON_NAME, data)
            except OSError as exc:
                self.record_errors.append(f"{sess.JSON_NAME}: {exc}")
        try:
            self.source.close()
        except Exception:  # a source failing to close must not lose the session
            pass
        return data

