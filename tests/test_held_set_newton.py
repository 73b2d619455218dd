"""The KKT Newton fast path (geckoopt.held_set_newton): derivatives and certified points."""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from problems.pose_simulation import random_problems  # noqa: E402

from geckoopt.held_set_newton import NZ, KKTEvaluator, solve_held_set  # noqa: E402
from geckoopt.simulation import PoseSimulator, _objective, _terms  # noqa: E402


@pytest.fixture(scope="module")
def F():
    return KKTEvaluator(jit=False)


def test_kkt_jacobian_matches_finite_differences(F):
    """∂F/∂z of the masked KKT system against central differences, for random masks."""
    rng = np.random.default_rng(4)
    sim = PoseSimulator()
    pr = random_problems(1, seed=5)[0]
    _, _, w, p, xs, lbx, ubx = sim._inputs(pr.prev, pr.alpha_ref_deg, pr.fix, None, None)
    for _ in range(3):
        fix = rng.integers(0, 2, 4).astype(float)
        s, h = rng.integers(0, 2, 3).astype(float), rng.integers(0, 2, 3).astype(float)
        par = np.concatenate([p, fix, s * (1 - h), h, rng.integers(0, 2, 13).astype(float), rng.normal(size=13)])
        z = np.concatenate([xs + 0.05 * rng.normal(size=13), rng.normal(size=NZ - 13)])
        _, Jz = F(z, par)
        E = np.eye(NZ) * 1e-6
        fd = np.stack([(F(z + e, par)[0] - F(z - e, par)[0]) / 2e-6 for e in E], axis=1)
        assert np.allclose(Jz, fd, rtol=1e-5, atol=1e-5 * max(1.0, np.abs(Jz).max()))


def test_certified_points_are_feasible_and_no_worse_than_socp(F):
    """Started at the conic route's answer with its held set, every certified point keeps the
    fixed feet (1e-10), holds the bounds and its held terms at zero, and has J within the
    conic route's tolerance below its J and never above it (1e-9 relative)."""
    n_cert = 0
    for pr in random_problems(20, seed=3):
        sim = PoseSimulator(weights=pr.weights, strict=False)
        pattern, _, w, p, _, lbx, ubx = sim._inputs(pr.prev, pr.alpha_ref_deg, pr.fix, None, None)
        r = sim.step(pr.prev, pr.alpha_ref_deg, pr.fix)
        if not r.ok or r.stress == 0.0:
            continue
        v = r.pose.as_vector()
        x0 = np.r_[np.radians(v[:5]), v[5:10], np.radians(v[10]), v[11:13]]
        terms = _terms(pattern, p, w)
        out = solve_held_set(p, pattern, terms, x0, lbx, ubx, r.zero, F)
        if out is None:
            continue
        n_cert += 1
        x, held, bounds, _ = out
        assert np.all(x >= lbx) and np.all(x <= ubx)
        for i, side in bounds:
            assert x[i] == (lbx[i] if side == "lb" else ubx[i])
        for k in held:
            assert np.linalg.norm(terms[k][1] @ x - terms[k][2]) <= 1e-9
        fixed = np.asarray(pr.fix).astype(bool)
        feet = sim._pose(x, pattern).feet
        assert np.max(np.abs(feet[fixed] - pr.prev.feet[fixed])) <= 1e-10
        J = _objective(x, terms, False)
        assert r.stress * (1 - 1e-6) <= J <= r.stress * (1 + 1e-9) + 1e-12, (pr.name, J, r.stress)
    assert n_cert >= 3


# ---------------------------------------------------------------- the compiled version
native = pytest.mark.skipif(KKTEvaluator().lib is None, reason="no C compiler (or GECKOOPT_JIT=0): numpy only")


