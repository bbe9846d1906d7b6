"""Headless sessions with the scripted virtual patient: verdicts against the truth labels,
counts in session.json, and the orange warning read from the screenshots' pixels.

Short (30 s of play) sessions are fast tests; whole sessions are marked slow."""
import json
from pathlib import Path

import numpy as np
import pygame
import pytest

import main
from game import hud
from game.session import read_tracking_csv

TOL = 0.10


def play(tmp_path, exercise="rectangle", profile="paper", duration=None, extra=(), every=5):
    out = tmp_path / f"{exercise}_{profile}"
    argv = ["play", "--headless", "--exercise", exercise, "--subject", "S1", "--profile", profile,
            "--out", str(out), "--screenshot-every", str(every)] + list(extra)
    if duration is not None:
        argv += ["--duration", str(duration)]
    assert main.main(argv) == 0
    data = json.loads((out / "session.json").read_text())
    return out, data


def check_verdicts(data):
    """Every cycle labelled proper/compensatory by the truth has that verdict; the counts match."""
    cycles = data["cycles"]
    judged = [c for c in cycles if c["truth_label"] in ("proper", "compensatory")]
    assert judged, "no cycle matched to the truth"
    wrong = [(c["index"], c["verdict"], c["truth_label"]) for c in judged if c["verdict"] != c["truth_label"]]
    assert not wrong
    c = data["counts"]
    assert c["cycles"] == len(cycles)
    assert c["proper"] == sum(x["verdict"] == "proper" for x in cycles)
    assert c["compensatory"] == sum(x["verdict"] == "compensatory" for x in cycles)
    assert c["agreement"]["correct"] == c["agreement"]["judged_against_truth"] == len(judged)
    assert data["score"] == sum(x["points"] for x in cycles)


def indicator_is_orange(png: Path, rect) -> bool:
    img = pygame.image.load(str(png))
    x, y = rect[0] + 8, rect[1] + rect[3] // 2
    return all(abs(a - b) <= 6 for a, b in zip(img.get_at((x, y))[:3], hud.ORANGE))


def classify_screens(out: Path, data):
    """(screens that must show the warning, screens that must not), from the TRUE shoulder:
    outside by 1.5 cm for the allowed time + 0.4 s before the shot / inside by 3 cm for the
    3 s before it."""
    cols = read_tracking_csv(out / "tracking.csv")
    t, d = cols["t"], cols["truth_displacement"]
    must, must_not = [], []
    for s in data["screens"]:
        w_out = (t > s["t"] - s["allowed_s"] - 0.4) & (t <= s["t"])
        w_in = (t > s["t"] - 3.0) & (t <= s["t"])
        played = s["t_play"] >= s["allowed_s"] + 0.4  # the warning counts only from the start of play
        if played and w_out.any() and np.all(d[w_out] > TOL + 0.015):
            must.append(s)
        elif w_in.any() and np.all(d[w_in] < TOL - 0.03):
            must_not.append(s)
    return must, must_not


def check_audio(data):
    """Every verdict has its cue, at the moment it was given; cue times lie within the play."""
    cues = data["audio_cues"]
    verdict_cues = [c for c in cues if c["kind"] in ("proper", "compensatory", "unjudged")]
    assert [c["kind"] for c in verdict_cues] == [c["verdict"] for c in data["cycles"]]
    for cue, cycle in zip(verdict_cues, data["cycles"]):
        assert cycle["t_end"] <= cue["t"] <= cycle["t_end"] + 0.1
    assert all(c["audible"] for c in cues)  # the dummy driver mixes them
    return [c for c in cues if c["kind"] == "warning"]


def check_screens(out, data, expect_warning: bool, expect_calm: bool):
    must, must_not = classify_screens(out, data)
    if expect_warning:
        assert must, "no screenshot in a clearly compensatory stretch"
    if expect_calm:
        assert must_not, "no screenshot in a clearly proper stretch"
    for s in must:
        assert indicator_is_orange(out / s["file"], s["indicator_rect"]), s
        assert s["warning"]
    for s in must_not:
        assert not indicator_is_orange(out / s["file"], s["indicator_rect"]), s
        assert not s["warning"]
    for s in data["screens"]:  # the pixels say what the game state said
        assert indicator_is_orange(out / s["file"], s["indicator_rect"]) == s["warning"]
        assert (out / s["file"]).exists()


