"""GaitLawModel: eq. (45) fits by scaled least squares and by cvxpy (OSQP)."""
from fractions import Fraction

import numpy as np
import pytest

from geckoopt.gaitlaw import OUTPUTS, Constraint, GaitLawModel, exponents, weights_from_spread
from problems.gait_law_fits import GaitLawFit, exact_lstsq


def _coef_scale(X, E):
    """Typical size of each monomial q1^i q2^j over the data (to compare coefficients)."""
    return np.abs(X[:, 0]).max() ** E[:, 0] * np.abs(X[:, 1]).max() ** E[:, 1]


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("symmetric", [False, True])
def test_exact_polynomial_surface_is_reproduced(order, symmetric):
    prob = GaitLawFit(order=order, grid="sim", noise=0.0, seed=order, symmetric=symmetric)
    m = GaitLawModel(order=order, symmetric=symmetric).fit(prob.X, prob.y)
    scale = np.abs(prob.y).max()
    # at the data and between the data
    Xt = np.column_stack([np.random.default_rng(1).uniform(30, 90, 50), np.random.default_rng(2).uniform(-.5, .5, 50)])
    assert np.abs(m.predict(prob.X) - prob.y).max() < 1e-9 * scale
    assert np.abs(m.predict(Xt) - prob.truth(Xt)).max() < 1e-9 * scale
    # the a_ij of eq. (45) themselves, and eq. (45) evaluated from them
    s = _coef_scale(prob.X, m.exponents_)
    assert np.abs((m.coef_ - prob.monomial_coef()) * s).max() < 1e-9 * scale
    assert np.abs(m.predict_monomial(Xt) - prob.truth(Xt)).max() < 1e-8 * scale


def test_scaled_order5_fit_matches_exact_rational_solve():
    prob = GaitLawFit(order=3, grid="sim", noise=0.5, seed=7, symmetric=False)  # not an order-5 surface
    m = GaitLawModel(order=5).fit(prob.X, prob.y)
    E = exponents(5)
    k = OUTPUTS.index("dx")
    exact = exact_lstsq(prob.X, prob.y[:, k], E)
    s = _coef_scale(prob.X, E)
    scale = np.abs(prob.y[:, k]).max()
    assert np.abs((m.coef_[k] - np.array([float(a) for a in exact])) * s).max() < 1e-9 * scale
    pred_exact = [float(sum(a * Fraction(q1) ** int(i) * Fraction(q2) ** int(j) for a, (i, j) in zip(exact, E)))
                  for q1, q2 in prob.X]
    assert np.abs(m.predict(prob.X)[:, k] - pred_exact).max() < 1e-10 * scale


def test_symmetric_fit_is_mirror_symmetric_and_cvxpy_agrees():
    prob = GaitLawFit(order=3, grid="sim", noise=1.0, seed=3, symmetric=False)
    m = GaitLawModel(order=3, symmetric=True).fit(prob.X, prob.y)
    X = prob.X
    Xm = X * [1, -1]
    P, Pm = m.predict(X), m.predict(Xm)
    np.testing.assert_allclose(Pm[:, 0], -P[:, 0], atol=1e-12)
    np.testing.assert_allclose(Pm[:, 1], P[:, 1], atol=1e-12)
    np.testing.assert_allclose(Pm[:, 2], -P[:, 2], atol=1e-12)
    # forbidden monomials are exactly zero
    E = m.exponents_
    assert np.all(m.coef_[0, E[:, 1] % 2 == 0] == 0) and np.all(m.coef_[1, E[:, 1] % 2 == 1] == 0)
    # symmetry as equality constraints in cvxpy/OSQP gives the same least-squares solution
    mc = GaitLawModel(order=3, symmetric=True, method="cvxpy").fit(prob.X, prob.y)
    assert all(s.ok for s in mc.status_)
    np.testing.assert_allclose(mc.predict(X), P, atol=1e-5 * np.abs(prob.y).max())
    # the symmetric fit on mirrored-and-averaged data equals the plain fit of that data
    ys = (prob.y + prob.y[_mirror_index(X)] * [-1, 1, -1]) / 2
    mp = GaitLawModel(order=3).fit(X, ys)
    np.testing.assert_allclose(mp.predict(X), P, atol=1e-9 * np.abs(prob.y).max())


def _mirror_index(X):
    idx = {(round(a, 9), round(b, 9)): k for k, (a, b) in enumerate(X)}
    return np.array([idx[(round(a, 9), round(-b, 9))] for a, b in X])


