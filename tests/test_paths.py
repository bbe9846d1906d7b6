"""Exercise path geometry (tracking.paths) against analytic cases."""
import numpy as np
import pytest

from tracking.paths import (CirclePath, FigureEightPath, ReachingPath, RectanglePath, minimum_jerk,
                            minimum_jerk_inverse)

C = np.array([0.1, 0.3, 0.8])


def shoelace(pts):
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def test_rectangle_corners_in_ccw_order_from_near_right():
    r = RectanglePath(C, 0.4, 0.2)
    expected = C + np.array([[0.2, -0.1, 0], [0.2, 0.1, 0], [-0.2, 0.1, 0], [-0.2, -0.1, 0]])
    np.testing.assert_allclose(r.point_at(r.corner_phases()), expected, atol=1e-12)
    np.testing.assert_allclose(r.corners(), expected, atol=1e-12)
    assert shoelace(r.polyline(400)) == pytest.approx(0.4 * 0.2, rel=1e-6)  # ccw: positive area
    np.testing.assert_allclose(r.corner_phases(), [0, 0.2 / 1.2, 0.6 / 1.2, 0.8 / 1.2])
    assert r.length == pytest.approx(1.2, rel=1e-9)


def test_left_arm_rectangle_is_mirror_image_and_clockwise():
    r, l = RectanglePath(C, 0.4, 0.2), RectanglePath(C * [-1, 1, 1], 0.4, 0.2, side=-1)
    ph = np.linspace(0, 1, 101)
    np.testing.assert_allclose(l.point_at(ph), r.point_at(ph) * [-1, 1, 1], atol=1e-12)
    assert shoelace(l.polyline(400)) < 0


def test_rectangle_hand_stops_at_corners_and_is_c2():
    r = RectanglePath(C, 0.4, 0.2)
    def acc(c, h):
        return np.linalg.norm((r.point_at(c + h) - 2 * r.point_at(c) + r.point_at(c - h)) / h**2)

    h = 1e-5
    for c in r.corner_phases():
        v = (r.point_at(c + h) - r.point_at(c - h)) / (2 * h)
        assert np.linalg.norm(v) < 1e-6
        # acceleration vanishes at the corner (linearly in h: no jump across the corner)
        assert acc(c, 1e-4) < 0.1 and acc(c, 1e-5) < 0.2 * acc(c, 1e-4)
    # the edge midpoint moves at the minimum-jerk peak speed 1.875 x mean speed
    mid = (0.2 / 1.2) * 0.5
    v = (r.point_at(mid + h) - r.point_at(mid - h)) / (2 * h)
    assert np.linalg.norm(v) == pytest.approx(1.875 * 1.2, rel=1e-6)


def test_minimum_jerk_inverse_round_trip():
    tau = np.linspace(0, 1, 1001)
    back = minimum_jerk_inverse(minimum_jerk(tau))
    np.testing.assert_allclose(minimum_jerk(back), minimum_jerk(tau), atol=1e-14)
    # tau itself is ill-conditioned only at the flat ends (s ~ tau^3)
    np.testing.assert_allclose(back, tau, atol=1e-5)
    np.testing.assert_allclose(back[50:-50], tau[50:-50], atol=1e-12)


@pytest.mark.parametrize("path", [RectanglePath(C, 0.36, 0.22), CirclePath(C, 0.12),
                                  FigureEightPath(C, 0.4, 0.16), RectanglePath(C, 0.36, 0.22, side=-1)])
def test_progress_inverts_point_at(path):
    rng = np.random.default_rng(0)
    ph = rng.uniform(0, 1, 500)
    if isinstance(path, RectanglePath):  # corners are dwell points (zero speed): skip their neighbourhood
        d = np.abs(ph[:, None] - np.r_[path.corner_phases(), 1.0][None, :]).min(axis=1)
        ph = ph[d > 0.01]
    if isinstance(path, FigureEightPath):  # the crossing point is ambiguous
        ph = ph[(np.abs(ph - 0.5) > 0.01) & (ph > 0.01) & (ph < 0.99)]
    got = path.progress(path.point_at(ph))
    err = np.abs((got - ph + 0.5) % 1.0 - 0.5)
    assert err.max() < 2e-4
    np.testing.assert_allclose(path.distance(path.point_at(ph)), 0.0, atol=1e-6)


def test_circle_radius_length_and_progress_analytic():
    c = CirclePath(C, 0.12)
    pts = c.point_at(np.linspace(0, 1, 50))
    np.testing.assert_allclose(np.linalg.norm(pts - C, axis=1), 0.12, atol=1e-12)
    assert c.length == pytest.approx(2 * np.pi * 0.12, rel=1e-6)
    np.testing.assert_allclose(c.point_at(0.0), C + [0, -0.12, 0], atol=1e-12)  # nearest point first
    np.testing.assert_allclose(c.point_at(0.25), C + [0.12, 0, 0], atol=1e-12)  # then ccw to the right
    # a point outside the circle, 5 cm beyond the radius at 30 deg
    a = np.deg2rad(30)
    q = C + 0.17 * np.array([np.cos(a), np.sin(a), 0])
    assert c.progress(q)[0] == pytest.approx((a + np.pi / 2) / (2 * np.pi), abs=1e-5)
    assert c.distance(q)[0] == pytest.approx(0.05, abs=1e-6)


def test_distance_to_rectangle_edges():
    r = RectanglePath(C, 0.4, 0.2)
    q = np.array([C + [0.25, 0.0, 0.0], C + [0.0, 0.0, 0.0], C + [0.2, 0.0, 0.03]])
    np.testing.assert_allclose(r.distance(q), [0.05, 0.1, 0.03], atol=1e-9)
    np.testing.assert_allclose(r.distance(q, planar=True), [0.05, 0.1, 0.0], atol=1e-9)


def test_reaching_targets_and_progress():
    rp = ReachingPath(C, 0.13, 8)
    tg = rp.targets()
    np.testing.assert_allclose(np.linalg.norm(tg - C, axis=1), 0.13, atol=1e-12)
    np.testing.assert_allclose(tg[0], C + [0, 0.13, 0], atol=1e-12)  # first straight ahead
    for k in range(8):  # cycle k reaches target k at its half
        np.testing.assert_allclose(rp.point_at(k + 0.5), tg[k], atol=1e-12)
        np.testing.assert_allclose(rp.point_at(float(k)), C, atol=1e-12)
    ph = np.linspace(0.05, 0.45, 9)
    np.testing.assert_allclose(rp.progress(rp.point_at(ph + 3)), ph, atol=1e-6)
    assert np.all(rp.target_index(rp.point_at(ph + 3)) == 3)
    assert rp.length == pytest.approx(0.26)


def test_bad_path_arguments_raise():
    with pytest.raises(ValueError, match="width"):
        RectanglePath(C, -0.1, 0.2)
    with pytest.raises(ValueError, match="side"):
        CirclePath(C, 0.1, side=0)
    with pytest.raises(ValueError, match="shape"):
        CirclePath(C, 0.1).progress(np.zeros((4, 2)))
