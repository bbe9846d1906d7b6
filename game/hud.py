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

# colours (RGB)
BG = (24, 28, 36)
PANEL = (44, 50, 62)
TEXT = (240, 240, 240)
MUTED = (170, 176, 190)
GREY_CIRCLE = (150, 150, 150)
GREEN = (40, 200, 80)
BLUE = (40, 110, 255)
ORANGE = (255, 140, 0)
RED = (220, 50, 50)
YELLOW = (255, 215, 0)
PATH = (120, 130, 150)
BAND = (60, 68, 84)
HAND = (255, 255, 255)

SIZE = (1280, 720)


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
        view3d=pygame.Rect(w - view_w, top_h, view_w, h - top_h - ind - 20),
        indicator=pygame.Rect(w - ind - 10, h - ind - 10, ind, ind),
        readout=pygame.Rect(path_w, h - ind - 10, readout_w, ind),
        banner=pygame.Rect(16, top_h + 10, w - view_w - 32, 96),
        status=pygame.Rect(0, h - 56, path_w, 56),
    )


_FONTS: dict[tuple[int, bool], pygame.font.Font] = {}


def font(size: int, bold: bool = False) -> pygame.font.Font:
    """The default font at ``size`` px (cached; the cache is dropped when pygame's font
    module was shut down and has to start again)."""
    if not pygame.font.get_init():
        pygame.font.init()
        _FONTS.clear()
        _rendered.cache_clear()
    f = _FONTS.get((size, bold))
    if f is None:
        f = _FONTS[(size, bold)] = pygame.font.Font(None, size)
        f.set_bold(bold)
    return f


@lru_cache(maxsize=1024)
def _rendered(s: str, size: int, color: tuple, bold: bool) -> pygame.Surface:
    return font(size, bold).render(s, True, color)


def text(surface: pygame.Surface, s: str, pos: tuple[int, int], size: int = 36, color=TEXT,
         anchor: str = "topleft", bold: bool = False) -> pygame.Rect:
    img = _rendered(s, size, tuple(color), bold)
    r = img.get_rect(**{anchor: pos})
    surface.blit(img, r)
    return r


def label_plate(surface: pygame.Surface, s: str, pos: tuple[int, int], size: int = 30, color=TEXT,
                plate=(20, 24, 32, 200)) -> pygame.Rect:
    """Text on a dark translucent plate, readable over any picture (the 3-D view)."""
    img = _rendered(s, size, tuple(color), True)
    r = img.get_rect(topleft=pos).inflate(16, 10)
    r.topleft = pos
    bg = pygame.Surface(r.size, pygame.SRCALPHA)
    pygame.draw.rect(bg, plate, bg.get_rect(), border_radius=6)
    surface.blit(bg, r)
    surface.blit(img, img.get_rect(center=r.center))
    return r


def fit_text(surface: pygame.Surface, s: str, pos: tuple[int, int], width: int, size: int = 32, color=TEXT,
             anchor: str = "topleft") -> pygame.Rect:
    """Text shrunk (down to 60 % of size) to fit ``width`` px."""
    while size > 18 and font(size).size(s)[0] > width:
        size -= 2
    return text(surface, s, pos, size, color, anchor)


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
    (cx, cy), _, scale = indicator_geometry(rect, tolerance_m)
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
    (cx, cy), radius, _ = indicator_geometry(rect, tolerance_m)
    pygame.draw.circle(surface, GREY_CIRCLE, (cx, cy), radius)
    pygame.draw.line(surface, PANEL, (cx - 10, cy), (cx + 10, cy), 2)
    pygame.draw.line(surface, PANEL, (cx, cy - 10), (cx, cy + 10), 2)
    if warning:
        _warning_sign(surface, (rect.left + 34, rect.top + 34), 22)
        _warning_sign(surface, (rect.right - 34, rect.top + 34), 22)
        text(surface, "MOVE SHOULDER BACK", (rect.centerx, rect.bottom - 12), 32, (0, 0, 0), "midbottom", bold=True)
    else:
        text(surface, "shoulder (top view)", (rect.centerx, rect.bottom - 12), 26, MUTED, "midbottom")
    if displacement is None:
        text(surface, "no shoulder estimate", (rect.centerx, rect.top + 14), 28, TEXT, "midtop")
        return
    d = float(np.linalg.norm(displacement))
    inside = d <= tolerance_m
    (x, y), clamped = shoulder_to_px(rect, tolerance_m, np.asarray(displacement))
    if inside:
        pygame.draw.circle(surface, GREEN, (int(x), int(y)), 15)
        pygame.draw.circle(surface, (0, 0, 0), (int(x), int(y)), 15, 2)
    else:
        # arrow head pointing away from the centre: shape, not only colour
        ang = math.atan2(y - cy, x - cx)
        tip = (x + 20 * math.cos(ang), y + 20 * math.sin(ang))
        left = (x + 14 * math.cos(ang + 2.4), y + 14 * math.sin(ang + 2.4))
        right = (x + 14 * math.cos(ang - 2.4), y + 14 * math.sin(ang - 2.4))
        pygame.draw.polygon(surface, BLUE, [tip, left, right])
        pygame.draw.polygon(surface, (255, 255, 255), [tip, left, right], 2)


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
    inside = displacement_m is not None and displacement_m <= tolerance_m
    if displacement_m is None:
        text(surface, "shoulder ?", (x, rect.top + 6), 36, MUTED, "topright", bold=True)
    else:
        text(surface, "INSIDE" if inside else "OUTSIDE", (x, rect.top + 6), 40, GREEN if inside else (120, 170, 255),
             "topright", bold=True)
    value = "--" if displacement_m is None else f"{100 * displacement_m:.1f} cm"
    col = TEXT if displacement_m is None or inside else (120, 170, 255)
    text(surface, value, (x, rect.top + 48), 56, col, "topright", bold=True)
    text(surface, f"limit {100 * tolerance_m:.0f} cm", (x, rect.top + 102), 30, MUTED, "topright")
    text(surface, "outside for", (x, rect.top + 160), 30, MUTED, "topright")
    text(surface, f"{outside_s:.1f} s", (x, rect.top + 190), 48, ORANGE if outside_s > allowed_s else TEXT,
         "topright", bold=True)
    text(surface, f"warning after {allowed_s:.1f} s", (x, rect.top + 238), 30, MUTED, "topright")


