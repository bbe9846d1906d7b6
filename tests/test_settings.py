"""Therapist settings: validation (field and range named), TOML round trip, atomic save,
safe patient folder names, previous valid settings kept on error."""
import os

import pytest

from game.settings import (PatientSettings, SettingsError, SettingsStore, TornHistoryWarning, dumps, load_file,
                           load_or_keep,
                           safe_name, save_file, validate, with_value)


def test_round_trip_through_toml(tmp_path):
    s = PatientSettings(name="Anna Müller", tolerance_m=0.08, fraction_outside=0.25, time_outside_s=1.5,
                        arm_side="left", upper_arm_length_m=0.31, exercise_plan=("circle", "rectangle"),
                        difficulty=7, difficulty_override=True)
    path = save_file(s, tmp_path / "p.toml")
    assert load_file(path) == s
    # None (= the device's value) is written by omission and read back as None
    assert "upper_arm_length_m" in path.read_text()
    assert "sensor_to_elbow_m" not in path.read_text()
    assert load_file(path).sensor_to_elbow_m is None


@pytest.mark.parametrize("field,value,fragment", [
    ("tolerance_m", 0.5, "[0.02, 0.3]"),
    ("fraction_outside", 1.2, "[0, 1]"),
    ("time_outside_s", -1.0, "[0, 10]"),
    ("difficulty", 11, "[1, 10]"),
    ("difficulty", 2.5, "integer"),
    ("arm_side", "middle", "right"),
    ("robot_kind", "tablet", "end-effector"),
    ("tolerance_m", "ten", "expected a number"),
])
def test_invalid_value_names_file_field_and_range(tmp_path, field, value, fragment):
    import json

    path = tmp_path / "bad.toml"
    lines = [line for line in dumps(PatientSettings()).splitlines() if not line.startswith(f"{field} =")]
    path.write_text("\n".join(lines) + f"\n{field} = {json.dumps(value)}\n")
    with pytest.raises(SettingsError) as e:
        load_file(path)
    msg = str(e.value)
    assert str(path) in msg and repr(field) in msg and fragment in msg


