"""Live LSL streams over this machine's loopback: format round trip, metadata checks,
lost and recovered streams, the emulator command, and a live recording killed with SIGKILL.
Each test publishes a short session (1-3 s) under its own session id."""
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
import warnings
from pathlib import Path

import numpy as np
import pytest

from tracking.hal import ExoSample, ImuSample, RobotSample, live_source
from tracking.sources.faults import Fault, FaultySource
from tracking.sources.lsl import LslSource
from tracking.sources.lsl_publish import LslPublisher, publish_realtime, timed_samples
from tracking.sources.synthetic import SyntheticSource, synthetic_info

ROOT = Path(__file__).resolve().parent.parent


def _session(tag):
    return f"test-{tag}-{uuid.uuid4().hex[:8]}"


class Publishing:
    """Publish ``source`` in real time from a thread once a receiver is connected."""

    def __init__(self, source, session, wait=10.0, start_delay=0.1):
        self.source, self.session = source, session
        self.publisher = LslPublisher(source.info, session=session)
        first = {}
        for s in source:
            first.setdefault((type(s), getattr(s, "camera_id", "")), s)
        for s in first.values():
            self.publisher.declare(s)
        self.wait, self.start_delay = wait, start_delay
        self.result, self.last_t = None, None
        self.stop = threading.Event()
        self._lsl_push, self.publisher.push = self.publisher.push, self._push
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _progress(self):
        return self.source.timed() if isinstance(self.source, FaultySource) else timed_samples(self.source)

    def _push(self, sample, stamp):
        self._lsl_push(sample, stamp)
        self.last_t = sample.t  # the time of the latest sample actually sent

    def _run(self):
        self.publisher.wait_for_consumers(self.wait)
        t0 = self.publisher.pylsl.local_clock() + self.start_delay
        self.result = publish_realtime(self._progress(), self.publisher, t0, stop=self.stop)
        self.publisher.close()

    def join(self):
        self.thread.join(30)


def _receive(session, **kw):
    src = LslSource(source_id=session, timeout=kw.pop("timeout", 10.0), **kw)
    samples = list(src)
    src.close()
    return src, samples


def test_round_trip_over_loopback_keeps_values_order_and_metadata():
    info = synthetic_info("exoskeleton", cameras=("r0", "r1"), exo=True, robot=False, arm_side="left")
    sent = list(SyntheticSource(1.0, info))
    session = _session("rt")
    pub = Publishing(SyntheticSource(1.0, info), session)
    src, got = _receive(session)
    pub.join()
    assert pub.result["pushed"] == len(sent) == len(got)
    assert src.info.robot_kind == "exoskeleton" and src.info.arm_side == "left"
    assert src.info.exo_joints == info.exo_joints and sorted(src.info.cameras) == ["r0", "r1"]
    assert src.info.params == info.params and src.info.nominal_shoulder == info.nominal_shoulder
    assert src.info.rates == {"imu": 100.0, "exo": 50.0, "camera": 10.0}
    times = [s.t for s in got]
    assert times == sorted(times) and src.stats["late"] == 0
    by_key = {(type(s), getattr(s, "camera_id", ""), round(s.t, 6)): s for s in sent}
    for g in got:
        o = by_key[(type(g), getattr(g, "camera_id", ""), round(g.t, 6))]
        assert abs(g.t - o.t) < 1e-9
        if isinstance(g, ImuSample):
            assert np.array_equal(g.gyr, o.gyr) and np.array_equal(g.acc, o.acc)
        elif isinstance(g, ExoSample):
            assert np.array_equal(g.joints, o.joints)
        else:
            assert np.array_equal(g.rgb, o.rgb) and g.rgb.dtype == np.uint8
            np.testing.assert_allclose(g.depth, o.depth, atol=0.51e-6)  # micrometre channels
    assert [e.status for e in src.events if e.stream == "imu"][0] == "ok"


