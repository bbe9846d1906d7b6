"""Levels: loading, validation errors naming file and field, placement for every subject."""
import numpy as np
import pytest

from tracking.level import list_levels, load_level
from tracking.body.subject import list_subjects, load_subject

RECT = """
kind = "rectangle"
cycles = 10
[geometry]
width = 0.36
depth = 0.22
"""


def write(tmp_path, text, name="lvl.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_shipped_levels_load():
    assert {"rectangle", "circle", "figure8", "reaching"} <= set(list_levels())
    for name in list_levels():
        lvl = load_level(name)
        assert lvl.name == name and lvl.kind in ("rectangle", "circle", "figure8", "reaching")
        assert lvl.session_duration > 0
    rect = load_level("rectangle")
    assert rect.geometry["width"] == 0.36 and rect.cycle_time == 4.6
    assert load_level("reaching").duration == 120.0


def test_minimal_file_takes_defaults(tmp_path):
    lvl = load_level(write(tmp_path, RECT))
    assert lvl.name == "lvl" and lvl.cycles == 10 and lvl.table["height"] == 0.65
    assert lvl.geometry["centre_offset"] == [0.0, 0.0]


@pytest.mark.parametrize("text, field", [
    (RECT.replace("width = 0.36", "width = -0.36"), "geometry.width"),
    (RECT.replace("width = 0.36", 'width = "wide"'), "geometry.width"),
    (RECT.replace("depth = 0.22\n", ""), "geometry.depth"),
    (RECT.replace('"rectangle"', '"triangle"'), "kind"),
    (RECT.replace("cycles = 10", "cycles = 2.5"), "cycles"),
    (RECT + "[placement]\nforwards = 0.3\n", "placement.forwards"),
    (RECT + "[geometry.extra]\n", "geometry.extra"),
    (RECT.replace("cycles = 10", "speed = 3"), "speed"),
    (RECT + "[table]\ndepth = 0.3\nbox_front = 0.2\n", "table.depth"),
])
def test_invalid_level_names_file_and_field(tmp_path, text, field):
    p = write(tmp_path, text)
    with pytest.raises(ValueError) as err:
        load_level(p)
    msg = str(err.value)
    assert str(p) in msg and f"field '{field}'" in msg


def test_bad_toml_and_unknown_level(tmp_path):
    p = write(tmp_path, "kind = [")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_level(p)
    with pytest.raises(ValueError, match="unknown level"):
        load_level("no-such-level")


@pytest.mark.parametrize("name", ["rectangle", "circle", "figure8", "reaching"])
def test_placement_reachable_for_every_subject_and_mirrored(name):
    lvl = load_level(name)
    for sname in list_subjects():
        right = load_subject(sname)
        pr = lvl.place(right)
        pl = lvl.place(load_subject(sname, arm_side="left"))
        np.testing.assert_allclose(pl.nominal_shoulder, pr.nominal_shoulder * [-1, 1, 1], atol=1e-12)
        np.testing.assert_allclose(pl.hip, pr.hip * [-1, 1, 1], atol=1e-12)
        pts = pr.path.polyline(200)
        np.testing.assert_allclose(pl.path.polyline(200), pts * [-1, 1, 1], atol=1e-12)
        # in front of and below the shoulder, within a comfortable reach of the arm
        rel = pts - pr.nominal_shoulder
        assert np.all(rel[:, 1] > 0.1) and np.all(rel[:, 2] < -0.05)
        arm = right.upper_arm_length + right.forearm_length + right.hand_length
        assert np.linalg.norm(rel, axis=1).max() < 0.92 * arm
        # box under the path, on the table
        top = pr.box_centre[2] + 0.5 * pr.box_size[2]
        assert top == pytest.approx(pts[0, 2] - lvl.table["hand_clearance"])
        assert pr.box_centre[2] - 0.5 * pr.box_size[2] == pytest.approx(lvl.table["height"])


def test_table_too_high_for_subject_is_reported(tmp_path):
    lvl = load_level(write(tmp_path, RECT + "[table]\nheight = 1.1\n"))
    with pytest.raises(ValueError, match="table.height"):
        lvl.place(load_subject("S1"))


def test_path_from_shoulder_inverts_place():
    for name in list_levels():
        lvl = load_level(name)
        for side in ("right", "left"):
            s = load_subject("S5", arm_side=side)
            pl = lvl.place(s)
            arm = s.upper_arm_length + s.forearm_length + s.hand_length
            path = lvl.path_from_shoulder(pl.nominal_shoulder, s.side_sign, arm)
            np.testing.assert_allclose(path.polyline(50), pl.path.polyline(50), atol=1e-12)
            assert path.side == s.side_sign


def test_a_level_sets_no_thresholds(tmp_path):
    """[thresholds] was parsed and never used (issue 11, case 10): a therapist editing it
    would have believed it; the thresholds are the patient's settings, and say so."""
    p = write(tmp_path, RECT + "[thresholds]\nradius = 0.05\n")
    with pytest.raises(ValueError, match=r"lvl\.toml: field 'thresholds': a level sets no thresholds; .*tolerance_m"):
        load_level(p)