def test_constrained_fit_satisfies_its_constraints():
    prob = GaitLawFit(order=4, grid="real", noise=3.0, seed=11, symmetric=False)
    y = prob.y.copy()
    y[:, 1] = 0.02 * (prob.X[:, 0] - 50) + np.random.default_rng(0).normal(0, 0.6, len(y))  # dx: small, noisy
    cons = ["dx:nonneg", "dx:increasing:q1", Constraint("deps", "opposite_sign", "q2")]
    free = GaitLawModel(order=4).fit(prob.X, y)
    m = GaitLawModel(order=4, constraints=cons).fit(prob.X, y)
    assert all(s.ok for s in m.status_)
    Xg = m._check_grid(prob.X)
    tol = 1e-6 * np.abs(y).max(axis=0)
    for c in m.constraints_:
        k = OUTPUTS.index(c.output)
        G = m.constraint_rows(c, Xg)
        assert (G @ m.scaled_coef_[k]).min() > -tol[k], c
        # the data make the unconstrained fit violate it, so the constraint did something
        assert (G @ free.scaled_coef_[k]).min() < -10 * tol[k], c
    # an interior-point solver (Clarabel) finds the same optimum of the QP as OSQP
    mc = GaitLawModel(order=4, constraints=cons, solver="CLARABEL").fit(prob.X, y)
    np.testing.assert_allclose(mc.predict(prob.X), m.predict(prob.X), atol=1e-5 * np.abs(y).max())
    # the unconstrained output (dy) is the plain least-squares fit
    np.testing.assert_allclose(m.scaled_coef_[2], free.scaled_coef_[2])
    # constraints can only raise the residual
    assert np.all(m.residual_rms_[:2] >= free.residual_rms_[:2] - 1e-12)
    # direct check of the sign meaning: q2 > 0 never turns counter-clockwise
    P = m.predict(Xg)
    assert np.all(P[:, 0] * Xg[:, 1] <= tol[0] * 0.5 + 1e-9) and np.all(P[:, 1] >= -tol[1])


def test_weights_act_like_repeated_gaits():
    prob = GaitLawFit(order=2, grid="real", noise=1.0, seed=5)
    w = np.ones(len(prob.X))
    w[[0, 7, 12]] = 3.0
    rep = np.r_[np.arange(len(prob.X)), [0, 0, 7, 7, 12, 12]]
    a = GaitLawModel(order=2).fit(prob.X, prob.y, sample_weight=w)
    b = GaitLawModel(order=2).fit(prob.X[rep], prob.y[rep])
    np.testing.assert_allclose(a.predict(prob.X), b.predict(prob.X), atol=1e-10)
    ws = weights_from_spread(np.array([[1.0, 2.0, 0.0], [2.0, np.nan, 1.0]]), n=np.array([4, 1]))
    np.testing.assert_allclose(ws[:, 0], [4.0, 0.25])
    assert ws[1, 1] == pytest.approx(1.0)  # NaN spread: the median sigma (1.0) of that output
    assert ws[0, 2] == pytest.approx(1 / 0.1 ** 2)  # zero spread: the floor, 10 % of the median


@pytest.mark.parametrize("suffix", [".h5", ".json"])
def test_save_load_round_trip(tmp_path, suffix):
    prob = GaitLawFit(order=3, grid="sim", noise=0.3, seed=2)
    m = GaitLawModel(order=3, symmetric=True, constraints=["dx:nonneg"]).fit(prob.X, prob.y)
    path = tmp_path / f"law{suffix}"
    m.save(path)
    r = GaitLawModel.load(path)
    np.testing.assert_array_equal(r.coef_, m.coef_)
    np.testing.assert_array_equal(r.predict(prob.X), m.predict(prob.X))
    assert r.get_params() == m.get_params()
    assert [s.status for s in r.status_] == [s.status for s in m.status_]


def test_bad_input_is_refused(tmp_path):
    X = np.array([[50, 0.1], [60, 0.1], [70, 0.3]], float)
    with pytest.raises(ValueError, match="distinct gaits"):
        GaitLawModel(order=2).fit(X, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="lstsq"):
        GaitLawModel(order=1, method="lstsq", constraints=["dx:nonneg"]).fit(X, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="OUTPUT:KIND"):
        Constraint.parse("dx")
    with pytest.raises(ValueError, match="row 1"):
        GaitLawModel(order=1).fit([[50, 0.1], [np.nan, 0.2], [70, 0.3]], np.zeros((3, 3)))
    (tmp_path / "x.json").write_text("{}")
    with pytest.raises(ValueError, match="x.json"):
        GaitLawModel.load(tmp_path / "x.json")
