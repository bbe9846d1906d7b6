"""The seams' protocols (tracking.hal SensorSource / HasTruth / LiveSource, tracking.state
Tracker) hold for every concrete source and tracker: each is used through the protocol's
methods alone, with the numbers they must give."""
import numpy as np
import pytest

from game.feeds import LiveFeed, PacedFeed, feed_for
from game.runner import LevelEnd, PlayFor, UntilSourceEnds
from tracking.stream_guard import StreamGuard
from tracking.tracker_config import TrackerConfig
from tracking.hal import (SAMPLE_TYPES, ImuSample, ListSource, SensorSource, SourceInfo, StreamState, StreamStatus,
                          live_source)
from tracking.sources.faults import APPLY, Fault, FaultKind, FaultySource
from tracking.sources.recorder import LiveTeeSource, TeeSource, record, tee_source
from tracking.sources.replay import ReplaySource
from tracking.sources.synthetic import SyntheticSource, synthetic_info
from tracking.state import TRACKERS, make_tracker


@pytest.fixture
def sim():
    from tracking.sim.source import SimulatedSource

    return SimulatedSource("S1", "proper", seed=1, duration=3.0)


@pytest.fixture
def exo():
    from tracking.sim.exo_source import ExoSimConfig, SimulatedExoSource

    return SimulatedExoSource("COMB", "S1", samples=6, config=ExoSimConfig(parallel_render=False))


def _check_source(src, truth_expected):
    """Iterate through the protocol only: time-ordered samples of hal's types, each stream
    the info names; the truth, when there is one, as SourceTruth describes it."""
    assert isinstance(src, SensorSource) and live_source(src) is None
    samples = list(src)
    assert samples and all(isinstance(s, SAMPLE_TYPES) for s in samples)
    t = [s.t for s in samples]
    assert t == sorted(t)
    assert {s.stream for s in samples} <= set(src.info.rates)
    truth = src.truth
    if truth_expected:
        assert truth is not None and len(truth.t) == len(truth.shoulder) > 1
        assert np.shape(truth.shoulder)[1] == 3 and isinstance(truth.cycles, list)
    else:
        assert truth is None
    src.close()
    src.close()  # idempotent
    return samples


def test_every_iterated_source_is_a_sensor_source_that_says_whether_it_has_truth(sim, exo, tmp_path):
    from tracking.sim.live_patient import LivePatientSource

    info = synthetic_info()
    _check_source(ListSource(info, list(SyntheticSource(0.5, info))), truth_expected=False)
    _check_source(SyntheticSource(0.5, info), truth_expected=False)
    _check_source(exo, truth_expected=True)
    assert exo.truth.shoulder is exo.truth.kin.shoulder
    sim_samples = _check_source(sim, truth_expected=True)
    _check_source(ReplaySource(record(ListSource(sim.info, sim_samples), tmp_path / "rec")["out"]),
                  truth_expected=False)  # a recording without its truth folder
    from tracking.sources.xdf_replay import XdfSource

    record(ListSource(sim.info, sim_samples), tmp_path / "rec.xdf")
    assert len(_check_source(XdfSource(tmp_path / "rec.xdf"), truth_expected=False)) == len(sim_samples)
    live = LivePatientSource("S1", "rectangle", seed=0)
    assert live_source(live) is None
    assert len(live.truth.t) == 0 and live.truth.cycles == []  # the truth grows with the readings
    samples = []
    for s in live:
        samples.append(s)
        if s.t >= 0.5:
            break
    t_imu = [s.t for s in samples if isinstance(s, ImuSample)]
    np.testing.assert_allclose(live.truth.t[:len(t_imu)], t_imu)
    assert live.truth.shoulder.shape == (len(live.truth.t), 3)
    # at rest the true shoulder is near the true nominal one (not the measured one)
    assert np.linalg.norm(live.truth.shoulder - live.truth.nominal_shoulder, axis=1).max() < 0.05
    np.testing.assert_array_equal(live.truth.nominal_shoulder, live.motion.nominal_shoulder)
    live.close()


