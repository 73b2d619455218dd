"""Arc kinematics, equations (16)-(29) and MODEL.md §2."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from geckoopt import kinematics as K
from geckoopt.pose import Pose
from geckoopt.robot import FOOT_MARKER, MIRROR_MARKERS, get_robot

L = get_robot("vS11").lengths
rng = np.random.default_rng(0)


def rot(th_deg):
    t = np.radians(th_deg)
    return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])


def random_pose(rng):
    return (rng.uniform(-120, 120, 5), L * rng.uniform(0.9, 1.1, 5), rng.uniform(-180, 180),
            rng.uniform(-20, 20, 2))


def chord_of_limb(P, limb):
    start, end = {0: (1, 0), 1: (1, 2), 2: (1, 4), 3: (4, 3), 4: (4, 5)}[limb]
    return np.linalg.norm(P[end] - P[start])


def test_straight_limbs_at_zero():
    P = K.markers(np.zeros(5), L, 90.0, [1.0, 2.0])
    # heading +y: left is -x, the torso runs straight back
    np.testing.assert_allclose(P[1], [1, 2], atol=1e-14)
    np.testing.assert_allclose(P[0], [1 - L[0], 2], atol=1e-14)
    np.testing.assert_allclose(P[2], [1 + L[1], 2], atol=1e-14)
    np.testing.assert_allclose(P[4], [1, 2 - L[2]], atol=1e-14)
    np.testing.assert_allclose(P[3], [1 - L[3], 2 - L[2]], atol=1e-14)
    np.testing.assert_allclose(P[5], [1 + L[4], 2 - L[2]], atol=1e-14)


def test_quarter_circle_chord():
    P = K.markers(np.full(5, 90.0), L, 0.0)
    for limb in range(5):
        assert chord_of_limb(P, limb) == pytest.approx(L[limb] * 2 * np.sqrt(2) / np.pi, rel=1e-13)


def test_arc_transform_quarter_circle_closed_form():
    T = K.arc_transform(90.0, np.pi / 2)  # unit radius
    np.testing.assert_allclose(T, [[0, -1, 1], [1, 0, 1], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(K.arc_transform(0.0, 3.0), [[1, 0, 3], [0, 1, 0], [0, 0, 1]], atol=0)


def test_arc_transform_composes():
    # two arcs of the same curvature make one arc of the summed angle and length
    T = K.arc_transform(30.0, 2.0) @ K.arc_transform(45.0, 3.0)
    np.testing.assert_allclose(T, K.arc_transform(75.0, 5.0), atol=1e-14)


@pytest.mark.parametrize("seed", range(5))
def test_chord_random_poses(seed):
    a, l, e, p = random_pose(np.random.default_rng(seed))
    P = K.markers(a, l, e, p)
    for limb in range(5):
        expect = 2 * l[limb] * np.sin(np.radians(a[limb]) / 2) / np.radians(a[limb])
        assert chord_of_limb(P, limb) == pytest.approx(abs(expect), rel=1e-12)
        assert K.chord_length(a[limb], l[limb]) == pytest.approx(abs(expect), rel=1e-12)


def fd_jacobian(a, l, e, p, h=1e-5):
    x0 = np.concatenate([a, l, [e], p])
    f = lambda x: K.markers(x[0:5], x[5:10], x[10], x[11:13]).reshape(-1)
    cols = []
    for i in range(13):
        d = np.zeros(13)
        d[i] = h
        cols.append((f(x0 + d) - f(x0 - d)) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("case", ["random0", "random1", "random2", "zero", "mixed_zero"])
def test_jacobian_matches_finite_differences(case):
    r = np.random.default_rng(abs(hash(case)) % 1000)
    a, l, e, p = random_pose(r)
    if case == "zero":
        a = np.zeros(5)
    if case == "mixed_zero":
        a[[0, 2, 4]] = 0.0
    J = K.marker_jacobian(a, l, e, p)
    Jfd = fd_jacobian(a, l, e, p)
    assert np.all(np.isfinite(J))
    err = np.linalg.norm(J - Jfd) / np.linalg.norm(J)
    assert err < 1e-6


def test_jacobian_near_series_threshold_is_continuous():
    # the series/exact switch (|α/2| = 0.1 rad) must not show in value or slope
    a_switch = np.degrees(0.2)
    lo = K.marker_jacobian(np.full(5, a_switch - 1e-9), L, 0.0)
    hi = K.marker_jacobian(np.full(5, a_switch + 1e-9), L, 0.0)
    np.testing.assert_allclose(lo, hi, atol=1e-9)


def test_series_matches_exact_formula():
    for a in [1e-8, 1e-4, 0.05, 0.099, 0.101, 0.3]:
        cx, cy = K.arc_chord_coefficients(a)
        assert cx == pytest.approx(np.sin(a) / a, rel=1e-15, abs=1e-16)
        # reference without cancellation: 2 sin²(a/2)/a
        assert cy == pytest.approx(2 * np.sin(a / 2) ** 2 / a, rel=1e-14)
    import casadi as ca
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [K.sinc(x), ca.jacobian(K.sinc(x), x), ca.hessian(K.sinc(x), x)[0]])
    v, d, h = f(0.0)
    assert (float(v), float(d), float(h)) == (1.0, 0.0, pytest.approx(-1 / 3, rel=1e-15))
    for xv in [0.05, 0.0999999, 0.1000001, 0.5]:
        v, d, _ = f(xv)
        assert float(v) == pytest.approx(np.sin(xv) / xv, rel=1e-15)
        assert float(d) == pytest.approx((xv * np.cos(xv) - np.sin(xv)) / xv**2, rel=1e-10)


@given(theta=st.floats(-360, 360), shift=arrays(float, 2, elements=st.floats(-50, 50)),
       alpha=arrays(float, 5, elements=st.floats(-180, 180)), eps=st.floats(-180, 180))
@settings(max_examples=60, deadline=None)
def test_frame_invariance(theta, shift, alpha, eps):
    p1 = np.array([3.0, -4.0])
    P = K.markers(alpha, L, eps, p1)
    Pr = K.markers(alpha, L, eps + theta, p1)
    np.testing.assert_allclose(Pr - p1, (P - p1) @ rot(theta).T, atol=1e-9)
    Ps = K.markers(alpha, L, eps, p1 + shift)
    np.testing.assert_allclose(Ps, P + shift, atol=1e-9)


def mirror_points(P, eps_deg, p1):
    u = np.array([np.cos(np.radians(eps_deg)), np.sin(np.radians(eps_deg))])
    M = 2 * np.outer(u, u) - np.eye(2)  # reflection in the heading line
    return p1 + (P - p1) @ M.T


@given(alpha=arrays(float, 5, elements=st.one_of(st.just(0.0), st.just(180.0), st.just(-180.0),
                                                   st.floats(-180, 180))),
       eps=st.floats(-180, 180))
@settings(max_examples=80, deadline=None)
def test_mirror_symmetry(alpha, eps):
    p1 = np.array([1.0, 2.0])
    pose = Pose(alpha, L, eps, p1, (0, 1, 1, 0))
    mirrored = pose.mirrored()
    expect = mirror_points(pose.markers, eps, p1)[list(MIRROR_MARKERS)]
    np.testing.assert_allclose(mirrored.markers, expect, atol=1e-9)
    assert list(mirrored.fix) == [1, 0, 0, 1]


def test_named_mirror_pair():
    a = Pose([0, 90, 90, 0, 90], L, 90.0).mirrored()
    np.testing.assert_allclose(a.alpha, [90, 0, -90, 90, 0])


def test_batch_equals_single():
    r = np.random.default_rng(7)
    N = 17
    A = r.uniform(-180, 180, (N, 5))
    A[0] = 0.0
    Ls = L * r.uniform(0.9, 1.1, (N, 5))
    E = r.uniform(-180, 180, N)
    Pp = r.uniform(-10, 10, (N, 2))
    PB = K.markers(A, Ls, E, Pp)
    JB = K.marker_jacobian(A, Ls, E, Pp)
    FB = K.foot_orientations(A, E)
    assert PB.shape == (N, 6, 2) and JB.shape == (N, 12, 13) and FB.shape == (N, 4)
    for i in range(N):
        np.testing.assert_array_equal(PB[i], K.markers(A[i], Ls[i], E[i], Pp[i]))
        np.testing.assert_array_equal(JB[i], K.marker_jacobian(A[i], Ls[i], E[i], Pp[i]))
        np.testing.assert_array_equal(FB[i], K.foot_orientations(A[i], E[i]))


@given(alpha=arrays(float, 5, elements=st.one_of(st.just(0.0), st.just(180.0), st.just(-180.0),
                                                   st.floats(-180, 180))),
       eps=st.floats(-180, 180))
@settings(max_examples=60, deadline=None)
def test_foot_orientation_is_direction_to_arc_centre(alpha, eps):
    """φ of MODEL.md §2 points from the foot to the centre of its leg's arc (for α > 0)."""
    P = K.markers(alpha, L, eps)
    phi = K.foot_orientations(alpha, eps)
    for foot, (leg, start) in enumerate(zip((0, 1, 3, 4), (1, 1, 4, 4))):
        a = np.radians(alpha[leg])
        if abs(a) < 1e-3:
            continue
        radius = L[leg] / abs(a)
        # the centre is at distance r from both ends of the arc, on the side φ points to
        centre = P[FOOT_MARKER[foot]] + radius * np.array([np.cos(np.radians(phi[foot])),
                                                           np.sin(np.radians(phi[foot]))])
        if a < 0:  # bent the other way: the centre lies opposite to φ
            centre = P[FOOT_MARKER[foot]] - (centre - P[FOOT_MARKER[foot]])
        assert np.linalg.norm(centre - P[start]) == pytest.approx(radius, rel=1e-9, abs=1e-9)


@given(alpha=arrays(float, 5, elements=st.floats(-180, 180)), eps=st.floats(-180, 180))
@settings(max_examples=40, deadline=None)
def test_markers_finite_and_limb_chords_hold(alpha, eps):
    P = K.markers(alpha, L, eps)
    assert np.all(np.isfinite(P))
    for limb in range(5):
        assert chord_of_limb(P, limb) == pytest.approx(float(K.chord_length(alpha[limb], L[limb])),
                                                       rel=1e-9, abs=1e-12)


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="5 angles"):
        K.markers([1, 2, 3], L, 0.0)
