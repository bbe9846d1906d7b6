"""Issue 11, the stream guard's cases: a silent robot, a stray time stamp, an absurd finite
value and silent optical streams, each through the public entry points (tracker factory,
session runner, the play command)."""
import dataclasses
import json
import math

import numpy as np
import pytest

from tracking.hal import DeviceIdentity, ImuSample, RobotSample, StreamState, StreamStatus
from tracking.sim.analytic_arm import synthetic_session
from tracking.state import make_tracker


# -- 1. the robot silent for 2 s or more while the IMU keeps sending ---------------------------
def test_the_hand_trail_keeps_its_shape_when_the_hand_is_gone_for_longer_than_the_trail():
    from game import hud
    from game.exercise import TRAIL_S, Exercise, session_path
    from game.settings import PatientSettings
    from tracking.level import load_level
    from tracking.state import OK, TrackingState

    level = load_level("rectangle")
    nominal = np.array([0.05, -0.15, 0.92])
    ex = Exercise(level, session_path(level, nominal, "right"), PatientSettings())
    hand = nominal + [0.0, 0.35, -0.2]
    for k in range(25):
        ex.update(TrackingState(k / 25, nominal, hand - [0, 0.2, 0], hand, nominal, status=OK))
    for k in range(1, int((TRAIL_S + 0.5) * 25)):  # robot lost: no hand, no elbow
        ex.update(TrackingState(1.0 + k / 25, None, None, None, nominal, status="degraded", flags=("robot_lost",)))
    trail = ex.trail()
    assert trail.shape == (0, 3)
    assert hud.smooth_trail(trail)[:, :2].shape == (0, 2)  # what the play scene draws


@pytest.mark.slow
def test_a_robot_sending_nan_for_3_s_does_not_crash_a_headless_session(tmp_path, no_report):
    import main

    faults = tmp_path / "faults.toml"
    faults.write_text('[[fault]]\nkind = "nan"\nstream = "robot"\nstart = 30.0\nduration = 3.0\n')
    out = tmp_path / "out"
    assert main.main(["play", "--headless", "--exercise", "rectangle", "--subject", "S1", "--profile", "proper",
                      "--duration", "30", "--out", str(out), "--screenshot-every", "0.5", "--faults",
                      str(faults)]) == 0
    data = json.loads((out / "session.json").read_text())
    assert data["complete"] and len(data["cycles"]) >= 3
    assert data["stream_guard"]["refused"]["robot"]["invalid_sample"] >= 70  # 3 s at 25 Hz


# -- 4. one bad time stamp must not hold back the rest of the session ------------------------
class _Restamped:
    """A source whose one sample (the first of ``stream`` at or after ``at`` s) gets the
    stamp ``stamp`` (absolute) or its own plus ``shift``; samples otherwise unchanged."""

    def __init__(self, source, stream, at, stamp=None, shift=None):
        self.inner, self.info, self.truth = source, source.info, source.truth
        self.stream, self.at, self.stamp, self.shift = stream, at, stamp, shift

    def __iter__(self):
        done = False
        for s in self.inner:
            if not done and s.stream == self.stream and s.t >= self.at:
                done = True
                s = dataclasses.replace(s, t=self.stamp if self.stamp is not None else s.t + self.shift)
            yield s

    def close(self):
        self.inner.close()


def _play(source, seconds=40.0, step=0.05):
    from game.runner import PlayFor, SessionRunner
    from game.settings import PatientSettings
    from tracking.level import load_level

    r = SessionRunner(source, PatientSettings(), load_level("rectangle"), end=PlayFor(seconds))
    t = 0.0
    while not r.finished and t < 400.0:  # bounded: a held-back source never finishes
        t += step
        r.advance_to(t)
    return r


@pytest.mark.slow
@pytest.mark.parametrize("stamp, shift", [(math.inf, None), (None, 1e9), (None, -1e9)])
def test_one_bad_stamp_is_refused_and_the_session_plays_on(stamp, shift):
    from tracking.sim.source import SimulatedSource

    src = SimulatedSource("S1", "proper", level="rectangle", seed=2, duration=70.0)
    r = _play(_Restamped(src, "robot", 15.0, stamp, shift))
    assert r.exhausted or r.finished
    data = r.close()
    assert len(data["cycles"]) >= 3  # about 40 s of play at the level's pace
    assert sum(data["stream_guard"]["refused"]["robot"].values()) == 1


