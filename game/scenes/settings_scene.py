"""Therapist settings scene: edit the patient's thresholds and profile, then save.

Keys: Up/Down choose a field, Left/Right (or click - / +) change it by one step, Enter
type a value (in the units shown), Ctrl+S or F2 save, L reload from the file, Esc back
(unsaved changes are dropped). A value out of range is refused with a message naming
the field and the allowed range; the previous valid value stays. Saving is atomic.
"""
from __future__ import annotations

from dataclasses import dataclass

import pygame

from game import hud
from game.i18n import N_, _, error_text, number
from game.scenes.base import ENTER_KEYS, Button, Scene, edit_text, message, title
from game.settings import BOOLEANS, CHOICES, NUMERIC_RANGES, SettingsError, load_or_keep, with_value


@dataclass(frozen=True)
class Field:
    key: str
    label: str
    unit: str = ""
    scale: float = 1.0  # display = SI x scale
    step: float = 1.0  # in display units
    decimals: int = 0
    unset: str = N_("from device")  # what None means for this field (translated when shown)


FIELDS = (
    Field("tolerance_m", N_("Shoulder tolerance radius"), N_("cm"), 100.0, 1.0),
    Field("fraction_outside", N_("Allowed share of a cycle outside"), "%", 100.0, 5.0),
    Field("time_outside_s", N_("Allowed time outside (reaching)"), N_("s"), 1.0, 0.1, 1),
    Field("robot_kind", N_("Robot kind")),
    Field("arm_side", N_("Arm side")),
    Field("upper_arm_length_m", N_("Upper-arm length"), N_("cm"), 100.0, 0.5, 1),
    Field("sensor_to_elbow_m", N_("Sensor to elbow"), N_("cm"), 100.0, 0.5, 1),
    Field("cuff_to_palm_m", N_("Wrist cuff to palm centre"), N_("cm"), 100.0, 0.5, 1),
    Field("exercise_plan", N_("Exercise plan")),
    Field("difficulty", N_("Difficulty (1-10)"), "", 1.0, 1.0),
    Field("difficulty_override", N_("Difficulty set by therapist")),
    Field("session_duration_s", N_("Session length (play)"), N_("min"), 1 / 60, 1.0, 0, unset=N_("the level's")),
    Field("audio_volume", N_("Sound volume"), "%", 100.0, 10.0),
    Field("audio_muted", N_("Sound muted")),
    Field("language", N_("Language")),
    Field("large_text", N_("Large text, high contrast")),
)
# the choices' words as the settings scene shows them (translated when drawn)
CHOICE_WORDS = {"end-effector": N_("end-effector"), "exoskeleton": N_("exoskeleton"), "right": N_("right"),
                "left": N_("left"), "en": N_("English"), "de": N_("German")}
ROW_H = 28  # sixteen rows above the message and the buttons
TOP = 126


def display_value(f: Field, v) -> str:
    if v is None:
        return _(f.unset)
    if isinstance(v, bool):
        return _("yes") if v else (_("no (adapts)") if f.key == "difficulty_override" else _("no"))
    if isinstance(v, (tuple, list)):
        return ", ".join(v)
    if isinstance(v, (int, float)) and f.key in NUMERIC_RANGES:
        return f"{number(v * f.scale, f.decimals)} {_(f.unit)}".strip()
    return _(CHOICE_WORDS.get(v, str(v)))


def range_text(f: Field) -> str:
    lo, hi = NUMERIC_RANGES[f.key]
    return _("{lo} to {hi} {unit}").format(lo=number(lo * f.scale, f.decimals), hi=number(hi * f.scale, f.decimals),
                                          unit=_(f.unit)).strip()


