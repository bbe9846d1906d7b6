"""Exercise and session runner on scripted states: cycle bookkeeping, verdicts from the
compensation judge, scores, the lead-in, session files."""
import json

import numpy as np
import pytest

from game.exercise import palm_estimate, session_path
from game.runner import SessionRunner, UntilSourceEnds
from game.settings import PatientSettings
from test_game_fakes import NOMINAL, scripted
from tracking.level import load_level
from tracking.body.subject import load_subject


def run(tmp_path, **kw):
    source, tracker, level, t_play = scripted(**kw)
    r = SessionRunner(source, PatientSettings(), level, out_dir=tmp_path, tracker=tracker, hold_s=0.5)
    t = 0.0
    while not r.finished:
        t += 0.01
        r.advance_to(t)
    return r, r.close(), t_play


def test_verdicts_scores_and_lead_in(tmp_path):
    r, data, t_play = run(tmp_path, displacements=(0.03, 0.15, 0.03, 0.16))
    verdicts = [c["verdict"] for c in data["cycles"]]
    # the first (lead-in) boundary is at phase 0 right after play started: 4 full cycles follow
    assert verdicts == ["proper", "compensatory", "proper", "compensatory"]
    comp = data["cycles"][1]
    assert comp["fraction_outside"] == pytest.approx(0.6, abs=0.05)
    assert comp["max_displacement_m"] == pytest.approx(0.15, abs=1e-6)
    assert "60%" in comp["reason"] or "60 %" in comp["reason"] or "beyond" in comp["reason"]
    for c in data["cycles"]:
        assert c["t_end"] - c["t_start"] == pytest.approx(4.6, abs=0.1)
        assert c["accuracy"] == pytest.approx(1.0)  # the hand is exactly on the path
        assert c["pace"] > 0.95
    proper_pts = [c["points"] for c in data["cycles"] if c["verdict"] == "proper"]
    comp_pts = [c["points"] for c in data["cycles"] if c["verdict"] == "compensatory"]
    assert min(proper_pts) > 90 and comp_pts == [0, 0]  # no points for a compensatory cycle
    assert data["counts"] == {"cycles": 4, "proper": 2, "compensatory": 2, "unjudged": 0}
    assert data["score"] == sum(c["points"] for c in data["cycles"])
    saved = json.loads((tmp_path / "session.json").read_text())
    assert saved["counts"] == data["counts"] and saved["format"] == "rehab-game-session/1"
    assert r.calibration.nominal is not None and np.allclose(r.calibration.nominal, NOMINAL)


def test_tracking_csv_has_one_row_per_state(tmp_path):
    from game.session import read_tracking_csv

    r, data, _ = run(tmp_path, displacements=(0.03, 0.15))
    cols = read_tracking_csv(tmp_path / "tracking.csv")
    assert len(cols["t"]) > 250 and np.all(np.diff(cols["t"]) > 0)
    outside = cols["displacement"] > 0.10
    assert outside.any() and np.all(cols["inside"][outside] == 0)
    assert np.nanmax(cols["displacement"]) == pytest.approx(0.15, abs=1e-4)


def test_warning_only_in_the_compensatory_cycle(tmp_path):
    from game.session import read_tracking_csv

    r, data, _ = run(tmp_path, displacements=(0.03, 0.15, 0.03))
    cols = read_tracking_csv(tmp_path / "tracking.csv")
    c1 = data["cycles"][1]
    in_comp = (cols["t"] >= c1["t_start"]) & (cols["t"] < c1["t_end"])
    assert cols["warning"][in_comp].any()
    assert not cols["warning"][~in_comp].any()


def test_reaching_uses_the_time_rule(tmp_path):
    # reaching: out and back is a cycle; 0.6 of 3 s outside = 1.8 s at a stretch > 1 s
    r, data, _ = run(tmp_path, level_name="reaching", displacements=(0.03, 0.15, 0.03), cycle_s=3.0,
                     outside_share=0.6)
    v = [c["verdict"] for c in data["cycles"]]
    assert "compensatory" in v and v.count("compensatory") == 1
    comp = next(c for c in data["cycles"] if c["verdict"] == "compensatory")
    assert comp["time_outside_s"] == pytest.approx(1.8, abs=0.1)


@pytest.mark.parametrize("level_name", ["rectangle", "circle", "figure8", "reaching"])
def test_session_path_inverts_level_placement(level_name):
    level = load_level(level_name)
    subject = load_subject("S2")
    placement = level.place(subject)
    arm = subject.upper_arm_length + subject.forearm_length + subject.hand_length
    path = session_path(level, placement.nominal_shoulder, subject.arm_side, arm_length=arm)
    assert np.allclose(path.centre, placement.path.centre)
    assert np.allclose(session_path(level, None, "right", placement.path.centre).centre, placement.path.centre)