def test_wrappers_are_sources_of_their_own_with_the_wrapped_truth(sim, tmp_path):
    faulty = FaultySource(sim, [Fault("drop", "imu", 1.0, 2.0)])
    assert faulty.truth is sim.truth and faulty.info is sim.info
    t_imu = sim.arrays().t_imu
    n_imu = sum(isinstance(s, ImuSample) for s in _check_source(faulty, truth_expected=True))
    assert n_imu == len(t_imu) - np.count_nonzero((t_imu >= 1.0) & (t_imu < 2.0)) == len(t_imu) - 100
    again = type(sim)("S1", "proper", seed=1, duration=3.0)
    tee = tee_source(again, tmp_path / "tee")
    assert type(tee) is TeeSource and tee.truth is again.truth
    passed = _check_source(tee, truth_expected=True)
    assert ReplaySource(tmp_path / "tee").counts == {"imu": len(t_imu), "robot": len(sim.arrays().t_robot)}
    assert [s.t for s in ReplaySource(tmp_path / "tee")] == [s.t for s in passed]


class _Live:
    """A tracking.hal.LiveSource over samples: each poll brings the next ``per_poll``."""

    truth = None

    def __init__(self, samples, per_poll):
        self.info, self.samples, self.per_poll, self.i = synthetic_info(), samples, per_poll, 0
        self.events = [StreamStatus(0.0, "imu", StreamState.OK)]
        self.clock_offsets, self.origin = [(5.0, "imu", 0.25)], 4.0

    def now(self):
        return self.samples[max(self.i - 1, 0)].t

    def poll(self):
        out = self.samples[self.i:self.i + self.per_poll]
        self.i += len(out)
        return out

    @property
    def ended(self):
        return self.i >= len(self.samples)

    end_reason = None

    def health(self):
        return {"imu": StreamState.OK}

    def __iter__(self):  # pragma: no cover - a live source is polled
        raise AssertionError("iterated a live source")

    def close(self):
        pass


def test_a_live_source_stays_live_when_recorded_but_not_with_faults(tmp_path):
    samples = [s for s in SyntheticSource(0.3) if isinstance(s, ImuSample)]
    src = _Live(samples, per_poll=7)
    assert live_source(src) is src
    tee = tee_source(src, tmp_path / "live")
    assert isinstance(tee, LiveTeeSource) and live_source(tee) is tee and tee.truth is None
    got = []
    while not tee.ended:
        got += tee.poll()
    assert got == samples and tee.health() == {"imu": "ok"} and tee.events is src.events
    assert (tee.origin, tee.clock_offsets) == (4.0, [(5.0, "imu", 0.25)])
    tee.close()
    assert ReplaySource(tmp_path / "live").counts == {"imu": len(samples)}
    assert live_source(FaultySource(_Live(samples, 7), [])) is None  # polling would bypass the faults


def test_paced_feed_gives_each_sample_once_up_to_the_game_time():
    samples = [ImuSample(10.0 + k / 10, np.zeros(3), np.zeros(3)) for k in range(10)]  # 10.0 .. 10.9 s
    info = SourceInfo("end-effector", "right", {"imu": 10.0})
    feed = feed_for(ListSource(info, samples), StreamGuard(info, TrackerConfig()))
    assert isinstance(feed, PacedFeed)
    first = list(feed.take(0.25))
    assert [round(s.t - 10.0, 6) for s in first] == [0.0, 0.1, 0.2] and feed.t_first == 10.0
    assert list(feed.take(0.25)) == [] and not feed.exhausted  # 10.3 s is held back, not lost
    rest = list(feed.take(5.0))
    assert first + rest == samples and feed.exhausted
    assert feed.stream_events() == [] and feed.health() == {} and feed.clock_record() is None


def test_live_feed_takes_what_the_source_has_whatever_the_game_time():
    samples = [s for s in SyntheticSource(0.2) if isinstance(s, ImuSample)]
    live = _Live(samples, per_poll=5)
    feed = feed_for(live, StreamGuard(live.info, TrackerConfig()))
    assert isinstance(feed, LiveFeed)
    assert list(feed.take(0.0)) == samples[:5] and not feed.exhausted
    while not feed.exhausted:
        list(feed.take(0.0))
    assert feed.health() == {"imu": StreamState.OK} and feed.stream_events()[0].status == "ok"
    assert feed.clock_record() == {"origin_local_s": 4.0, "offsets": [{"t_local_s": 5.0, "stream": "imu", "offset_s": 0.25}]}


