"""Equations (1)-(7) and Table 1: closed forms, invariances, NaN propagation, and the
inverse (tag_placement) giving the pose back."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from geckoopt import tags
from geckoopt.pose import Pose
from geckoopt.robot import get_robot

LENGTHS = get_robot("vS11", unit="px").lengths


def square(centre, theta_deg, side=30.0):
    return tags.tag_corners(np.asarray(centre, float), theta_deg, side)


def test_axes_and_centre_of_a_rotated_square():
    th = 37.0
    c = square((100.0, 50.0), th)
    x, y = tags.tag_axes(c)
    t = np.radians(th)
    np.testing.assert_allclose(x, [np.cos(t), np.sin(t)], atol=1e-12)       # (1)
    np.testing.assert_allclose(y, [-np.sin(t), np.cos(t)], atol=1e-12)      # (2)
    np.testing.assert_allclose(tags.tag_centres(c), [100.0, 50.0], atol=1e-12)
    # upright tag: p0 bottom-left (largest y, smallest x) in pixel coordinates
    u = square((0.0, 0.0), 0.0, 2.0)
    np.testing.assert_allclose(u, [[-1, 1], [1, 1], [1, -1], [-1, -1]])


def test_shift_eq3_closed_form():
    c = square(np.zeros((6, 2)) + [10.0, 20.0], np.zeros(6) + 90.0)
    p = tags.shifted_positions(np.tile([10.0, 20.0], (6, 1)), c)
    # x axis = +y, y axis = -x for θ = 90°: p = c + s_x e_y - s_y e_x
    np.testing.assert_allclose(p, np.stack([10.0 - tags.SHIFT_Y_PX, 20.0 + tags.SHIFT_X_PX], 1), atol=1e-12)


def test_alpha_tilde_is_the_wrapped_difference_and_rotation_invariant():
    rng = np.random.default_rng(0)
    a1, a2, rot = rng.uniform(-720, 720, (3, 200))
    v = lambda a: np.stack([np.cos(np.radians(a)), np.sin(np.radians(a))], -1)
    for phi_b in (0.0, 70.0, 180.0):
        got = tags.alpha_tilde(v(a1), v(a2) * 3.0, phi_b)
        assert np.all(got > phi_b - 180 - 1e-9) and np.all(got <= phi_b + 180 + 1e-9)
        np.testing.assert_allclose(np.cos(np.radians(got - (a2 - a1))), 1.0, atol=1e-12)
        np.testing.assert_allclose(tags.alpha_tilde(v(a1 + rot), v(a2 + rot), phi_b), got, atol=1e-9)


def test_branch_puts_angles_near_180_on_the_positive_side():
    v = lambda a: np.array([np.cos(np.radians(a)), np.sin(np.radians(a))])
    ex = v(0.0)
    # with the default φ_B = 70° a bend of ±185° is 185° / -175° resp.; φ_B = 0 would wrap 185 to -175
    assert tags.alpha_tilde(ex, v(185.0)) == pytest.approx(185.0)
    assert tags.alpha_tilde(ex, v(-175.0)) == pytest.approx(185.0)
    assert tags.alpha_tilde(ex, v(179.0)) == pytest.approx(179.0)
    assert tags.alpha_tilde(ex, v(-100.0)) == pytest.approx(-100.0)
    assert tags.alpha_tilde(ex, v(185.0), 0.0) == pytest.approx(-175.0)
    # the cut itself: exactly φ_B + 180 belongs to the range, φ_B - 180 does not
    assert tags.alpha_tilde(ex, v(250.0)) == pytest.approx(250.0)


def test_heading_eq7():
    p = np.zeros((3, 6, 2))
    p[:, 1] = [[1.0, 0.0], [0.0, -1.0], [-1.0, 1e-15]]
    assert tags.heading(p) == pytest.approx([0.0, 270.0, 180.0])
    rng = np.random.default_rng(1)
    q = rng.normal(size=(50, 6, 2))
    e = tags.heading(q)
    d = q[:, 1] - q[:, 4]
    np.testing.assert_allclose(np.mod(tags.alpha_tilde(np.array([1.0, 0.0]), d, 180.0), 360), e, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-120, 170), min_size=5, max_size=5), st.floats(-150, 150), st.floats(-720, 720),
       st.floats(0, 1600), st.floats(0, 1200))
def test_tag_placement_inverts_eq3_to_eq7(a, a2, eps, x, y):
    a = np.array(a)
    a[2] = a2
    pose = Pose(a, LENGTHS, eps, (x, y))
    c, th = tags.tag_placement(pose)
    corners = tags.tag_corners(c, th, 30.0)
    m = tags.measure(c, corners)
    np.testing.assert_allclose(m["positions"], pose.markers, atol=1e-9)
    want = np.array([a[0], a[1], a[2], -a[2], a[3], a[4]])
    np.testing.assert_allclose(np.cos(np.radians(m["alpha"] - want)), 1.0, atol=1e-12)
    inside = (want > -110 + 1e-6) & (want < 250 - 1e-6)
    np.testing.assert_allclose(m["alpha"][inside], want[inside], atol=1e-8)
    assert np.cos(np.radians(m["eps"] - eps)) == pytest.approx(1.0, abs=1e-12)


def test_straight_robot_has_all_tags_aligned_and_edge_variant_agrees():
    pose = Pose(np.zeros(5), LENGTHS, 33.0, (500.0, 400.0))
    c, th = tags.tag_placement(pose)
    assert np.ptp(th) == 0.0
    pose = Pose([20, 60, -40, 10, 90], LENGTHS, 33.0, (500.0, 400.0))
    c, th = tags.tag_placement(pose)
    corners = tags.tag_corners(c, th, 30.0)
    np.testing.assert_allclose(tags.actuator_angles(corners, which="edge"), tags.actuator_angles(corners), atol=1e-9)


def test_missing_tag_gives_nan_for_exactly_what_needs_it():
    pose = Pose([20, 60, -40, 10, 90], LENGTHS, 33.0, (500.0, 400.0))
    c, th = tags.tag_placement(pose)
    corners = tags.tag_corners(c, th, 30.0)
    for hidden in range(6):
        cc, co = c.copy(), corners.copy()
        cc[hidden] = np.nan
        co[hidden] = np.nan
        m = tags.measure(cc, co)
        pos_nan = np.isnan(m["positions"]).any(1)
        assert pos_nan.tolist() == [i == hidden for i in range(6)]
        uses = [hidden in (l, r) for l, r in zip(tags.LEFT_TAG, tags.RIGHT_TAG)]
        assert np.isnan(m["alpha"]).tolist() == uses
        assert bool(np.isnan(m["eps"])) == (hidden in (1, 4))
        # everything else unchanged
        full = tags.measure(c, corners)
        np.testing.assert_allclose(m["alpha"][~np.array(uses)], full["alpha"][~np.array(uses)])


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="corners"):
        tags.tag_axes(np.zeros((6, 3, 2)))
    with pytest.raises(ValueError, match="tags 0..5"):
        tags.actuator_angles(np.zeros((5, 4, 2)))
