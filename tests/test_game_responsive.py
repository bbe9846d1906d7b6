"""Interactive play feels immediate: the mouse-driven hand on screen trails the mouse by
the documented smoothing only (tracking.sim.hand_follower.LAG_S, --hand-smoothing)."""
import numpy as np
import pygame
import pytest

from game import hud
from game.app import GameApp, PlayConfig
from game.loop import ManualClock
from game.scenes.calibration_scene import CalibrationScene
from test_game_scenes import PointerAt

FRAME_MS = 16  # a 60-Hz display


def hand_lag(tmp_path, smoothing_s=None, lap_s=5.0, play_s=10.0) -> tuple[float, float]:
    """(lag s, mean distance m after removing it) of the displayed hand behind the mouse,
    which traces the rectangle at lap_s a lap: the time shift that best aligns the mouse's
    table positions (ground truth: where the mouse was) with the hand dot's."""
    pointer = PointerAt()  # the play scene reads the pointer from the input state each step
    app = GameApp(PlayConfig(data_dir=str(tmp_path / "d"), out=str(tmp_path / "s"), view3d=False, duration=60,
                             hand_smoothing_s=smoothing_s), clock=ManualClock(), player_input=pointer)
    app.loop.max_steps_per_frame = 100000
    try:
        app.start_session()
        app.set_scene(CalibrationScene(app))
        while app.scene.name != "play":
            app.clock.advance(500)
            app.frame()
        scene, path = app.scene, app.runner.exercise.path
        t0, rec = app.runner.t_game, []
        for _ in range(int(play_s * 1000 / FRAME_MS)):
            t = app.runner.t_game - t0
            px = np.round(scene.proj(path.point_at(t / lap_s)[:2]))
            pointer.at = (int(px[0]), int(px[1]))
            app.clock.advance(FRAME_MS)
            app.frame()
            dot = hud.hand_dot(app.runner.exercise.trail())  # the hand dot as the play scene draws it
            if dot is not None:
                rec.append((t, *scene.proj.inverse(px), *dot[:2]))
    finally:
        app.close()
        pygame.display.quit()
    r = np.array(rec)[len(rec) // 5:]  # after the hand has caught up with the first mouse position
    lags = np.arange(0.0, 1.0, 0.008)
    err = [np.mean(np.hypot(np.interp(r[:, 0] - lag, r[:, 0], r[:, 1]) - r[:, 3],
                            np.interp(r[:, 0] - lag, r[:, 0], r[:, 2]) - r[:, 4])) for lag in lags]
    k = int(np.argmin(err))
    return float(lags[k]), float(err[k])


@pytest.mark.slow
def test_hand_follows_the_mouse_within_the_documented_lag(tmp_path):
    """Measured 0.11 s with the default 0.1-s follower lag (0.29 s with the former three
    0.08-s lags and the five-sample dot; 0.07 s with --hand-smoothing 0.05)."""
    lag, residual = hand_lag(tmp_path)
    assert lag <= 0.15 and residual < 0.03
    slow_lag, _ = hand_lag(tmp_path / "slow", smoothing_s=0.25)  # the setting is what sets the lag
    assert slow_lag > lag + 0.1
