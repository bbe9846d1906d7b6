"""session.json is on disk from the start and rewritten after every judged cycle, in every
mode, so that any exit keeps what was judged; sessions cut short or without cycles say
why, and the history marks them incomplete."""
import json

import pygame
import pytest

from game.runner import (STOPPED_AFTER_CYCLE, STOPPED_BEFORE_FIRST_CYCLE, STOPPED_IN_CALIBRATION, LevelEnd, PlayFor,
                         SessionRunner, UntilSourceEnds, UpToSourceEnd)
from game.settings import PatientSettings
from test_game_fakes import scripted
from test_game_scenes import make_app, post_key, run_for, wait_while_busy


def saved(folder):
    return json.loads((folder / "session.json").read_text())


def test_session_json_follows_every_judged_cycle_of_a_paced_session(tmp_path):
    source, tracker, level, t_play = scripted(displacements=(0.03, 0.15, 0.03))
    # the scripted source's three cycles are the whole session (as a scripted virtual patient's)
    r = SessionRunner(source, PatientSettings(), level, out_dir=tmp_path, tracker=tracker, hold_s=0.5,
                      end=UntilSourceEnds())
    first = saved(tmp_path)
    assert first["complete"] is False and first["reason"] == STOPPED_IN_CALIBRATION and first["cycles"] == []
    t, reasons, judged = 0.0, [], 0
    while not r.finished:
        t += 0.05
        r.advance_to(t)
        if r.phase == "play" and not reasons:
            reasons.append(saved(tmp_path)["reason"])
        if r.exercise is not None and len(r.exercise.results) > judged:
            judged = len(r.exercise.results)
            data = saved(tmp_path)  # what a crash right now would leave
            assert data["complete"] is False and data["reason"] == f"{STOPPED_AFTER_CYCLE} {r.exercise.results[-1].index}"
            assert [c["verdict"] for c in data["cycles"]] == [c.verdict for c in r.exercise.results]
            assert data["difficulty"]["after"] == data["difficulty"]["before"]  # adapted only when complete
            reasons.append(data["reason"])
    assert reasons[0] == STOPPED_BEFORE_FIRST_CYCLE and judged == 3 and len(reasons) == 1 + 3
    final = r.close()
    assert final["complete"] is True and final["reason"] is None
    assert saved(tmp_path)["complete"] is True and len(saved(tmp_path)["cycles"]) == 3


def _play_out(r):
    t = 0.0
    while not r.finished:
        t += 0.05
        r.advance_to(t)
    return r.close()


@pytest.mark.parametrize("end, planned", [(PlayFor(60.0), "60.0 s"), (LevelEnd(), "of the level's 20 cycles")])
def test_a_source_that_runs_out_before_the_planned_play_cuts_the_session_short(tmp_path, end, planned):
    """Before: a source shorter than calibration + the planned play ended play early and the
    session said ``complete: true`` (chaos seed 1 runs 14 and 44: 18.5 of 27.6 s played)."""
    from game.endings import EXIT_SESSION_FAULT, session_exit_status

    source, tracker, level, t_play = scripted(displacements=(0.03, 0.15, 0.03))  # about 14 s of play
    r = SessionRunner(source, PatientSettings(), level, out_dir=tmp_path, tracker=tracker, hold_s=0.5, end=end)
    data = _play_out(r)
    assert len(data["cycles"]) == 3 and data["complete"] is False
    assert data["reason"].startswith(f"the source ended after {data['duration_s']:.1f} s") and planned in data["reason"]
    assert data["difficulty"]["after"] == data["difficulty"]["before"]  # a session cut short adapts nothing
    assert saved(tmp_path)["reason"] == data["reason"] and session_exit_status(data) == EXIT_SESSION_FAULT


def test_a_source_end_is_planned_for_a_replay_and_for_a_session_the_source_sets(tmp_path):
    # a replay plays what was recorded: a recording shorter than --duration ends as planned
    from game.endings import session_exit_status

    for k, end in enumerate((UpToSourceEnd(PlayFor(60.0)), UpToSourceEnd(LevelEnd()), UntilSourceEnds())):
        source, tracker, level, _ = scripted()
        data = _play_out(SessionRunner(source, PatientSettings(), level, out_dir=tmp_path / str(k), tracker=tracker,
                                       hold_s=0.5, end=end))
        assert data["complete"] is True and data["reason"] is None and len(data["cycles"]) == 3
        assert session_exit_status(data) == 0


def test_the_reason_of_a_source_that_ran_out_is_german_in_a_german_session(tmp_path):
    from game.i18n import set_language

    set_language("de")
    try:
        source, tracker, level, _ = scripted()
        data = _play_out(SessionRunner(source, PatientSettings(), level, out_dir=tmp_path, tracker=tracker,
                                       hold_s=0.5, end=PlayFor(60.0)))
    finally:
        set_language("en")
    assert data["reason"].startswith("die Quelle endete nach ") and "der geplanten 60,0 s Spielzeit" in data["reason"]


def test_a_session_closed_without_cycles_says_why(tmp_path):
    source, tracker, level, _ = scripted()
    r = SessionRunner(source, PatientSettings(), level, out_dir=tmp_path, tracker=tracker, hold_s=0.5)
    r.advance_to(1.0)
    data = r.close()
    assert data["complete"] is True and data["cycles"] == []
    assert data["reason"].startswith("No cycles: calibration not completed")
    assert saved(tmp_path)["reason"] == data["reason"]


@pytest.fixture()
def patient_app(tmp_path):
    a = make_app(tmp_path, scripted=True)
    post_key(a, pygame.K_n)
    for ch in "Rest":
        post_key(a, pygame.key.key_code(ch), unicode=ch)
    post_key(a, pygame.K_RETURN)
    yield a
    a.close()
    pygame.display.quit()


def test_esc_during_calibration_keeps_the_session_as_cut_short_in_the_history(patient_app, tmp_path):
    app = patient_app
    post_key(app, pygame.K_RETURN)
    wait_while_busy(app)  # the session starts behind the busy screen
    assert app.scene.name == "calibration"
    for _ in range(20):  # into step 2 (keep moving)
        run_for(app, 1000)
        if app.runner.calibration_record().get("step") == "move":
            break
    post_key(app, pygame.K_ESCAPE)
    assert app.scene.name == "start" and app.runner is None
    data = saved(tmp_path / "session")
    assert data["complete"] is False and data["reason"] == "Esc during calibration"
    assert data["calibration"]["step"] == "move"
    (entry,) = app.store.history("Rest")
    assert entry["complete"] is False and entry["reason"] == "Esc during calibration" and entry["cycles"] == 0
    assert app.settings.difficulty == 5


@pytest.mark.slow  # a whole session played through the game
def test_a_lost_display_in_play_keeps_the_cycles_judged(patient_app, tmp_path):
    app = patient_app
    post_key(app, pygame.K_RETURN)
    for _ in range(120):
        if app.scene.name == "play" and len(app.runner.exercise.results) >= 2:
            break
        wait_while_busy(app)  # starting the session and play run behind the busy screen
        run_for(app, 1000)
    n = len(app.runner.exercise.results)
    assert n >= 2
    app.abandon("display lost (the X connection broke)")  # what game.display_guard / the loop call
    assert not app.running
    data = saved(tmp_path / "session")
    assert data["complete"] is False and data["reason"] == "display lost (the X connection broke)"
    assert len(data["cycles"]) == n
    (entry,) = app.store.history("Rest")
    assert entry["complete"] is False and entry["cycles"] == n