def test_a_stray_stamp_is_neither_held_back_nor_used_by_a_paced_replay():
    from game.runner import feed_for

    info, samples, _ = synthetic_session(3.0, seed=1)
    i_rob = next(i for i, s in enumerate(samples) if isinstance(s, RobotSample) and s.t >= 1.0)
    i_imu = next(i for i, s in enumerate(samples) if isinstance(s, ImuSample) and s.t >= 1.5)
    bad = list(samples)
    bad[i_rob] = dataclasses.replace(bad[i_rob], t=math.inf)
    bad[i_imu] = dataclasses.replace(bad[i_imu], t=bad[i_imu].t + 1e9)

    class Iterated:
        def __init__(self):
            self.info, self.truth = info, None

        def __iter__(self):
            return iter(bad)

        def close(self):
            pass

    tracker = make_tracker(info, None, "conventional")
    feed = feed_for(Iterated(), tracker.guard)
    states = [st for s in feed.take(2.5) if (st := tracker.push(s)) is not None]
    t_last = max(s.t for s in samples if isinstance(s, RobotSample) and s.t - samples[0].t <= 2.5)
    assert states[-1].t == t_last  # everything up to the game time came
    assert all(math.isfinite(s.t) and s.t < 3.0 for s in states)
    assert any("invalid_sample" in s.flags for s in states if 1.0 < s.t < 2.0)
    assert any("time_jump" in s.flags for s in states if 1.5 < s.t < 2.5)


# -- 5. a finite absurd value ------------------------------------------------------------------
@pytest.mark.parametrize("method", ["default", "published", "conventional"])
def test_an_absurd_finite_value_is_refused_by_plausibility_naming_the_stream(method):
    info, samples, _ = synthetic_session(30.0, seed=3)
    tracker = make_tracker(info, None, method)
    states = []
    for s in samples:
        if isinstance(s, ImuSample) and 12.0 <= s.t < 12.01:
            s = ImuSample(s.t, np.array([1e300, 0.0, 0.0]), s.acc)
        if isinstance(s, RobotSample) and 20.0 <= s.t < 20.04:
            s = dataclasses.replace(s, elbow=np.array([0.0, 1e300, 0.0]))
        if (st := tracker.push(s)) is not None:
            states.append(st)
            for v in (st.shoulder, st.elbow, st.hand):
                assert v is None or np.isfinite(v).all()
    assert states[-1].t > 29.0
    near_imu = [s for s in states if 12.0 < s.t < 12.9]
    near_robot = [s for s in states if 20.0 < s.t < 20.9]
    assert near_imu and all("invalid_sample" in s.flags for s in near_imu)
    assert any(m.startswith("invalid sensor sample rejected: imu: gyr = 1e+300") for m in near_imu[0].messages())
    assert near_robot and any("robot: elbow = 1e+300" in m for m in near_robot[0].messages())
    assert "invalid_sample" not in states[-1].flags


# -- the optical tracker: the same loss handling ---------------------------------------------
@pytest.fixture(scope="module")
def exo_run():
    from tracking.sim.exo_source import SimulatedExoSource

    src = SimulatedExoSource("COMB", "S1", samples=60)  # 0.9 s at 66.6 Hz
    samples = list(src)
    yield src.info, samples
    src.close()


@pytest.mark.parametrize("silent, flag", [("camera_r1", "camera_lost"), ("exo", "exo_lost")])
def test_the_optical_tracker_says_which_stream_is_silent_and_judges_nothing_meanwhile(exo_run, silent, flag):
    from tracking.hal import stream_key

    info, samples = exo_run
    tracker = make_tracker(info)
    kept = [s for s in samples if not (stream_key(s) == silent and s.t >= 0.3)]
    states = [st for s in kept if (st := tracker.push(s)) is not None]
    tracker.close()
    before = [s for s in states if s.t < 0.3]
    late = [s for s in states if s.t > 0.65]
    assert before and not any(flag in s.flags for s in before)
    assert late and all(flag in s.flags and s.status == "lost" and not s.usable for s in late)
    assert len(late) >= 10  # it keeps publishing at about the camera rate