def test_each_stream_type_has_its_layout_and_a_camera_without_its_metadata_is_refused():
    from tracking.sources import lsl_format as F

    def header(lsl_type, rehab, labels=()):
        return F.StreamHeader("x-camera_r0", lsl_type, 0, 10.0, "int32", "x/camera_r0", rehab, labels=labels)

    w = "LSL stream 'x-camera_r0'"
    cam = F.STREAM_KINDS[F.TYPE_CAMERA]
    spec, camera_id, shape = cam.receive(header(F.TYPE_CAMERA, {"camera_id": "r0", "height": "12", "width": "16"}), w)
    assert (camera_id, shape, spec.channel_count) == ("r0", (12, 16), 2 * 12 * 16)
    assert F.STREAM_KINDS[F.TYPE_EXO].receive(header(F.TYPE_EXO, {}, ("sh_abd", "elbow")), w)[0].labels == \
        ("sh_abd", "elbow")
    assert [F.STREAM_KINDS[t].stream for t in F.DATA_TYPES] == ["imu", "robot", "exo", "camera"]
    # what a publisher sends is what a receiver expects, for every type
    info = synthetic_info("exoskeleton", cameras=("r0",), exo=True, robot=True)
    for s in {type(s): s for s in SyntheticSource(0.5, info)}.values():
        h = F.sample_header(info, s, "x")
        spec, _, _ = F.STREAM_KINDS[h.lsl_type].receive(h, w)
        assert spec.channel_count == h.channel_count == F.sample_rows([s]).shape[1]
        assert h.channel_format in F.STREAM_KINDS[h.lsl_type].formats
    with pytest.raises(ValueError, match=r"x-camera_r0': rehab/height, rehab/width: expected the frame size"):
        cam.receive(header(F.TYPE_CAMERA, {"camera_id": "r0", "height": "12"}), w)
    with pytest.raises(ValueError, match=r"rehab/camera_id: expected the camera's id"):
        cam.receive(header(F.TYPE_CAMERA, {"height": "12", "width": "16"}), w)
    with pytest.raises(ValueError, match=r"rehab/depth_unit_m: expected 1e-06, got 0.001"):
        cam.receive(header(F.TYPE_CAMERA, {"camera_id": "r0", "height": "12", "width": "16", "depth_unit_m": "0.001"}), w)


def test_robot_stream_round_trip_keeps_absent_rope_data_absent():
    info = synthetic_info()
    sent = [s for s in SyntheticSource(0.6, info) if isinstance(s, RobotSample)]
    session = _session("robot")
    pub = Publishing(SyntheticSource(0.6, info), session)
    src, got = _receive(session)
    pub.join()
    got = [s for s in got if isinstance(s, RobotSample)]
    assert len(got) == len(sent) == 15
    for g, o in zip(got, sent):
        assert (g.rope_length is None) == (o.rope_length is None)
        assert np.array_equal(g.elbow, o.elbow) and np.array_equal(g.wrist_cuff, o.wrist_cuff)
        if o.deflection is not None:
            assert np.array_equal(g.deflection, o.deflection)


def test_metadata_mismatches_are_refused_saying_what_was_expected():
    info = synthetic_info(arm_side="left")
    session = _session("meta")
    pub = LslPublisher(info, session=session)
    for s in SyntheticSource(0.1, info):
        pub.declare(s)
    with pytest.raises(ValueError, match=r"arm side: expected 'right', got 'left'"):
        LslSource(source_id=session, arm_side="right", timeout=3.0)
    with pytest.raises(ValueError, match=r"no device stream of type 'Exoskeleton'"):
        LslSource(source_id=session, robot_kind="exoskeleton", timeout=0.5)
    other = LslPublisher(info, session=session + "-b")
    for s in SyntheticSource(0.1, info):
        other.declare(s)
    with pytest.raises(ValueError, match=r"found 2 device streams.*select it"):
        LslSource(source_id=session, timeout=3.0)
    pub.close(), other.close()