@pytest.fixture(scope="module")
def compensatory(tmp_path_factory):
    """One short compensatory session (3-D view on), its sensors recorded as they pass:
    (out, session.json, recording folder)."""
    tmp = tmp_path_factory.mktemp("compensatory")
    out, data = play(tmp, profile="compensatory", duration=30, extra=["--record", str(tmp / "recording")])
    return out, data, tmp / "recording"


@pytest.mark.slow
def test_short_compensatory_session(compensatory):
    out, data, _ = compensatory
    check_verdicts(data)
    assert data["counts"]["compensatory"] >= 3 and data["counts"]["proper"] == 0
    check_screens(out, data, expect_warning=True, expect_calm=False)
    warnings = [s for s in data["screens"] if s["reason"] == "warning"]
    assert len(warnings) >= data["counts"]["compensatory"] - 1  # a shot as each warning starts
    for s in warnings:  # taken as the warning starts: just past the allowed time outside, shoulder out
        assert s["warning"] and not s["inside"] and s["displacement_m"] > TOL
        assert s["allowed_s"] < s["outside_s"] <= s["allowed_s"] + 0.05
        assert Path(s["file"]).name.startswith("warning_cycle")
    assert (out / "report" / "summary.png").exists()
    warnings = check_audio(data)
    # the warning cue starts with the warning and repeats while it lasts: one at least every
    # compensatory cycle, and no two closer than the repeat interval
    assert len(warnings) >= data["counts"]["compensatory"]
    assert np.all(np.diff([c["t"] for c in warnings]) >= 2.5 - 1e-6)


@pytest.mark.slow
def test_short_proper_session(tmp_path, capsys, no_report):
    out, data = play(tmp_path, profile="proper", duration=30, extra=["--no-3d"])
    captured = capsys.readouterr()
    # the progress bar, once the play's end is known, with the phase after the seconds
    assert "session:" in captured.err and "%|" in captured.err and "s, play [" in captured.err
    assert captured.out.strip().endswith(f"-> {out}; verdict = truth in {data['counts']['agreement']['correct']}/"
                                         f"{data['counts']['agreement']['judged_against_truth']}")
    check_verdicts(data)
    assert data["counts"]["proper"] >= 4 and data["counts"]["compensatory"] == 0
    check_screens(out, data, expect_warning=False, expect_calm=True)
    assert data["duration_s"] == pytest.approx(30.0, abs=0.1)
    assert check_audio(data) == []  # no warning cue while the shoulder stays in place
    # the tracker's own l_A, within its tape prior's reach of the configured one, and the IMU's position
    body, configured = data["body_calibration"], data["source"]["info"]["params"]
    assert abs(body["upper_arm_length_m"] - configured["upper_arm_length_m"]) < 0.05
    assert 0 < body["upper_arm_length_sd_m"] < 0.02 and 0.05 < body["sensor_to_elbow_m"] < 0.25


def test_default_command_is_the_paper_session():
    from game.cli_play import default_args

    args = main.build_parser().parse_args(default_args())
    # no --out: a new session folder in the (guest's) data folder, never overwritten
    assert (args.headless, args.exercise, args.subject, args.profile, args.out) == (
        True, "rectangle", "S1", "paper", None)


def test_bad_patient_file_is_an_error_naming_file_and_field(tmp_path, capsys):
    from game.settings import SettingsStore

    store = SettingsStore(tmp_path / "d")
    p = store.settings_path("Kim")
    p.parent.mkdir(parents=True)
    p.write_text('name = "Kim"\nfraction_outside = 3\n')
    rc = main.main(["play", "--headless", "--data-dir", str(tmp_path / "d"), "--patient", "Kim",
                    "--out", str(tmp_path / "o"), "--duration", "5"])
    err = capsys.readouterr().err
    assert rc == 2 and str(p) in err and "fraction_outside" in err