class SettingsScene(Scene):
    name = "settings"

    def __init__(self, app):
        super().__init__(app)
        self.draft = app.settings
        self.row = 0
        self.typing: str | None = None
        self.msg, self.msg_error = "", False
        w, h = app.screen.get_size()
        self.buttons = [
            Button(pygame.Rect(40, h - 90, 330, 66), N_("Save"), self.save, pygame.K_F2, "F2"),
            Button(pygame.Rect(390, h - 90, 330, 66), N_("Reload file"), self.reload, pygame.K_l, "L"),
            Button(pygame.Rect(w - 370, h - 90, 330, 66), N_("Back"), self.back, pygame.K_ESCAPE, N_("Esc")),
        ]
        for i in range(len(FIELDS)):
            y = TOP + i * ROW_H
            self.buttons.append(Button(pygame.Rect(940, y + 2, 60, ROW_H - 6), "-", self._stepper(i, -1)))
            self.buttons.append(Button(pygame.Rect(1010, y + 2, 60, ROW_H - 6), "+", self._stepper(i, +1)))

    def _stepper(self, i: int, d: int):
        def act():
            self.row = i
            self.step(d)
        return act

    # -- input ---------------------------------------------------------------------------
    def handle(self, event) -> None:
        if self.typing is not None:
            self._type(event)
            return
        if event.type == pygame.KEYDOWN and event.key == pygame.K_s and event.mod & pygame.KMOD_CTRL:
            self.save()
            return
        if event.type == pygame.MOUSEBUTTONDOWN and event.button == 1:
            x, y = event.pos
            i = (y - TOP) // ROW_H
            if 0 <= i < len(FIELDS) and x < 930:
                self.row = int(i)
                return
        super().handle(event)

    def on_event(self, event) -> None:
        if event.type != pygame.KEYDOWN:
            return
        if event.key == pygame.K_UP:
            self.row = (self.row - 1) % len(FIELDS)
        elif event.key == pygame.K_DOWN:
            self.row = (self.row + 1) % len(FIELDS)
        elif event.key == pygame.K_LEFT:
            self.step(-1)
        elif event.key == pygame.K_RIGHT:
            self.step(+1)
        elif event.key in ENTER_KEYS:
            f = FIELDS[self.row]
            if f.key in CHOICES or f.key in BOOLEANS:
                self.step(+1)
            else:
                self.typing = ""

    def _type(self, event) -> None:
        self.typing, text = edit_text(self.typing, event, max_len=60)
        if text is not None:
            self.set_text(text)

    # -- editing ---------------------------------------------------------------------------
    def _apply(self, key: str, value) -> bool:
        f = next(f for f in FIELDS if f.key == key)
        try:
            self.draft = with_value(self.draft, key, value)
        except SettingsError:
            if key in NUMERIC_RANGES and isinstance(value, (int, float)):
                shown = f"{number(value * f.scale, f.decimals)} {_(f.unit)}".strip()
                self.msg = _("{field}: {value} is outside the allowed range {range}").format(
                    field=_(f.label), value=shown, range=range_text(f))
            else:
                self.msg = _("{field}: {value} is not allowed").format(field=_(f.label), value=repr(value))
            self.msg_error = True
            return False
        self.msg = ""
        return True

    def set_text(self, text: str) -> None:
        f = FIELDS[self.row]
        if f.key == "exercise_plan":
            from tracking.level import list_levels

            names = [n.strip() for n in text.split(",") if n.strip()]
            bad = [n for n in names if n not in list_levels()]
            if bad or not names:
                self.msg, self.msg_error = _("{field}: unknown level(s) {bad}; allowed: {allowed}").format(
                    field=_(f.label), bad=bad or repr(text), allowed=", ".join(list_levels())), True
                return
            self._apply(f.key, names)
            return
        try:
            shown = float(text.replace(",", "."))
        except ValueError:
            self.msg, self.msg_error = _("{field}: {value} is not a number ({range})").format(
                field=_(f.label), value=repr(text), range=range_text(f)), True
            return
        value = shown / f.scale
        if f.key == "difficulty":
            value = int(round(value)) if float(value).is_integer() else value
        self._apply(f.key, value)

    def step(self, d: int) -> None:
        f = FIELDS[self.row]
        v = getattr(self.draft, f.key)
        if f.key in CHOICES:
            opts = CHOICES[f.key]
            self._apply(f.key, opts[(opts.index(v) + d) % len(opts)])
        elif f.key in BOOLEANS:
            self._apply(f.key, not v)
        elif f.key == "exercise_plan":
            from tracking.level import list_levels

            names = list_levels()
            cur = v[0] if v and v[0] in names else names[0]
            self._apply(f.key, [names[(names.index(cur) + d) % len(names)]])
        else:
            if v is None:
                lo, hi = NUMERIC_RANGES[f.key]
                v = round((lo + hi) / 2, 3)
            new = round(v * f.scale + d * f.step, 6) / f.scale
            if f.key == "difficulty":
                new = int(round(new))
            self._apply(f.key, new)

    def save(self) -> None:
        try:
            path = self.app.store.save(self.draft)
        except (SettingsError, OSError) as exc:
            self.msg, self.msg_error = error_text(exc), True  # the stored file and app settings stay as they were
            return
        self.app.settings = self.draft
        self.msg, self.msg_error = _("saved {path}").format(path=path), False

    def reload(self) -> None:
        path = self.app.store.settings_path(self.app.settings.name)
        if not path.exists():
            self.msg, self.msg_error = _("{path}: not saved yet").format(path=path), True
            return
        settings, err = load_or_keep(path, self.app.settings, self.app.settings.name)
        self.app.settings = settings
        self.draft = settings
        self.msg, self.msg_error = (err, True) if err else (_("loaded {path}").format(path=path), False)

    def back(self) -> None:
        from game.scenes.start import StartScene

        self.app.set_scene(StartScene(self.app))

    # -- drawing ---------------------------------------------------------------------------
    def draw(self, surface: pygame.Surface) -> None:
        title(surface, _("Therapist settings"),
              _("patient {name}   (Up/Down field, Left/Right change, Enter type, F2 save)").format(name=self.draft.name))
        for i, f in enumerate(FIELDS):
            y = TOP + i * ROW_H
            row = pygame.Rect(30, y, 900, ROW_H - 4)
            if i == self.row:
                pygame.draw.rect(surface, hud.PANEL, row, border_radius=8)
                pygame.draw.rect(surface, hud.YELLOW, row, 3, border_radius=8)
            hud.fit_text(surface, _(f.label), (row.left + 14, row.centery), 560, 30, hud.TEXT, "midleft")
            if i == self.row and self.typing is not None:
                val = self.typing + "_  " + _(f.unit)
                col = hud.YELLOW
            else:
                val = display_value(f, getattr(self.draft, f.key))
                col = hud.TEXT if getattr(self.draft, f.key) == getattr(self.app.settings, f.key) else hud.YELLOW
            hud.fit_text(surface, val, (row.right - 14, row.centery), 300, 30, col, "midright", bold=True)
        self.draw_buttons(surface)
        if self.msg:
            message(surface, self.msg, self.msg_error, y=TOP + len(FIELDS) * ROW_H + 4)  # below the rows