def test_a_device_stream_with_wrong_channels_or_no_imu_is_refused():
    import pylsl

    session = _session("bad")
    sinfo = pylsl.StreamInfo(f"{session}-robot", "EndEffector", 15, 25.0, pylsl.cf_double64, f"{session}/robot")
    chans = sinfo.desc().append_child("channels")
    for i in range(15):
        chans.append_child("channel").append_child_value("label", f"ch{i}").append_child_value("unit", "m")
    rehab = sinfo.desc().append_child("rehab")
    for k, v in {"format": "rehab-lsl", "version": "1", "robot_kind": "end-effector", "arm_side": "right"}.items():
        rehab.append_child_value(k, v)
    outlet = pylsl.StreamOutlet(sinfo)
    with pytest.raises(ValueError, match=r"no stream of type 'IMU' beside it"):
        LslSource(source_id=session, timeout=0.5)
    imu = pylsl.StreamInfo(f"{session}-imu", "IMU", 6, 100.0, pylsl.cf_double64, f"{session}/imu")
    imu.desc().append_child("rehab").append_child_value("format", "rehab-lsl").append_child_value("version", "1")
    imu_outlet = pylsl.StreamOutlet(imu)
    with pytest.raises(ValueError, match=r"channel labels: expected \['wrist_x'"):
        LslSource(source_id=session, timeout=3.0)
    del outlet, imu_outlet


def _states(source):
    from tracking.state import make_tracker

    tracker = make_tracker(source.info)
    return [st for st in map(tracker.push, source) if st is not None]


@pytest.mark.slow
def test_imu_stream_silent_is_marked_lost_and_recovers_and_the_tracker_says_so(tmp_path):
    from tracking.sources.recorder import tee_source
    from tracking.sources.replay import ReplaySource
    from tracking.sim.source import SimulatedSource

    sim = SimulatedSource("S1", "proper", seed=2, duration=2.4)
    session = _session("stall")
    pub = Publishing(FaultySource(sim, [Fault("stall", "imu", 0.8, 1.6)]), session)
    src = LslSource(source_id=session, timeout=10.0)
    tee = tee_source(src, tmp_path / "live")  # the live session, recorded as it is used
    assert live_source(src) is src and live_source(tee) is tee and src.truth is None
    states = _states(tee)
    tee.close()
    pub.join()
    replayed = ReplaySource(tmp_path / "live")
    robot_during = sum(isinstance(s, RobotSample) and 0.8 <= round(s.t, 6) < 1.6 for s in replayed)
    # replayed later, the recording gives the very same tracking
    again = _states(replayed)
    assert len(again) == len(states) and all(
        a.t == b.t and a.flags == b.flags and a.status == b.status
        and (a.shoulder is None and b.shoulder is None or np.array_equal(a.shoulder, b.shoulder))
        for a, b in zip(states, again))
    imu_events = [(e.t, e.status) for e in src.events if e.stream == "imu"]
    lost = [t for t, status in imu_events if status == "lost"]
    back = [t for t, status in imu_events if status == "ok" and t > 1.3]
    assert lost and 0.8 < lost[0] <= 1.3  # the source says so within 0.5 s of the silence
    assert back and 1.6 - 1e-9 <= back[0] <= 1.9  # and recovers by itself (event times are sums of steps)
    assert robot_during == 20  # the robot stream went on meanwhile
    # the 25-Hz robot stream's first sample comes at 0.04 s, after the IMU's: it waited, it was never lost
    robot_events = [(e.t, e.status) for e in src.events if e.stream == "robot"]
    assert robot_events and robot_events[0][1] == "ok" and all(status == "ok" for _, status in robot_events)
    assert imu_events[0][1] == "ok"
    # the set-up geometry travels in the LSL metadata and the recording (item: path centre, palm offset)
    for key in ("path_centre_x_m", "path_centre_y_m", "path_centre_z_m", "cuff_to_palm_m"):
        assert src.info.params[key] == sim.info.params[key] == replayed.info.params[key]
    flagged = [st.t for st in states if "imu_lost" in st.flags]
    assert flagged and 0.8 < flagged[0] <= 1.3
    assert any(st.t >= 1.6 and "imu_lost" not in st.flags for st in states if st.t <= 2.4)


