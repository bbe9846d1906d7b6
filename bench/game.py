"""Speed figures of the game (``python main.py bench``).

- ``game_frame_ms_p99``: 99th percentile of the wall time of one frame of the play scene
  at 1280x720 (events, fixed steps of the session, HUD with the indicator, 3-D view,
  flip) with the dummy video driver, frames paced at 60 per second as in interactive play
  (the 3-D view refreshes at its own rate, so some frames render it and some do not).
  The source is the scripted virtual patient (as a recording or live device would be:
  samples arrive, the game does not compute them).
- ``game_frame_ms_median`` and ``game_view3d_render_ms_median`` beside it;
  ``game_frame_ms_p99_live_patient``: the same with the mouse-driven virtual patient,
  whose sensor models run in a worker process beside the game
  (``tracking.sim.live_patient_worker``, inline where none may be forked:
  ``game_live_patient_worker`` says which).
- ``game_audio``: "mixer" when the frames were measured with the sound on (pygame.mixer
  opened on SDL's dummy audio driver, the cues synthesised and played as in a session),
  else why it was silent; ``game_frame_ms_p99`` and ``headless_session_x_realtime`` are
  meant with the sound on (issue 14).
- ``headless_session_x_realtime``: simulated seconds (calibration + play) of a headless
  session per wall-clock second, everything included (virtual patient, tracker, game,
  screenshots, session files and report).
"""
from __future__ import annotations

import os
import tempfile
import time


def _frame_times(n_frames: int, live: bool = False) -> tuple[list[float], list[float], str | None, dict]:
    """Frame times (ms) of the play scene, the 3-D view's render times (ms), its mode and
    what ran beside (audio, the live patient's worker); live: the mouse-driven virtual
    patient as source, else the scripted one."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    import pygame

    from game.app import GameApp, PlayConfig
    from game.audio import MixerPlayer
    from game.loop import MonotonicClock
    from game.scenes.calibration_scene import CalibrationScene

    with tempfile.TemporaryDirectory() as tmp:
        app = GameApp(PlayConfig(profile="paper", out=os.path.join(tmp, "s"), data_dir=os.path.join(tmp, "d"),
                                 scripted=not live), clock=MonotonicClock())
        app.start_session()
        app.set_scene(CalibrationScene(app))
        while app.scene.name != "play":  # calibration as fast as possible
            app.loop.run_steps(1, app.scene.update)
        app.loop.reset_timing()
        app.frame()
        times = []
        period = 1.0 / 60.0
        next_t = time.perf_counter()
        for _ in range(n_frames):
            t0 = time.perf_counter()
            app.frame()
            times.append(1000.0 * (time.perf_counter() - t0))
            next_t += period
            delay = next_t - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        render = list(app.view3d.render_ms) if app.view3d is not None else []
        mode = app.view3d.mode if app.view3d is not None else None
        player = app.audio_player()
        beside = {"audio": "mixer" if isinstance(player, MixerPlayer) else player.reason,
                  "worker": None if app.live_patient is None else app.live_patient.process is not None}
        app.runner.close()
        app.close()
        pygame.display.quit()
    return times, render, mode, beside


def _headless_ratio(quick: bool) -> float:
    from game.app import PlayConfig
    from game.headless import run_headless

    with tempfile.TemporaryDirectory() as tmp:
        cfg = PlayConfig(profile="proper" if quick else "paper", duration=30.0 if quick else None,
                         out=os.path.join(tmp, "s"), data_dir=os.path.join(tmp, "d"), headless=True, quiet=True)
        t0 = time.perf_counter()
        data, _ = run_headless(cfg)
        wall = time.perf_counter() - t0
    simulated = (data["calibration_s"] or 0.0) + data["duration_s"]
    return simulated / wall


def bench_figures(quick: bool = False) -> dict:
    import numpy as np

    times, render, mode, beside = _frame_times(240 if quick else 900)
    live, _, _, live_beside = _frame_times(240 if quick else 600, live=True)
    return {
        "game_frame_ms_p99": round(float(np.percentile(times, 99)), 2),
        "game_frame_ms_median": round(float(np.median(times)), 2),
        "game_frame_ms_p99_live_patient": round(float(np.percentile(live, 99)), 2),
        "game_view3d_render_ms_median": round(float(np.median(render)), 2) if render else None,
        "game_view3d_mode": mode,
        "game_audio": beside["audio"],
        "game_live_patient_worker": live_beside["worker"],
        "headless_session_x_realtime": round(_headless_ratio(quick), 1),
    }
