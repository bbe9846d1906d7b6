"""Play scene: the exercise with score, biofeedback indicator, verdict banner and 3-D view.

Keys: P or Space pause, Esc ends the session (results), F12 saves a screenshot. In
headless runs screenshots go to ``<session>/screens/`` every ``screenshot_every_s`` of
play and at the moment each warning starts (the screen is drawn only then).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pygame

from game import hud
from game.runner import LevelEnd, PlayFor
from tracking.io.atomic import PRIVATE
from game.i18n import N_, _, flag_messages, number
from game.scenes.base import Scene


class PlayScene(Scene):
    """The exercise; the 3-D view is set up before (``GameApp.setup_view3d``)."""

    name = "play"
    animated = True

    def __init__(self, app):
        super().__init__(app)
        self.layout = hud.layout(app.screen.get_size())
        ex = app.runner.exercise
        pts = ex.path.polyline(256)
        self.proj = hud.PathProjection.fit(self.layout.path, pts[:, :2])
        self.path_layer = hud.path_layer(self.proj, pts[:, :2], ex.band,
                                         ex.path.point_at(0.0)[:2],
                                         outer=-1 if app.runner.info.arm_side == "left" else 1)
        self.next_shot = 0.0
        self.warned = False  # the warning was on at the last step
        self.shots_dir = Path(app.runner.out_dir) / "screens" if app.runner.out_dir else None
        self.live = app.live_patient is not None
        self.hand_z = float(ex.path.centre[2])

    # -- input --------------------------------------------------------------------------
    def on_event(self, event) -> None:
        # pointer and Shift are read from the input state each step (game.player_input), not from events
        if event.type != pygame.KEYDOWN:
            return
        if event.key in (pygame.K_p, pygame.K_SPACE):
            from game.scenes.pause import PauseScene

            self.app.set_scene(PauseScene(self.app, self))
        elif event.key == pygame.K_ESCAPE:
            self.end()
        elif event.key == pygame.K_F12:
            self.screenshot("manual")

    # -- time ---------------------------------------------------------------------------
    def update(self, dt_ms: int) -> None:
        app = self.app
        runner = app.runner
        if runner is None:
            return
        # Shift held: the virtual patient leans with the trunk
        app.advance_runner(self.hand_target(app.input.pointer()), app.input.lean())
        headless = app.config.headless
        for kind, item in runner.pop_events():
            if kind == "verdict":
                app.audio.verdict(session_time(runner), item.verdict)
        ex = runner.exercise
        if ex is not None and ex.t0 is not None:
            app.audio.update(session_time(runner), ex.feedback.inside, ex.feedback.warning)
        warning = ex is not None and ex.feedback.warning
        if headless and warning and not self.warned:
            self.screenshot("warning")  # the moment the warning starts: the shoulder is out
        self.warned = warning
        # (the first once the exercise has its first state: the indicator shows the shoulder)
        if headless and ex is not None and ex.t0 is not None and ex.elapsed() >= self.next_shot:
            self.screenshot("interval")
            self.next_shot += app.config.screenshot_every_s
        if runner.finished:
            self.end()

    def hand_target(self, pointer: tuple[int, int] | None) -> np.ndarray | None:
        """The live virtual patient's hand target: the pointer (window pixels) on the table
        (top view); None (the hand keeps its target) off the table or outside the window."""
        if not self.live or pointer is None or not self.layout.path.collidepoint(pointer):
            return None
        x, y = self.proj.inverse(np.asarray(pointer, dtype=float))
        return np.array([x, y, self.hand_z])

    def end(self) -> None:
        app = self.app
        if app.runner is None:
            return
        app.finish_session()
        if not app.config.headless:
            from game.scenes.results import ResultsScene

            app.set_scene(ResultsScene(app))

    def screenshot(self, reason: str, cycle=None) -> Path | None:
        """Save the screen as ``<reason>_cycle<NN>_t<session time>s.png``: NN is the cycle
        the verdict is about (a judged ``cycle``) or the cycle in progress (interval, warning,
        manual; 00 = the warm-up before the first cycle);
        the time is the session time (s on the samples' clock, since the source's first
        sample: the clock of session.json's cycles ``t_start``/``t_end`` and screens ``t``)."""
        runner = self.app.runner
        if self.shots_dir is None or runner is None or runner.exercise is None:
            return None
        self.draw(self.app.screen)
        ex = runner.exercise
        n = cycle.index if cycle is not None else ex.cycle_number  # 0: the warm-up
        t = session_time(runner)
        name = f"{reason}_cycle{n:02d}_t{t:06.1f}s.png"
        self.shots_dir.mkdir(parents=True, exist_ok=True)
        pygame.image.save(self.app.screen, str(self.shots_dir / name))
        os.chmod(self.shots_dir / name, PRIVATE)  # patient data, private like every session file
        fb = ex.feedback
        runner.screens.append({
            "file": f"screens/{name}", "reason": reason, "t": t, "t_play": ex.elapsed(),
            "cycle": n, "cycle_judged": cycle is not None,
            "warning": fb.warning, "inside": fb.inside, "allowed_s": fb.allowed_s,
            "outside_s": fb.continuous_outside_s,
            "displacement_m": fb.distance, "indicator_rect": list(self.layout.indicator),
        })
        return self.shots_dir / name

    # -- drawing ----------------------------------------------------------------------------
    def draw(self, surface: pygame.Surface) -> None:
        runner = self.app.runner
        if runner is None or runner.exercise is None:
            return
        ex = runner.exercise
        lay = self.layout
        st = runner.state
        surface.fill(hud.BG)
        level = ex.level
        open_ended = runner.end.open_ended
        n = len(ex.results) + 1
        if ex.warming_up:
            cyc = _("warm-up")  # the lead-in to the first cycle boundary: not counted
        elif open_ended:
            cyc = (_("cycle {n}") if ex.cyclic else _("reach {n}")).format(n=n)
        elif level.duration is None:
            cyc = (_("cycle {n} / {of}") if ex.cyclic else _("reach {n} / {of}")).format(
                n=min(n, level.cycles), of=level.cycles)
        else:
            cyc = (_("cycle {n}") if ex.cyclic else _("reach {n}")).format(n=n)
        length = play_length(runner)
        remaining = None if length is None else length - ex.elapsed()
        hud.draw_top_bar(surface, lay.top, _(level.title), cyc, ex.score, ex.elapsed(), ex.proper_share, remaining)
        raw = ex.trail()
        trail, hand = hud.smooth_trail(raw), hud.hand_dot(raw)
        hud.draw_path_view(surface, self.proj, self.path_layer, None if hand is None else hand[:2],
                           ex.target_point()[:2], None if trail is None else trail[:, :2])
        hud.draw_legend(surface, lay.path, _("mouse: hand   hold Shift: lean") if self.live else None)
        view = self.app.get_view3d()
        if view is not None:
            img = view.surface(st, ex, runner.calibration.nominal, fresh=self.app.config.headless)
            surface.blit(img, lay.view3d)
            pygame.draw.rect(surface, hud.MUTED, lay.view3d, 2)
        fb = ex.feedback
        hud.draw_indicator(surface, lay.indicator, fb.displacement, ex.tolerance, fb.warning)
        hud.draw_readout(surface, lay.readout, fb.distance, ex.tolerance, fb.continuous_outside_s, fb.allowed_s)
        shown = ex.banner()
        if shown is not None:
            st_ = ex.settings
            head, detail = (shown.banner(N_("Cycle"), allowed_fraction=st_.fraction_outside) if ex.cyclic
                            else shown.banner(N_("Reach"), allowed_s=st_.time_outside_s))
            hud.draw_banner(surface, lay.banner, head, detail, shown.verdict != "compensatory")
        messages = [] if st is None else flag_messages(st)
        messages += [m for m in map(_, runner.stream_problems()) if m not in messages]  # live streams gone silent
        hud.draw_status(surface, lay.status, messages)


def play_length(runner) -> float | None:
    """The play's set length, s (the top bar counts it down): the therapist's session length
    or ``--duration`` (``PlayFor``), else a level of fixed duration; None when play ends
    with the level's cycles or the source."""
    if isinstance(runner.end, PlayFor):
        return runner.end.seconds
    if isinstance(runner.end, LevelEnd):
        return runner.exercise.level.duration if runner.exercise is not None else None
    return None


OVERRUN_MARGIN = 0.1  # of the planned play, the time a session may run past it before it is stopped
OVERRUN_MIN_S = 60.0  # s, the least such margin (the last cycle, the session's finish)


def overrun_limit_s(runner, open_ended_s: float) -> float:
    """The game time, s, past which a headless session is stopped as overrun: the planned
    end (calibration plus the play's set length, ``play_length``) with a margin of
    ``OVERRUN_MARGIN`` of the length (at least ``OVERRUN_MIN_S``), so the bound follows the
    session however long it is planned; ``open_ended_s`` while the plan is not known
    (calibration) or play has no set length (the level's cycles, the source's end)."""
    length = play_length(runner)
    if runner.t_play is None or length is None:
        return float(open_ended_s)
    return float(runner.t_play + length + max(OVERRUN_MIN_S, OVERRUN_MARGIN * length))


def session_time(runner) -> float:
    """The session's current time, s on the samples' clock (the clock of the cycles'
    ``t_start``/``t_end``): the last TrackingState's time, before any state the game
    time plus the first sample's time."""
    ex = runner.exercise
    if ex is not None and ex.t0 is not None:
        return float(ex.t_now)
    if runner.state is not None:
        return float(runner.state.t)
    return float(runner.t_game + (runner.t_first or 0.0))
