"""Interactive play: the game window at 60 frames per second, starting in the start scene.

With ``--source sim`` the virtual patient is driven live (the sources registry's "live-patient": mouse =
hand target, Shift held = lean with the trunk); ``--scripted`` plays the scripted profile;
with a recording or live streams the game just follows them.
"""
from __future__ import annotations

import os
import sys

FPS = 60
IDLE_FPS = 15  # a still scene (start, settings, results, pause): redrawn less often, little CPU
NO_DISPLAY = "no display: use --headless"
HEADLESS_DRIVERS = ("dummy", "offscreen")
EXIT_INTERRUPTED = 130  # Ctrl+C: the shells' 128 + SIGINT


def display_problem(env=None, driver: str | None = None) -> str | None:
    """Why an interactive window cannot be shown, or None. env: the environment (default
    os.environ); driver: the video driver SDL chose (``pygame.display.get_driver()``), if
    known. Without DISPLAY / WAYLAND_DISPLAY and without an explicit SDL_VIDEODRIVER
    there is no screen; an invisible driver (dummy, offscreen) that SDL fell back to
    (not asked for explicitly) would run the game where nobody sees it."""
    env = os.environ if env is None else env
    asked = env.get("SDL_VIDEODRIVER", "").strip().lower()
    if not asked and not env.get("DISPLAY") and not env.get("WAYLAND_DISPLAY") and sys.platform.startswith("linux"):
        return f"{NO_DISPLAY} (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    if driver is not None and driver.lower() in HEADLESS_DRIVERS and asked not in HEADLESS_DRIVERS:
        return f"{NO_DISPLAY} (SDL fell back to its invisible '{driver}' video driver)"
    return None


def invisible_notice(env=None) -> str | None:
    """What interactive play does when asked for an invisible video driver explicitly
    (``SDL_VIDEODRIVER=dummy``: tests, automation), or None with a visible one."""
    env = os.environ if env is None else env
    asked = env.get("SDL_VIDEODRIVER", "").strip().lower()
    if asked not in HEADLESS_DRIVERS:
        return None
    return (f"play: SDL_VIDEODRIVER={asked}: interactive play runs without a visible window (nobody can see or "
            "steer it; stop it with Ctrl+C). For a whole session without a screen use --headless.")


def run_interactive(config) -> int:
    import pygame

    from game.app import GameApp
    from game.endings import fault_line, session_exit_status
    from game.display_guard import EXIT_DISPLAY_LOST, guard_x11_display
    from game.scenes.start import StartScene

    problem = display_problem()
    if problem is None:
        pygame.display.init()
        problem = display_problem(driver=pygame.display.get_driver())
    if problem is not None:
        pygame.display.quit()
        print(problem, file=sys.stderr)
        return 2
    notice = invisible_notice()
    if notice is not None:
        print(notice, file=sys.stderr)
    app = GameApp(config)
    guard_x11_display(app.abandon)  # an X error or a lost X display keeps the session too
    app.set_scene(StartScene(app))
    tick = pygame.time.Clock()
    try:
        while app.running:
            app.frame()
            tick.tick(FPS if app.scene.animated else IDLE_FPS)
    except KeyboardInterrupt:  # Ctrl+C (the invisible window's notice says so): keep the session, no traceback
        kept = app.runner is not None
        app.abandon("interrupted (Ctrl+C)")
        print("play: interrupted (Ctrl+C)" + (f"; the session was kept as cut short ({app.last_session_dir})"
                                             if kept else ""), file=sys.stderr)
        return EXIT_INTERRUPTED
    except pygame.error as exc:  # the video system failed (the display lost): keep the session
        app.abandon(f"display lost ({exc})")
        print(f"play: display lost ({exc}); the session was kept as cut short", file=sys.stderr)
        return EXIT_DISPLAY_LOST
    except Exception as exc:  # a tracker or device error, the disk full, in a session: keep it
        if app.runner is None:
            raise  # no session to keep: an error of the menus is a bug, shown as one
        app.fail(exc)
        print(fault_line(app.last_session, app.last_session_dir), file=sys.stderr)
        return session_exit_status(app.last_session)
    finally:
        app.close()
        pygame.display.quit()
    if app.fault is not None:  # the last session ended for a fault (a device lost too long)
        print(fault_line(app.last_session, app.last_session_dir), file=sys.stderr)
        return session_exit_status(app.last_session)
    return 0