@pytest.mark.slow
def test_emulator_command_publishes_the_virtual_patient_and_writes_truth(tmp_path):
    from tracking.sim.source import SimulatedSource

    session = _session("emu")
    code = ("import sys, argparse; from tracking.sources import cli_publish as m; p = argparse.ArgumentParser(); "
            "m.add_arguments(p); sys.exit(m.run(p.parse_args(sys.argv[1:])))")
    proc = subprocess.Popen([sys.executable, "-c", code, "--subject", "S2", "--profile", "compensatory",
                             "--duration", "1.0", "--seed", "3", "--out", str(tmp_path / "emu"),
                             "--session", session, "--wait", "20"],
                            cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.PIPE, text=True)
    try:
        src, got = _receive(session, timeout=20.0)
    finally:
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    sim = SimulatedSource("S2", "compensatory", seed=3, duration=1.0)
    sent = list(sim)
    assert src.info.params == sim.info.params and src.info.nominal_shoulder == sim.info.nominal_shoulder
    assert len(got) == len(sent)
    by_key = {(type(s), round(s.t, 6)): s for s in sent}  # (equal times may swap: stamps carry ~1e-13 s)
    for g in got:
        o = by_key[(type(g), round(g.t, 6))]
        assert abs(g.t - o.t) < 1e-9
        if isinstance(g, ImuSample):
            assert np.array_equal(g.gyr, o.gyr) and np.array_equal(g.acc, o.acc)
        else:
            assert np.array_equal(g.elbow, o.elbow) and np.array_equal(g.rope_length, o.rope_length)
    assert (tmp_path / "emu" / "truth" / "cycles.csv").exists() and (tmp_path / "emu" / "publish.json").exists()
    assert f"session {session} done" in out


_LIVE_RECORDER = ("import sys, argparse; from tracking.sources import cli_record as m; p = argparse.ArgumentParser(); "
                  "m.add_arguments(p); sys.exit(m.run(p.parse_args(sys.argv[1:])))")


@pytest.mark.slow
def test_live_recording_killed_with_sigkill_reads_back_up_to_its_last_second(tmp_path):
    from tracking.io.table import TornRecordingWarning
    from tracking.sources.replay import ReplaySource

    info = synthetic_info()
    session = _session("kill")
    pub = Publishing(SyntheticSource(30.0, info), session)
    out = tmp_path / "live"
    proc = subprocess.Popen([sys.executable, "-c", _LIVE_RECORDER, "--source", "lsl", "--lsl-source-id", session,
                             "--out", str(out)], cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    deadline = time.monotonic() + 30
    while (pub.last_t or 0.0) < 2.0 and time.monotonic() < deadline:
        time.sleep(0.01)
    t_kill = pub.last_t
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    pub.stop.set()
    pub.join()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TornRecordingWarning)
        back = list(ReplaySource(out))
    assert t_kill is not None and t_kill >= 2.0
    last = {type(s): s.t for s in back}
    assert set(last) == {ImuSample, RobotSample}
    assert all(t >= t_kill - 1.0 for t in last.values()), (last, t_kill)


def test_faulty_device_streams_arrive_as_sent_per_stream():
    info = synthetic_info()
    faults = [Fault("duplicate", "imu", 0.2, 0.3), Fault("out_of_order", "robot", 0.3, 0.7, probability=0.5),
              Fault("time_jump", "imu", 0.5, 0.6, value=-0.25), Fault("nan", "robot", 0.1, 0.2),
              Fault("drop", "imu", 0.7, 0.8)]
    expected = list(FaultySource(SyntheticSource(1.0, info), faults, seed=3))
    session = _session("faulty")
    pub = Publishing(FaultySource(SyntheticSource(1.0, info), faults, seed=3), session)
    src, got = _receive(session)
    pub.join()
    for kind in (ImuSample, RobotSample):
        sent_k = [s for s in expected if isinstance(s, kind)]
        got_k = [s for s in got if isinstance(s, kind)]
        assert len(got_k) == len(sent_k)
        assert np.allclose([s.t for s in got_k], [s.t for s in sent_k], atol=1e-9, rtol=0)  # same order
        a = [s.gyr if kind is ImuSample else s.elbow for s in got_k]
        b = [s.gyr if kind is ImuSample else s.elbow for s in sent_k]
        assert np.array_equal(np.array(a), np.array(b), equal_nan=True)
    assert sum(np.isnan(s.elbow).all() for s in got if isinstance(s, RobotSample)) == 2


