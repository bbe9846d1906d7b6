"""The one TOML field checker (tracking.io.toml): values in their Python types, and every
refusal in one form naming the file, the field and what was expected."""
import pytest

from tracking.io.toml import check_choice, check_known, check_number, check_vector


def test_numbers_come_back_typed_within_their_range():
    assert check_number("f.toml", "a", 3, 0, 5) == 3.0 and isinstance(check_number("f.toml", "a", 3, 0, 5), float)
    assert check_number("f.toml", "n", 4.0, 1, 10, integer=True) == 4
    assert check_number("f.toml", "x", -1e9) == -1e9  # no bounds


@pytest.mark.parametrize("value, kw, message", [
    (True, {}, "field 'a': expected a number, got True"),  # a TOML boolean is no number
    (float("nan"), {"lo": 0}, "field 'a': expected a number >= 0, got nan"),
    (0.0, {"lo": 0, "lo_open": True, "unit": "Hz"}, r"field 'a': expected a number > 0 Hz \(the allowed range\), got 0.0"),
    (0.4, {"lo": 0.5, "hi": 2}, r"field 'a': expected a number in \[0.5, 2\] \(the allowed range\), got 0.4"),
    (2.5, {"lo": 1, "hi": 10, "integer": True}, r"field 'a': expected an integer in \[1, 10\], got 2.5"),
])
def test_refusals_name_file_field_and_range(value, kw, message):
    with pytest.raises(ValueError, match="^f.toml: " + message + "$"):
        check_number("f.toml", "a", value, **kw)


def test_vectors_choices_and_unknown_fields():
    assert check_vector("f.toml", "o", [1, 0.5], 2, bound=1.0) == (1.0, 0.5)
    with pytest.raises(ValueError, match=r"field 'o': expected 2 finite numbers \[u, v\], each within \+-1"):
        check_vector("f.toml", "o", [1.5, 0], 2, bound=1.0, what="[u, v]")
    with pytest.raises(ValueError, match="field 'side': expected one of 'right', 'left', got 'up'"):
        check_choice("f.toml", "side", "up", ("right", "left"))
    with pytest.raises(ValueError, match=r"^f.toml: unknown field 'table.hieght'; expected one of depth, height$"):
        check_known("f.toml", {"height": 1, "hieght": 2}, {"height", "depth"}, "table.")
