"""Pose simulation: feasibility, J = 0 fixed point, optimality, gait symmetry."""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from problems.pose_simulation import random_problems  # noqa: E402

from geckoopt import kinematics  # noqa: E402
from geckoopt.pose import Pose  # noqa: E402
from geckoopt.robot import FOOT_MARKER  # noqa: E402
from geckoopt.simulation import ALPHA_WINDOW_DEG, PoseSimulator, cycle_motion, simulate_gait, stress  # noqa: E402
from geckoopt.solvers import SolveError  # noqa: E402

PROBLEMS = random_problems(30, seed=3)


@pytest.fixture(scope="module")
def solved():
    sims, out = {}, []
    for pr in PROBLEMS:
        sim = sims.setdefault(pr.weights, PoseSimulator(weights=pr.weights, strict=False))
        out.append((pr, sim, sim.step(pr.prev, pr.alpha_ref_deg, pr.fix)))
    return out


def test_all_random_problems_converge(solved):
    bad = [pr.name for pr, _, r in solved if not r.ok]
    assert not bad, bad


def test_fixed_feet_stay_and_bounds_hold(solved):
    for pr, sim, r in [s for s in solved if s[2].ok]:
        fixed = pr.fix.astype(bool)
        assert np.max(np.linalg.norm(r.pose.feet[fixed] - pr.prev.feet[fixed], axis=1)) <= 1e-8
        assert np.all(r.pose.ell >= 0.9 * sim.ell_nom - 1e-12) and np.all(r.pose.ell <= 1.1 * sim.ell_nom + 1e-12)
        assert np.all(np.abs(r.pose.alpha - pr.alpha_ref_deg) <= ALPHA_WINDOW_DEG + 1e-9)
        assert np.array_equal(r.pose.fix, pr.fix)
        assert r.stress == pytest.approx(stress(r.pose, pr.prev, pr.alpha_ref_deg, pr.fix, pr.weights, sim.ell_nom))


def _project(x, pr, ell_nom, iters=30):
    """Gauss-Newton back onto the fixed-feet constraints (min-norm steps)."""
    fixed = [k for k in range(4) if pr.fix[k]]
    rows = sum(([2 * FOOT_MARKER[k], 2 * FOOT_MARKER[k] + 1] for k in fixed), [])
    target = pr.prev.feet[fixed].ravel()
    for _ in range(iters):
        P = kinematics.markers(x[0:5], x[5:10], x[10], x[11:13]).ravel()
        c = P[rows] - target
        if np.max(np.abs(c)) < 1e-12:
            return x
        Jc = kinematics.marker_jacobian(x[0:5], x[5:10], x[10], x[11:13])[rows]
        x = x - np.linalg.lstsq(Jc, c, rcond=None)[0]
    return None


def test_feasible_perturbations_do_not_lower_stress(solved):
    rng = np.random.default_rng(0)
    for pr, sim, r in [s for s in solved if s[2].ok]:
        x = r.pose.as_vector()
        for scale in (1e-4, 1e-3, 1e-2):
            for _ in range(4):
                y = _project(x + scale * rng.standard_normal(13) * np.r_[np.ones(5), 0.1 * np.ones(5), 1, 0, 0],
                             pr, sim.ell_nom)
                if y is None:
                    continue
                y[5:10] = np.clip(y[5:10], 0.9 * sim.ell_nom, 1.1 * sim.ell_nom)
                y = _project(y, pr, sim.ell_nom)
                if y is None or np.any(y[5:10] < 0.9 * sim.ell_nom - 1e-12) or np.any(y[5:10] > 1.1 * sim.ell_nom + 1e-12):
                    continue
                Jy = stress(Pose.from_vector(y, pr.fix), pr.prev, pr.alpha_ref_deg, pr.fix, pr.weights, sim.ell_nom)
                assert Jy >= r.stress * (1 - 1e-9) - 1e-9, (pr.name, scale, Jy, r.stress)


def test_derivative_free_solve_does_not_beat_geckoopt(solved):
    """COBYQA on the original non-smooth J with the feet equalities (slow: 3 problems)."""
    from scipy.optimize import minimize
    for pr, sim, r in [s for s in solved if s[2].ok][:3]:
        fixed = [k for k in range(4) if pr.fix[k]]
        tf = pr.prev.feet[fixed].ravel()

        def J(x):
            return stress(Pose.from_vector(x, pr.fix), pr.prev, pr.alpha_ref_deg, pr.fix, pr.weights, sim.ell_nom)

        def ceq(x):
            return kinematics.markers(x[0:5], x[5:10], x[10], x[11:13])[list(FOOT_MARKER)][fixed].ravel() - tf
        lo = np.r_[pr.alpha_ref_deg - 100, 0.9 * sim.ell_nom, [-1e4] * 3]
        hi = np.r_[pr.alpha_ref_deg + 100, 1.1 * sim.ell_nom, [1e4] * 3]
        x0 = r.pose.as_vector() + 0.5 * np.r_[np.ones(5), 0.01 * np.ones(5), 1, 0, 0]
        res = minimize(J, np.clip(x0, lo, hi), method="COBYQA", constraints=[{"type": "eq", "fun": ceq}],
                       bounds=list(zip(lo, hi)), options={"maxfev": 600, "feasibility_tol": 1e-10})
        if np.max(np.abs(ceq(res.x))) < 1e-8:
            assert r.stress <= res.fun * (1 + 1e-6), (pr.name, r.stress, res.fun)