# -- device identity through the session runner ----------------------------------------------
class _LiveWithReconnects:
    """A tracking.hal.LiveSource over samples, 0.1 s a poll; a poll that reaches an
    ``(t, stream, identity)`` of ``reconnects`` records its StreamStatus event first, as the
    LSL layer does when a stream reconnects. arrival: each sample's arrival time on the
    local clock (``now``), s; default its stamp."""

    truth = None
    end_reason = None  # ends as a recording does, never for a fault

    def __init__(self, info, samples, reconnects, arrival=None):
        self.info, self.samples, self.i = info, samples, 0
        self.arrival = [s.t for s in samples] if arrival is None else list(arrival)
        self.reconnects = list(reconnects)
        self.events, self.clock_offsets, self.origin = [], [], 0.0
        self._t = self.arrival[0]

    def now(self):
        return self._t

    def poll(self):
        self._t += 0.1
        while self.reconnects and self.reconnects[0][0] <= self._t:
            t, stream, identity = self.reconnects.pop(0)
            self.events.append(StreamStatus(t, stream, StreamState.OK, identity))
        j = self.i
        while j < len(self.samples) and self.arrival[j] <= self._t:
            j += 1
        out, self.i = self.samples[self.i:j], j
        return out

    @property
    def ended(self):
        return self.i >= len(self.samples)

    def health(self):
        return {}

    def __iter__(self):  # pragma: no cover - a live source is polled
        raise AssertionError("iterated a live source")

    def close(self):
        pass


def _play_live(runner, limit_s=60.0):
    """Advance the runner 0.1 s a frame until its live source ends: every state it took."""
    states = []
    t = 0.0
    while not runner.exhausted and t < limit_s:
        t += 0.1
        runner.advance_to(t)
        if runner.state is not None and (not states or runner.state is not states[-1]):
            states.append(runner.state)
    return states


def test_a_foreign_outlet_on_the_robot_stream_is_refused_until_the_pinned_device_returns():
    from game.runner import SessionRunner, UntilSourceEnds
    from game.settings import PatientSettings
    from tracking.level import load_level

    info, samples, _ = synthetic_session(16.0, seed=4)
    device = DeviceIdentity("rehab-robot", "robot-7", "lab-pc", "sess-1", "uid-1")
    foreign = DeviceIdentity("rehab-robot", "robot-7", "visitor-laptop", "sess-9", "uid-2")
    back = dataclasses.replace(device, uid="uid-3")  # the device restarted: a new outlet, the same device
    reconnects = [(0.0, "robot", device), (0.0, "imu", dataclasses.replace(device, name="rehab-imu")),
                  (5.0, "robot", foreign), (10.0, "robot", back)]
    tracker = make_tracker(info, None, "conventional")
    r = SessionRunner(_LiveWithReconnects(info, samples, reconnects), PatientSettings(), load_level("rectangle"),
                      tracker=tracker, end=UntilSourceEnds())
    states = _play_live(r)
    taken = [s for s in states if 5.4 < s.t < 9.9]
    assert taken and all("foreign_device" in s.flags and "robot_lost" in s.flags and not s.usable for s in taken)
    assert any("different device: robot: hostname: 'lab-pc' != 'visitor-laptop'" in m for m in taken[0].messages())
    assert all(s.elbow is None for s in taken)  # nothing of the foreign outlet is used
    after = [s for s in states if s.t > 11.5]
    assert after and not any("foreign_device" in s.flags or "robot_lost" in s.flags for s in after)
    data = r.close()
    assert data["stream_guard"]["refused"]["robot"]["foreign_device"] == pytest.approx(5.0 * 25, abs=2)
    assert data["stream_guard"]["pinned"]["robot"]["hostname"] == "lab-pc"


def test_while_a_foreign_outlet_takes_every_stream_the_refused_state_says_foreign_device():
    """Before: the stream_refused state carried the detail "imu: source_id ..." but not the
    foreign_device flag, so nothing flagged said that a different device was refused."""
    from game.runner import SessionRunner, UntilSourceEnds
    from game.settings import PatientSettings
    from tracking.level import load_level
    from tracking.state import STREAM_REFUSED

    info, samples, _ = synthetic_session(16.0, seed=4)
    robot = DeviceIdentity("rehab-robot", "robot-7", "lab-pc", "sess-1", "uid-1")
    imu = dataclasses.replace(robot, name="rehab-imu", source_id="imu-7")
    reconnects = [(0.0, "robot", robot), (0.0, "imu", imu),
                  (5.0, "robot", dataclasses.replace(robot, source_id="robot-9", uid="uid-2")),
                  (5.0, "imu", dataclasses.replace(imu, source_id="imu-9", uid="uid-3")),
                  (10.0, "robot", dataclasses.replace(robot, uid="uid-4")), (10.0, "imu", dataclasses.replace(imu, uid="uid-5"))]
    tracker = make_tracker(info, None, "conventional")
    r = SessionRunner(_LiveWithReconnects(info, samples, reconnects), PatientSettings(), load_level("rectangle"),
                      tracker=tracker, end=UntilSourceEnds())
    states = _play_live(r)
    refused = [s for s in states if 5.5 < s.t < 9.9 and STREAM_REFUSED in s.flags]
    assert len(refused) >= 30  # one a game frame (0.1 s)
    for s in refused:
        assert "foreign_device" in s.flags and not s.usable and s.elbow is None
        detail = dict(s.flag_details)["foreign_device"]
        assert "source_id: 'robot-7' != 'robot-9'" in detail and "source_id: 'imu-7' != 'imu-9'" in detail
    assert any("different device: " in m for m in refused[-1].messages())
    after = [s for s in states if s.t > 11.5]
    assert after and not any("foreign_device" in s.flags or STREAM_REFUSED in s.flags for s in after)


