"""The game's events (game.events): marker text, and what the session runner publishes."""
import pytest

from game.events import event_text, parse_event
from game.runner import SessionRunner
from game.settings import PatientSettings
from test_game_fakes import scripted


class Sink:
    def __init__(self):
        self.events = []

    def publish(self, kind, t=None, **fields):
        self.events.append(parse_event(event_text(kind, t, **fields)))

    def close(self):
        pass


def test_event_text_round_trips_and_refuses_values_with_spaces():
    text = event_text("cycle-verdict", 12.5, cycle=3, verdict="proper", fraction_outside=0.1)
    assert text == "cycle-verdict t=12.5 cycle=3 verdict=proper fraction_outside=0.1"
    assert parse_event(text) == ("cycle-verdict", {"t": "12.5", "cycle": "3", "verdict": "proper",
                                                   "fraction_outside": "0.1"})
    assert parse_event(event_text("pause")) == ("pause", {})
    with pytest.raises(ValueError, match="without spaces"):
        event_text("scene", name="two words")


def test_runner_publishes_calibration_cycles_verdicts_and_warnings(tmp_path):
    source, tracker, level, t_play = scripted(displacements=(0.03, 0.15, 0.03, 0.16))
    sink = Sink()
    r = SessionRunner(source, PatientSettings(), level, out_dir=tmp_path, tracker=tracker, hold_s=0.5,
                      game_events=sink)
    t = 0.0
    while not r.finished:
        t += 0.01
        r.advance_to(t)
    data = r.close()
    kinds = [k for k, _ in sink.events]
    assert kinds[:2] == ["calibration-done", "cycle-start"]
    verdicts = [f for k, f in sink.events if k == "cycle-verdict"]
    assert [(int(f["cycle"]), f["verdict"]) for f in verdicts] == [(c["index"], c["verdict"]) for c in data["cycles"]]
    for f, c in zip(verdicts, data["cycles"]):
        assert float(f["fraction_outside"]) == c["fraction_outside"]
        assert float(f["max_displacement_m"]) == c["max_displacement_m"]
        assert float(f["t_end"]) == float(f["t"]) == c["t_end"]
    starts = [int(f["cycle"]) for k, f in sink.events if k == "cycle-start"]
    assert starts == list(range(1, len(verdicts) + 2))
    # the compensatory cycles (0.15 m) turn the strong warning on, the proper ones off again
    on = [k for k in kinds if k.startswith("warning-")]
    assert on[:2] == ["warning-on", "warning-off"] and on.count("warning-on") == 2
