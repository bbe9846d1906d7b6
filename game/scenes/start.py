"""Start scene: choose the patient and the exercise, then start (calibration), open the
therapist settings, or look at the results.

Keys: Up/Down patient, Left/Right exercise, N new patient (type the name, Enter),
Enter start, S settings, R results, Esc quit. Everything is also clickable.
A patient or level file with a wrong value shows its error (file and field) and the
previous valid choice stays in force.
"""
from __future__ import annotations

import pygame

from game import hud
from game.i18n import N_, _, error_text, number
from game.scenes.base import Button, Scene, edit_text, message, title
from game.settings import PatientSettings, SettingsError, load_or_keep


class StartScene(Scene):
    name = "start"

    def __init__(self, app):
        super().__init__(app)
        from tracking.level import list_levels

        self.levels = list_levels()
        self.patients = app.store.patients()
        if app.settings.name not in self.patients:
            self.patients.insert(0, app.settings.name)
        self.msg, self.msg_error = "", False
        self.typing: str | None = None
        w, h = app.screen.get_size()
        self.buttons = [
            Button(pygame.Rect(40, h - 100, 300, 70), N_("Start"), self.start, pygame.K_RETURN, N_("Enter")),
            Button(pygame.Rect(360, h - 100, 300, 70), N_("Settings"), self.open_settings, pygame.K_s, "S"),
            Button(pygame.Rect(680, h - 100, 280, 70), N_("Results"), self.open_results, pygame.K_r, "R"),
            Button(pygame.Rect(980, h - 100, 260, 70), N_("Quit"), self.app.quit, pygame.K_ESCAPE, N_("Esc")),
            Button(pygame.Rect(1000, 190, 240, 60), N_("New patient"), self.new_patient, pygame.K_n, "N"),
            Button(pygame.Rect(40, 430, 70, 70), "<", lambda: self.step_level(-1)),
            Button(pygame.Rect(860, 430, 70, 70), ">", lambda: self.step_level(+1)),
        ]

    # -- actions ---------------------------------------------------------------------------
    def handle(self, event) -> None:
        if self.typing is not None:
            self._type(event)
            return
        super().handle(event)

    def on_event(self, event) -> None:
        if event.type == pygame.KEYDOWN:
            if event.key == pygame.K_UP:
                self.step_patient(-1)
            elif event.key == pygame.K_DOWN:
                self.step_patient(+1)
            elif event.key == pygame.K_LEFT:
                self.step_level(-1)
            elif event.key == pygame.K_RIGHT:
                self.step_level(+1)

    def _type(self, event) -> None:
        self.typing, name = edit_text(self.typing, event, max_len=40)
        if not name:
            return
        try:
            settings = self.app.store.load(name)
            self.app.store.save(settings)
        except (SettingsError, OSError) as exc:
            self.msg, self.msg_error = error_text(exc), True
            return
        self.app.settings = settings
        if name not in self.patients:
            self.patients.append(name)
        self.msg, self.msg_error = _("patient {name} ready").format(name=name), False

    def new_patient(self) -> None:
        self.typing = ""

    def step_patient(self, d: int) -> None:
        if not self.patients:
            return
        i = self.patients.index(self.app.settings.name) if self.app.settings.name in self.patients else 0
        name = self.patients[(i + d) % len(self.patients)]
        path = self.app.store.settings_path(name)
        if not path.exists():
            self.app.settings = PatientSettings(name=name)
            return
        settings, err = load_or_keep(path, self.app.settings, name)
        self.app.settings = settings
        self.msg, self.msg_error = (err, True) if err else (_("patient {name}").format(name=name), False)
        if not err:
            self.app.follow_plan()

    def step_level(self, d: int) -> None:
        from tracking.level import load_level

        names = self.levels
        i = names.index(self.app.exercise_name) if self.app.exercise_name in names else 0
        name = names[(i + d) % len(names)]
        try:
            load_level(name)
        except (ValueError, FileNotFoundError) as exc:
            self.msg, self.msg_error = error_text(exc), True  # keep the previous level
            return
        self.app.exercise_name = name
        self.msg = ""

    def start(self) -> None:
        """Open the source and the session behind a progress display (seconds for the
        virtual patient), then calibrate; a failure comes back here with its message."""
        from game.scenes.busy import BusyScene
        from game.scenes.calibration_scene import CalibrationScene

        try:
            self.app.level()  # a bad level file: say so at once
        except (ValueError, FileNotFoundError, OSError) as exc:
            self.msg, self.msg_error = error_text(exc), True
            return

        def calibrate():
            self.app.runner_t0_ms = self.app.loop.game_ms  # the session starts now, not when opening began
            return CalibrationScene(self.app)

        self.app.set_scene(BusyScene(self.app, self.app.start_session, calibrate, _("Starting the session"),
                                     _("preparing the sensors and the virtual patient ...")))

    def open_settings(self) -> None:
        from game.scenes.settings_scene import SettingsScene

        self.app.set_scene(SettingsScene(self.app))

    def open_results(self) -> None:
        from game.scenes.results import ResultsScene

        self.app.set_scene(ResultsScene(self.app))

    # -- drawing ---------------------------------------------------------------------------
    def draw(self, surface: pygame.Surface) -> None:
        title(surface, _("Rehabilitation training"), _("choose the patient and the exercise"))
        s = self.app.settings
        hud.text(surface, _("Patient"), (40, 160), 40, hud.MUTED)
        hud.text(surface, _("Up / Down"), (40, 204), 28, hud.MUTED)
        if self.typing is not None:
            box = pygame.Rect(240, 180, 700, 70)
            pygame.draw.rect(surface, hud.PANEL, box, border_radius=10)
            pygame.draw.rect(surface, hud.YELLOW, box, 3, border_radius=10)
            hud.text(surface, self.typing + "_", (box.left + 16, box.centery), 52, hud.TEXT, "midleft")
            hud.text(surface, _("type the name, Enter to create, Esc to cancel"), (240, 260), 30, hud.MUTED)
        else:
            hud.text(surface, s.name, (240, 176), 72, hud.TEXT, bold=True)
            hud.fit_text(surface, _("{robot}, {arm} arm, tolerance {tol} cm, difficulty {level}").format(
                robot=_(s.robot_kind), arm=_(s.arm_side), tol=number(100 * s.tolerance_m, 0), level=s.difficulty),
                (240, 250), surface.get_width() - 280, 32, hud.MUTED)
        r = hud.text(surface, _("Exercise"), (40, 380), 40, hud.MUTED)
        hud.text(surface, _("Left / Right"), (r.right + 24, 392), 28, hud.MUTED)
        try:
            from tracking.level import load_level

            lvl = load_level(self.app.exercise_name)
            label, sub = _(lvl.title), (_("{n} cycles").format(n=lvl.cycles) if lvl.cycles and not lvl.duration
                                        else _("{value} s").format(value=number(lvl.duration, 0)))
        except (ValueError, FileNotFoundError):
            label, sub = self.app.exercise_name, _("cannot be loaded")
        hud.text(surface, label, (485, 465), 64, hud.YELLOW, "center", bold=True)
        hud.text(surface, sub, (485, 520), 32, hud.MUTED, "center")
        hud.fit_text(surface, source_text(self.app.config), (40, 560), surface.get_width() - 80, 32, hud.MUTED)
        message(surface, self.msg, self.msg_error, y=300 if self.typing is None else 320)
        self.draw_buttons(surface)


def source_text(config) -> str:
    """What drives the patient on screen, as the start scene says it: the mouse (the live
    virtual patient), the scripted virtual patient, a recording or live sensors."""
    from game.sources import mouse_drives

    kind = config.source[0]
    if mouse_drives(config):
        return _("you move the virtual patient's hand with the mouse (hold Shift: lean)")
    if kind == "sim":
        return _("scripted virtual patient {subject} ({profile})").format(subject=config.subject,
                                                                         profile=config.profile)
    if kind == "replay":
        return _("recording: {path}").format(path=" ".join(config.source[1:]))
    return _("live sensors (LSL)")
