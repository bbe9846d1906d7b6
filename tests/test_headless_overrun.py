"""The headless session's overrun bound follows the session's planned length."""
from __future__ import annotations

from types import SimpleNamespace

import pytest

from game.runner import LevelEnd, PlayFor, UntilSourceEnds
from game.scenes import play
from game.scenes.play import overrun_limit_s


def test_the_bound_is_the_planned_end_plus_a_margin():
    three_hours = SimpleNamespace(end=PlayFor(10800.0), t_play=25.0, exercise=None)
    assert overrun_limit_s(three_hours, 7200.0) == pytest.approx(25.0 + 10800.0 + 1080.0)
    short = SimpleNamespace(end=PlayFor(30.0), t_play=25.0, exercise=None)
    assert overrun_limit_s(short, 7200.0) == pytest.approx(25.0 + 30.0 + 60.0)  # the least margin


def test_without_a_plan_the_open_ended_bound_holds():
    calibrating = SimpleNamespace(end=PlayFor(10800.0), t_play=None, exercise=None)
    assert overrun_limit_s(calibrating, 7200.0) == 7200.0
    by_source = SimpleNamespace(end=UntilSourceEnds(), t_play=25.0, exercise=None)
    assert overrun_limit_s(by_source, 7200.0) == 7200.0
    by_cycles = SimpleNamespace(end=LevelEnd(), t_play=25.0, exercise=SimpleNamespace(level=SimpleNamespace(duration=None)))
    assert overrun_limit_s(by_cycles, 7200.0) == 7200.0


@pytest.mark.slow
def test_a_headless_session_that_does_not_end_is_stopped_at_the_bound(tmp_path, monkeypatch):
    """Play that never says it is done (a stuck end rule) stops at the bound, kept."""
    from game.app import PlayConfig
    from game.headless import run_headless

    monkeypatch.setattr(PlayFor, "done", lambda self, exercise: False)
    monkeypatch.setattr(play, "OVERRUN_MARGIN", -1.0)
    monkeypatch.setattr(play, "OVERRUN_MIN_S", -4.0)  # the bound: 4 s before the planned 8 s of play end
    data, folder = run_headless(PlayConfig(profile="proper", duration=8.0, out=str(tmp_path / "s"),
                                           data_dir=str(tmp_path / "d"), view3d=False, quiet=True))
    assert (folder / "session.json").exists()
    assert data["duration_s"] == pytest.approx(4.0, abs=0.05)
