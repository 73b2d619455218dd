"""The operators of Section 4.3-4.8 (geckoopt.processing) on synthetic recordings with known answers."""
import numpy as np
import pytest

from geckoopt import kinematics
from geckoopt.gait import extreme_poses
from geckoopt.processing import (angle_between, displacement_robot_frame, extreme_pose_indices, first_fixation_index,
                                 heading, heading_change_derivative, heading_change_lstsq, motion_per_cycle,
                                 rotate_translate, time_shift, unwrap_deg)
from geckoopt.recording import Recording
from geckoopt.robot import OM, get_robot

ELL_PX = get_robot("vS11", unit="px").lengths


def synthetic_walk(deps=12.0, dx=60.0, dy=-8.0, cycles=6, eps0=170.0, p0=(800.0, 600.0), rest=5, per_pose=6,
                   q=(70.0, 0.2), t0=1.5e9, dt=0.1, ramp=False):
    """A log-like recording (px) of a robot that moves by exactly (Δε, Δx, Δy) per cycle in the
    frame at the cycle start.  Layout per pose: moving samples (feet of the move fixed),
    all feet fixed, release, then the reference changes; a rest phase with zero reference first."""
    (aA, fA), (aB, fB) = extreme_poses(*q)
    prA, prB = np.array([.3, .9, 1.1, 0, .2, 1.0]), np.array([.6, 0, 0, .6, .5, 0])
    P, F, R = [], [], []
    ep_truth = []
    eps, p = eps0, np.array(p0, float)
    n_ep = 2 * cycles + 1
    for n in range(n_ep):
        if n % 2 == 0:
            e_n, p_n, alpha, fix, pr = eps, p.copy(), aA, fA, prA
        else:
            e_n = eps + deps / 2
            p_n = p + displacement_robot_frame([0, 0], [dx / 2, dy / 2], -eps)  # R(eps)·half step
            alpha, fix, pr = aB, fB, prB
        M = kinematics.markers(alpha, ELL_PX, e_n, p_n)
        moving = [fix] * (per_pose - 3) + [np.ones(4)] * 2 + [1 - np.asarray(fB if n % 2 == 0 else fA)]
        other = prB if n % 2 == 0 else prA
        for j, f in enumerate(moving):
            P.append(M if j >= per_pose - 3 else M + np.random.default_rng(n * 10 + j).normal(0, 20, M.shape))
            F.append(f)
            # slow runs ramp the reference while moving and hold it at the pose
            w = (j + 1) / (per_pose - 2)
            R.append(other + (pr - other) * w if ramp and j < per_pose - 3 else pr)
        ep_truth.append(len(P) - 1)
        if n % 2 == 1:
            p = p + displacement_robot_frame([0, 0], [dx, dy], -eps)
            eps = eps + deps
    # rest before the walk, and the stop after it (reference back to zero)
    P = [kinematics.markers(aA, ELL_PX, eps0, p0)] * rest + P + [P[-1]] * 2
    F = [np.zeros(4)] * rest + F + [np.ones(4)] * 2
    R = [np.zeros(6)] * rest + R + [np.zeros(6)] * 2
    n = len(P)
    P = np.array(P)
    rec = Recording(time=t0 + dt * np.arange(n), positions=P, fix=np.array(F, float), pressure_ref=np.array(R),
                    eps=np.mod(heading(P), 360), length_unit="px", q1=q[0], q2=q[1], c1=1.0)
    return rec, np.array(ep_truth) + rest


def test_constant_walk_gives_its_motion_per_cycle():
    rec, ep = synthetic_walk()
    np.testing.assert_array_equal(extreme_pose_indices(rec), ep)  # the zero-reference rest is no extreme pose
    m = motion_per_cycle(rec, cm_per_px=0.112)
    assert m.n_cycles == 5 and m.drops["cycles_first_dropped"] == 1 and not m.used[0]
    np.testing.assert_allclose(m.deps_deg[m.used], 12.0, atol=1e-9)  # across the 180/360 wrap
    np.testing.assert_allclose(m.dx_cm[m.used], 60.0 * 0.112, atol=1e-9)
    np.testing.assert_allclose(m.dy_cm[m.used], -8.0 * 0.112, atol=1e-9)
    s = m.summary()
    assert s["deps_deg"] == pytest.approx(12.0) and s["dx_cm_std"] == pytest.approx(0.0, abs=1e-9)
    # the line fit of eq. (41)-(43) and the derivative of eq. (40) give the same Δε here
    assert m.trend.deps_deg == pytest.approx(12.0, abs=1e-6)
    assert heading_change_derivative(m.eps_ep_deg)[0] == pytest.approx(12.0, abs=1e-9)
    # the recording's own scale is used by default
    assert motion_per_cycle(rec).summary()["dx_cm"] == pytest.approx(60.0 * rec.cm_per_px)


@pytest.mark.parametrize("phi,shift", [(37.0, (-300.0, 95.0)), (-150.0, (1e4, -2e3))])
def test_eq44_invariant_to_rigid_motion_of_the_recording(phi, shift):
    rec, _ = synthetic_walk(deps=-17.0, dx=45.0, dy=11.0, eps0=-60.0)
    R = np.array([[np.cos(np.radians(phi)), -np.sin(np.radians(phi))], [np.sin(np.radians(phi)), np.cos(np.radians(phi))]])
    moved = rec.select(slice(None))
    moved.positions = rec.positions @ R.T + shift
    a, b = motion_per_cycle(rec), motion_per_cycle(moved)
    for name in ("deps_deg", "dx_cm", "dy_cm"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), atol=1e-9, equal_nan=True)
    np.testing.assert_allclose(np.diff(b.eps_ep_deg), np.diff(a.eps_ep_deg), atol=1e-9)


