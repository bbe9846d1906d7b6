"""Calibration scene: "sit upright and hold still" (nominal shoulder set), then "keep
moving" until the tracker's heading has converged, with the progress shown. Play starts
by itself when calibration is done; Esc goes back to the start scene."""
from __future__ import annotations

import pygame

from game import hud
from game.i18n import _, flag_messages, number, status_word
from game.scenes.base import Scene, title


# measured with the scripted virtual patient (profile proper, S1, seeds 0-3, all levels):
# the heading converged 13-37 s after the hold (docs/game.md)
MOVE_TYPICAL = "15-40"  # s
# session.json's reason when the source ends before tracking converged
CALIBRATION_NOT_COMPLETED = "calibration not completed: the source ended after {t:.0f} s before tracking converged"
# ... and when it ended for a fault (a live device lost longer than its maximum outage): the device's reason
CALIBRATION_FAULT = "calibration not completed after {t:.0f} s: {fault}"
# ... and when tracking did not converge within the calibration's bound (game.calibration_phase)
CALIBRATION_EXPIRED = "calibration not completed: tracking did not converge within {max:.0f} s"
# ... and when tracking converged against an implausible set-up (game.calibration_phase)
CALIBRATION_IMPLAUSIBLE = ("calibration implausible: {problem}; check the device's set-up (nominal shoulder, "
                           "arm side) and recalibrate")


class CalibrationScene(Scene):
    name = "calibration"
    animated = True

    def on_event(self, event) -> None:
        if event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE and not self.app.config.headless:
            if self.app.runner is not None:  # kept, with the reason, as every session is
                self.app.finish_session("Esc during calibration")
            from game.scenes.start import StartScene

            self.app.set_scene(StartScene(self.app))

    def update(self, dt_ms: int) -> None:
        app = self.app
        r = app.runner
        target = None
        if r is not None and app.live_patient is not None:
            # the live virtual patient moves along the path by itself while calibrating
            target = app.live_patient.path.point_at(app.runner_time() / r.level.cycle_time)
        app.advance_runner(target)
        r = app.runner
        if r is None:
            return
        if r.exercise is not None:
            from game.scenes.busy import BusyScene
            from game.scenes.play import PlayScene

            if app.config.headless:
                app.setup_view3d()
                app.set_scene(PlayScene(app))
            else:  # building the 3-D scene takes seconds: behind a progress display
                app.set_scene(BusyScene(app, app.setup_view3d, lambda: PlayScene(app), _("Calibration done"),
                                        _("preparing the game ...")))
        elif r.calibration.problem is not None:  # no cycle is judged against a wrong centre
            self.end_calibration(CALIBRATION_IMPLAUSIBLE.format(problem=r.calibration.problem))
        elif r.calibration.expired:
            self.end_calibration(CALIBRATION_EXPIRED.format(max=r.calibration.max_s))
        elif r.exhausted:
            self.end_calibration(CALIBRATION_NOT_COMPLETED.format(t=r.t_game) if r.fault is None
                                 else CALIBRATION_FAULT.format(t=r.t_game, fault=r.fault))

    def end_calibration(self, reason: str) -> None:
        """The calibration cannot complete: the session is kept with ``reason``, as every
        session is (the report says "no cycles" and why); interactive play goes back to the
        start scene showing it, for the therapist to check the set-up and start again."""
        app = self.app
        app.end_for_fault(reason)
        if not app.config.headless:
            from game.scenes.start import StartScene

            start = StartScene(app)
            start.msg, start.msg_error = reason, True
            app.set_scene(start)

    def draw(self, surface: pygame.Surface) -> None:
        r = self.app.runner
        title(surface, _("Calibration"), _("Esc: back to the start"))
        if r is None:
            return
        cal = r.calibration
        steps = [("1", _("Sit upright and hold still"), _("the shoulder's home position is set")),
                 ("2", _("Keep moving your hand along the path"), _("until tracking is ready"))]
        active = 0 if cal.step == "hold" else 1
        for i, (num, head, sub) in enumerate(steps):
            y = 170 + i * 150
            col = hud.TEXT if i == active else hud.MUTED
            mark = ">" if i == active else (_("OK") if i < active else " ")
            hud.text(surface, mark, (60, y), 56, hud.YELLOW if i == active else hud.GREEN, bold=True)
            hud.fit_text(surface, f"{num}. {head}", (140, y), surface.get_width() - 180, 56, col, bold=i == active)
            hud.fit_text(surface, sub, (140, y + 58), surface.get_width() - 180, 36, hud.MUTED)
        bar = pygame.Rect(140, 500, 900, 48)
        pygame.draw.rect(surface, hud.PANEL, bar, border_radius=10)
        fill = bar.copy()
        fill.width = int(bar.width * cal.progress)
        pygame.draw.rect(surface, hud.GREEN if active else hud.YELLOW, fill, border_radius=10)
        pygame.draw.rect(surface, hud.MUTED, bar, 3, border_radius=10)
        hud.text(surface, f"{100 * cal.progress:.0f} %", (bar.right + 20, bar.centery), 44, hud.TEXT, "midleft", True)
        if self.app.live_patient is not None:
            hud.fit_text(surface, _("(the virtual patient moves by itself while tracking converges)"), (140, 420),
                         surface.get_width() - 180, 32, hud.MUTED)
        if cal.step == "move" and cal.longer_than_usual:
            # faulty or missing samples delay the convergence: the patient keeps moving, up to the bound
            hud.fit_text(surface, _("tracking takes longer than usual ({moving} s): keep moving; the calibration "
                                    "gives up after {max} s").format(moving=number(cal.moving_s, 0),
                                                                      max=number(cal.max_s, 0)),
                         (140, 460), surface.get_width() - 180, 32, hud.YELLOW)
        elif cal.step == "move":
            # the tracker's own progress may sit at 0 % for a while: show that time passes
            hud.fit_text(surface, _("moving for {moving} s  (tracking is usually ready after {typical} s)").format(
                moving=number(cal.moving_s, 0), typical=MOVE_TYPICAL), (140, 460), surface.get_width() - 180, 32,
                hud.TEXT)
        st = r.state
        if st is not None:
            hud.text(surface, _("tracking: {status}   t = {t} s").format(status=status_word(st.status),
                                                                        t=number(r.t_game, 0)), (140, 570), 32, hud.MUTED)
        if st is not None and st.body_calibration is not None:
            b = st.body_calibration
            estimating = _(" (estimating)")
            hud.fit_text(surface, _("upper arm {length} +- {sd} cm{state};  IMU {elbow} cm from the elbow, {lateral} cm "
                                    "lateral{observable}").format(
                length=number(100 * b.upper_arm_length_m, 1), sd=number(100 * b.upper_arm_length_sd_m, 1),
                state="" if b.upper_arm_converged else estimating, elbow=number(100 * b.sensor_to_elbow_m, 1),
                lateral=number(100 * b.sensor_lateral_m, 1), observable="" if b.sensor_observable else estimating),
                (140, 610), surface.get_width() - 180, 30, hud.MUTED)
        messages = [] if st is None else flag_messages(st)
        messages += [m for m in map(_, r.stream_problems()) if m not in messages]
        hud.draw_status(surface, pygame.Rect(0, surface.get_height() - 56, surface.get_width(), 56), messages)
