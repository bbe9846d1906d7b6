"""export c3d / export bids of a headless demo session, read back with ezc3d and as
TSV + JSON against the BIDS specification's required fields; no patient name in BIDS."""
import csv
import json
import math
import re

import numpy as np
import pytest

import main
from conftest import without_report
from game.session import read_tracking_csv
from tracking.hal import ImuSample
from tracking.sources.replay import ReplaySource

PATIENT = "Erika Mustermann"


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """A 30-s headless demo session of a named patient that kept its sensors."""
    from game.settings import PatientSettings, SettingsStore

    root = tmp_path_factory.mktemp("export")
    SettingsStore(root / "data").save(PatientSettings(name=PATIENT))
    out = root / "session"
    with without_report():  # the exports read the session files and the recording, never the report
        assert main.main(["play", "--headless", "--no-3d", "--profile", "demo", "--duration", "30",
                          "--screenshot-every", "1000", "--data-dir", str(root / "data"), "--patient", PATIENT,
                          "--record", str(root / "sensors"), "--out", str(out)]) == 0
    return root, out, json.loads((out / "session.json").read_text())


@pytest.mark.slow
def test_c3d_export_reads_back_with_ezc3d(demo):
    ezc3d = pytest.importorskip("ezc3d")
    root, out, session = demo
    assert main.main(["export", "c3d", str(out), "--out", str(root / "s.c3d")]) == 0
    c = ezc3d.c3d(str(root / "s.c3d"))
    labels = c["parameters"]["POINT"]["LABELS"]["value"]
    assert labels == ["shoulder", "elbow", "hand", "nominal_shoulder", "true_shoulder", "wrist_cuff", "proximal_cuff"]
    assert c["parameters"]["POINT"]["UNITS"]["value"] == ["mm"]
    rate = float(c["parameters"]["POINT"]["RATE"]["value"][0])
    cols = read_tracking_csv(out / "tracking.csv")
    assert rate == pytest.approx(1.0 / np.median(np.diff(cols["t"])))
    pts = c["data"]["points"]
    t0 = float(c["parameters"]["REHAB"]["T0_S"]["value"][0])
    assert t0 == pytest.approx(cols["t"][0], abs=1e-6)
    t0 = float(cols["t"][0])  # (C3D parameters are float32)
    # every logged state is a frame (the states come at the robot's 25 Hz): same values, in mm
    frame = np.round((cols["t"] - t0) * rate).astype(int)
    for j, prefix in enumerate(("shoulder", "elbow", "hand", "nominal", "truth_shoulder")):
        want = np.column_stack([cols[f"{prefix}_{a}"] for a in "xyz"]) * 1000.0
        got = pts[:3, j, frame].T
        assert np.array_equal(np.isnan(got), np.isnan(want)), prefix
        np.testing.assert_allclose(got[~np.isnan(want)], want[~np.isnan(want)], atol=1e-3)
    # the IMU as analogs, at 4 x the point rate, against the recording itself
    assert c["parameters"]["ANALOG"]["LABELS"]["value"] == ["gyr_x", "gyr_y", "gyr_z", "acc_x", "acc_y", "acc_z"]
    assert c["parameters"]["ANALOG"]["UNITS"]["value"] == ["rad/s"] * 3 + ["m/s^2"] * 3
    a_rate = float(c["parameters"]["ANALOG"]["RATE"]["value"][0])
    assert a_rate == 4 * rate
    imu = [s for s in ReplaySource(root / "sensors") if isinstance(s, ImuSample)]
    analogs = c["data"]["analogs"][0]
    for s in imu[100:110]:
        k = int(round((s.t - t0) * a_rate))
        np.testing.assert_allclose(analogs[:, k], np.concatenate([s.gyr, s.acc]), rtol=1e-6, atol=1e-6)
    # events: each cycle's start and its verdict
    ev = c["parameters"]["EVENT"]
    assert int(ev["USED"]["value"][0]) == 2 * len(session["cycles"]) > 0
    want = sorted([("cycle-start", cy["t_start"] - t0) for cy in session["cycles"]]
                  + [(cy["verdict"], cy["t_end"] - t0) for cy in session["cycles"]], key=lambda e: (e[1], e[0]))
    got = sorted(zip(ev["LABELS"]["value"], ev["TIMES"]["value"][1]), key=lambda e: (e[1], e[0]))
    assert [g[0] for g in got] == [w[0] for w in want]
    np.testing.assert_allclose([g[1] for g in got], [w[1] for w in want], atol=1e-4)


def _read_tsv(path, header=True):
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f, delimiter="\t"))
    return (rows[0], rows[1:]) if header else (None, rows)


MOTION_JSON_REQUIRED = ("SamplingFrequency", "TaskName")  # BIDS 1.9, motion: REQUIRED sidecar fields
CHANNELS_REQUIRED = ("name", "component", "type", "tracked_point", "units")  # in this order, first
EVENTS_REQUIRED = ("onset", "duration")
DESCRIPTION_REQUIRED = ("Name", "BIDSVersion")
CHANNEL_TYPES = {"ACCEL", "ANGACCEL", "GYRO", "JNTANG", "LATENCY", "MAGN", "MISC", "ORNT", "POS", "VEL"}
COMPONENTS = {"x", "y", "z", "quat_x", "quat_y", "quat_z", "quat_w", "n/a"}


