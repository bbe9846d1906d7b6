"""simulate --device exoskeleton and evaluate optical --source replay: a recording and its
optical truth carry everything the in-memory evaluation has (identical figures)."""
import argparse
import json

import numpy as np
import pytest

from tracking.evaluation import metrics as M
from tracking.evaluation.optical import command
from tracking.evaluation.optical.errors import match_times
from tracking.evaluation.optical.recording import evaluate_recording, evaluate_source
from tracking.sim.exo_source import ExoSimConfig
from tracking.sources import cli_simulate as cli

# a dataset is simulated and published with whole camera images (windowed rendering is for
# online play only): the in-memory reference must render them the same way
WHOLE_IMAGES = ExoSimConfig(windowed_render=False)

SAMPLES = 60
DURATION = SAMPLES / 66.6


def parse(module, *argv):
    p = argparse.ArgumentParser()
    module.add_arguments(p)
    return p.parse_args(list(argv))


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("exo") / "rec"
    args = parse(cli, "--device", "exoskeleton", "--dataset", "COMB", "--duration", str(DURATION),
                 "--subject", "S1", "--seed", "4", "--out", str(out))
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert cli.run(args) == 0
    return out, buf.getvalue()


@pytest.fixture(scope="module")
def in_memory():
    """The same dataset / seed / length evaluated on the simulated source directly."""
    from tracking.sim.exo_source import SimulatedExoSource

    out = {}
    for method in ("default", "exoskeleton-angles"):
        src = SimulatedExoSource("COMB", "S1", samples=SAMPLES, seed=4, config=WHOLE_IMAGES)
        out[method] = evaluate_source(src, src.truth, method)
        src.close()
    return out


FIGURES = ("estimates", "estimates_with_pose", "valid_fraction", "unmatched_estimates", "marker_rms_mm",
           "arm_position_rms_mm", "arm_orientation_rms_deg", "gh_rms_deg", "status", "flags")


@pytest.mark.slow
def test_simulate_exoskeleton_records_sensors_and_optical_truth(recording):
    from tracking.truth.optical import read_optical_truth
    from tracking.sources.replay import ReplaySource

    out, printed = recording
    line = printed.strip()
    assert "\n" not in line and "dataset COMB" in line and "samples exo 60, camera_r0 60, camera_r1 60" in line
    assert "true GH range alpha" in line and "x real time" in line
    rec = ReplaySource(out)
    assert rec.counts == {"exo": SAMPLES, "camera_r0": SAMPLES, "camera_r1": SAMPLES}
    tr = read_optical_truth(out)
    assert rec.info.robot_kind == "exoskeleton" and np.array_equal(rec.truth.t, tr.t)  # the replay finds it
    assert len(tr.t) == len(tr.t_exo) == SAMPLES
    assert tr.meta["dataset"] == "COMB" and tr.meta["subject"] == "S1" and tr.meta["seed"] == 4
    frames = [s for s in ReplaySource(out) if s.stream == "camera"]
    assert np.array_equal([f.t for f in frames[::2]], tr.t)  # the truth is at the frames' times


@pytest.mark.parametrize("method", ["default", "exoskeleton-angles"])
@pytest.mark.slow
def test_replayed_recording_gives_the_in_memory_figures(recording, in_memory, method):
    out, _ = recording
    got = evaluate_recording(out, method)
    want = in_memory[method]
    got_json, want_json = got.as_dict(), want.as_dict()
    for key in FIGURES:  # (as JSON text: floats by repr, exact; NaN as null)
        assert M.to_json(got_json[key]) == M.to_json(want_json[key]), key
    assert got.estimates_with_pose == SAMPLES and got.unmatched_estimates == 0
    if method == "default":
        assert got.arm_position_rms_mm < 3.0 and got.arm_orientation_rms_deg < 1.5
        assert got.marker_rms_mm.m0 < 3.0 and got.marker_rms_mm.m1 < 3.0
    else:  # the encoders-only baseline: no markers, and clearly worse than the cameras
        assert np.isnan(got.marker_rms_mm.m0)
        assert got.arm_orientation_rms_deg > 2 * in_memory["default"].arm_orientation_rms_deg