def test_reference_equal_to_pose_all_feet_fixed_stays_with_zero_stress():
    sim = PoseSimulator()
    prev = Pose([20, 70, -35, 10, 60], sim.ell_nom, 37.0, (3.0, -2.0), (1, 1, 1, 1))
    r = sim.step(prev, prev.alpha, (1, 1, 1, 1))
    assert r.ok and r.stress == 0.0
    assert np.allclose(r.pose.as_vector(), prev.as_vector(), rtol=0, atol=1e-12)
    assert stress(r.pose, prev, prev.alpha, prev.fix) <= 1e-10


@pytest.mark.parametrize("solver,options", [("socp", {"max_iter": 1}), ("ipopt", {"ipopt": {"max_iter": 1}})])
def test_strict_raises_and_lenient_flags(solver, options):
    # fast_path=False: the certified fast path does not use the conic solver's options
    sim = PoseSimulator(strict=True, solver=solver, solver_options=options, fast_path=False)
    prev = Pose.nominal([60, 20, 80, 60, 20], fix=(0, 1, 1, 0))
    with pytest.raises(SolveError):
        sim.step(prev, [10, 80, -80, 10, 80], (1, 0, 0, 1))
    r = sim.step(prev, [10, 80, -80, 10, 80], (1, 0, 0, 1), strict=False)
    assert not r.ok


def test_conic_and_held_set_routes_agree(solved):
    """Two independent exact methods for the non-smooth J (conic SQP; ipopt on held sets)
    reach the same stress where the older held-set route certifies an optimum."""
    n = 0
    for pr, sim, r in solved[:8]:
        other = PoseSimulator(weights=pr.weights, solver="ipopt", strict=False)
        o = other.step(pr.prev, pr.alpha_ref_deg, pr.fix)
        if o.ok:
            n += 1
            assert r.stress == pytest.approx(o.stress, rel=1e-6, abs=1e-9), pr.name
            # J is flat to second order along some directions: the poses agree less closely
            assert np.allclose(r.pose.as_vector(), o.pose.as_vector(), atol=1e-2), pr.name
    assert n >= 5


def test_feet_constraint_derivatives_match_finite_differences():
    from geckoopt.simulation import _feet_function
    F_cj, F_cjh = _feet_function()
    rng = np.random.default_rng(1)
    x = np.r_[np.radians([30, -20, 75, 5, 60]), 9.1 + rng.uniform(-0.5, 0.5, 5), 0.7, 1.0, -2.0]
    y = rng.standard_normal(8)
    out = F_cjh(x, y).full()
    c, Jc, H = out[:8, 0], out[:8, 1:], out[8:, 1:]
    assert np.allclose(F_cj(x).full(), out[:8])
    feet = kinematics.markers(np.degrees(x[0:5]), x[5:10], np.degrees(x[10]), x[11:13])[list(FOOT_MARKER)]
    assert np.allclose(c, feet.ravel(), atol=1e-12)
    h = 1e-6
    E = np.eye(13)
    Jfd = np.stack([(F_cj(x + h * E[i]).full()[:, 0] - F_cj(x - h * E[i]).full()[:, 0]) / (2 * h)
                    for i in range(13)], axis=1)
    assert np.allclose(Jc, Jfd, atol=1e-7)
    Hfd = np.stack([(y @ F_cj(x + h * E[i]).full()[:, 1:] - y @ F_cj(x - h * E[i]).full()[:, 1:]) / (2 * h)
                    for i in range(13)], axis=1)
    assert np.allclose(H, Hfd, atol=1e-6) and np.allclose(H, H.T, atol=1e-12)