@pytest.fixture(scope="module")
def bids(demo):
    root, out, session = demo
    assert main.main(["export", "bids", str(out), "--out", str(root / "bids")]) == 0
    return root / "bids", session


def test_bids_export_has_every_required_file_and_field(bids):
    root, session = bids
    desc = json.loads((root / "dataset_description.json").read_text())
    assert all(desc.get(k) for k in DESCRIPTION_REQUIRED) and desc["BIDSVersion"].startswith("1.9")
    header, rows = _read_tsv(root / "participants.tsv")
    assert header[0] == "participant_id" and len(rows) == 1 and re.fullmatch(r"sub-p[0-9a-f]{8}", rows[0][0])
    motion = root / rows[0][0] / "motion"
    systems = sorted(p.name.split("tracksys-")[1].split("_")[0] for p in motion.glob("*_motion.tsv"))
    assert systems == ["game", "imu", "robot"]
    for sys_name in systems:
        stem = next(motion.glob(f"*_tracksys-{sys_name}_*motion.tsv")).name[: -len("_motion.tsv")]
        assert re.fullmatch(rf"{rows[0][0]}_task-rectangle_tracksys-{sys_name}_run-1", stem)
        side = json.loads((motion / f"{stem}_motion.json").read_text())
        assert all(k in side for k in MOTION_JSON_REQUIRED) and side["TaskName"] == "rectangle"
        ch_header, channels = _read_tsv(motion / f"{stem}_channels.tsv")
        assert tuple(ch_header[:5]) == CHANNELS_REQUIRED
        assert all(c[2] in CHANNEL_TYPES and c[1] in COMPONENTS and c[4] for c in channels)
        _, data = _read_tsv(motion / f"{stem}_motion.tsv", header=False)
        assert data and all(len(r) == len(channels) for r in data)  # no header line, one column per channel
        assert all(v == "n/a" or math.isfinite(float(v)) for r in data[:200] for v in r)
        assert side["MotionChannelCount"] == len(channels)
        assert side["RecordingDuration"] == pytest.approx(len(data) / side["SamplingFrequency"])
    assert json.loads(next(motion.glob("*_tracksys-imu_*motion.json")).read_text())["SamplingFrequency"] == 100.0
    ev_header, events = _read_tsv(next(motion.glob("*_events.tsv")))
    assert tuple(ev_header[:2]) == EVENTS_REQUIRED
    t0 = read_tracking_csv(bids[0].parent / "session" / "tracking.csv")["t"][0]
    assert [(float(e[0]), e[4]) for e in events] == [(pytest.approx(c["t_start"] - t0, abs=1e-6), c["verdict"])
                                                     for c in session["cycles"]]


def test_bids_export_holds_no_patient_name_and_names_follow_the_validator(bids):
    root, _ = bids
    for path in root.rglob("*"):
        text = path.name + (path.read_text(encoding="utf-8") if path.is_file() else "")
        for part in PATIENT.lower().split():
            assert part not in text.lower(), path
    bids_validator = pytest.importorskip("bids_validator")
    validator = bids_validator.BIDSValidator()
    for path in root.rglob("*"):
        if path.is_file():
            assert validator.is_bids("/" + path.relative_to(root).as_posix()), path


def test_bids_columns_and_sidecars_against_the_bids_schema(bids):
    schema = pytest.importorskip("bidsschematools.schema").load_schema()
    root, _ = bids
    channels = schema.rules.tabular_data.motion.motionChannels
    required = [c.split("__")[0] for c, level in channels.columns.items() if level == "required"]
    types = set(schema.objects.columns["type__channels"]["enum"])
    for f in root.rglob("*_channels.tsv"):
        header, rows = _read_tsv(f)
        assert header[: len(channels.initial_columns)] == [c.split("__")[0] for c in channels.initial_columns]
        assert set(required) <= set(header) and all(r[header.index("type")] in types for r in rows)
    sidecar_required = [k for group in schema.rules.sidecars.motion.values() for k, v in group["fields"].items()
                        if (v if isinstance(v, str) else v["level"]) == "required"]
    assert {"SamplingFrequency", "TaskName"} <= set(sidecar_required)
    for f in root.rglob("*_motion.json"):
        assert set(sidecar_required) <= set(json.loads(f.read_text()))


def test_bids_subject_ids_are_checked(demo, tmp_path, capsys):
    _, out, _ = demo
    assert main.main(["export", "bids", str(out), "--out", str(tmp_path / "b"), "--subject", "Mustermann1"]) == 2
    assert "contains the patient's name" in capsys.readouterr().err
    assert main.main(["export", "bids", str(out), "--out", str(tmp_path / "b"), "--subject", "ab-1"]) == 2
    assert "letters and digits" in capsys.readouterr().err
    assert main.main(["export", "bids", str(out), "--out", str(tmp_path / "b"), "--subject", "K07"]) == 0
    assert main.main(["export", "bids", str(out), "--out", str(tmp_path / "b"), "--subject", "K07"]) == 0
    assert sorted(p.name for p in (tmp_path / "b" / "sub-K07" / "motion").glob("*_events.tsv")) == \
        ["sub-K07_task-rectangle_run-1_events.tsv", "sub-K07_task-rectangle_run-2_events.tsv"]
