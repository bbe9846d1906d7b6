"""The biofeedback indicator (Figure 5) read back from the pixels."""
import numpy as np
import pygame
import pytest

from game import hud


@pytest.fixture(scope="module")
def surface():
    pygame.display.init()
    pygame.font.init()
    return pygame.Surface(hud.SIZE)


def draw(surface, disp, warning, tol=0.10):
    rect = hud.layout().indicator
    surface.fill((0, 0, 0))
    hud.draw_indicator(surface, rect, None if disp is None else np.array(disp, dtype=float), tol, warning)
    return rect


def near(c, ref, tol=40):
    return all(abs(int(a) - int(b)) <= tol for a, b in zip(c[:3], ref))


def test_background_orange_only_with_warning(surface):
    rect = draw(surface, [0.0, 0.15, 0.0], warning=True)
    assert near(surface.get_at((rect.left + 8, rect.centery)), hud.ORANGE, 5)
    rect = draw(surface, [0.0, 0.15, 0.0], warning=False)
    assert near(surface.get_at((rect.left + 8, rect.centery)), hud.PANEL, 5)


def test_grey_tolerance_circle_and_dot_colours(surface):
    rect = draw(surface, [0.05, 0.0, 0.0], warning=False)
    (cx, cy), r, scale = hud.indicator_geometry(rect, 0.10)
    assert near(surface.get_at((cx - r // 2, cy)), hud.GREY_CIRCLE, 5)  # grey circle around the centre
    assert near(surface.get_at((int(cx + 0.05 * scale), cy)), hud.GREEN, 5)  # dot right of centre: x to the right
    rect = draw(surface, [0.0, 0.13, 0.0], warning=False)
    (x, y), clamped = hud.shoulder_to_px(rect, 0.10, np.array([0.0, 0.13, 0.0]))
    assert not clamped and y < cy  # forward = up on screen
    assert near(surface.get_at((int(x), int(y) + 2)), hud.BLUE, 5)


def test_dot_distance_is_the_3d_distance(surface):
    rect = hud.layout().indicator
    (cx, cy), r, scale = hud.indicator_geometry(rect, 0.10)
    (x, y), _ = hud.shoulder_to_px(rect, 0.10, np.array([0.03, 0.0, -0.12]))
    assert np.hypot(x - cx, y - cy) == pytest.approx(np.linalg.norm([0.03, 0, -0.12]) * scale)
    assert x > cx and y == pytest.approx(cy)
    (x, y), clamped = hud.shoulder_to_px(rect, 0.10, np.array([0.0, 0.0, -0.5]))
    assert clamped and x == pytest.approx(cx) and y < cy


def test_outside_is_an_arrow_not_a_disc(surface):
    """Shape as well as colour: the outside marker is a triangle pointing away."""
    disp = np.array([0.0, 0.14, 0.0])
    rect = draw(surface, disp, warning=False)
    (x, y), _ = hud.shoulder_to_px(rect, 0.10, disp)
    r = hud.MARKER_R
    assert near(surface.get_at((int(x), int(y) - r)), hud.BLUE, 5)  # towards the tip (up: forward)
    # a disc would cover a radius to the side of its centre; the arrow head, narrow there, does not
    assert near(surface.get_at((int(x) + r + 2, int(y))), hud.GREY_CIRCLE, 5) or \
        near(surface.get_at((int(x) + r + 2, int(y))), hud.PANEL, 5)
    rect = draw(surface, [0.0, 0.05, 0.0], warning=False)
    (x, y), _ = hud.shoulder_to_px(rect, 0.10, np.array([0.0, 0.05, 0.0]))
    assert near(surface.get_at((int(x) + r - 3, int(y))), hud.GREEN, 5)


@pytest.mark.parametrize("disp, warning", [([0.0, 0.05, 0.0], False), ([0.0, 0.14, 0.0], False),
                                           ([0.0, 0.14, 0.0], True), ([0.08, -0.03, 0.0], True)])
def test_marker_is_large_and_outlined_in_every_state(surface, disp, warning):
    """Inside or outside, on the panel or on the orange warning: the marker covers at least a
    disc of MARKER_R px (~1250 px) in its own colour, inside a white and a black outline."""
    rect = draw(surface, disp, warning=warning)
    (x, y), _ = hud.shoulder_to_px(rect, 0.10, np.array(disp))
    inside = np.linalg.norm(disp) <= 0.10
    colour = hud.GREEN if inside else hud.BLUE
    px = pygame.surfarray.array3d(surface)[int(x) - 60:int(x) + 60, int(y) - 60:int(y) + 60].astype(int)
    own = np.all(np.abs(px - colour) < 10, axis=-1)
    white = np.all(px > 245, axis=-1)
    black = np.all(px < 10, axis=-1)
    assert own.sum() >= (600 if not inside else 3.0 * hud.MARKER_R ** 2)
    assert white.sum() > 150 and black.sum() > 150
    if inside:  # the disc's ring is white, then black: scan leftwards from its centre
        row = px[:61, 60][::-1]
        kinds = ["own" if np.all(np.abs(p - colour) < 10) else "white" if np.all(p > 245) else
                 "black" if np.all(p < 10) else "bg" for p in row]
        first = [k for i, k in enumerate(kinds) if i == 0 or k != kinds[i - 1]]
        assert first[:4] == ["own", "white", "black", "bg"]


def test_indicator_says_which_way_is_forward(surface, monkeypatch):
    shown = []
    real = hud._rendered
    monkeypatch.setattr(hud, "_rendered", lambda s, *a: shown.append(s) or real(s, *a))
    draw(surface, [0.0, 0.05, 0.0], warning=False)
    assert "forward / table" in shown


def test_no_estimate_draws_no_dot(surface):
    rect = draw(surface, None, warning=False)
    (cx, cy), r, _ = hud.indicator_geometry(rect, 0.10)
    px = pygame.surfarray.array3d(surface)[cx - r:cx + r, cy - r:cy + r]
    green = np.all(np.abs(px.astype(int) - hud.GREEN) < 10, axis=-1)
    assert not green.any()


def test_readout_and_banner_render(surface):
    surface.fill((0, 0, 0))
    lay = hud.layout()
    hud.draw_readout(surface, lay.readout, 0.123, 0.10, 1.5, 0.9)
    hud.draw_banner(surface, lay.banner, "Cycle 3: COMPENSATORY", "x" * 400, proper=False)
    assert near(surface.get_at((lay.banner.right - 5, lay.banner.centery)), hud.ORANGE, 5)
    # long detail text is shrunk to the banner, never drawn over the 3-D view
    assert surface.get_at((lay.banner.right + 5, lay.banner.centery))[:3] == (0, 0, 0)


def test_path_projection_keeps_aspect_and_fits():
    rect = hud.layout().path
    pts = np.array([[0.0, 0.0], [0.36, 0.0], [0.36, 0.22], [0.0, 0.22]])
    proj = hud.PathProjection.fit(rect, pts)
    px = proj(pts)
    assert rect.contains(pygame.Rect(px[:, 0].min(), px[:, 1].min(), np.ptp(px[:, 0]), np.ptp(px[:, 1])))
    assert np.ptp(px[:, 0]) / np.ptp(px[:, 1]) == pytest.approx(0.36 / 0.22)
    assert px[2, 1] < px[1, 1]  # forward is up


def test_smooth_trail():
    pts = np.column_stack([np.arange(10.0), np.zeros(10)])
    assert np.allclose(hud.smooth_trail(pts, 5)[:, 0], np.arange(2.0, 8.0))
    assert hud.hand_dot(pts)[0] == pytest.approx(8.5)  # the dot: the newest two, not the trail's lag
    assert hud.hand_dot(None) is None and hud.hand_dot(pts[:0]) is None


def test_status_bar_shows_tracking_problems(surface):
    from tracking.state import DEGRADED, TrackingState

    st = TrackingState(t=1.0, shoulder=None, elbow=None, hand=None, status=DEGRADED,
                       flags=("imu_lost", "marker_m0_unseen"))
    assert st.messages() == ["IMU sensor lost", "camera cannot see shoulder marker"]
    rect = hud.layout().status
    surface.fill((0, 0, 0))
    hud.draw_status(surface, rect, st.messages())
    assert near(surface.get_at((rect.right - 4, rect.centery)), hud.RED, 5)
    px = pygame.surfarray.array3d(surface)[rect.left + 64:rect.right, rect.top:rect.bottom]
    assert (px.min(axis=-1) > 200).sum() > 300  # white text on the red bar
    surface.fill((0, 0, 0))
    hud.draw_status(surface, rect, [])
    assert surface.get_at((rect.right - 4, rect.centery))[:3] == (0, 0, 0)