def test_play_ends_by_strategy():
    class _Ex:
        def __init__(self, elapsed, finished):
            self.elapsed, self.finished = (lambda: elapsed), (lambda: finished)

    assert LevelEnd().done(_Ex(999.0, True)) and not LevelEnd().done(_Ex(999.0, False))
    assert PlayFor(30.0).done(_Ex(30.0, False)) and not PlayFor(30.0).done(_Ex(29.9, True))
    assert not UntilSourceEnds().done(_Ex(999.0, True))
    assert (LevelEnd.open_ended, PlayFor(1.0).open_ended, UntilSourceEnds.open_ended) == (False, True, True)


@pytest.mark.parametrize("kind,method", [(k, m) for k, methods in TRACKERS.items() for m in methods])
def test_every_tracker_pushes_publishes_closes_and_keeps_diagnostics_only_when_asked(kind, method, sim, exo):
    src = sim if kind == "end-effector" else exo
    samples = list(src)
    plain = make_tracker(src.info, method=method)
    states = [st for s in samples if (st := plain.push(s)) is not None]
    assert states and plain.state is states[-1]
    assert all(st.t <= samples[-1].t for st in states)
    assert plain.diagnostics() is None  # the game's trackers keep nothing
    plain.close()
    option = {"end-effector": {"diagnostics": True}, "exoskeleton": {"keep_history": True}}[kind]
    if method == "conventional":
        option = {}
    kept = make_tracker(src.info, method=method, **option)
    for s in samples:
        kept.push(s)
    diag = kept.diagnostics()
    if method == "conventional":
        assert diag is None  # the baseline has no record to keep
    elif kind == "end-effector":
        assert len(diag.arrays()["t"]) > 0
    else:
        assert [h.t for h in diag] == [st.t for st in states]  # one estimate per published state
    kept.close()


def test_fault_kinds_are_an_enum_with_the_file_strings_and_one_function_each():
    assert set(APPLY) == set(FaultKind)
    f = Fault(kind="stall", stream="imu", start=1.0, end=2.0)
    assert f.kind is FaultKind.STALL and f.kind == "stall"
    with pytest.raises(ValueError, match=r"Fault.kind: expected one of \('drop', .*'marker_unseen'\), got 'stal'"):
        Fault(kind="stal")


def test_stream_state_and_sync_mode_keep_their_strings():
    from tracking.optical.tracker import SyncMode

    assert [s.value for s in StreamState] == ["waiting", "ok", "lost"]
    assert [m.value for m in SyncMode] == ["hold", "extrapolate"]
    assert f"{StreamStatus(1.0, 'imu', StreamState.LOST).status}" == "lost"  # as session.json writes it


def test_an_unknown_sync_mode_is_refused(exo):
    with pytest.raises(ValueError, match=r"sync: expected one of \['hold', 'extrapolate'\], got 'later'"):
        make_tracker(exo.info, sync="later")


def test_a_state_published_in_one_step_is_the_dataclass_state():
    import dataclasses
    import pickle

    from tracking.state import OK, TrackingState

    values = dict(t=1.5, shoulder=np.array([0.1, 0.2, 0.3]), elbow=np.zeros(3), hand=np.ones(3),
                  nominal_shoulder=None, upper_arm_quat=np.array([1.0, 0.0, 0.0, 0.0]), elbow_angle=0.4,
                  gh_angles=None, heading_offset=-0.2, status=OK, flags=("at_rest",), flag_details=(),
                  convergence=1.0, body_calibration=None)
    fast, slow = TrackingState.publish(**values), TrackingState(**values)
    assert type(fast) is TrackingState and vars(fast).keys() == vars(slow).keys()
    for f in dataclasses.fields(TrackingState):
        assert getattr(fast, f.name) is getattr(slow, f.name)
    assert fast.usable and fast.shoulder_displacement is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.t = 2.0
    assert dataclasses.replace(fast, t=3.0).t == 3.0 and pickle.loads(pickle.dumps(fast)).elbow_angle == 0.4
    with pytest.raises(TypeError, match="missing \\['gh_angles'\\]"):
        TrackingState.publish(**{k: v for k, v in values.items() if k != "gh_angles"})
    with pytest.raises(TypeError, match="unknown \\['heading'\\]"):
        TrackingState.publish(**values, heading=0.0)
