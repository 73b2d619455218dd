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
