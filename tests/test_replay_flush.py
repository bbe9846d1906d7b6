"""The recorder flushes by the wall clock even while a live source is silent, so a kill
during a stall keeps the samples from before it; the header is replaced atomically."""
import json

import numpy as np

from tracking.hal import ImuSample, SourceInfo
from tracking.sources.recorder import FLUSH_INTERVAL_S, HEADER_FILE, LiveTeeSource, Recorder, tee_source

INFO = SourceInfo("end-effector", "right", {"imu": 100.0, "robot": 25.0}, name="flush test")


def _lines_on_disk(path):
    with open(path, encoding="utf-8") as f:  # what another process (the replay after a kill) sees
        return f.read().count("\n")


class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


class _Silent:
    """A live source whose poll returns one sample, then nothing (the stream stalls)."""

    info = INFO
    truth = None
    events: list = []
    clock_offsets: list = []
    origin = None
    ended = False
    end_reason = None

    def __init__(self):
        self.calls = 0

    def now(self):
        return 0.02

    def poll(self):
        self.calls += 1
        if self.calls > 1:
            return []
        return [ImuSample(t, np.zeros(3), np.array([0, 0, 9.81])) for t in (0.01, 0.02)]

    def health(self):
        return {}

    def __iter__(self):
        return iter(())

    def close(self):
        pass


def test_tick_flushes_a_stalled_stream_by_the_wall_clock(tmp_path):
    clock = _Clock()
    tee = tee_source(_Silent(), tmp_path / "rec")
    assert isinstance(tee, LiveTeeSource)  # a live source stays live when recorded
    tee.recorder.close()
    tee.recorder = Recorder(tmp_path / "rec2", INFO, clock=clock)
    assert len(tee.poll()) == 2
    csv = tmp_path / "rec2" / "imu.csv"
    assert _lines_on_disk(csv) == 2  # column names and the first sample: the second is buffered
    clock.now = FLUSH_INTERVAL_S / 2
    tee.poll()
    assert _lines_on_disk(csv) == 2
    clock.now = FLUSH_INTERVAL_S + 0.01
    assert tee.poll() == []
    assert _lines_on_disk(csv) == 3  # flushed although no new sample came
    tee.close()


def test_header_is_replaced_atomically_and_lists_the_streams(tmp_path):
    rec = Recorder(tmp_path / "r", INFO)
    rec.write(ImuSample(0.0, np.zeros(3), np.array([0, 0, 9.81])))
    header = json.loads((tmp_path / "r" / HEADER_FILE).read_text())
    assert list(header["streams"]) == ["imu"]
    assert not list((tmp_path / "r").glob("*.tmp"))  # no temporary file left behind
    rec.close()