def test_unknown_field_and_bad_toml_are_refused(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text('name = "a"\ntolerance = 0.1\n')
    with pytest.raises(SettingsError, match="unknown field 'tolerance'"):
        load_file(p)
    p.write_text("name = \n")
    with pytest.raises(SettingsError, match="not valid TOML"):
        load_file(p)


def test_with_value_validates_and_keeps_the_original():
    s = PatientSettings()
    assert with_value(s, "tolerance_m", 0.12).tolerance_m == 0.12
    with pytest.raises(SettingsError, match="'tolerance_m'.*allowed range"):
        with_value(s, "tolerance_m", 0.01)
    assert s.tolerance_m == 0.10


def test_save_is_atomic_and_never_writes_invalid_settings(tmp_path, monkeypatch):
    path = tmp_path / "p.toml"
    good = PatientSettings(name="A", tolerance_m=0.07)
    save_file(good, path)
    with pytest.raises(SettingsError, match="tolerance_m"):
        save_file(PatientSettings(name="A", tolerance_m=3.0), path)  # constructed unchecked, refused on save
    assert load_file(path) == good
    # a crash while writing leaves the old file and no temporary behind
    def boom(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        save_file(PatientSettings(name="A", tolerance_m=0.09), path)
    assert load_file(path) == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.toml"]


def test_load_or_keep_returns_previous_on_error(tmp_path):
    prev = PatientSettings(name="B", tolerance_m=0.06)
    p = tmp_path / "s.toml"
    p.write_text('name = "B"\nfraction_outside = 7\n')
    kept, err = load_or_keep(p, prev)
    assert kept is prev
    assert str(p) in err and "'fraction_outside'" in err and "[0, 1]" in err
    p.write_text('name = "B"\nfraction_outside = 0.3\n')
    new, err = load_or_keep(p, prev)
    assert err is None and new.fraction_outside == 0.3


@pytest.mark.parametrize("name", ["../../etc/passwd", "a/b", "..", "C:\\x", "名前", " spaced  name "])
def test_safe_name_stays_inside_the_data_folder(tmp_path, name):
    store = SettingsStore(tmp_path)
    folder = store.patient_dir(name)
    assert folder.parent == tmp_path / "patients"
    assert "/" not in safe_name(name) and "\\" not in safe_name(name) and not safe_name(name).startswith(".")
    store.save(PatientSettings(name=name.strip()))
    assert store.load(name).name == name.strip()


def test_distinct_names_get_distinct_folders():
    assert safe_name("Müller") != safe_name("Muller")
    assert safe_name("Anna") == safe_name("Anna")
    with pytest.raises(SettingsError):
        safe_name("   ")


def test_store_lists_patients_and_history(tmp_path):
    store = SettingsStore(tmp_path)
    assert store.patients() == []
    store.save(PatientSettings(name="Zoe"))
    store.save(PatientSettings(name="adam"))
    assert store.patients() == ["adam", "Zoe"]
    assert store.load("new one") == PatientSettings(name="new one")
    store.append_history("Zoe", {"score": 10})
    store.append_history("Zoe", {"score": 12})
    assert [h["score"] for h in store.history("Zoe")] == [10, 12]
    # patient data like the session files: readable by the user only
    assert store.history_path("Zoe").stat().st_mode & 0o077 == 0


def test_thresholds_for_the_judge():
    th = PatientSettings(tolerance_m=0.08, fraction_outside=0.3, time_outside_s=2.0).thresholds()
    assert (th.radius, th.fraction_outside, th.time_outside) == (0.08, 0.3, 2.0)


def test_validate_defaults_and_plan():
    s = validate({"exercise_plan": "circle"})
    assert s.exercise_plan == ("circle",)
    with pytest.raises(SettingsError, match="exercise_plan"):
        validate({"exercise_plan": []})


# -- issue 11, case 9: sessions filed under the patient asked for -------------------------

def test_patient_asked_for_decides_the_profile_name(tmp_path):
    """A settings file without ``name`` (hand-written, or copied) is the patient's whose
    folder it lies in, never "guest": history and difficulty follow --patient."""
    store = SettingsStore(tmp_path)
    path = store.settings_path("Anna")
    path.parent.mkdir(parents=True)
    path.write_text("tolerance_m = 0.08\ndifficulty = 7\n", encoding="utf-8")
    s = store.load("Anna")
    assert (s.name, s.tolerance_m, s.difficulty) == ("Anna", 0.08, 7)
    store.save(s)  # and the adapted profile goes back to Anna's folder
    assert store.load("Anna").name == "Anna"
    assert not store.settings_path("guest").exists()


def test_profile_of_another_patient_is_refused_naming_both(tmp_path):
    store = SettingsStore(tmp_path)
    path = store.settings_path("Anna")
    path.parent.mkdir(parents=True)
    path.write_text('name = "Bob"\n', encoding="utf-8")
    with pytest.raises(SettingsError, match=r"settings\.toml: field 'name'.*'Bob'.*'Anna'"):
        store.load("Anna")
    settings, err = load_or_keep(path, PatientSettings(name="Anna"), "Anna")
    assert settings.name == "Anna" and "'Bob'" in err


def test_torn_history_line_is_skipped_with_a_warning(tmp_path):
    store = SettingsStore(tmp_path)
    store.append_history("Zoe", {"score": 10})
    with open(store.history_path("Zoe"), "a", encoding="utf-8") as fh:
        fh.write('{"score": 11, "lev\n')  # a write cut short, then a later session
    store.append_history("Zoe", {"score": 12})
    with pytest.warns(TornHistoryWarning, match=r"history\.jsonl:2: not valid JSON"):
        history = store.history("Zoe")
    assert [h["score"] for h in history] == [10, 12]
