"""Interactive play (placeholder until the virtual patient can be driven live)."""
from __future__ import annotations


def run_interactive(config) -> int:
    from game.app import GameApp
    from game.scenes.start import StartScene

    app = GameApp(config)
    app.set_scene(StartScene(app))
    import pygame

    tick = pygame.time.Clock()
    while app.running:
        app.frame()
        tick.tick(60)
    app.close()
    pygame.quit()
    return 0