def test_squared_form_matches_ipopt_and_resists_feasible_perturbations():
    """form='squared' (a different, smooth model): the conic route and ipopt reach the same
    J, and feasible perturbations inside the bounds do not lower it."""
    rng = np.random.default_rng(5)
    for pr in PROBLEMS[:4]:
        sim = PoseSimulator(weights=pr.weights, form="squared")
        r = sim.step(pr.prev, pr.alpha_ref_deg, pr.fix)
        o = PoseSimulator(weights=pr.weights, form="squared", solver="ipopt").step(pr.prev, pr.alpha_ref_deg, pr.fix)
        assert r.stress == pytest.approx(o.stress, rel=1e-7), pr.name
        x = r.pose.as_vector()
        lo, hi = 0.9 * sim.ell_nom - 1e-12, 1.1 * sim.ell_nom + 1e-12
        for _ in range(10):
            y = _project(x + 1e-3 * rng.standard_normal(13) * np.r_[np.ones(5), np.zeros(5), 1, 0, 0], pr, sim.ell_nom)
            if y is None or np.any(y[5:10] < lo) or np.any(y[5:10] > hi):
                continue
            Jy = stress(Pose.from_vector(y, pr.fix), pr.prev, pr.alpha_ref_deg, pr.fix, pr.weights, sim.ell_nom,
                        form="squared")
            assert Jy >= r.stress * (1 - 1e-9) - 1e-9, pr.name


@pytest.mark.parametrize("q1,q2", [(60, 0.2), (80, 0.4), (90, 0.1)])
def test_mirror_gait_mirrors_motion(q1, q2):
    a = np.array(cycle_motion(q1, q2))
    b = np.array(cycle_motion(q1, -q2))
    assert np.allclose(b, a * [-1, 1, -1], atol=1e-6)


@pytest.mark.parametrize("q1", [50, 80])
def test_straight_gait_does_not_turn(q1):
    deps, dx, dy = cycle_motion(q1, 0.0)
    assert abs(deps) < 1e-6 and abs(dy) < 1e-6 and dx > 0


def test_gait_result_consistency():
    g = simulate_gait(70, 0.2, cycles=2)
    assert g.ok and len(g.poses) == 5 and g.markers.shape == (5, 6, 2)
    om = g.markers[:, 1]
    assert np.allclose(g.displacement_cm, om[-1] - om[0])
    assert g.deps_total_deg == pytest.approx(g.deps_deg.sum())
    # the motion of cycle k rotated back to the camera frame is OM's displacement over it
    for k in range(2):
        e = np.radians(g.poses[2 * k].eps)
        d = np.array([[np.cos(e), -np.sin(e)], [np.sin(e), np.cos(e)]]) @ [g.dx_cm[k], g.dy_cm[k]]
        assert np.allclose(d, om[2 * k + 2] - om[2 * k])


def test_figure11_grid_converges():
    sim = PoseSimulator(weights=(0.1, 1, 10), strict=False)
    bad = []
    for q1 in range(30, 91, 10):
        for q2 in np.round(np.arange(-0.5, 0.51, 0.1), 1) + 0.0:
            g = simulate_gait(q1, q2, weights=(0.1, 1, 10), simulator=sim)
            if not g.ok:
                bad.append((q1, q2))
    assert not bad, bad


def test_step_batch_gives_the_answers_of_step():
    """The lock-step batch follows each problem's own iteration: same poses, stress and
    statuses as one step at a time (bit for bit), including a closed-form J = 0 step."""
    sim = PoseSimulator(strict=False)
    probs = PROBLEMS[:8]
    prevs = [pr.prev for pr in probs]
    arefs = [pr.alpha_ref_deg for pr in probs]
    fixes = [pr.fix for pr in probs]
    ws = [pr.weights for pr in probs]
    still = Pose([20, 70, -35, 10, 60], sim.ell_nom, 37.0, (3.0, -2.0), (1, 1, 1, 1))
    prevs.append(still), arefs.append(still.alpha), fixes.append(still.fix), ws.append(None)
    batch = sim.step_batch(prevs, arefs, fixes, weights=ws)
    for pr, a, f, w, b in zip(prevs, arefs, fixes, ws, batch):
        s = sim.step(pr, a, f, weights=w)
        assert s.status == b.status and s.ok
        assert np.array_equal(s.pose.as_vector(), b.pose.as_vector()) and s.stress == b.stress
    assert batch[-1].stress == 0.0


def test_step_batch_keeps_failures_to_their_problem():
    """With one SQP iteration allowed, a far step fails while a J = 0 step beside it
    succeeds; strict raises SolveError, lenient flags only the failed problem."""
    sim = PoseSimulator(strict=True, solver_options={"max_iter": 1}, fast_path=False)
    far = Pose.nominal([60, 20, 80, 60, 20], fix=(0, 1, 1, 0))
    still = Pose([20, 70, -35, 10, 60], sim.ell_nom, 37.0, (3.0, -2.0), (1, 1, 1, 1))
    args = ([still, far], [still.alpha, [10, 80, -80, 10, 80]], [(1, 1, 1, 1), (1, 0, 0, 1)])
    with pytest.raises(SolveError):
        sim.step_batch(*args)
    ok, bad = sim.step_batch(*args, strict=False)
    assert ok.ok and ok.stress == 0.0 and not bad.ok