def test_palm_estimate_extends_the_forearm():
    palm = palm_estimate(np.array([0.0, 0.3, 0.8]), np.array([0.0, 0.0, 0.8]), 0.08)
    assert np.allclose(palm, [0.0, 0.38, 0.8])
    assert np.allclose(palm_estimate(np.array([1.0, 2, 3]), None, 0.08), [1, 2, 3])
    assert palm_estimate(None, None, 0.08) is None


@pytest.mark.slow
def test_exoskeleton_source_runs_through_the_game(tmp_path):
    """The second robot kind: the scripted patient plays the rectangle in the exoskeleton;
    the optical tracker comes from make_tracker(info); the nominal shoulder is the
    device's; the game calibrates, plays, judges the cycles and labels them from the truth."""
    from tracking.sim.exo_source import exercise_exo_source

    src = exercise_exo_source("S1", "proper", "rectangle", seed=1, duration=25.0)
    r = SessionRunner(src, PatientSettings(robot_kind="exoskeleton"), load_level("rectangle"), out_dir=tmp_path,
                      hold_s=1.0, path_centre=src.motion.path.centre, end=UntilSourceEnds())
    t = 0.0
    while not r.finished:
        t += 0.05
        r.advance_to(t)
    data = r.close()
    assert r.calibration.done and data["source"]["info"]["robot_kind"] == "exoskeleton"
    assert np.allclose(data["nominal_shoulder"], src.info.nominal_shoulder)
    cycles = data["cycles"]
    assert all(c["truth_label"] == "proper" for c in cycles)
    # judged proper, or unjudged where both markers were hidden for much of the cycle, never compensatory
    assert sum(c["verdict"] == "proper" for c in cycles) >= 3
    assert all(c["verdict"] == "proper" or "why: camera cannot see" in c["reason"] for c in cycles)
    from game.session import read_tracking_csv

    cols = read_tracking_csv(tmp_path / "tracking.csv")
    ok = cols["status"] == "ok"
    assert ok.sum() > 300
    err = np.linalg.norm(np.column_stack([cols[f"shoulder_{a}"] - cols[f"truth_shoulder_{a}"] for a in "xyz"]), axis=1)
    assert np.nanmedian(err[ok]) < 0.004


def test_live_polled_source_is_followed_without_blocking(tmp_path):
    """A live source (LSL): whatever poll() has now is consumed, the game never waits."""
    source, tracker, level, _ = scripted(displacements=(0.03, 0.15, 0.03))
    samples = list(source)

    class Polled:  # a tracking.hal.LiveSource
        info = source.info
        truth = None
        ended = False
        end_reason = None
        events: list = []
        clock_offsets: list = []
        origin = None

        def health(self):
            return {}

        def __init__(self):
            self.i = 0

        def now(self):
            return samples[min(self.i, len(samples)) - 1].t if self.i else samples[0].t

        def poll(self):
            out = samples[self.i:self.i + 7]  # whatever arrived since the last frame
            self.i += 7
            Polled.ended = self.i >= len(samples)
            return out

        def __iter__(self):  # pragma: no cover - must not be used for a live source
            raise AssertionError("iterated a live source")

        def close(self):
            pass

    r = SessionRunner(Polled(), PatientSettings(), level, out_dir=tmp_path, tracker=tracker, hold_s=0.5)
    for _ in range(10_000):
        r.advance_to(0.0)  # game time is irrelevant for a live source
        if r.finished:
            break
    data = r.close()
    assert [c["verdict"] for c in data["cycles"]] == ["proper", "compensatory", "proper"]


def test_banner_says_how_far_and_how_long_against_the_allowed():
    from game.exercise import CycleResult

    r = CycleResult(index=4, t_start=0.0, t_end=5.0, verdict="compensatory", reason="judge's words",
                    time_outside_s=2.1, fraction_outside=0.42, max_displacement_m=0.142, mean_path_distance_m=0.01,
                    accuracy=1.0, pace=1.0, normalized_jerk=20.0, smoothness=1.0, points=40, longest_outside_s=1.9)
    head, detail = r.banner("Cycle", allowed_fraction=0.2)
    assert head == "Cycle 4: LEAN LESS - no points"
    assert detail == "shoulder out 42 % of the cycle (allowed 20 %), up to 14 cm"
    assert r.banner("Reach", allowed_s=1.0)[1] == "shoulder out 1.9 s at a stretch (allowed 1.0 s), up to 14 cm"
    assert r.banner()[1] == "judge's words"
    u = CycleResult(**{**r.to_dict(), "verdict": "unjudged", "reason": "shoulder estimate available for only 10%"})
    assert u.banner("Cycle", allowed_fraction=0.2) == ("Cycle 4: NOT JUDGED", "shoulder estimate available for only 10%")
