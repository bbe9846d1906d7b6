"""Subjects: anthropometric defaults (Winter 2009), shipped S1..S5, subject files."""
import pytest

from tracking.body.subject import Subject, list_subjects, load_subject


def test_defaults_follow_winter_fractions():
    s = Subject(name="x", height=1.80)
    assert s.upper_arm_length == pytest.approx(0.186 * 1.8)
    assert s.forearm_length == pytest.approx(0.146 * 1.8)
    assert s.hand_length == pytest.approx(0.4 * 0.108 * 1.8)
    assert s.shoulder_breadth == pytest.approx(0.259 * 1.8)
    assert s.trunk_length + s.acromion_offset == pytest.approx((0.818 - 0.530) * 1.8)


def test_shipped_subjects_span_the_paper():
    names = list_subjects()
    assert names == ["S1", "S2", "S3", "S4", "S5"]
    subs = [load_subject(n) for n in names]
    heights = [s.height for s in subs]
    arms = [s.upper_arm_length for s in subs]
    assert min(heights) == pytest.approx(1.60) and max(heights) == pytest.approx(1.92)
    assert min(arms) == pytest.approx(0.28) and max(arms) == pytest.approx(0.33)
    assert load_subject("S3", arm_side="left").arm_side == "left"


def test_subject_file_fields_optional_over_defaults(tmp_path):
    p = tmp_path / "me.toml"
    p.write_text('base = "S2"\nforearm_length = 0.25\narm_side = "left"\n')
    s = load_subject(p)
    assert s.name == "S2" and s.height == 1.67 and s.forearm_length == 0.25 and s.arm_side == "left"
    p.write_text("height = 1.70\n")
    s = load_subject(p)
    assert s.name == "me" and s.upper_arm_length == pytest.approx(0.186 * 1.7)
    p.write_text("seat_height = 0.5\n")  # no height: starts from S3
    s = load_subject(p)
    assert s.height == 1.75 and s.upper_arm_length == 0.305 and s.seat_height == 0.5


@pytest.mark.parametrize("text, field", [
    ("height = 3.0\n", "height"),
    ("height = 1.7\nupper_arm_length = 0.9\n", "upper_arm_length"),
    ('height = 1.7\narm_side = "middle"\n', "arm_side"),
    ("height = 1.7\nwingspan = 2\n", "wingspan"),
    ('base = "S7"\n', "base"),
    ('height = "tall"\n', "height"),
])
def test_invalid_subject_file_names_file_and_field(tmp_path, text, field):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ValueError) as err:
        load_subject(p)
    assert str(p) in str(err.value) and f"field '{field}'" in str(err.value)


def test_unknown_subject_name():
    with pytest.raises(ValueError, match="unknown subject"):
        load_subject("S9")


def test_subject_dict_round_trip():
    s = load_subject("S4", arm_side="left")
    assert Subject(**s.to_dict()) == s