# -- every stamp of every live stream refused: a "stream refused" state, never judged ----------
def test_a_live_stream_whose_every_stamp_is_refused_shows_stream_refused_and_is_never_judged():
    """Before: from 6 s on every stamp was 60 s ahead of the local clock, so the guard refused
    all of them, the tracker published nothing, and the HUD kept the last (OK) state."""
    from game.i18n import flag_messages
    from game.runner import SessionRunner, UntilSourceEnds
    from game.settings import PatientSettings
    from tracking.level import load_level
    from tracking.state import STREAM_REFUSED

    info, samples, _ = synthetic_session(16.0, seed=4)
    arrival = [s.t for s in samples]
    bad = [dataclasses.replace(s, t=s.t + 60.0) if 6.0 <= s.t < 11.0 else s for s in samples]
    tracker = make_tracker(info, None, "conventional")
    r = SessionRunner(_LiveWithReconnects(info, bad, [], arrival), PatientSettings(), load_level("rectangle"),
                      tracker=tracker, end=UntilSourceEnds())
    states = _play_live(r)
    before = [s for s in states if 5.0 < s.t < 6.0]
    assert before and all(STREAM_REFUSED not in s.flags for s in before)
    during = [s for s in states if 6.5 < s.t < 11.0]
    assert len(during) >= 40  # one a game frame (0.1 s), from the lost timeout on
    assert all(s.flags == (STREAM_REFUSED,) and not s.usable and s.shoulder is None for s in during)
    shown = flag_messages(during[-1])
    assert len(shown) == 1 and shown[0].startswith("sensor stream refused, not judged: ")
    assert "from the local clock" in shown[0] and ("imu:" in shown[0] or "robot:" in shown[0])
    assert {"imu", "robot"} <= {d.split(":")[0] for d in dict(during[-1].flag_details)[STREAM_REFUSED].split("; ")}
    after = [s for s in states if s.t > 11.5]
    assert after and not any(STREAM_REFUSED in s.flags for s in after)  # the stamps fit again: tracked
    assert all(b.t > a.t for a, b in zip(states, states[1:]))  # one clock, the refused states on it


def test_stream_refused_is_untrusted_and_in_german():
    from game.i18n import flag_messages, set_language
    from game.feeds import refused_state
    from tracking.state import STREAM_REFUSED, UNTRUSTED_FLAGS

    assert STREAM_REFUSED in UNTRUSTED_FLAGS
    st = refused_state(3.0, {"imu": "imu: time 63.000 s, +60.000 s from the local clock"})
    set_language("de")
    try:
        (shown,) = flag_messages(st)
        assert shown.startswith("Sensordaten verworfen, nicht gewertet: imu: time 63.000 s")
    finally:
        set_language("en")


