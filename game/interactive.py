"""Interactive play: the game window at 60 frames per second, starting in the start scene.

With ``--source sim`` the virtual patient is driven live (``game.live_patient``: mouse =
hand target, Shift held = lean with the trunk); ``--scripted`` plays the scripted profile;
with a recording or live streams the game just follows them.
"""
from __future__ import annotations

FPS = 60


def run_interactive(config) -> int:
    import pygame

    from game.app import GameApp
    from game.scenes.start import StartScene

    app = GameApp(config)
    app.set_scene(StartScene(app))
    tick = pygame.time.Clock()
    try:
        while app.running:
            app.frame()
            tick.tick(FPS)
    finally:
        app.close()
        pygame.display.quit()
    return 0
