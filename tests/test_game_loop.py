"""The fixed-timestep loop with an injected integer-millisecond clock."""
import pytest

from game.loop import FixedStepLoop, ManualClock


def test_steps_follow_the_clock_exactly():
    clock = ManualClock()
    loop = FixedStepLoop(clock, step_ms=10)
    steps, draws = [], []
    loop.frame(steps.append, lambda: draws.append(loop.game_ms))
    assert steps == [] and draws == [0]
    clock.advance(35)
    assert loop.frame(steps.append, lambda: draws.append(loop.game_ms)) == 3
    clock.advance(5)  # 5 ms left over + 5 = one more step
    assert loop.frame(steps.append) == 1
    assert steps == [10, 10, 10, 10] and loop.game_ms == 40
    assert draws == [0, 30]


def test_a_stalled_frame_does_not_snowball():
    clock = ManualClock()
    loop = FixedStepLoop(clock, step_ms=10, max_steps_per_frame=5)
    loop.frame(lambda dt: None)
    clock.advance(10_000)
    assert loop.frame(lambda dt: None) == 5


def test_pause_and_reset_timing():
    clock = ManualClock()
    loop = FixedStepLoop(clock, step_ms=10)
    loop.frame(lambda dt: None)
    loop.paused = True
    clock.advance(100)
    assert loop.frame(lambda dt: None) == 0
    loop.paused = False
    loop.reset_timing()
    clock.advance(50)
    assert loop.frame(lambda dt: None) == 0  # the first frame after a reset only takes the time
    clock.advance(20)
    assert loop.frame(lambda dt: None) == 2


def test_drawing_cannot_advance_game_time():
    clock = ManualClock()
    loop = FixedStepLoop(clock, step_ms=10)
    state = {"n": 0}

    def update(dt):
        state["n"] += dt

    loop.frame(update)
    for _ in range(5):
        loop.frame(update, lambda: None)
    assert state["n"] == 0 and loop.game_ms == 0


def test_run_steps_and_bad_step():
    loop = FixedStepLoop(ManualClock(), step_ms=10)
    seen = []
    loop.run_steps(7, seen.append)
    assert loop.game_ms == 70 and len(seen) == 7
    with pytest.raises(ValueError, match="step_ms"):
        FixedStepLoop(ManualClock(), step_ms=16.7)
    with pytest.raises(ValueError):
        ManualClock().advance(-1)