@pytest.mark.slow
def test_paper_session(tmp_path, no_report):
    out, data = play(tmp_path, profile="paper")
    check_verdicts(data)
    c = data["counts"]
    assert c["truth"]["proper"] >= 30 and c["truth"]["compensatory"] >= 30
    check_screens(out, data, expect_warning=True, expect_calm=True)


@pytest.mark.slow
@pytest.mark.parametrize("exercise", ["circle", "figure8"])
@pytest.mark.parametrize("profile", ["proper", "compensatory"])
def test_closed_paths(tmp_path, exercise, profile, no_report):
    out, data = play(tmp_path, exercise=exercise, profile=profile, every=2)
    check_verdicts(data)
    assert data["counts"]["cycles"] >= 4  # the 120-s profiles, minus the tracker's convergence
    check_screens(out, data, expect_warning=profile == "compensatory", expect_calm=profile == "proper")


@pytest.mark.slow
@pytest.mark.parametrize("profile", ["proper", "compensatory"])
def test_reaching_with_its_time_rule(tmp_path, profile, no_report):
    """Each reach is judged by the time rule (outside longer than 1 s at a stretch) and the
    verdict equals the truth label of every reach: the profile keeps the true shoulder
    beyond 13 cm for > 3 s of every compensatory reach and beyond 7 cm for < 0.5 s of every
    proper one (tracking.sim.profiles), so the estimate's few-cm error cannot flip a verdict."""
    out, data = play(tmp_path, exercise="reaching", profile=profile)
    check_verdicts(data)
    assert data["counts"]["cycles"] >= 8
    labels = [c["truth_label"] for c in data["cycles"]]
    assert set(labels) - {None} == {profile} and labels.count(None) <= 1  # the last reach may be cut off
    if profile == "compensatory":
        assert data["counts"]["compensatory"] == data["counts"]["cycles"]
        assert all(c["time_outside_s"] > 1.0 for c in data["cycles"])
    else:
        assert data["counts"]["compensatory"] == 0


@pytest.mark.slow
def test_headless_replay_of_a_recording(compensatory, tmp_path, no_report):
    """With a recording as source the game just follows it (no truth, no scripted length)."""
    first, _, rec = compensatory
    assert (rec / "header.json").exists()
    out = tmp_path / "replayed"
    assert main.main(["play", "--headless", "--source", "replay", str(rec), "--duration", "25",
                      "--out", str(out), "--no-3d"]) == 0
    data = json.loads((out / "session.json").read_text())
    assert data["source"]["kind"] == "replay" and "truth" not in data["counts"]
    assert data["counts"]["cycles"] >= 3
    assert data["counts"]["compensatory"] == data["counts"]["cycles"]
    assert data["duration_s"] == pytest.approx(25.0, abs=0.1)
    original = json.loads((first / "session.json").read_text())
    assert [c["verdict"] for c in data["cycles"]] == [c["verdict"] for c in original["cycles"]][:len(data["cycles"])]


@pytest.mark.slow
def test_demo_session_warns_by_sound_in_its_compensatory_part_only(tmp_path, no_report):
    out, data = play(tmp_path, profile="demo", extra=["--no-3d"], every=100)
    check_verdicts(data)
    warnings = [c["t"] for c in check_audio(data)]
    spans = {lab: [(c["t_start"], c["t_end"]) for c in data["cycles"] if c["truth_label"] == lab]
             for lab in ("proper", "compensatory")}
    assert spans["proper"] and spans["compensatory"]
    within = {lab: [t for t in warnings if any(a <= t <= b + 0.1 for a, b in s)] for lab, s in spans.items()}
    assert within["proper"] == []  # none while the patient sits upright
    assert len(within["compensatory"]) >= len(spans["compensatory"])  # at least one every compensatory cycle
    assert min(warnings) > max(b for _, b in spans["proper"])