@pytest.mark.slow
def test_calibration_sim_calibrates_for_the_truths_subject_and_seed(recording, in_memory):
    """Slow: the whole calibration procedure (calibration object and CAL movement rendered
    and tracked) before the evaluation."""
    out, _ = recording
    got = evaluate_recording(out, "default", calibration="sim")
    design = in_memory["default"]
    assert got.calibration.gh_centre_error_mm < 5.0 and got.calibration.mounts["r0"].mount_error_mm < 0.5
    assert got.as_dict()["calibration"]["r0_mount_error_mm"] == got.calibration.mounts["r0"].mount_error_mm
    # the calibrated camera mounts (design mounts 2 mm off) remove most of the arm position error
    assert got.arm_position_rms_mm < 0.8 * design.arm_position_rms_mm
    assert got.marker_rms_mm.m0 < 0.5 * design.marker_rms_mm.m0


def test_evaluate_optical_source_replay_command(recording, tmp_path, capsys):
    out, _ = recording
    dest = tmp_path / "r.json"
    args = parse(command, "--source", "replay", str(out), "--method", "paper", "--json", str(dest))
    assert command.run(args) == 0
    back = json.loads(dest.read_text())
    assert json.loads(capsys.readouterr().out) == back
    assert back["method"] == "paper" and back["estimates"] == SAMPLES and back["truth"]["seed"] == 4
    assert 0 < back["arm_orientation_rms_deg"] < 5 and back["status"]
    # a truth given separately (live sessions: publish --out DIR) works the same
    args = parse(command, "--source", "replay", str(out), "--truth", str(out / "optical_truth"))
    assert command.run(args) == 0
    assert json.loads(capsys.readouterr().out)["estimates"] == SAMPLES


def test_evaluate_optical_arguments_keep_the_full_evaluation(tmp_path):
    a = parse(command, "--out", "x", "--json", "y.json", "--quick")
    assert a.out == "x" and a.source is None and a.method == "default"
    a = parse(command, "--source", "replay", "DIR")
    assert a.out is None and a.source == ["replay", "DIR"]
    for argv in ([], ["--out", "x", "--source", "replay", "DIR"], ["--source", "replay", "D", "--method", "x"]):
        with pytest.raises(SystemExit):
            parse(command, *argv)
    with pytest.raises(ValueError, match="only 'replay DIR'"):
        command.run(parse(command, "--source", "sim"))


def test_a_recording_without_optical_truth_is_named(tmp_path):
    from tracking.hal import ExoSample, ListSource, SourceInfo
    from tracking.sources.recorder import record

    info = SourceInfo("exoskeleton", "right", {"exo": 66.6}, exo_joints=("a", "b"))
    record(ListSource(info, [ExoSample(0.0, np.zeros(2))]), tmp_path / "rec")
    with pytest.raises(FileNotFoundError, match="optical_truth/header.json"):
        evaluate_recording(tmp_path / "rec")


def test_an_end_effector_recording_is_sent_to_the_inertial_study(tmp_path):
    from tracking.hal import ImuSample, ListSource, SourceInfo
    from tracking.sources.recorder import record

    info = SourceInfo("end-effector", "right", {"imu": 100.0}, name="cable")
    record(ListSource(info, [ImuSample(0.0, np.zeros(3), np.zeros(3))]), tmp_path / "rec")
    with pytest.raises(ValueError, match="end-effector device.*evaluate inertial --source replay"):
        evaluate_recording(tmp_path / "rec")


def test_match_times_pairs_within_the_tolerance():
    k = match_times([0.0004, 1.5, 2.0, -1.0, 0.9995, 7.0], [0.0, 1.0, 2.0])
    assert k.tolist() == [0, -1, 2, -1, 1, -1]
    assert match_times([1.0], []).tolist() == [-1]
    assert match_times([0.5, 3.0], [0.5]).tolist() == [0, -1]


def test_simulate_publish_and_play_share_the_device_options():
    from game import cli_play
    from tracking.sources import cli_publish
    from tracking.sources.select import open_simulated_exoskeleton

    for module in (cli, cli_publish):
        a = parse(module, "--out", "d")
        assert a.device == "end-effector" and a.dataset is None  # the default stays the cable robot
        a = parse(module, "--out", "d", "--device", "exoskeleton", "--dataset", "SFE")
        assert a.device == "exoskeleton" and a.dataset == "SFE"
        with pytest.raises(SystemExit):
            parse(module, "--out", "d", "--device", "cable")
    assert parse(cli_play, "--device", "exoskeleton").device == "exoskeleton"
    left = open_simulated_exoskeleton(parse(cli, "--out", "d", "--device", "exoskeleton", "--arm", "left",
                                            "--dataset", "SFE", "--duration", "0.5"))
    assert left.info.arm_side == "left" and left.subject.arm_side == "left"  # the mirrored device
    left.close()
    with pytest.raises(ValueError, match="--duration"):
        open_simulated_exoskeleton(parse(cli, "--out", "d", "--device", "exoskeleton", "--duration", "0"))
    with pytest.raises(ValueError, match="optical dataset 'XYZ'"):
        open_simulated_exoskeleton(parse(cli, "--out", "d", "--device", "exoskeleton", "--dataset", "XYZ"))
    # without --dataset the scripted patient plays the level in the exoskeleton
    src = open_simulated_exoskeleton(parse(cli, "--out", "d", "--device", "exoskeleton", "--profile", "proper",
                                           "--duration", "3"))
    assert src.dataset is None and src.truth.cycles is not None
    src.close()