def test_simulate_gaits_matches_simulate_gait():
    from geckoopt.simulation import simulate_gaits
    specs = [dict(q1=70, q2=0.2, cycles=2), dict(q1=50, q2=-0.4, weights=(0.1, 1, 10)),
             dict(q1=90, q2=0.0, c1=1.5, weights="schiller2020")]
    for g, spec in zip(simulate_gaits(specs), specs):
        ref = simulate_gait(**spec)
        assert g.ok and ref.ok and len(g.poses) == len(ref.poses)
        assert np.array_equal(g.markers, ref.markers)
        assert np.allclose(g.stress, ref.stress, rtol=1e-12, atol=1e-12)
        assert np.array_equal(g.deps_deg, ref.deps_deg) and np.array_equal(g.dx_cm, ref.dx_cm)


@pytest.fixture(scope="module")
def fast_gaits():
    """Gaits of the three weight sets (2 cycles) with the fast path (the default)."""
    specs = [dict(q1=80, q2=0.3, weights=(0.1, 1, 10)), dict(q1=60, q2=-0.2, weights=(0.2, 12.1, 6.1)),
             dict(q1=70, q2=0.1, weights="schiller2020"), dict(q1=90, q2=-0.4, weights=(0.1, 1, 10))]
    return [(simulate_gait(cycles=2, **spec), spec) for spec in specs]


def test_fast_path_results_are_feasible_and_no_worse_than_socp(fast_gaits):
    """Every step the certified held-set fast path serves keeps the fixed feet (1e-8),
    holds the bounds, and has J ≤ J of the conic route from the same previous pose
    (relative 1e-9); the gaits use it at all."""
    from geckoopt.gait import reference_sequence
    n_fast = 0
    for g, spec in fast_gaits:
        socp = PoseSimulator(weights=spec["weights"], strict=False, fast_path=False)
        refs = reference_sequence(g.q1, g.q2, cycles=2)
        for k in range(1, len(refs)):
            if not g.statuses[k].solver_status.startswith("held-set"):
                continue
            n_fast += 1
            prev, pose = g.poses[k - 1], g.poses[k]
            fixed = np.asarray(refs[k].fix).astype(bool)
            assert np.max(np.abs(pose.feet[fixed] - prev.feet[fixed])) <= 1e-8
            assert np.all(pose.ell >= 0.9 * socp.ell_nom - 1e-12) and np.all(pose.ell <= 1.1 * socp.ell_nom + 1e-12)
            assert np.all(np.abs(pose.alpha - refs[k].alpha_deg) <= ALPHA_WINDOW_DEG + 1e-9)
            J = stress(pose, prev, refs[k].alpha_deg, refs[k].fix, spec["weights"], socp.ell_nom)
            assert J == pytest.approx(g.stress[k], rel=1e-9, abs=1e-12)
            r = socp.step(prev, refs[k].alpha_deg, refs[k].fix)
            assert r.ok and r.route == "socp"
            assert J <= r.stress * (1 + 1e-9) + 1e-12, (spec, k, J, r.stress)
    assert n_fast >= 4


def test_fast_path_off_uses_the_conic_route_only(fast_gaits):
    """fast_path=False: no step takes the held-set route, and the gait's stresses agree with
    the fast path's to the conic route's tolerance (both certified optima)."""
    g, spec = fast_gaits[0]
    sim = PoseSimulator(weights=spec["weights"], fast_path=False)
    ref = simulate_gait(cycles=2, simulator=sim, **spec)
    assert not any(s.solver_status.startswith("held-set") for s in ref.statuses)
    assert np.allclose(ref.stress, g.stress, rtol=1e-6, atol=1e-9)


def test_hint_for_same_and_mirrored_fixation():
    """A hint of the same fixation gives its shape, held set and bounds; of the mirror-image
    fixation only its held set; of any other fixation nothing."""
    from geckoopt.simulation import _hint_for
    sim = PoseSimulator(weights=(0.1, 1, 10))
    prev = Pose.nominal([80, 10, -30, 80, 10], fix=(1, 0, 0, 1))
    r = sim.step(prev, [10, 80, 30, 10, 80], (0, 1, 1, 0))
    a, ell, held, bounds = _hint_for(r, (0, 1, 1, 0))
    assert np.allclose(np.degrees(a), r.pose.alpha) and np.array_equal(ell, r.pose.ell)
    assert held == r.zero and bounds == r.bounds
    assert _hint_for(r, (1, 0, 0, 1)) == (None, None, r.zero, ())
    assert _hint_for(r, (1, 1, 0, 0)) is None
