"""XDF in and out: the writer against pyxdf, ``record --out F.xdf``, ``--source replay
F.xdf``, and a file made as LabRecorder makes it (own clocks per stream, ClockOffset
chunks, extra streams, two sessions)."""
import dataclasses
import json
import struct

import numpy as np
import pytest

import main
from conftest import without_report
from tracking.hal import stream_key
from tracking.sources import lsl_format as F
from tracking.sources.replay import ReplaySource
from tracking.sources.xdf_replay import XdfSource
from tracking.sources.xdf_writer import XdfWriter, footer_xml, header_xml, varlen_int

pyxdf = pytest.importorskip("pyxdf")


def _same_samples(a, b) -> bool:
    if type(a) is not type(b):
        return False
    for f in dataclasses.fields(a):
        u, v = getattr(a, f.name), getattr(b, f.name)
        if isinstance(u, np.ndarray) or isinstance(v, np.ndarray):
            if u is None or v is None or not np.array_equal(u, v):
                return False
        elif u != v:
            return False
    return True


def test_variable_length_integers_follow_the_specification():
    assert varlen_int(7) == b"\x01\x07"
    assert varlen_int(256) == b"\x04" + struct.pack("<I", 256)
    assert varlen_int(1 << 33) == b"\x08" + struct.pack("<Q", 1 << 33)
    with pytest.raises(ValueError, match="n >= 0"):
        varlen_int(-1)


def test_writer_output_reads_back_with_pyxdf_with_clock_offsets_applied(tmp_path):
    path = tmp_path / "w.xdf"
    num = F.StreamHeader("num", "IMU", 3, 10.0, "float32", "dev/num", {"format": "x"},
                         labels=("a", "b", "c"), units=("m", "m", "s"))
    txt = F.StreamHeader("txt", "Markers", 1, 0.0, "string", "dev/txt", {})
    t = 100.0 + np.arange(40) / 10.0
    values = np.arange(120, dtype=np.float32).reshape(40, 3)
    long_text = "x" * 300  # a string longer than 255 bytes needs a 4-byte length
    with XdfWriter(path) as w:
        w.stream_header(1, header_xml(num))
        w.stream_header(2, header_xml(txt))
        w.samples(1, "float32", t[:20], values[:20])
        w.samples(2, "string", [0.0, 101.5], [["start"], [long_text]])  # a sample at t = 0 keeps its stamp
        w.boundary()
        w.samples(1, "float32", t[20:], values[20:])
        for ct in (100.0, 102.0, 104.0):
            w.clock_offset(1, ct, 2.5)
        w.stream_footer(1, footer_xml(t[0], t[-1], 40, [(100.0, 2.5)]))
    streams, header = pyxdf.load_xdf(str(path), synchronize_clocks=True, dejitter_timestamps=False)
    assert header["info"]["version"] == ["1.0"]
    by_name = {s["info"]["name"][0]: s for s in streams}
    np.testing.assert_allclose(by_name["num"]["time_stamps"], t + 2.5, atol=1e-9)
    np.testing.assert_array_equal(by_name["num"]["time_series"], values)
    chans = by_name["num"]["info"]["desc"][0]["channels"][0]["channel"]
    assert [c["label"][0] for c in chans] == ["a", "b", "c"] and [c["unit"][0] for c in chans] == ["m", "m", "s"]
    assert by_name["txt"]["time_series"] == [["start"], [long_text]]
    np.testing.assert_array_equal(by_name["txt"]["time_stamps"], [0.0, 101.5])
    assert by_name["num"]["footer"]["info"]["sample_count"] == ["40"]


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """The same 60-s compensatory simulation recorded as a CSV folder and as XDF."""
    root = tmp_path_factory.mktemp("xdf")
    args = ["record", "--source", "sim", "--subject", "S2", "--profile", "compensatory", "--duration", "60"]
    assert main.main(args + ["--out", str(root / "csv")]) == 0
    assert main.main(args + ["--out", str(root / "rec.xdf")]) == 0
    return root


