"""Recorder and replay: identical round trips, SIGKILL survival, errors that name the file."""
import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from tracking.hal import CameraFrame, ExoSample, ImuSample, ListSource, RobotSample, SensorSource
from tracking.io.table import TornRecordingWarning
from tracking.sources.recorder import Recorder, TeeSource, record
from tracking.sources.replay import ReplaySource
from tracking.sources.synthetic import SyntheticSource, synthetic_info

ROOT = Path(__file__).resolve().parent.parent


def _full_info():
    return synthetic_info("exoskeleton", cameras=("r0", "r1"), exo=True, arm_side="left")


def assert_same_samples(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert type(x) is type(y)
        assert x.t == y.t and x.stream == y.stream
        if isinstance(x, ImuSample):
            assert np.array_equal(x.gyr, y.gyr) and np.array_equal(x.acc, y.acc)
        elif isinstance(x, RobotSample):
            for f in ("wrist_cuff", "proximal_cuff", "elbow", "rope_length", "deflection"):
                u, v = getattr(x, f), getattr(y, f)
                assert (u is None) == (v is None), f
                if u is not None:
                    assert np.array_equal(u, v, equal_nan=True), f
        elif isinstance(x, ExoSample):
            assert np.array_equal(x.joints, y.joints)
        else:
            assert x.camera_id == y.camera_id
            assert x.rgb.dtype == y.rgb.dtype == np.uint8 and np.array_equal(x.rgb, y.rgb)
            assert y.depth.dtype == np.float32 and np.array_equal(x.depth, y.depth)


def test_round_trip_of_all_four_sample_types_is_identical(tmp_path):
    src = SyntheticSource(3.0, _full_info())
    samples = list(src)
    kinds = {type(s) for s in samples}
    assert kinds == {ImuSample, RobotSample, ExoSample, CameraFrame}
    # values that need every digit, and the special ones
    samples.append(ImuSample(3.5, np.array([0.1 + 0.2, 1e-300, -np.inf]), np.array([np.nan, 5e-324, 1 / 3])))
    summary = record(ListSource(src.info, samples), tmp_path / "rec")
    assert summary["samples"]["imu"] == 301 and summary["samples"]["camera_r1"] == 30
    replay = ReplaySource(tmp_path / "rec")
    assert isinstance(replay, SensorSource)
    assert replay.info == src.info
    back = list(replay)
    assert_same_samples(samples[:-1], back[:-1])
    last = back[-1]
    assert last.gyr[0] == 0.1 + 0.2 and last.gyr[1] == 1e-300 and last.gyr[2] == -np.inf
    assert np.isnan(last.acc[0]) and last.acc[1] == 5e-324 and last.acc[2] == 1 / 3
    header = json.loads((tmp_path / "rec" / "header.json").read_text())
    assert header["format"] == "rehab-recording" and header["version"] == 1
    assert header["streams"]["imu"]["units"][2] == "rad/s"
    assert header["streams"]["exo"]["columns"][2:] == list(src.info.exo_joints)


def test_replay_keeps_the_recorded_order_even_when_timestamps_are_faulty(tmp_path):
    info = synthetic_info()
    z = np.zeros(3)
    samples = [ImuSample(0.02, z, z), ImuSample(0.01, z + 1, z), RobotSample(0.0, z, z, z),
               ImuSample(0.01, z + 2, z)]
    with Recorder(tmp_path / "r", info) as rec:
        for s in samples:
            rec.write(s)
    back = list(ReplaySource(tmp_path / "r"))
    assert [s.t for s in back] == [0.02, 0.01, 0.0, 0.01]
    assert [type(s) for s in back] == [ImuSample, ImuSample, RobotSample, ImuSample]
    assert back[3].gyr[0] == 2.0


def test_tee_source_yields_the_source_unchanged_and_records_it(tmp_path):
    src = SyntheticSource(1.0)
    tee = TeeSource(src, tmp_path / "tee")
    seen = list(tee)
    tee.close()
    assert_same_samples(seen, list(SyntheticSource(1.0)))
    assert_same_samples(seen, list(ReplaySource(tmp_path / "tee")))


def test_recorder_refuses_to_overwrite_and_bad_samples(tmp_path):
    info = synthetic_info()
    with Recorder(tmp_path / "a", info) as rec:
        with pytest.raises(ValueError, match=r"imu\.gyr: expected shape \(3,\)"):
            rec.write(ImuSample(0.0, np.zeros(4), np.zeros(3)))
    with pytest.raises(ValueError, match="refusing to overwrite"):
        Recorder(tmp_path / "a", info)


_WRITER = r"""
import sys, time
import numpy as np
from tracking.sources.recorder import Recorder
from tracking.sources.synthetic import SyntheticSource, synthetic_info
info = synthetic_info("exoskeleton", cameras=("r0",), exo=True)
rec = Recorder(sys.argv[1], info)
t0 = time.monotonic()
for s in SyntheticSource(600.0, info):
    while time.monotonic() - t0 < s.t:   # a live session: sensor time runs with the clock
        time.sleep(0.002)
    rec.write(s)
    print(s.t, flush=True)
"""


@pytest.mark.slow
def test_recording_killed_with_sigkill_reads_back_up_to_its_last_second(tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    last_written = None
    t_wall = time.monotonic()
    for line in proc.stdout:
        last_written = float(line)
        if last_written >= 2.3 or time.monotonic() - t_wall > 30:
            break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert last_written is not None and last_written >= 2.3
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TornRecordingWarning)  # a torn last line is allowed
        back = list(ReplaySource(out))
    last = {type(s): s.t for s in back}
    # every stream holds everything up to the last second before the kill
    assert set(last) == {ImuSample, RobotSample, ExoSample, CameraFrame}
    for kind, t in last.items():
        assert t >= last_written - 1.0, kind
    # and what it holds is what was written
    expected = {}
    for s in SyntheticSource(max(last.values()) + 0.5, synthetic_info("exoskeleton", cameras=("r0",), exo=True)):
        expected[(type(s), getattr(s, "camera_id", ""), s.t)] = s
    assert_same_samples(back, [expected[(type(s), getattr(s, "camera_id", ""), s.t)] for s in back])


# -- corruption -----------------------------------------------------------------------

@pytest.fixture
def recording(tmp_path):
    path = tmp_path / "rec"
    record(SyntheticSource(1.0, _full_info()), path)
    return path


def _edit_line(path, lineno, new):
    lines = path.read_text().split("\n")
    lines[lineno - 1] = new
    path.write_text("\n".join(lines))


def test_torn_last_line_is_dropped_with_a_warning(recording):
    imu = recording / "imu.csv"
    text = imu.read_text()
    imu.write_text(text[: len(text) - 7])  # cut in the middle of the last line
    with pytest.warns(TornRecordingWarning, match=r"imu\.csv:\d+: last line is incomplete"):
        back = list(ReplaySource(recording))
    assert sum(isinstance(s, ImuSample) for s in back) == 99


def test_torn_camera_frame_is_dropped_with_a_warning(recording):
    data = recording / "camera_r0.bin"
    data.write_bytes(data.read_bytes()[:-100])
    with pytest.warns(TornRecordingWarning, match=r"camera_r0\.bin: 1 last frame"):
        back = list(ReplaySource(recording))
    assert sum(isinstance(s, CameraFrame) and s.camera_id == "r0" for s in back) == 9


@pytest.mark.parametrize("lineno, new, match", [
    (5, "4,0.03,1.0,2.0", r"imu\.csv:5: expected 8 fields"),
    (6, "12,0.04,abc,0,0,0,0,9.81", r"imu\.csv:6: field 'gyr_x': expected a number, got 'abc'"),
    (6, "12,0.04,,0,0,0,0,9.81", r"imu\.csv:6: field 'gyr_x': expected a number, got an empty field"),
    (7, "0,0.05,0,0,0,0,0,9.81", r"imu\.csv:7: field 'seq': expected a sample number above"),
    (1, "seq,t,gyr_x,gyr_y,gyr_z,acc_x,acc_y", r"imu\.csv:1: expected columns .*missing column\(s\) acc_z"),
])
def test_corrupt_csv_lines_raise_errors_naming_file_and_line(recording, lineno, new, match):
    _edit_line(recording / "imu.csv", lineno, new)
    with pytest.raises(ValueError, match=match):
        list(ReplaySource(recording))  # the streams are read as they are replayed


def test_a_bad_line_deep_in_a_recording_stops_the_replay_there_after_everything_before_it(recording, monkeypatch):
    import tracking.io.table as table_module

    monkeypatch.setattr(table_module, "BLOCK_BYTES", 300)  # many blocks: the replay streams from disk
    whole = [s for s in ReplaySource(recording) if isinstance(s, ImuSample)]
    _edit_line(recording / "imu.csv", 80, "78,0.78,0,0,zero,0,0,9.81")
    given = []
    with pytest.raises(ValueError, match=r"imu\.csv:80: field 'gyr_z': expected a number, got 'zero'"):
        for sample in ReplaySource(recording):
            given.append(sample)
    imu = [s for s in given if isinstance(s, ImuSample)]
    assert len(imu) >= 70 and all(a.t == b.t and np.array_equal(a.gyr, b.gyr) for a, b in zip(imu, whole))


def test_corrupt_robot_optional_group_and_camera_index(recording):
    robot = recording / "robot.csv"
    fields = robot.read_text().split("\n")[2].split(",")
    fields[11] = ""  # one rope length missing, the other present
    _edit_line(robot, 3, ",".join(fields))
    with pytest.raises(ValueError, match=r"robot\.csv:3: rope_length fields .*all numbers or all empty"):
        list(ReplaySource(recording))


def test_camera_index_with_wrong_offset_is_an_error(recording):
    idx = recording / "camera_r1.csv"
    fields = idx.read_text().split("\n")[3].split(",")
    fields[2] = str(int(fields[2]) + 1)
    _edit_line(idx, 4, ",".join(fields))
    with pytest.raises(ValueError, match=r"camera_r1\.csv:4: field 'offset': expected \d+"):
        ReplaySource(recording)


def test_bad_headers_and_future_versions_are_refused(recording, tmp_path):
    header = recording / "header.json"
    good = json.loads(header.read_text())
    header.write_text("{not json")
    with pytest.raises(ValueError, match=r"header\.json: not valid JSON"):
        ReplaySource(recording)
    header.write_text(json.dumps({**good, "version": 2}))
    with pytest.raises(ValueError, match=r"header\.json: recording format version 2 is newer .*up to 1"):
        ReplaySource(recording)
    header.write_text(json.dumps({**good, "format": "something-else"}))
    with pytest.raises(ValueError, match=r"header\.json: field 'format': expected 'rehab-recording'"):
        ReplaySource(recording)
    header.write_text(json.dumps({**good, "source": {**good["source"], "robot_kind": "treadmill"}}))
    with pytest.raises(ValueError, match="robot_kind"):
        ReplaySource(recording)
    header.write_text(json.dumps(good))
    (recording / "exo.csv").unlink()
    with pytest.raises(ValueError, match=r"header\.json: streams\['exo'\]\.file: 'exo\.csv' is missing"):
        ReplaySource(recording)
    with pytest.raises(ValueError, match="not a recording"):
        ReplaySource(tmp_path)


# A version-1 recording written out by hand: it must stay readable by every later reader.
_V1_HEADER = """{"format": "rehab-recording", "version": 1, "created": "2026-12-12T08:00:00.000+00:00",
 "source": {"robot_kind": "end-effector", "arm_side": "right", "rates": {"imu": 100.0, "robot": 25.0},
            "name": "v1", "exo_joints": [], "cameras": ["r0"], "params": {"cuff_to_elbow_m": 0.07},
            "nominal_shoulder": [0.1, -0.2, 1.1]},
 "streams": {"imu": {"type": "ImuSample", "stream": "imu", "file": "imu.csv"},
             "robot": {"type": "RobotSample", "stream": "robot", "file": "robot.csv"},
             "camera_r0": {"type": "CameraFrame", "stream": "camera", "camera_id": "r0",
                           "file": "camera_r0.csv", "data_file": "camera_r0.bin"}}}
"""
_V1_IMU = "seq,t,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,temperature\n0,0.0,0.1,0.2,0.30000000000000004,0,0,9.81,21.5\n" \
          "2,0.01,nan,-inf,1e-300,0,0,9.81,21.5\n"
_V1_ROBOT = ("seq,t,wrist_x,wrist_y,wrist_z,proximal_x,proximal_y,proximal_z,elbow_x,elbow_y,elbow_z,"
             "rope_len_wrist,rope_len_proximal,defl_wrist_az,defl_wrist_el,defl_proximal_az,defl_proximal_el\n"
             "1,0.0,1,2,3,4,5,6,7,8,9,,,,,,\n")
_V1_CAMERA = "seq,t,offset,height,width\n3,0.02,0,1,2\n"


def test_a_version_1_recording_written_by_hand_stays_readable(tmp_path):
    (tmp_path / "header.json").write_text(_V1_HEADER)
    (tmp_path / "imu.csv").write_text(_V1_IMU)
    (tmp_path / "robot.csv").write_text(_V1_ROBOT)
    (tmp_path / "camera_r0.csv").write_text(_V1_CAMERA)
    rgb = np.array([[[1, 2, 3], [4, 5, 6]]], np.uint8)
    depth = np.array([[0.5, 0.0]], "<f4")
    (tmp_path / "camera_r0.bin").write_bytes(rgb.tobytes() + depth.tobytes())
    src = ReplaySource(tmp_path)
    assert src.info.nominal_shoulder == (0.1, -0.2, 1.1) and src.info.params == {"cuff_to_elbow_m": 0.07}
    imu0, robot, imu1, frame = list(src)  # in seq order; the unknown 'temperature' column is ignored
    assert imu0.gyr[2] == 0.1 + 0.2 and imu0.acc[2] == 9.81
    assert np.isnan(imu1.gyr[0]) and imu1.gyr[1] == -np.inf and imu1.gyr[2] == 1e-300
    assert robot.rope_length is None and robot.deflection is None and robot.elbow.tolist() == [7, 8, 9]
    assert frame.camera_id == "r0" and np.array_equal(frame.rgb, rgb) and np.array_equal(frame.depth, depth)


def test_torn_warning_is_shown_as_one_line_naming_the_file(recording):
    from tracking.io.table import format_warning

    path = str(recording / "imu.csv")
    shown = format_warning(f"{path}:101: last line is incomplete (torn write); dropped", TornRecordingWarning,
                           "/x/tracking/sources/replay.py", 251, "self._streams = [...]")
    assert shown == f"warning: {path}:101: last line is incomplete (torn write); dropped\n"
    other = format_warning("careful", UserWarning, "/x/y.py", 3, "a = 1")
    assert "y.py:3: UserWarning: careful" in other


@pytest.mark.slow
def test_record_summary_gives_each_streams_span_and_flags_one_that_stopped_early(tmp_path):
    from tracking.sources.recorder import streams_stopped_early

    faults = tmp_path / "faults.toml"
    faults.write_text('[[fault]]\nkind = "stall"\nstream = "imu"\nstart = 1.0\nend = 100.0\n')
    out = subprocess.run([sys.executable, "main.py", "record", "--source", "sim", "--subject", "S1", "--profile",
                          "proper", "--duration", "3", "--faults", str(faults), "--out", str(tmp_path / "rec")],
                         cwd=Path(__file__).resolve().parent.parent, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "imu 99 samples over 1.0 s (0.01-0.99 s)" in out.stdout
    assert "robot 74 samples over 2.9 s (0.04-2.96 s)" in out.stdout
    assert "warning: stream imu stopped early: its last sample at 0.99 s is 2.0 s before" in out.stderr
    assert "robot" not in out.stderr
    assert streams_stopped_early({"imu": (0.0, 30.0), "robot": (0.0, 60.0)}) == {"imu": 30.0}
    assert streams_stopped_early({"imu": (0.0, 59.5), "robot": (0.0, 60.0)}) == {}
