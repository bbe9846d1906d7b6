"""Heads-up display (pygame): score bar, biofeedback indicator, verdict banner, status.

The biofeedback indicator follows Figure 5 and Sec. 3.4 of Passon et al. 2020: the
tolerated shoulder region is a grey circle around the nominal shoulder position (top
view, x right, y forward = up on screen); the current shoulder is a smaller dot, green
while inside and blue outside; the indicator's background turns orange once the
shoulder has been outside longer than the configured time. Shape and text say the same
as the colours (a round dot inside, an arrow-head pointing away outside, the words
"INSIDE" / "OUTSIDE" / "MOVE SHOULDER BACK" and a warning sign), so it reads without
colour vision. The displacement is written in centimetres beside it.

Drawing functions read their arguments and never change game state. Positions in m,
drawn in px.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pygame

from game.feedback import warning_delay_text
from game.i18n import _, number

# colours (RGB)
BG = (24, 28, 36)
PANEL = (44, 50, 62)
TEXT = (240, 240, 240)
MUTED = (170, 176, 190)
GREY_CIRCLE = (150, 150, 150)
GREEN = (40, 200, 80)
BLUE = (120, 170, 255)  # the shoulder outside: light, so that it stands out on the dark panel
MARKER_R = 20  # px, the shoulder marker's radius at the default size
ORANGE = (255, 140, 0)
RED = (220, 50, 50)
YELLOW = (255, 215, 0)
PATH = (120, 130, 150)
BAND = (60, 68, 84)
HAND = (255, 255, 255)

SIZE = (1280, 720)
DIRECTION_H = 40  # px, the band above the indicator that says which way is forward


@dataclass(frozen=True)
class Layout:
    """Screen regions of the play scene, px."""

    top: pygame.Rect
    path: pygame.Rect
    view3d: pygame.Rect
    indicator: pygame.Rect
    readout: pygame.Rect
    banner: pygame.Rect
    status: pygame.Rect


def layout(size: tuple[int, int] = SIZE) -> Layout:
    w, h = size
    top_h = 76
    view_w = 440
    ind = 300
    readout_w = 230
    path_w = w - ind - readout_w - 20
    return Layout(
        top=pygame.Rect(0, 0, w, top_h),
        path=pygame.Rect(0, top_h, path_w, h - top_h),
        view3d=pygame.Rect(w - view_w, top_h, view_w, h - top_h - ind - 20 - DIRECTION_H),
        indicator=pygame.Rect(w - ind - 10, h - ind - 10, ind, ind),
        readout=pygame.Rect(path_w, h - ind - 10, readout_w, ind),
        banner=pygame.Rect(16, top_h + 10, w - view_w - 32, 96),
        status=pygame.Rect(0, h - 56, path_w, 56),
    )


_FONTS: dict[tuple[int, bool], pygame.font.Font] = {}

# large-text / high-contrast mode (``set_style``): text this much larger, muted text and
# panels further apart in brightness
LARGE_TEXT_SCALE = 1.2
_text_scale = 1.0


def set_style(large_text: bool) -> None:
    """Switch the large-text / high-contrast mode on or off (the colours are module
    constants the scenes read when they draw)."""
    global _text_scale, MUTED, PANEL, BG, PATH
    if (_text_scale != 1.0) == large_text:
        return
    _text_scale = LARGE_TEXT_SCALE if large_text else 1.0
    MUTED, PANEL, BG, PATH = (((225, 228, 235), (30, 34, 44), (0, 0, 0), (200, 205, 215)) if large_text
                              else ((170, 176, 190), (44, 50, 62), (24, 28, 36), (120, 130, 150)))
    _FONTS.clear()
    _rendered.cache_clear()
    text_width.cache_clear()


def font(size: int, bold: bool = False) -> pygame.font.Font:
    """The default font at ``size`` px (cached; the cache is dropped when pygame's font
    module was shut down and has to start again)."""
    if not pygame.font.get_init():
        pygame.font.init()
        _FONTS.clear()
        _rendered.cache_clear()
        text_width.cache_clear()
    f = _FONTS.get((size, bold))
    if f is None:
        f = _FONTS[(size, bold)] = pygame.font.Font(None, round(size * _text_scale))
        f.set_bold(bold)
    return f


@lru_cache(maxsize=1024)
def _rendered(s: str, size: int, color: tuple, bold: bool) -> pygame.Surface:
    return font(size, bold).render(s, True, color)


@lru_cache(maxsize=4096)
def text_width(s: str, size: int, bold: bool = False) -> int:
    """Width px of ``s`` in the font of ``size`` (cached: the fitting runs every frame)."""
    return font(size, bold).size(s)[0]


def text(surface: pygame.Surface, s: str, pos: tuple[int, int], size: int = 36, color=TEXT,
         anchor: str = "topleft", bold: bool = False) -> pygame.Rect:
    img = _rendered(s, size, tuple(color), bold)
    r = img.get_rect(**{anchor: pos})
    surface.blit(img, r)
    return r


def label_plate(surface: pygame.Surface, s: str, pos: tuple[int, int], size: int = 30, color=TEXT,
                plate=(20, 24, 32, 200), width: int | None = None) -> pygame.Rect:
    """Text on a dark translucent plate, readable over any picture (the 3-D view); shrunk
    to fit ``width`` px (plate included) when given."""
    while width is not None and size > 18 and text_width(s, size, True) + 16 > width:
        size -= 2
    img = _rendered(s, size, tuple(color), True)
    r = img.get_rect(topleft=pos).inflate(16, 10)
    r.topleft = pos
    bg = pygame.Surface(r.size, pygame.SRCALPHA)
    pygame.draw.rect(bg, plate, bg.get_rect(), border_radius=6)
    surface.blit(bg, r)
    surface.blit(img, img.get_rect(center=r.center))
    return r


def fit_text(surface: pygame.Surface, s: str, pos: tuple[int, int], width: int, size: int = 32, color=TEXT,
             anchor: str = "topleft", bold: bool = False) -> pygame.Rect:
    """Text shrunk (down to 18 px) to fit ``width`` px, cut with "..." if it still does not."""
    while size > 18 and text_width(s, size, bold) > width:
        size -= 2
    while len(s) > 4 and text_width(s, size, bold) > width:
        s = s[:-4] + "..."
    return text(surface, s, pos, size, color, anchor, bold)


# -- biofeedback indicator (Figure 5) -------------------------------------------------
def indicator_geometry(rect: pygame.Rect, tolerance_m: float) -> tuple[tuple[int, int], int, float]:
    """(centre px, tolerance radius px, scale px/m) of the indicator inside rect."""
    radius = int(rect.width * 0.2)
    return rect.center, radius, radius / tolerance_m


def shoulder_to_px(rect: pygame.Rect, tolerance_m: float, displacement: np.ndarray) -> tuple[tuple[float, float], bool]:
    """Screen position of the shoulder dot for a displacement (3,) m (robot frame), and
    whether it had to be clamped to the indicator's edge.

    Top view: the direction is the horizontal direction of the displacement (x right, y
    forward = up on screen; straight up when it is purely vertical), the distance from
    the centre is the full 3-D distance, so the dot is outside the grey circle exactly
    when the shoulder is outside the tolerance sphere."""
    (cx, cy), _radius, scale = indicator_geometry(rect, tolerance_m)
    d = np.asarray(displacement, dtype=float)
    dist = float(np.linalg.norm(d))
    h = float(np.hypot(d[0], d[1]))
    direction = np.array([d[0], -d[1]]) / h if h > 1e-4 else np.array([0.0, -1.0])
    r = dist * scale
    limit = rect.width / 2 - 22
    clamped = r > limit
    r = min(r, limit)
    return (cx + r * direction[0], cy + r * direction[1]), clamped


def draw_indicator(surface: pygame.Surface, rect: pygame.Rect, displacement: np.ndarray | None,
                   tolerance_m: float, warning: bool) -> None:
    """The Figure 5 indicator. displacement: (3,) shoulder - nominal shoulder, robot frame,
    m, or None when there is no usable estimate."""
    pygame.draw.rect(surface, ORANGE if warning else PANEL, rect, border_radius=18)
    pygame.draw.rect(surface, TEXT if warning else MUTED, rect, width=3, border_radius=18)
    (cx, cy), radius, _scale = indicator_geometry(rect, tolerance_m)
    pygame.draw.circle(surface, GREY_CIRCLE, (cx, cy), radius)
    pygame.draw.line(surface, PANEL, (cx - 10, cy), (cx + 10, cy), 2)
    pygame.draw.line(surface, PANEL, (cx, cy - 10), (cx, cy + 10), 2)
    if warning:
        _warning_sign(surface, (rect.left + 34, rect.top + 34), 22)
        _warning_sign(surface, (rect.right - 34, rect.top + 34), 22)
        fit_text(surface, _("MOVE SHOULDER BACK"), (rect.centerx, rect.bottom - 12), rect.width - 20, 32, (0, 0, 0),
                 "midbottom", bold=True)
    else:
        fit_text(surface, _("shoulder (top view)"), (rect.centerx, rect.bottom - 12), rect.width - 20, 26, MUTED,
                 "midbottom")
    # what "up" means on the indicator (the direction to the table, away from the patient),
    # in the band above it, where the shoulder marker never comes
    band = pygame.Rect(rect.left, rect.top - DIRECTION_H, rect.width, DIRECTION_H - 6)
    pygame.draw.rect(surface, PANEL, band, border_radius=10)
    label = fit_text(surface, _("forward / table"), (band.centerx + 14, band.centery), band.width - 50, 30, TEXT,
                     "center", bold=True)
    _up_arrow(surface, (label.left - 18, band.top + 6), TEXT)
    if displacement is None:
        fit_text(surface, _("no shoulder estimate"), (rect.centerx, cy), rect.width - 20, 28, TEXT, "center",
                 bold=True)
        return
    d = float(np.linalg.norm(displacement))
    inside = d <= tolerance_m
    (x, y), clamped = shoulder_to_px(rect, tolerance_m, np.asarray(displacement))
    draw_shoulder_marker(surface, (x, y), (cx, cy), inside, radius)


def draw_shoulder_marker(surface: pygame.Surface, pos: tuple[float, float], centre: tuple[float, float],
                         inside: bool, tolerance_px: int) -> None:
    """The current shoulder on the indicator, outlined black-white-black so that it stands
    out on the grey circle, the dark panel and the orange warning alike: inside a disc
    (MARKER_R px), outside a large arrow-head pointing away from the centre (shape, not
    only colour, says which)."""
    x, y = pos
    r = max(MARKER_R, tolerance_px // 4)
    if inside:
        pygame.draw.circle(surface, (0, 0, 0), (int(x), int(y)), r + 5)
        pygame.draw.circle(surface, (255, 255, 255), (int(x), int(y)), r + 3)
        pygame.draw.circle(surface, GREEN, (int(x), int(y)), r)
        return
    ang = math.atan2(y - centre[1], x - centre[0])
    length, half = 1.6 * r, 1.1 * r

    def head(grow: float) -> list[tuple[float, float]]:
        tip = (x + (length + grow) * math.cos(ang), y + (length + grow) * math.sin(ang))
        back = [(x + (half + grow) * math.cos(ang + a), y + (half + grow) * math.sin(ang + a)) for a in (2.2, -2.2)]
        return [tip, back[0], back[1]]

    pygame.draw.polygon(surface, (0, 0, 0), head(7))
    pygame.draw.polygon(surface, (255, 255, 255), head(4))
    pygame.draw.polygon(surface, BLUE, head(0))


def _up_arrow(surface: pygame.Surface, tip: tuple[int, int], colour) -> None:
    x, y = tip
    pygame.draw.polygon(surface, colour, [(x, y), (x - 11, y + 22), (x + 11, y + 22)])


def _warning_sign(surface: pygame.Surface, centre: tuple[int, int], r: int) -> None:
    cx, cy = centre
    pts = [(cx, cy - r), (cx - r, cy + r * 0.8), (cx + r, cy + r * 0.8)]
    pygame.draw.polygon(surface, (0, 0, 0), pts)
    text(surface, "!", (cx, cy + 4), 40, ORANGE, "center", bold=True)


def draw_readout(surface: pygame.Surface, rect: pygame.Rect, displacement_m: float | None,
                 tolerance_m: float, outside_s: float, allowed_s: float) -> None:
    """The displacement in cm beside the indicator (with INSIDE / OUTSIDE in words), the
    tolerance, and how long the shoulder has been outside without a break (outside_s, s)
    against the allowed time: the numbers the orange warning compares."""
    x = rect.right - 8
    w = rect.width - 12
    inside = displacement_m is not None and displacement_m <= tolerance_m
    if displacement_m is None:
        fit_text(surface, _("shoulder ?"), (x, rect.top + 6), w, 36, MUTED, "topright", bold=True)
    else:
        fit_text(surface, _("INSIDE") if inside else _("OUTSIDE"), (x, rect.top + 6), w, 40,
                 GREEN if inside else BLUE, "topright", bold=True)
    value = "--" if displacement_m is None else _("{value} cm").format(value=number(100 * displacement_m, 1))
    col = TEXT if displacement_m is None or inside else BLUE
    fit_text(surface, value, (x, rect.top + 48), w, 56, col, "topright", bold=True)
    fit_text(surface, _("limit {value} cm").format(value=number(100 * tolerance_m, 0)), (x, rect.top + 102), w, 30,
             MUTED, "topright")
    fit_text(surface, _("outside for"), (x, rect.top + 160), w, 30, MUTED, "topright")
    fit_text(surface, _("{value} s").format(value=number(outside_s, 1)), (x, rect.top + 190), w, 48,
             ORANGE if outside_s > allowed_s else TEXT, "topright", bold=True)
    fit_text(surface, warning_delay_text(allowed_s), (x, rect.top + 238), w, 30, MUTED, "topright")



# -- bars and banners -------------------------------------------------------------------
def draw_top_bar(surface: pygame.Surface, rect: pygame.Rect, title: str, cycle_text: str, score: int,
                 elapsed_s: float, proper_share: float | None, remaining_s: float | None = None) -> None:
    """Title, cycle, share of proper cycles, score, and the clock: the time played, or with a
    set session length (remaining_s, s) the countdown "left m:ss"."""
    pygame.draw.rect(surface, PANEL, rect)
    col = rect.width / 100
    fit_text(surface, title, (20, rect.centery), int(34 * col) - 30, 44, TEXT, "midleft", bold=True)
    fit_text(surface, cycle_text, (int(36 * col), rect.centery), int(14 * col) - 10, 40, TEXT, "midleft")
    share = _("proper --") if proper_share is None else _("{value} % proper").format(
        value=number(100 * proper_share, 0))
    fit_text(surface, share, (int(50 * col), rect.centery), int(20 * col) - 10, 40, TEXT, "midleft")
    fit_text(surface, _("score {score}").format(score=score), (int(70 * col), rect.centery), int(14 * col), 44,
             YELLOW, "midleft", bold=True)
    if remaining_s is None:
        m, s = divmod(int(elapsed_s), 60)
        text(surface, f"{m}:{s:02d}", (rect.right - 16, rect.centery), 40, MUTED, "midright")
    else:
        m, s = divmod(math.ceil(max(0.0, remaining_s)), 60)
        fit_text(surface, _("left {clock}").format(clock=f"{m}:{s:02d}"), (rect.right - 16, rect.centery),
                 int(15 * col), 40, TEXT, "midright", bold=True)


def draw_banner(surface: pygame.Surface, rect: pygame.Rect, headline: str, detail: str, proper: bool) -> None:
    """The per-cycle verdict: green with a tick for proper, orange with a cross and the
    reason for compensatory."""
    colour = GREEN if proper else ORANGE
    pygame.draw.rect(surface, colour, rect, border_radius=14)
    cx, cy = rect.left + 46, rect.centery
    if proper:
        pygame.draw.lines(surface, (0, 0, 0), False, [(cx - 18, cy), (cx - 5, cy + 14), (cx + 20, cy - 16)], 7)
    else:
        pygame.draw.line(surface, (0, 0, 0), (cx - 16, cy - 16), (cx + 16, cy + 16), 7)
        pygame.draw.line(surface, (0, 0, 0), (cx - 16, cy + 16), (cx + 16, cy - 16), 7)
    fit_text(surface, headline, (rect.left + 86, rect.top + 12), rect.right - rect.left - 100, 46, (0, 0, 0),
             bold=True)
    fit_text(surface, detail, (rect.left + 86, rect.top + 56), rect.right - rect.left - 100, 32, (0, 0, 0))


def draw_status(surface: pygame.Surface, rect: pygame.Rect, messages: list[str]) -> None:
    """Tracking problems ("IMU sensor lost", "camera cannot see shoulder marker")."""
    if not messages:
        return
    pygame.draw.rect(surface, RED, rect)
    _warning_sign(surface, (rect.left + 32, rect.centery), 18)
    fit_text(surface, "  |  ".join(messages), (rect.left + 64, rect.centery), rect.width - 76, 36, TEXT, "midleft",
             bold=True)


# -- the path seen from above -------------------------------------------------------------
@dataclass(frozen=True)
class PathProjection:
    """Maps table-plane points (x, y) m to pixels of a rect, fitted around the path."""

    origin: tuple[float, float]
    scale: float
    rect: pygame.Rect

    @classmethod
    def fit(cls, rect: pygame.Rect, points_xy: np.ndarray, margin_px: int = 90) -> "PathProjection":
        lo, hi = points_xy.min(axis=0), points_xy.max(axis=0)
        span = np.maximum(hi - lo, 1e-3)
        scale = float(min((rect.width - 2 * margin_px) / span[0], (rect.height - 2 * margin_px - 90) / span[1]))
        mid = (lo + hi) / 2
        return cls((float(mid[0]), float(mid[1])), scale, rect)

    def inverse(self, px: np.ndarray) -> np.ndarray:
        """Table-plane point (x, y) m of a pixel position."""
        px = np.asarray(px, dtype=float)
        return np.array([self.origin[0] + (px[0] - self.rect.centerx) / self.scale,
                         self.origin[1] - (px[1] - self.rect.centery - 45) / self.scale])

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=float)
        px = np.empty(xy.shape)
        px[..., 0] = self.rect.centerx + (xy[..., 0] - self.origin[0]) * self.scale
        px[..., 1] = self.rect.centery + 45 - (xy[..., 1] - self.origin[1]) * self.scale
        return px


def start_label_anchor(start_px: np.ndarray, path_px: np.ndarray, outer: int = 1,
                       gap: int = 20, avoid: pygame.Rect | None = None,
                       label_size: tuple[int, int] = (60, 30)) -> tuple[tuple[int, int], str]:
    """Where the "start" label goes (pixel position and the text's anchor): on the outer
    side of the start mark, away from the path's centre (where the hand comes from and
    goes to), so the hand dot at the start never covers it. When the start is the centre
    (reaching), below it on the arm's outer side: outer = +1 right arm, -1 left arm
    (screen x grows to the patient's right)."""
    d = np.asarray(start_px, float) - np.asarray(path_px, float).mean(axis=0)
    if float(np.hypot(*d)) < 20.0:
        d = np.array([float(outer), 1.0])
    # straight above/below the centre (a circle's start): to the arm's outer side
    sx = (1 if outer >= 0 else -1) if abs(d[0]) < 0.25 * float(np.hypot(*d)) else (1 if d[0] > 0 else -1)
    sy = 1 if d[1] >= 0 else -1
    # diagonally away from the path; if that covers the legend (avoid), the other
    # vertical side, still on the outer side horizontally
    for ky in (sy, -sy):
        pos = (int(start_px[0] + sx * gap), int(start_px[1] + ky * gap))
        anchor = ("top" if ky > 0 else "bottom") + ("left" if sx > 0 else "right")
        r = pygame.Rect((0, 0), label_size)
        setattr(r, anchor, pos)
        if avoid is None or not r.colliderect(avoid):
            break
    return pos, anchor


def legend_rect(rect: pygame.Rect) -> pygame.Rect:
    """Where ``draw_legend`` draws in the path view ``rect`` (screen px)."""
    return pygame.Rect(rect.left + 10, rect.bottom - 60, 400, 40)


def path_layer(proj: PathProjection, path_xy: np.ndarray, band_m: float,
               start_xy: np.ndarray | None = None, outer: int = 1) -> pygame.Surface:
    """The static part of the path view (drawn once): the tolerance band as a soft wide
    stroke, the path line and the start mark (label on the outer side, see
    ``start_label_anchor``; outer = +1 right arm, -1 left arm)."""
    rect = proj.rect
    layer = pygame.Surface(rect.size)
    layer.fill(BG)
    off = np.array(rect.topleft)
    dense = np.concatenate([np.linspace(a, b, 12, endpoint=False) for a, b in zip(path_xy[:-1], path_xy[1:])])
    band_px = max(2, int(band_m * proj.scale))
    for p in (proj(dense) - off).astype(int).tolist():
        pygame.draw.circle(layer, BAND, p, band_px)
    pts = (proj(path_xy) - off).astype(int).tolist()
    pygame.draw.lines(layer, PATH, False, pts, 6)
    if start_xy is not None:
        s = (proj(start_xy) - off).astype(int)
        pygame.draw.rect(layer, TEXT, pygame.Rect(s[0] - 10, s[1] - 10, 20, 20), 4)
        label = _("start")
        size = _rendered(label, 30, tuple(TEXT), False).get_size()
        pos, anchor = start_label_anchor(s, np.asarray(pts, float), outer,
                                         avoid=legend_rect(rect).move(-rect.left, -rect.top), label_size=size)
        text(layer, label, pos, 30, TEXT, anchor)
    return layer


def draw_path_view(surface: pygame.Surface, proj: PathProjection, layer: pygame.Surface,
                   hand_xy: np.ndarray | None, target_xy: np.ndarray | None, trail_xy: np.ndarray | None) -> None:
    """Top view of the exercise: the static layer (path, band, start), the target moving at
    the level's pace (yellow ring) and the hand (white dot with its recent trail)."""
    surface.blit(layer, proj.rect.topleft)
    if trail_xy is not None and len(trail_xy) > 1:
        pygame.draw.lines(surface, (200, 200, 255), False, proj(trail_xy).astype(int).tolist(), 2)
    if target_xy is not None:
        t = proj(target_xy).astype(int)
        pygame.draw.circle(surface, YELLOW, t, 22, 5)
    if hand_xy is not None:
        h = proj(hand_xy).astype(int)
        pygame.draw.circle(surface, HAND, h, 13)
        pygame.draw.circle(surface, (0, 0, 0), h, 13, 2)


HAND_DOT_SAMPLES = 2  # the hand dot: mean of the newest estimates (at 25 Hz: 0.02 s behind the newest)


def hand_dot(points: np.ndarray | None) -> np.ndarray | None:
    """Where the hand dot is drawn: the mean of the newest HAND_DOT_SAMPLES hand estimates
    (points (N, 3) m, oldest first; None if none). The trail behind it is smoothed more
    (``smooth_trail``), but the dot must follow the hand without the trail's lag."""
    if points is None or not len(points):
        return None
    return np.mean(points[-HAND_DOT_SAMPLES:], axis=0)


def smooth_trail(points: np.ndarray, n: int = 5) -> np.ndarray:
    """Moving average over n samples (display only: the cuffs' rope jitter is not the hand's)."""
    if points is None or len(points) < n:
        return points
    c = np.cumsum(np.vstack([np.zeros((1, points.shape[1])), points]), axis=0)
    return (c[n:] - c[:-n]) / n


def draw_legend(surface: pygame.Surface, rect: pygame.Rect, hint: str | None = None) -> pygame.Rect:
    """The path panel's legend along its bottom (ring, hand), then ``hint`` (the live
    patient's keys) after it, shrunk to what is left of the panel's width: the words'
    lengths differ by language and text size. Returns the rect of the last text drawn."""
    y = rect.bottom - 40
    pygame.draw.circle(surface, YELLOW, (rect.left + 30, y), 12, 4)
    r = text(surface, _("follow the ring"), (rect.left + 50, y), 30, MUTED, "midleft")
    pygame.draw.circle(surface, HAND, (r.right + 30, y), 10)
    r = text(surface, _("your hand"), (r.right + 48, y), 30, MUTED, "midleft")
    if hint:
        r = fit_text(surface, hint, (r.right + 40, y), rect.right - 24 - (r.right + 40), 30, MUTED, "midleft")
    return r