def test_recorded_xdf_holds_imu_and_end_effector_streams_with_labels_units_and_rehab_metadata(recordings):
    streams, _ = pyxdf.load_xdf(str(recordings / "rec.xdf"))
    by_type = {s["info"]["type"][0]: s for s in streams}
    assert set(by_type) == {"IMU", "EndEffector", "Markers"}
    for lsl_type, labels, units in (("IMU", F.IMU_LABELS, F.IMU_UNITS), ("EndEffector", F.ROBOT_LABELS, F.ROBOT_UNITS)):
        chans = by_type[lsl_type]["info"]["desc"][0]["channels"][0]["channel"]
        assert tuple(c["label"][0] for c in chans) == labels
        assert tuple(c["unit"][0] for c in chans) == units
    imu = by_type["IMU"]
    assert imu["info"]["nominal_srate"] == ["100.0"] and imu["time_series"].shape == (5999, 6)
    rehab = by_type["EndEffector"]["info"]["desc"][0]["rehab"][0]
    assert rehab["format"] == ["rehab-lsl"] and rehab["robot_kind"] == ["end-effector"]
    assert len(rehab["nominal_shoulder"][0].split()) == 3
    assert [m[0] for m in by_type["Markers"]["time_series"]] == ["session-start", "session-end"]


def test_xdf_replay_yields_the_csv_recordings_samples_exactly(recordings):
    xdf, csv = XdfSource(recordings / "rec.xdf"), ReplaySource(recordings / "csv")
    a, b = list(xdf), list(csv)
    assert len(a) == len(b) == sum(csv.counts.values())
    assert all(_same_samples(x, y) for x, y in zip(a, b))
    assert dataclasses.replace(xdf.info, name="") == dataclasses.replace(csv.info, name="")
    assert xdf.ignored == []


def _play(source: list[str], out) -> dict:
    with without_report():  # the tests compare the sessions' verdicts, never their reports
        assert main.main(["play", "--headless", "--no-3d", "--screenshot-every", "1000", "--source", *source,
                          "--out", str(out)]) == 0
    return json.loads((out / "session.json").read_text())


@pytest.fixture(scope="module")
def csv_session(recordings):
    return _play(["replay", str(recordings / "csv")], recordings / "play_csv")


@pytest.mark.slow
def test_playing_the_xdf_recording_gives_the_verdicts_of_the_csv_recording(recordings, csv_session):
    data = _play(["replay", str(recordings / "rec.xdf")], recordings / "play_xdf")
    assert len(csv_session["cycles"]) >= 4
    assert [(c["verdict"], c["t_start"], c["t_end"]) for c in data["cycles"]] == \
        [(c["verdict"], c["t_start"], c["t_end"]) for c in csv_session["cycles"]]


# -- a file as LabRecorder makes it --------------------------------------------------------

CLOCKS = {  # per stream key: the sender's clock = recorder clock - (offset + drift * recorder clock)
    "robot": (-1234.567, 2e-5), "imu": (17.25, -1e-5), "events": (-1234.567, 2e-5)}
T0 = 50_000.0  # recorder clock (local_clock()) at the session's time 0, s


def _labrecorder_file(path, recording, session="lab-1", other_session="lab-2"):
    """The recording's streams as LabRecorder records a device set on other machines:
    raw stamps of each sender's clock, ClockOffset chunks every 5 s (CollectionTime on
    the sender's clock, as LabRecorder writes now - offset), 0.1-ms time-stamp jitter;
    beside them an EEG amplifier, a video marker stream and a second device set."""
    src = ReplaySource(recording)
    rng = np.random.default_rng(3)
    samples = {}
    for s in src:
        samples.setdefault(stream_key(s), []).append(s)
    end = max(s[-1].t for s in samples.values())

    def raw(key, t_local):  # recorder clock -> sender's clock
        a, b = CLOCKS[key]
        return t_local - (a + b * t_local)

    with XdfWriter(path) as w:
        sid = 0
        for sess in (session, other_session):
            ids = {}
            for key in ("robot", "imu"):
                sid += 1
                ids[key] = sid
                w.stream_header(sid, header_xml(F.sample_header(src.info, samples[key][0], sess)))
            sid += 1
            ids["events"] = sid
            w.stream_header(sid, header_xml(F.events_header(sess)))
            if sess != session:
                continue
            for key in ("robot", "imu"):
                for chunk in range(0, len(samples[key]), 50):
                    part = samples[key][chunk:chunk + 50]
                    t_local = T0 + np.array([s.t for s in part]) + rng.uniform(-1e-4, 1e-4, len(part))
                    rows = F.imu_rows(part) if key == "imu" else F.robot_rows(part)
                    w.samples(ids[key], "double64", raw(key, t_local), rows)
            starts = np.full(int(end), T0)  # the emulator repeats session-start, stamped with its t0, every second
            w.samples(ids["events"], "string", raw("events", starts), [[F.EVENT_START]] * len(starts))
            w.samples(ids["events"], "string", [raw("events", T0 + end)], [[F.EVENT_END]])
            for key, i in ids.items():
                for t_local in T0 + np.arange(-2.0, end + 5.0, 5.0):
                    a, b = CLOCKS[key]
                    offset = a + b * t_local + rng.normal(0, 5e-5)
                    w.clock_offset(i, t_local - offset, offset)
        eeg = F.StreamHeader("BioSemi", "EEG", 8, 256.0, "float32", "biosemi-1", {})
        video = F.StreamHeader("VideoMarkers", "Markers", 1, 0.0, "string", "cam-1", {})
        w.stream_header(sid + 1, header_xml(eeg))
        w.stream_header(sid + 2, header_xml(video))
        w.samples(sid + 1, "float32", T0 + np.arange(512) / 256.0, np.zeros((512, 8)))
        w.samples(sid + 2, "string", [T0 + 1.0], [["frame 30"]])