# -- bars and banners -------------------------------------------------------------------
def draw_top_bar(surface: pygame.Surface, rect: pygame.Rect, title: str, cycle_text: str, score: int,
                 elapsed_s: float, proper_share: float | None, remaining_s: float | None = None) -> None:
    """Title, cycle, share of proper cycles, score, and the clock: the time played, or with a
    set session length (remaining_s, s) the countdown "left m:ss"."""
    pygame.draw.rect(surface, PANEL, rect)
    text(surface, title, (20, rect.centery), 44, TEXT, "midleft", bold=True)
    text(surface, cycle_text, (rect.width * 0.36, rect.centery), 40, TEXT, "midleft")
    share = "proper --" if proper_share is None else f"{100 * proper_share:.0f} % proper"
    text(surface, share, (rect.width * 0.50, rect.centery), 40, TEXT, "midleft")
    text(surface, f"score {score}", (rect.width * 0.70, rect.centery), 44, YELLOW, "midleft", bold=True)
    if remaining_s is None:
        m, s = divmod(int(elapsed_s), 60)
        text(surface, f"{m}:{s:02d}", (rect.right - 16, rect.centery), 40, MUTED, "midright")
    else:
        m, s = divmod(math.ceil(max(0.0, remaining_s)), 60)
        text(surface, f"left {m}:{s:02d}", (rect.right - 16, rect.centery), 40, TEXT, "midright", bold=True)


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
    text(surface, headline, (rect.left + 86, rect.top + 12), 46, (0, 0, 0), bold=True)
    fit_text(surface, detail, (rect.left + 86, rect.top + 56), rect.right - rect.left - 100, 32, (0, 0, 0))


def draw_status(surface: pygame.Surface, rect: pygame.Rect, messages: list[str]) -> None:
    """Tracking problems ("IMU sensor lost", "camera cannot see shoulder marker")."""
    if not messages:
        return
    pygame.draw.rect(surface, RED, rect)
    _warning_sign(surface, (rect.left + 32, rect.centery), 18)
    text(surface, "  |  ".join(messages), (rect.left + 64, rect.centery), 36, TEXT, "midleft", bold=True)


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
        size = _rendered("start", 30, tuple(TEXT), False).get_size()
        pos, anchor = start_label_anchor(s, np.asarray(pts, float), outer,
                                         avoid=legend_rect(rect).move(-rect.left, -rect.top), label_size=size)
        text(layer, "start", pos, 30, TEXT, anchor)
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


def smooth_trail(points: np.ndarray, n: int = 5) -> np.ndarray:
    """Moving average over n samples (display only: the cuffs' rope jitter is not the hand's)."""
    if points is None or len(points) < n:
        return points
    c = np.cumsum(np.vstack([np.zeros((1, points.shape[1])), points]), axis=0)
    return (c[n:] - c[:-n]) / n


def draw_legend(surface: pygame.Surface, rect: pygame.Rect) -> None:
    y = rect.bottom - 40
    pygame.draw.circle(surface, YELLOW, (rect.left + 30, y), 12, 4)
    text(surface, "follow the ring", (rect.left + 50, y), 30, MUTED, "midleft")
    pygame.draw.circle(surface, HAND, (rect.left + 270, y), 10)
    text(surface, "your hand", (rect.left + 288, y), 30, MUTED, "midleft")
