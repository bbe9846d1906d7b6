"""The optical truth folder (tracking.truth.optical): exact round trip, errors naming
file and line, and no confusion with the end-effector truth."""
import json

import numpy as np
import pytest

from tracking.truth.end_effector import Truth, read_truth, write_truth
from tracking.truth.optical import (ENCODERS_FILE, FRAMES_FILE, OPTICAL_TRUTH_DIR, OpticalTruthRecord, frame_columns,
                                    read_optical_truth, write_optical_truth)


@pytest.fixture(scope="module")
def source():
    from tracking.sim.exo_source import SimulatedExoSource

    src = SimulatedExoSource("SIR", "S2", samples=40, seed=5)
    yield src
    src.close()


@pytest.fixture
def written(source, tmp_path):
    return write_optical_truth(source.truth, tmp_path, source.info.exo_joints, source.truth_meta())


def _same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def test_round_trip_is_exact_to_the_bit(source, written, tmp_path):
    tr = source.truth
    back = read_optical_truth(tmp_path)
    assert isinstance(back, OpticalTruthRecord) and written == tmp_path / OPTICAL_TRUTH_DIR
    for name in ("t", "gh", "q", "t_exo", "q_exo"):
        assert _same_bits(getattr(back, name), getattr(tr, name)), name
    for group in ("markers", "joints", "cameras", "exo_markers", "exo_joints", "mounts", "cam_link"):
        want, got = getattr(tr, group), getattr(back, group)
        assert set(got) == set(want), group
        for k in want:
            assert _same_bits(got[k], want[k]), (group, k)
    assert _same_bits(back.T_arm_m0, tr.T_arm_m0)
    assert back.meta == {"subject": "S2", "dataset": "SIR", "seed": 5, "source": source.info.name, "samples": 40}
    assert back.joint_names == source.info.exo_joints
    assert _same_bits(back.nominal_shoulder, np.asarray(getattr(tr, "nominal_shoulder", np.zeros(3)), float))
    assert back.cycles == []  # (a dataset has no cycles)
    # the folder itself reads too, and writing the record back gives the same bytes
    rec = read_optical_truth(written)
    again = write_optical_truth(rec, tmp_path / "copy", rec.joint_names, rec.meta)
    for f in (FRAMES_FILE, ENCODERS_FILE, "cycles.csv", "header.json"):
        assert (again / f).read_bytes() == (written / f).read_bytes(), f


def test_an_exercise_sessions_cycles_round_trip(written, tmp_path):
    from dataclasses import replace

    from tracking.truth.cycles import Cycle

    cycles = [Cycle(0, 0.1, 4.2, "proper", 0.0, 0.01), Cycle(1, 4.2, 8.0 / 3.0, "compensatory", 0.25, 0.061)]
    rec = replace(read_optical_truth(written), cycles=cycles, nominal_shoulder=np.array([0.1, -0.2, 1.0 / 3.0]))
    back = read_optical_truth(write_optical_truth(rec, tmp_path / "ex", rec.joint_names))
    assert back.cycles == cycles and _same_bits(back.nominal_shoulder, rec.nominal_shoulder)
    (tmp_path / "ex" / OPTICAL_TRUTH_DIR / "cycles.csv").write_text(
        "index,t_start,t_end,label,fraction_outside,max_displacement\n0,0.1,x,proper,0,0\n")
    with pytest.raises(ValueError, match=r"cycles\.csv:2: field 't_end': expected a number, got 'x'"):
        read_optical_truth(tmp_path / "ex")


def test_columns_are_named_and_poses_take_their_first_three_rows(source, written):
    lines = (written / FRAMES_FILE).read_text().splitlines()
    names = lines[0].split(",")
    assert tuple(names) == frame_columns(source.info.exo_joints)
    assert names[:6] == ["t", "gh_y", "gh_x", "gh_z", "m0_00", "m0_01"] and "r1_23" in names
    row = [float(v) for v in lines[3].split(",")]
    assert row[names.index("m1_13")] == source.truth.markers["m1"][2, 1, 3]
    assert row[names.index("q_elbow")] == source.truth.q[2, source.info.exo_joints.index("elbow")]
    header = json.loads((written / "header.json").read_text())
    assert header["format"] == "rehab-optical-truth" and header["version"] == 1
    assert header["columns"][FRAMES_FILE] == names


def _edit_line(path, lineno, fn):
    lines = path.read_text().split("\n")
    lines[lineno - 1] = fn(lines[lineno - 1])
    path.write_text("\n".join(lines))