def _gait_step_cases(n=40):
    """(p, pattern, terms, x0, lbx, ubx, held, bounds) as the simulator's fast path sees them
    in gaits of the three weight sets, hinted as simulate_gait hints."""
    from geckoopt.gait import reference_sequence
    from geckoopt.robot import WEIGHT_SETS
    cases = []
    rng = np.random.default_rng(11)
    for i in range(n // 4):
        w = list(WEIGHT_SETS.values())[i % 3]
        sim = PoseSimulator(weights=w, strict=False)
        q1, q2 = rng.uniform(50, 90), rng.uniform(-0.5, 0.5)
        refs = reference_sequence(q1, q2, cycles=2)
        prev, hint = sim.initial_pose(refs[0].alpha_deg, refs[0].fix), None
        for ref in refs[1:]:
            pattern, _, ww, p, xs, lbx, ubx = sim._inputs(prev, ref.alpha_deg, ref.fix, None, None)
            terms = _terms(pattern, p, ww)
            g = next(sim._guesses(pattern, p, terms, hint))
            cases.append((p, pattern, terms, sim._placed(pattern, p, g[0], g[1], xs[10]), lbx, ubx, g[2], g[3]))
            r = sim.step(prev, ref.alpha_deg, ref.fix, hint=hint)
            prev, hint = r.pose, r
    return cases


@native
def test_compiled_kkt_equals_the_casadi_function():
    """The C library's KKT evaluation (CasADi's generated code of the same Function) against
    the interpreted Function, at random points and masks."""
    Fc, Fi = KKTEvaluator(native=True), KKTEvaluator(native=False)
    rng = np.random.default_rng(2)
    sim = PoseSimulator()
    pr = random_problems(1, seed=1)[0]
    _, _, _, p, xs, _, _ = sim._inputs(pr.prev, pr.alpha_ref_deg, pr.fix, None, None)
    for _ in range(5):
        par = np.concatenate([p, rng.integers(0, 2, 4), rng.integers(0, 2, 3), rng.integers(0, 2, 3),
                              rng.integers(0, 2, 13), rng.normal(size=13)]).astype(float)
        z = np.concatenate([xs + 0.1 * rng.normal(size=13), rng.normal(size=NZ - 13)])
        (f1, j1), (f2, j2) = Fc(z, par), Fi(z, par)
        assert np.allclose(f1, f2, rtol=1e-12, atol=1e-12) and np.allclose(j1, j2, rtol=1e-12, atol=1e-12)


class _Evaluations:
    """The compiled KKT evaluations without the compiled iteration (numpy _newton on them)."""
    native = False

    def __init__(self, F):
        self.F = F

    @property
    def calls(self):
        return self.F.calls

    def __call__(self, z, par):
        return self.F(z, par)


@native
def test_compiled_newton_follows_the_numpy_iteration():
    """hsn_newton (C) and _newton (numpy) from the same start on the same KKT system: the same
    outcome ('ok' / 'bound' / 'fail', the same blocking bound) and the same point (1e-9)."""
    from geckoopt.held_set_newton import _least_squares_multipliers, _newton, _off_kinks
    Fc = KKTEvaluator(native=True)
    seen = set()
    for p, pattern, terms, x0, lbx, ubx, held, bounds in _gait_step_cases(24):
        s = [float(k in terms and k not in held) for k in ("l", "a", "o")]
        h = [float(k in held) for k in ("l", "a", "o")]
        par = np.concatenate([p, np.asarray(pattern, float), s, h, np.zeros(13), np.zeros(13)])
        z = np.zeros(NZ)
        free_terms = [k for k in terms if k not in held]
        z[:13] = _off_kinks(np.clip(x0, lbx, ubx), terms, free_terms, np.zeros(13, bool))
        z = _least_squares_multipliers(Fc, z, par, terms, free_terms)
        free = np.ones(13, bool)
        c = _newton(Fc, z, par, 1e-8, 30, lbx, ubx, free, None)
        n = _newton(_Evaluations(Fc), z, par, 1e-8, 30, lbx, ubx, free, None)
        assert c[3] == n[3] and c[4] == n[4]
        if c[3] != "fail":
            assert np.allclose(c[0], n[0], rtol=1e-9, atol=1e-9)
        seen.add(c[3])
    assert {"ok", "bound"} <= seen


@native
def test_compiled_solve_held_set_agrees_with_numpy():
    """The whole active-set solve in C (hsn_solve_held_set) against the numpy reference on
    gait steps: the same steps certified, the same held sets and active bounds, the same
    points (1e-9), and certified points that keep the fixed feet (1e-10)."""
    Fc, Fp = KKTEvaluator(native=True), KKTEvaluator(native=False)
    n_cert = 0
    for p, pattern, terms, x0, lbx, ubx, held, bounds in _gait_step_cases(40):
        c = solve_held_set(p, pattern, terms, x0, lbx, ubx, held, Fc, bounds=bounds, max_evals=60)
        n = solve_held_set(p, pattern, terms, x0, lbx, ubx, held, Fp, bounds=bounds, max_evals=60, python=True)
        assert (c is None) == (n is None)
        if c is None:
            continue
        n_cert += 1
        assert c[1] == n[1] and c[2] == n[2]
        assert np.allclose(c[0], n[0], rtol=1e-9, atol=1e-9)
        assert abs(c[3] - n[3]) <= 1e-6 * max(1.0, abs(n[3]))
        from geckoopt import kinematics
        feet = kinematics.markers_state(c[0])[[0, 2, 3, 5]]
        fixed = np.asarray(pattern, bool)
        assert np.max(np.abs(feet[fixed] - p[0:8].reshape(4, 2)[fixed])) <= 1e-10
    assert n_cert >= 20


@native
def test_simulation_gives_the_same_gait_with_and_without_the_compiled_library():
    """A gait simulated with the compiled fast path and with the numpy one: the same routes
    and poses (1e-9)."""
    from geckoopt.simulation import simulate_gait
    a = PoseSimulator(weights=(0.1, 1, 10))
    b = PoseSimulator(weights=(0.1, 1, 10))
    b._kkt = KKTEvaluator(native=False)
    ga = simulate_gait(70, 0.3, cycles=2, simulator=a)
    gb = simulate_gait(70, 0.3, cycles=2, simulator=b)
    for pa, pb in zip(ga.poses, gb.poses):
        assert np.allclose(pa.as_vector(), pb.as_vector(), rtol=1e-9, atol=1e-9)
    assert np.allclose(ga.dx_cm, gb.dx_cm, atol=1e-9) and np.allclose(ga.deps_deg, gb.deps_deg, atol=1e-9)
