"""Results scene: the last session (cycles, verdicts, score, difficulty) and the patient's
trend over sessions: the share of proper cycles and the path accuracy (%, the progress
report's length-independent metrics, ``game.history``) per session, with a % axis, the
sessions' dates and the values. Enter or Esc: back to start."""
from __future__ import annotations

import datetime as dt
from pathlib import Path

import pygame

from game import hud
from game.i18n import N_, _, number
from game.scenes.base import Button, Scene, title


class ResultsScene(Scene):
    name = "results"

    def __init__(self, app):
        super().__init__(app)
        w, h = app.screen.get_size()
        self.buttons = [Button(pygame.Rect(w - 360, h - 100, 320, 70), N_("Continue"), self.back, pygame.K_RETURN,
                               N_("Enter"))]
        try:
            self.history = app.store.history(app.settings.name)
        except ValueError as exc:
            self.history, self.error = [], str(exc)
        else:
            self.error = ""
        self.data, self.data_dir = app.last_session, app.last_session_dir
        if self.data is None:  # a fresh launch: the patient's latest kept session
            self.data, self.data_dir = latest_session(self.history, app.store.data_dir)

    def on_event(self, event) -> None:
        if event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE:
            self.back()

    def back(self) -> None:
        from game.scenes.start import StartScene

        self.app.set_scene(StartScene(self.app))

    def draw(self, surface: pygame.Surface) -> None:
        data = self.data
        title(surface, _("Results"), _("patient {name}").format(name=self.app.settings.name))
        self._history_chart(surface, pygame.Rect(690, 150, 560, 400))
        if data is None:
            hud.text(surface, _("no session played yet"), (60, 180), 48)
            self.draw_buttons(surface)
            return
        c = data["counts"]
        lines = [
            (_("{level}: {n} cycles in {t} s").format(level=_(data["level"]["title"]), n=c["cycles"],
                                                       t=number(data["duration_s"], 0)), hud.TEXT),
            (_("proper {proper}     compensatory {compensatory}").format(**c), hud.TEXT),
            (_("score {score}").format(score=data["score"]), hud.YELLOW),
            ((_("difficulty {before} -> {after}  (set by therapist)") if data["difficulty"]["override"]
              else _("difficulty {before} -> {after}")).format(**data["difficulty"]), hud.MUTED),
        ]
        for i, (s, col) in enumerate(lines):
            hud.fit_text(surface, s, (60, 150 + 62 * i), 610, 50, col, bold=i == 2)
        if data["cycles"]:
            self._verdict_strip(surface, pygame.Rect(60, 420, 560, 60), data["cycles"])
        hud.text(surface, _("report:"), (60, 575), 26, hud.MUTED)
        hud.fit_text(surface, f"{self.data_dir}/report/report.pdf", (60, 605), 840, 26, hud.MUTED)
        self.draw_buttons(surface)

    @staticmethod
    def _verdict_strip(surface, rect, cycles) -> None:
        """One cell a cycle: green tick-box proper, orange with a cross compensatory."""
        hud.text(surface, _("cycles"), (rect.left, rect.top - 34), 30, hud.MUTED)
        w = max(4, rect.width // max(1, len(cycles)))
        for i, cy in enumerate(cycles):
            r = pygame.Rect(rect.left + i * w, rect.top, w - 1, rect.height)
            comp = cy["verdict"] == "compensatory"
            pygame.draw.rect(surface, hud.ORANGE if comp else hud.GREEN, r)
            if comp:
                pygame.draw.line(surface, (0, 0, 0), r.topleft, r.bottomright, 2)

    def _history_chart(self, surface, rect) -> None:
        pygame.draw.rect(surface, hud.PANEL, rect, border_radius=12)
        hud.fit_text(surface, _("progress over sessions"), (rect.left + 14, rect.top + 8), rect.width - 28, 30,
                     hud.TEXT, bold=True)
        hist = self.history[-TREND_SESSIONS:]
        if not hist:
            hud.fit_text(surface, self.error or _("no earlier sessions"), (rect.left + 14, rect.top + 60),
                         rect.width - 28, 30, hud.MUTED)
            return
        plot = trend_plot_rect(rect)
        for pct in (0, 50, 100):  # the % axis with grid lines
            y = value_y(plot, pct)
            pygame.draw.line(surface, hud.BAND if pct else hud.MUTED, (plot.left, y), (plot.right, y), 1)
            hud.text(surface, f"{pct} %", (plot.left - 8, y), 22, hud.MUTED, "midright")
        xs = session_xs(plot, len(hist))
        for x, h in zip(xs, hist):
            when = entry_time(h)
            for k, s in enumerate(("?", "") if when is None else (f"{when:%d.%m}", f"{when:%H:%M}")):
                hud.text(surface, s, (x, plot.bottom + 6 + 20 * k), 20, hud.MUTED, "midtop")
        ends = []  # (y, words, colour) of each series' last point: its direct label
        values = {key: [trend_value(h, key) for h in hist] for key, *_r in TREND_SERIES}
        for key, colour, shape, ly in TREND_SERIES:
            pts = [(x, v) for x, v in zip(xs, values[key]) if v is not None]
            screen = [(x, value_y(plot, v)) for x, v in pts]
            if len(screen) > 1:
                pygame.draw.lines(surface, colour, False, screen, 3)
            for (x, y), (_x, v) in zip(screen, pts):
                _marker(surface, shape, (x, y), colour)
                # the value above its marker, below it where another series is higher there:
                # the numbers of close lines do not cover each other
                k = xs.index(x)
                above = all(values[o][k] is None or values[o][k] <= v for o in values if o != key)
                hud.text(surface, f"{v:.0f}", (x, y - 10 if above else y + 10), 22, colour,
                         "midbottom" if above else "midtop", bold=True)
            if screen:
                ends.append((screen[-1][1], _(TREND_END_LABELS[key]), colour))
            # legend: the shape and the words, not the colour alone
            _marker(surface, shape, (rect.left + 24, rect.top + ly), colour)
            hud.text(surface, _(TREND_LABELS[key]), (rect.left + 40, rect.top + ly), 24, hud.TEXT, "midleft")
        # words at the line ends too: which line is which never rests on colour or shape
        label_x = xs[-1] + 14
        for y, (_y, words, colour) in zip(spread_labels([e[0] for e in ends], 24), ends):
            hud.fit_text(surface, words, (label_x, y - 12), rect.right - 8 - label_x, 22, colour, bold=True)


TREND_SESSIONS = 10  # sessions shown, the latest
TREND_LABELS = {"proper_share": N_("proper cycles %"), "accuracy": N_("path accuracy %")}
# the direct labels at the lines' ends (short: they sit right of the newest session)
TREND_END_LABELS = {"proper_share": N_("proper"), "accuracy": N_("accuracy")}
# metric, colour, marker shape, legend row (px below the panel's top)
TREND_SERIES = (("proper_share", hud.GREEN, "circle", 52), ("accuracy", hud.YELLOW, "square", 78))


def trend_plot_rect(panel: pygame.Rect) -> pygame.Rect:
    """The plotting area inside the trend panel (room for the legend, axis labels, dates)."""
    return pygame.Rect(panel.left + 70, panel.top + 120, panel.width - 190, panel.height - 180)


def spread_labels(ys: list[float], gap: float) -> list[float]:
    """Label positions (px) near ys, in the same order, at least gap apart (labels of
    lines ending close together are pushed apart around their mean)."""
    order = sorted(range(len(ys)), key=lambda i: ys[i])
    out = [0.0] * len(ys)
    prev = -float("inf")
    for i in order:
        out[i] = max(float(ys[i]), prev + gap)
        prev = out[i]
    if ys:  # keep the labels' mean at the lines' mean: pushed labels move both ways
        shift = (sum(ys) - sum(out)) / len(ys)
        out = [y + shift for y in out]
    return out


def value_y(plot: pygame.Rect, pct: float) -> int:
    """Screen y of a value in % (0 at the bottom of the plot, 100 at its top)."""
    return int(round(plot.bottom - plot.height * max(0.0, min(100.0, pct)) / 100.0))


def session_xs(plot: pygame.Rect, n: int) -> list[int]:
    """Screen x of n sessions, evenly spread over the plot."""
    step = plot.width / max(1, n)
    return [int(round(plot.left + step * (i + 0.5))) for i in range(n)]


def trend_value(entry: dict, key: str) -> float | None:
    """A history entry's metric in % (entries before the metrics were kept: the proper share only)."""
    v = (entry.get("metrics") or {}).get(key, entry.get(key))
    return None if v is None else 100.0 * float(v)


def entry_time(entry: dict) -> dt.datetime | None:
    """The session's start in local time, or None when the entry has no readable date."""
    try:
        t = dt.datetime.fromisoformat(entry["created"])
    except (KeyError, TypeError, ValueError):
        return None
    return t.astimezone() if t.tzinfo else t


def _marker(surface, shape: str, centre: tuple[int, int], colour) -> None:
    if shape == "circle":
        pygame.draw.circle(surface, colour, centre, 7)
    else:
        pygame.draw.rect(surface, colour, pygame.Rect(centre[0] - 6, centre[1] - 6, 13, 13))


def latest_session(history: list[dict], data_dir) -> tuple[dict | None, Path | None]:
    """(session.json, folder) of the newest history entry whose session is still there
    (``game.history.locate_session``), else (None, None)."""
    from game.history import locate_session
    from game.session import read_session

    for entry in reversed(history):
        folder = locate_session(entry, data_dir)
        if folder is not None:
            try:
                return read_session(folder), folder
            except (ValueError, OSError):
                continue
    return None, None