# -- outages, reconnection and device identity (issue 11) ------------------------------------

def _publish_span(session, t0, t_from, t_to, device_session=None, end=False, after=None, late=False, wait=10.0):
    """In a thread: a device (an LslPublisher of ``session``, once the thread ``after``
    is over; ``late``: only 0.5 s before its first sample is due) that sends the synthetic samples of [t_from, t_to) s at local_clock() t0 + t,
    then dies (``vanish``) or, with ``end``, ends the session with its marker. Returns the
    thread."""
    import pylsl

    info = synthetic_info()
    samples = list(SyntheticSource(t_to, info, seed=_seed(device_session)))

    def run():
        if after is not None:
            after.join()
        if late:
            time.sleep(max(0.0, t0 + t_from - 0.5 - pylsl.local_clock()))
        pub = LslPublisher(info, session=session, device_session=device_session)
        for s in samples[:2]:
            pub.declare(s)
        pub.wait_for_consumers(wait)
        publish_realtime(((s.t, s) for s in samples if s.t >= t_from), pub, t0)
        time.sleep(0.1)  # the last samples leave (a device that dies loses what it has not sent yet)
        pub.close() if end else pub.vanish()

    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


def _seed(device_session):
    """Another device sends other values (so that a test tells whose samples it got)."""
    return 0 if device_session is None else 1


def _value(s):
    return float(s.gyr[0]) if isinstance(s, ImuSample) else float(s.wrist_cuff[0])


def _follow(src, limit_s=15.0):
    """Poll ``src`` until it ends: [(samples of the poll, events appended by it)]."""
    polls, seen, deadline = [], 0, time.monotonic() + limit_s
    while not src.ended and time.monotonic() < deadline:
        got = src.poll()
        polls.append((got, src.events[seen:]))
        seen = len(src.events)
        time.sleep(0.002)
    return polls


def _check_announced(polls):
    """Every sample a poll returns comes after an "ok" event of its stream carrying an
    identity, at or before the sample's time; returns {stream: [identities announced]}."""
    current, announced = {}, {}
    for got, events in polls:
        for e in events:
            if e.status == "ok":
                assert e.identity is not None, e
                current[e.stream] = e
                announced.setdefault(e.stream, []).append(e.identity)
            else:
                current.pop(e.stream, None)
        for s in got:
            e = current.get(s.stream)
            assert e is not None and e.t <= s.t + 1e-9, (s.stream, s.t, e)
    return announced


@pytest.mark.slow
def test_a_restarted_device_is_reconnected_and_announced_before_its_samples():
    session = _session("restart")
    import pylsl

    t0 = pylsl.local_clock() + 1.0
    first = _publish_span(session, t0, 0.0, 1.0)
    again = _publish_span(session, t0, 1.6, 2.6, end=True, after=first)  # the same device, restarted 0.6 s later
    src = LslSource(source_id=session, timeout=10.0, max_outage=5.0)
    polls = _follow(src)
    again.join(10)
    src.close()
    assert src.ended and src.end_reason is None  # its session-end marker ended the session
    announced = _check_announced(polls)
    for stream in ("imu", "robot"):
        ids = announced[stream]
        assert len(ids) == 2 and ids[0].uid != ids[1].uid  # two outlets, one after the other
        assert not ids[0].differences(ids[1]) and ids[0].device_session == session
        statuses = [e.status for _, evs in polls for e in evs if e.stream == stream]
        assert statuses == ["ok", "lost", "ok"], statuses
    got = [s for ss, _ in polls for s in ss]
    sent = [s for s in SyntheticSource(2.6, synthetic_info()) if s.t < 1.0 or s.t >= 1.6]
    assert len(got) == len(sent)  # nothing lost, nothing twice
    assert src.stats["reconnections"] == 3  # imu, robot and the session markers