def test_time_shift_finds_first_fixation_of_foot_0():
    rec, ep = synthetic_walk()
    k = first_fixation_index(rec)
    assert rec.fix[k, 0] == 1 and not (rec.fix[:k, 0] == 1).any()
    shifted, t0 = time_shift(rec)
    assert shifted.time[k] == 0.0 and t0 == rec.time[k]
    np.testing.assert_allclose(np.diff(shifted.time), np.diff(rec.time))
    never = rec.select(slice(None))
    never.fix[:, 0] = 0
    never.source = "walk.csv"
    with pytest.raises(ValueError, match="walk.csv: foot 0 is never fixed"):
        time_shift(never)


def test_rotate_translate_puts_om_at_origin_with_given_heading():
    rec, ep = synthetic_walk(eps0=123.0)
    k = int(ep[2])
    out, place = rotate_translate(rec, k, heading_deg=90.0)
    np.testing.assert_allclose(out.positions[k, OM], 0.0, atol=1e-9)
    assert heading(out.positions[k]) == pytest.approx(90.0)
    assert place.eps0_deg == pytest.approx(heading(rec.positions[k]))
    # rigid: all pairwise marker distances are kept
    d0 = np.linalg.norm(rec.positions[:, :, None] - rec.positions[:, None], axis=-1)
    d1 = np.linalg.norm(out.positions[:, :, None] - out.positions[:, None], axis=-1)
    np.testing.assert_allclose(d1, d0, atol=1e-8)
    np.testing.assert_allclose(np.diff(unwrap_deg(out.eps)), np.diff(unwrap_deg(rec.eps)), atol=1e-9)
    # a missing sample is replaced by the next measured one, and it says so
    gap = rec.select(slice(None))
    gap.positions[k] = np.nan
    out2, place2 = rotate_translate(gap, k)
    assert place2.substituted and place2.index == k + 1
    with pytest.raises(ValueError, match="torso tags"):
        rotate_translate(gap, k, search=False)


def test_heading_from_tags_eq39():
    rng = np.random.default_rng(0)
    P = rng.normal(0, 100, (50, 6, 2))
    d = P[:, 1] - P[:, 4]
    np.testing.assert_allclose(heading(P), np.degrees(np.arctan2(d[:, 1], d[:, 0])), atol=1e-12)
    # alpha-hat is the angle from r1 to r2: invariant to rotating both
    r1, r2 = rng.normal(size=(50, 2)), rng.normal(size=(50, 2))
    c, s = np.cos(0.7), np.sin(0.7)
    Rm = np.array([[c, -s], [s, c]])
    np.testing.assert_allclose(np.cos(np.radians(angle_between(r1 @ Rm.T, r2 @ Rm.T) - angle_between(r1, r2))), 1.0)
    P[3, 4] = np.nan
    assert np.isnan(heading(P)[3]) and np.isfinite(heading(P)[[2, 4]]).all()


def test_heading_change_operators_with_gaps():
    t = 10.0 + 1.7 * np.arange(15)
    eps = np.mod(100 + 4.5 * np.arange(15), 360) - 180  # wraps
    eps[[3, 4, 9]] = np.nan
    mean, steps = heading_change_derivative(eps)
    assert mean == pytest.approx(9.0) and np.allclose(steps, 9.0)
    tr = heading_change_lstsq(t, eps)
    assert tr.deps_deg == pytest.approx(9.0) and tr.n_used == 12 and tr.n_poses == 15
    assert tr.rate_deg_per_s == pytest.approx(4.5 / 1.7) and tr.oscillation_deg == pytest.approx(0, abs=1e-9)


def test_gaps_are_bridged_at_rest_or_counted():
    rec, ep = synthetic_walk()
    ref = motion_per_cycle(rec)
    gap = rec.select(slice(None))
    gap.positions[ep[4]] = np.nan  # last sample of a pose lost: an earlier sample at rest stands in
    m = motion_per_cycle(gap)
    assert m.drops["extreme_poses_substituted"] == 1 and m.drops["extreme_poses_missing"] == 0
    np.testing.assert_allclose(m.dx_cm, ref.dx_cm, atol=1e-9, equal_nan=True)
    gap.positions[ep[4] - 2: ep[4]] = np.nan  # the whole rest of that pose lost: its two cycles go
    m = motion_per_cycle(gap)
    assert m.drops["extreme_poses_missing"] == 1 and m.drops["cycles_unmeasured"] == 2
    assert m.n_cycles == ref.n_cycles - 2 and np.isnan(m.dx_cm[[1, 2]]).all()
    np.testing.assert_allclose(m.dx_cm[m.used], ref.dx_cm[m.used], atol=1e-9)
    assert m.drops["samples_unmeasured"] == 3


def test_ramped_references_give_the_same_extreme_poses():
    rec, ep = synthetic_walk()
    slow, ep_slow = synthetic_walk(ramp=True)
    np.testing.assert_array_equal(ep_slow, ep)
    assert len(extreme_pose_indices(slow, mode="change")) > 2 * len(ep)  # eq. (37) literally: every ramp sample
    np.testing.assert_array_equal(extreme_pose_indices(slow), ep)
    np.testing.assert_array_equal(extreme_pose_indices(rec, mode="change"), extreme_pose_indices(rec, mode="held"))
    np.testing.assert_allclose(motion_per_cycle(slow).dx_cm, motion_per_cycle(rec).dx_cm, equal_nan=True)