@pytest.mark.slow
def test_a_labrecorder_file_replays_with_cycle_times_within_20_ms_of_the_csv_replay(recordings, csv_session):
    path = recordings / "lab.xdf"
    _labrecorder_file(path, recordings / "csv")
    with pytest.raises(ValueError, match=r"2 device streams .*select a session.*lab-1.*lab-2.*BioSemi"):
        XdfSource(path)
    source = XdfSource(path, source_id="lab-1")
    assert sorted(source.ignored) == sorted(["EEG 'BioSemi'", "Markers 'VideoMarkers'",
                                             "EndEffector 'lab-2-robot' (session 'lab-2')",
                                             "IMU 'lab-2-imu' (session 'lab-2')",
                                             "Markers 'lab-2-events' (session 'lab-2')"])
    assert len(source.clock_offsets["imu"]) >= 12
    data = _play(["replay", str(path), "--lsl-source-id", "lab-1"], recordings / "play_lab")
    ours, ref = data["cycles"], csv_session["cycles"]
    assert [c["verdict"] for c in ours] == [c["verdict"] for c in ref]
    dt = [abs(a[k] - b[k]) for a, b in zip(ours, ref) for k in ("t_start", "t_end")]
    assert len(dt) == 2 * len(ref) and max(dt) < 0.020, dt


def test_an_xdf_stream_with_other_units_is_refused_by_the_live_sources_check(recordings, tmp_path):
    src = ReplaySource(recordings / "csv")
    first = {}
    for s in src:
        first.setdefault(stream_key(s), s)
        if len(first) == 2:
            break
    path = tmp_path / "bad.xdf"
    imu = dataclasses.replace(F.sample_header(src.info, first["imu"], "s"), units=("deg/s",) * 3 + ("g",) * 3)
    with XdfWriter(path) as w:
        w.stream_header(1, header_xml(F.sample_header(src.info, first["robot"], "s")))
        w.stream_header(2, header_xml(imu))
        w.samples(1, "double64", [0.04], F.robot_rows([first["robot"]]))
        w.samples(2, "double64", [0.01], F.imu_rows([first["imu"]]))
    with pytest.raises(ValueError, match=r"XDF .*bad.xdf: stream 's-imu': channel units: expected \['rad/s'"):
        XdfSource(path)
    with pytest.raises(ValueError, match="no device streams .*The file holds: EEG 'BioSemi'"):
        empty = tmp_path / "eeg.xdf"
        with XdfWriter(empty) as w:
            w.stream_header(1, header_xml(F.StreamHeader("BioSemi", "EEG", 8, 256.0, "float32", "b", {})))
        XdfSource(empty)


def test_a_cut_off_xdf_recording_reads_back_up_to_the_cut_and_a_file_is_never_overwritten(recordings, tmp_path):
    from tracking.sources.xdf_recorder import XdfRecorder

    data = (recordings / "rec.xdf").read_bytes()
    cut = tmp_path / "cut.xdf"
    cut.write_bytes(data[: int(len(data) * 0.6) + 3])  # killed mid-chunk, without footers
    full = XdfSource(recordings / "rec.xdf")
    part = XdfSource(cut)
    assert 0.5 * full.counts["imu"] < part.counts["imu"] < 0.7 * full.counts["imu"]
    for kind in ("ImuSample", "RobotSample"):  # each stream a prefix of the whole one
        a = [s for s in part if type(s).__name__ == kind]
        b = [s for s in full if type(s).__name__ == kind][: len(a)]
        assert all(_same_samples(x, y) for x, y in zip(a, b))
    with pytest.raises(ValueError, match="exists: refusing to overwrite"):
        XdfRecorder(cut, full.info)
    (tmp_path / "junk.xdf").write_bytes(b"hello")
    with pytest.raises(ValueError, match="junk.xdf: not a readable XDF file"):
        XdfSource(tmp_path / "junk.xdf")