@pytest.mark.slow
def test_another_device_under_the_same_names_is_announced_and_the_pinned_one_taken_back():
    import pylsl

    session = _session("foreign")
    t0 = pylsl.local_clock() + 1.0
    first = _publish_span(session, t0, 0.0, 1.0)
    foreign = _publish_span(session, t0, 1.3, 4.0, device_session="intruder", after=first)  # takes over the names
    back = _publish_span(session, t0, 3.2, 4.2, end=True, late=True)  # the device comes back beside it
    src = LslSource(source_id=session, timeout=10.0, max_outage=5.0)
    polls = _follow(src)
    foreign.join(10)
    back.join(10)
    src.close()
    assert src.ended and src.end_reason is None  # ended by the device's marker, not the intruder's
    announced = _check_announced(polls)
    for stream in ("imu", "robot"):
        ids = announced[stream]
        assert [i.device_session for i in ids] == [session, "intruder", session], ids
        assert ids[1].differences(ids[0]) == (f"device_session: 'intruder' != {session!r}",)
    # every sample is the one the device its stream's last event announced sent at that time
    sent = {ds: {(s.stream, round(s.t, 6)): _value(s) for s in SyntheticSource(4.2, synthetic_info(), seed=_seed(d))}
            for ds, d in ((session, None), ("intruder", "intruder"))}
    current, n_from = {}, {session: 0, "intruder": 0}
    for got, events in polls:
        current.update({e.stream: e.identity.device_session for e in events if e.status == "ok"})
        for s in got:
            assert _value(s) == sent[current[s.stream]][(s.stream, round(s.t, 6))], (s.stream, s.t)
            n_from[current[s.stream]] += 1
    assert n_from[session] > 150 and n_from["intruder"] > 50, n_from


@pytest.mark.slow
def test_a_device_lost_longer_than_the_maximum_outage_ends_the_session_for_that_fault():
    import pylsl

    session = _session("outage")
    dies = _publish_span(session, pylsl.local_clock() + 1.0, 0.0, 0.8)
    src = LslSource(source_id=session, timeout=10.0, max_outage=1.0)
    got = list(src)
    dies.join(10)
    src.close()
    assert len(got) == len(list(SyntheticSource(0.8, synthetic_info())))
    assert src.ended and src.end_reason.startswith("device lost: no samples for 1 s (the maximum outage) from")
    assert f"robot ('{session}-robot', source id '{session}/robot' on " in src.end_reason  # (it stops first)
    t_lost = [e.t for e in src.events if e.status == "lost"]
    assert len(t_lost) == 2 and all(0.8 <= t < 1.1 for t in t_lost)  # the outlets' end was seen at once


@pytest.mark.slow
def test_evaluate_over_lsl_reports_a_dead_device_as_a_fault_end_soon(monkeypatch, tmp_path, capsys):
    """Before: evaluate waited the game's 120 s for a dead emulator, then evaluated what it had
    as if the session had ended normally (end_reason never read)."""
    import pylsl

    import main
    import tracking.truth.end_effector as truth_files

    # the truth is not what is tested here: any truth with a level, so that samples are read
    monkeypatch.setattr(truth_files, "read_truth", lambda path: type("T", (), {"meta": {"level": "rectangle"}})())
    session = _session("evaldead")
    dies = _publish_span(session, pylsl.local_clock() + 1.0, 0.0, 0.6)
    rc = main.main(["evaluate", "inertial", "--source", "lsl", "--lsl-source-id", session, "--lsl-max-outage", "1",
                    "--truth", str(tmp_path), "--out", str(tmp_path / "out"), "--quiet", "--jobs", "1"])
    dies.join(10)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err[-1].startswith("error: evaluate inertial --source lsl: the live session ended for a fault after ")
    assert "device lost: no samples for 1 s (the maximum outage)" in err[-1]
    assert not (tmp_path / "out" / "tables.md").exists()  # no figures from a cut session