# -- a clock that jumps for good: the game re-times, play goes on -------------------------------
def test_a_recording_whose_clock_jumps_by_1e6_s_plays_its_full_duration_and_judges_after_the_jump(tmp_path):
    """Before: the states carried the jumped clock, so a level of 30 s ended at the jump."""
    from game.runner import SessionRunner
    from game.settings import PatientSettings
    from tests.test_game_fakes import ScriptedTracker, scripted
    from tracking.hal import ListSource
    from tracking.level import LEVELS_DIR
    from tracking.stream_guard import Admission

    level_file = tmp_path / "reach30.toml"  # the reaching level, 30 s long
    level_file.write_text((LEVELS_DIR / "reaching.toml").read_text().replace("duration = 120.0", "duration = 30.0"))
    pattern = (0.03, 0.15) * 7  # proper, compensatory, ... (the scripted shoulder's truth)
    source, scripted_tracker, level, t_play = scripted(str(level_file), displacements=pattern, cycle_s=3.0)
    t_jump = t_play + 4.5 * 3.0  # in the middle of cycle 5, for good
    jump = 1e6

    def jumped(t):
        return t + jump if t > t_jump else t

    samples = [dataclasses.replace(s, t=jumped(s.t)) for s in source]
    shoulders = {round(jumped(t), 4): v for t, v in scripted_tracker.shoulders.items()}

    class Guarded(ScriptedTracker):  # a tracker that uses only what its guard admits
        def push(self, s):
            return None if self.guard.admit(s) is Admission.REFUSE else super().push(s)

    tracker = Guarded(shoulders, scripted_tracker.converge_s, scripted_tracker.guard)
    r = SessionRunner(ListSource(source.info, samples), PatientSettings(), level, tracker=tracker, hold_s=0.5)
    t = 0.0
    while not r.finished and t < 120.0:
        t += 0.05
        r.advance_to(t)
    data = r.close()
    assert not r.exhausted  # the level's time ended play, not the recording
    assert data["duration_s"] == pytest.approx(30.0, abs=0.1)
    assert data["stream_guard"]["clock_shift_s"] == pytest.approx(jump, abs=0.05)
    after = [c for c in data["cycles"] if c["t_start"] > t_jump + 0.5]
    assert len(after) >= 4 and all(c["t_end"] < t_play + 31.0 for c in after)  # on the session's clock
    # each verdict is the scripted truth of the reach it covers (found by its middle on the
    # session's clock: the reach k of the pattern began at t_play + 3 k)
    truth = [pattern[int(((c["t_start"] + c["t_end"]) / 2 - t_play) // 3.0)] for c in after]
    assert [c["verdict"] for c in after] == ["proper" if d < 0.1 else "compensatory" for d in truth]


def test_a_live_clock_that_jumps_for_good_is_refused_by_the_local_clock_never_taken_for_a_new_one():
    """Before: the live source's time now was not in the LiveSource protocol, so the guard
    confirmed the jumped clock after 0.5 s and took it (clock_shift 1e6 s)."""
    from game.runner import SessionRunner, UntilSourceEnds
    from game.settings import PatientSettings
    from tracking.level import load_level

    info, samples, _ = synthetic_session(12.0, seed=2)
    arrival = [s.t for s in samples]
    # the robot's clock jumps for good; the IMU goes on, so the tracker goes on publishing
    jumped = [dataclasses.replace(s, t=s.t + 1e6) if s.t > 6.0 and isinstance(s, RobotSample) else s
              for s in samples]
    tracker = make_tracker(info, None, "conventional")
    src = _LiveWithReconnects(info, jumped, [], arrival=arrival)
    r = SessionRunner(src, PatientSettings(), load_level("rectangle"), tracker=tracker, end=UntilSourceEnds())
    states = _play_live(r)
    g = tracker.guard
    assert g.clock_shift == 0.0 and all(s.t < 13.0 for s in states)
    n_after = sum(1 for s in samples if s.t > 6.0 and isinstance(s, RobotSample))
    assert sum(n for (_, flag), n in g.refused.items() if flag == "time_jump") == n_after
    late = [s for s in states if s.t > 6.5]
    assert late and all("robot_lost" in s.flags and "time_jump" in s.flags for s in late)
    assert "from the local clock" in dict(late[-1].flag_details)["time_jump"]


def test_the_live_feed_words_its_device_notices_from_the_guards_decision():
    """One pinning rule: the feed hands the guard each stream event as a poll brings it and
    says "different device" exactly when the guard will refuse the stream."""
    from game.feeds import LiveFeed

    info, samples, _ = synthetic_session(3.0, seed=4)
    device = DeviceIdentity("rehab-robot", "robot-7", "lab-pc", "sess-1", "uid-1")
    foreign = dataclasses.replace(device, hostname="visitor-laptop", uid="uid-2")
    src = _LiveWithReconnects(info, samples, [(0.0, "robot", device), (1.0, "robot", foreign),
                                              (2.0, "robot", dataclasses.replace(device, uid="uid-3"))])
    tracker = make_tracker(info, None, "conventional")
    notices = []
    feed = LiveFeed(src, tracker.guard, notify=notices.append)
    taken = list(feed.take(0.0))
    assert tracker.guard.summary()["pinned"]["robot"]["hostname"] == "lab-pc"  # before any sample was pushed
    refused_foreign = []
    while not feed.exhausted:
        for s in taken:
            tracker.push(s)
        refused_foreign.append(tracker.guard.refused.get(("robot", "foreign_device"), 0))
        taken = list(feed.take(0.0))
    (notice,) = [n for n in notices if "different device" in n]
    assert "at 1.0 s" in notice and "hostname: 'lab-pc' != 'visitor-laptop'" in notice
    assert tracker.guard.refused[("robot", "foreign_device")] == pytest.approx(25, abs=2)