def test_malformed_files_name_file_and_line(written, tmp_path):
    frames = written / FRAMES_FILE
    good = frames.read_text()
    _edit_line(frames, 7, lambda ln: ln.rsplit(",", 1)[0])  # a field short
    with pytest.raises(ValueError, match=r"frames\.csv:7: expected \d+ fields"):
        read_optical_truth(tmp_path)
    frames.write_text(good)
    _edit_line(frames, 4, lambda ln: ",".join(ln.split(",")[:5] + ["x1"] + ln.split(",")[6:]))
    with pytest.raises(ValueError, match=r"frames\.csv:4: field 'm0_01': expected a number, got 'x1'"):
        read_optical_truth(tmp_path)
    frames.write_text(good)
    lines = good.split("\n")
    frames.write_text("\n".join(lines[:5] + [lines[3]] + lines[5:]))  # a repeated (earlier) time
    with pytest.raises(ValueError, match=r"frames\.csv:6: field 't': expected a time after"):
        read_optical_truth(tmp_path)
    frames.write_text(good[:-30])  # cut off
    with pytest.raises(ValueError, match=r"frames\.csv:\d+: last line has no final newline"):
        read_optical_truth(tmp_path)
    frames.write_text(good.replace("q_elbow", "q_elbowx", 1))
    with pytest.raises(ValueError, match=r"frames\.csv:1: expected .*missing column\(s\) q_elbow"):
        read_optical_truth(tmp_path)
    frames.write_text(good)
    (written / ENCODERS_FILE).unlink()
    with pytest.raises(FileNotFoundError, match="encoders.csv"):
        read_optical_truth(tmp_path)


def test_header_errors_name_the_field_and_a_newer_version_is_refused(written, tmp_path):
    hpath = written / "header.json"
    good = json.loads(hpath.read_text())
    hpath.write_text(json.dumps({**good, "version": 2}))
    with pytest.raises(ValueError, match=r"header\.json: optical truth version 2 is newer than this program reads"):
        read_optical_truth(tmp_path)
    bad = json.loads(json.dumps(good))
    bad["mounts"]["T_elw_m1"] = bad["mounts"]["T_elw_m1"][:3]
    hpath.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match=r"header\.json: field 'mounts\.T_elw_m1': expected a 4x4 matrix"):
        read_optical_truth(tmp_path)
    hpath.write_text(json.dumps({**good, "joint_names": []}))
    with pytest.raises(ValueError, match="field 'joint_names'"):
        read_optical_truth(tmp_path)
    hpath.write_text("{not json")
    with pytest.raises(ValueError, match=r"header\.json: not valid JSON"):
        read_optical_truth(tmp_path)
    with pytest.raises(FileNotFoundError, match="optical_truth/header.json"):
        read_optical_truth(tmp_path / "nothing-here")


def _tiny_end_effector_truth(n=4) -> Truth:
    z3, z4 = np.zeros((n, 3)), np.tile([1.0, 0, 0, 0], (n, 1))
    return Truth(t=np.arange(n) / 100.0, shoulder=z3, elbow=z3, wrist=z3, hand=z3, upper_arm_quat=z4,
                 sensor_quat=z4, elbow_angle=np.zeros(n), gh_angles=z3, trunk_angles=z3,
                 girdle_angles=np.zeros((n, 2)), compensation=np.zeros(n), phase=np.zeros(n))


def test_the_two_truth_kinds_refuse_each_other_by_name(written, tmp_path):
    with pytest.raises(ValueError, match="optical-exoskeleton truth.*read_optical_truth"):
        read_truth(tmp_path)
    with pytest.raises(ValueError, match="optical-exoskeleton truth.*read_optical_truth"):
        read_truth(written)
    ee = tmp_path / "ee"
    folder = write_truth(_tiny_end_effector_truth(), ee)
    assert len(read_truth(ee).t) == 4  # (its own reader still reads it)
    with pytest.raises(ValueError, match="end-effector truth.*read_truth"):
        read_optical_truth(ee)
    with pytest.raises(ValueError, match="end-effector truth.*read_truth"):
        read_optical_truth(folder)


def test_writer_refuses_what_it_cannot_write_exactly(source, tmp_path):
    from dataclasses import replace

    tr = source.truth
    bent = dict(tr.markers)
    bent["m1"] = tr.markers["m1"].copy()
    bent["m1"][3, 3, 0] = 1e-9  # not a homogeneous transform: the 12 columns would lose it
    with pytest.raises(ValueError, match=r"m1\[3\]: not a homogeneous transform"):
        write_optical_truth(replace(tr, markers=bent), tmp_path, source.info.exo_joints)
    with pytest.raises(ValueError, match="gh: expected shape"):
        write_optical_truth(replace(tr, gh=tr.gh[:-1]), tmp_path, source.info.exo_joints)
    with pytest.raises(ValueError, match="joint_names: expected 9 names"):
        write_optical_truth(tr, tmp_path, ("a", "b"))
