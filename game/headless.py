"""Headless play: one whole session without a screen, as fast as the machine allows (a live
source: at the pace of its clock), with a progress bar on stderr.

The game advances in ``game.app.STEP_MS`` steps and draws only when a screenshot is due;
the session stops, kept, at its planned end plus a margin.
"""
from __future__ import annotations

from dataclasses import replace

import pygame

from game.app import GameApp, PlayConfig
from game.endings import fault_reason
from game.loop import MonotonicClock
from tracking.io.memory import release_free_memory


def _progress_bar_class():
    """tqdm without its monitor thread (which even a disabled bar starts): a second thread
    would keep the simulated exoskeleton from forking its render worker
    (``tracking.sim.fork_worker.can_fork_worker``); the bar is refreshed by
    ``progress`` often enough not to need it."""
    from tqdm import tqdm

    class Bar(tqdm):
        monitor_interval = 0

    return Bar


def run_headless(config: PlayConfig, open_ended_s: float = 7200.0) -> tuple[dict, Path]:
    """Play one whole session without a screen, as fast as possible; returns (session.json
    content, session folder). The session stops, kept, at its planned end plus a margin
    (``overrun_limit_s``; ``open_ended_s`` of game time when it has no set length). A
    session that an error ends is kept as cut short
    (``GameApp.fail``); the files that could not be written are listed under the returned
    content's ``not_written`` (``GameApp.finish_session``). A progress bar of the session
    time goes to stderr unless ``config.quiet``."""
    from game.scenes.calibration_scene import CalibrationScene
    from game.scenes.play import overrun_limit_s, play_length

    live = bool(config.source) and config.source[0] == "lsl"
    # a live source comes in real time: its game clock is the wall clock (the screenshots'
    # times, the calibration time), and the loop sleeps between steps instead of spinning
    app = GameApp(replace(config, headless=True), clock=MonotonicClock() if live else None)
    try:
        app.start_session()
    except FileNotFoundError:  # a missing recording or file: its own message
        raise
    except OSError as exc:  # the disk full, a folder not writable, as the session starts: one line, no traceback
        raise ValueError(f"the session could not start: {fault_reason(exc)}") from None
    # a simulated source's survey of the whole session: freed, not yet given back (here, not
    # in start_session: a window's session opens in a thread beside the drawing, which the
    # trim's heap lock would hold up)
    release_free_memory()
    app.set_scene(CalibrationScene(app))
    # the phase is the postfix (tqdm writes it after a comma): "session: 28s, calibration [...]"
    bar = _progress_bar_class()(desc="session", unit="s", disable=config.quiet, leave=False, dynamic_ncols=True,
               bar_format="{desc}: {n:.0f}{unit}{postfix} [{elapsed}, {rate_fmt}]")

    def progress() -> None:
        runner = app.runner
        if runner is None:
            return
        length = play_length(runner)
        if runner.t_play is not None and length is not None and bar.total is None:
            bar.total = runner.t_play + length  # now the end is known: a bar
            bar.bar_format = "{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f}{unit}{postfix} [{elapsed}<{remaining}]"
        bar.set_postfix_str(runner.phase, refresh=False)
        bar.update(runner.t_game - bar.n)

    def overrun() -> bool:
        runner = app.runner
        return runner is not None and runner.t_game >= overrun_limit_s(runner, open_ended_s)

    try:
        if live:
            import time

            app.loop.reset_timing()
            while app.last_session is None and not overrun():
                if app.loop.frame(lambda dt: app.scene.update(dt)) == 0:
                    progress()
                    time.sleep(0.002)
        else:
            k = 0
            while app.last_session is None and not overrun():
                app.loop.run_steps(1, app.scene.update)  # the scene may change within a step
                if k % 100 == 0:
                    progress()
                k += 1
    except Exception as exc:  # a tracker or device error, the disk full: the session is kept, cut short
        app.fail(exc)
    except KeyboardInterrupt:  # Ctrl+C: kept too, and said so
        app.end_for_fault("interrupted (Ctrl+C)")
    bar.close()
    if app.last_session is None and app.runner is not None:
        app.finish_session()
    app.close()
    pygame.display.quit()
    return app.last_session, app.last_session_dir