def test_publish_exoskeleton_writes_the_optical_truth(tmp_path, capsys):
    pytest.importorskip("pylsl")
    from tracking.truth.optical import read_optical_truth
    from tracking.sources import cli_publish

    out = tmp_path / "emu"
    args = parse(cli_publish, "--device", "exoskeleton", "--dataset", "SFE", "--duration", "0.3", "--seed", "2",
                 "--wait", "0", "--out", str(out))
    assert cli_publish.run(args) == 0
    tr = read_optical_truth(out)
    assert len(tr.t_exo) == 20 and tr.meta["dataset"] == "SFE" and tr.meta["seed"] == 2
    assert not (out / "truth").exists() and (out / "publish.json").exists()
    assert "done: 60 samples pushed" in capsys.readouterr().out


@pytest.mark.slow
def test_live_exoskeleton_session_is_evaluated_against_the_emulators_truth(tmp_path):
    """publish --device exoskeleton in one process, record --source lsl in another, then
    evaluate optical --source replay REC --truth EMU (real time, ~10 s)."""
    pytest.importorskip("pylsl")
    import os
    import subprocess
    import sys
    import uuid
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    env = {**os.environ, "PYTHONPATH": str(root)}
    session = f"exo-{uuid.uuid4().hex[:8]}"
    emu, rec = tmp_path / "emu", tmp_path / "rec"
    publisher = subprocess.Popen([sys.executable, "main.py", "publish", "--device", "exoskeleton", "--dataset", "SFE",
                                  "--duration", "4", "--wait", "30", "--session", session, "--out", str(emu)],
                                 cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        recorder = subprocess.run([sys.executable, "main.py", "record", "--source", "lsl", "--lsl-source-id", session,
                                   "--lsl-timeout", "30", "--duration", "4", "--out", str(rec)],
                                  cwd=root, env=env, capture_output=True, text=True, timeout=120)
    finally:
        pub_out, _ = publisher.communicate(timeout=120)
    assert publisher.returncode == 0 and recorder.returncode == 0, (pub_out, recorder.stderr)
    got = evaluate_recording(rec, "default", truth_dir=emu)
    assert got.unmatched_estimates == 0 and got.estimates >= 260 and got.valid_fraction == 1.0
    # the live session is the simulated one: the in-memory figures, up to the ~1e-13 s the
    # LSL time stamps carry (they move the encoder extrapolation)
    from tracking.sim.exo_source import SimulatedExoSource

    src = SimulatedExoSource("SFE", "S1", samples=266, seed=0, config=WHOLE_IMAGES)
    want = evaluate_source(src, src.truth, "default")
    src.close()
    assert got.estimates == want.estimates
    assert got.arm_position_rms_mm == pytest.approx(want.arm_position_rms_mm, rel=1e-9)
    assert got.arm_orientation_rms_deg == pytest.approx(want.arm_orientation_rms_deg, rel=1e-9)
    assert got.marker_rms_mm.m1 == pytest.approx(want.marker_rms_mm.m1, rel=1e-9)


def test_re_recording_a_replayed_exoskeleton_session_keeps_its_optical_truth(recording, tmp_path, capsys):
    from tracking.truth.optical import read_optical_truth
    from tracking.sources import cli_record
    from tracking.sources.replay import ReplaySource

    out, _ = recording
    copy = tmp_path / "copy"
    assert cli_record.run(parse(cli_record, "--source", "replay", str(out), "--out", str(copy))) == 0
    a, b = read_optical_truth(out), read_optical_truth(copy)
    assert np.array_equal(a.t, b.t) and np.array_equal(a.joints["G"], b.joints["G"]) and a.meta == b.meta
    truth = ReplaySource(copy).truth  # the replay's truth is the optical one, with the GH centres as shoulder
    assert np.array_equal(truth.shoulder, a.joints["G"][:, :3, 3])
