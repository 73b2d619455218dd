"""The sequential conic solver on problems with closed-form answers."""
import numpy as np
import pytest

from geckoopt.conic_sqp import ConicSQP


def circle(x, y):
    """c(x) = ‖x‖² − 1 (the unit circle), its Jacobian and y·∇²c."""
    return np.array([x @ x - 1.0]), 2.0 * x[None, :], None if y is None else 2.0 * y[0] * np.eye(2)


INF = np.full(2, np.inf)


@pytest.mark.parametrize("b,tol", [((3.0, 4.0), 1e-6), ((-2.0, 0.5), 1e-6), ((0.2, -0.1), 1e-5)])
@pytest.mark.parametrize("squared", [False, True])
def test_nearest_point_on_the_circle(b, tol, squared):
    """min w‖x − b‖ (or squared) on ‖x‖ = 1: x = b/‖b‖, J = w·|‖b‖ − 1| (or its square);
    the multiplier satisfies the KKT condition w·u + 2y·x = 0.  b inside the circle makes the
    constraint curvature negative, which the PSD clipping drops: slower (linear)
    convergence, hence the looser tolerance there."""
    b = np.array(b)
    w = 2.5
    res = ConicSQP().solve(np.array([0.0, 1.0]) if b[0] < 0 else np.array([1.0, 0.0]),
                           [(w, np.eye(2), b)], circle, -INF, INF, squared=squared)
    assert res.status.ok, res.status
    nb = np.linalg.norm(b)
    assert np.allclose(res.x, b / nb, atol=tol)
    assert res.J == pytest.approx(w * abs(nb - 1) ** (2 if squared else 1), rel=1e-9)
    g = 2 * w * (res.x - b) if squared else w * (res.x - b) / np.linalg.norm(res.x - b)
    assert np.allclose(g + 2 * res.y[0] * res.x, 0, atol=10 * tol)


def test_apex_of_the_cone_is_found_with_a_valid_subgradient():
    """b on the circle plus a second term pulling away: min 3‖x − b‖ + ‖x − a‖ on the circle.
    With weight 3 > 1 the optimum is the kink x = b, where no gradient exists; the dual of
    the cone is a subgradient multiplier of norm ≤ 3."""
    b = np.array([np.cos(0.3), np.sin(0.3)])
    a = np.array([0.0, 2.0])
    res = ConicSQP().solve(np.array([1.0, 0.0]), [(3.0, np.eye(2), b), (1.0, np.eye(2), a)], circle, -INF, INF)
    assert res.status.ok, res.status
    assert np.allclose(res.x, b, atol=1e-7)
    assert res.J == pytest.approx(np.linalg.norm(b - a), rel=1e-7)


def test_bounds_are_kept():
    """Nearest point of the circle to (3, 4) with x0 ≤ 0.5: (0.5, √0.75)."""
    res = ConicSQP().solve(np.array([0.0, 1.0]), [(1.0, np.eye(2), np.array([3.0, 4.0]))], circle,
                           np.array([-np.inf, -np.inf]), np.array([0.5, np.inf]))
    assert res.status.ok
    assert np.allclose(res.x, [0.5, np.sqrt(0.75)], atol=1e-7)


def test_infeasible_start_region_is_reported():
    """The circle does not meet the box x ≥ 2: no feasible point, a flagged status."""
    res = ConicSQP().solve(np.array([2.0, 2.0]), [(1.0, np.eye(2), np.zeros(2))], circle,
                           np.array([2.0, 2.0]), INF)
    assert not res.status.ok


def test_batch_follows_the_serial_iteration_and_isolates_failures():
    """solve_batch runs each problem through exactly the iteration of solve (same iterates,
    bit for bit); an infeasible problem and one whose evaluations are broken fail alone."""
    solver = ConicSQP()
    box = (-INF, INF)
    probs = [dict(x0=np.array([1.0, 0.0]), terms=[(2.5, np.eye(2), np.array(b))], lb=box[0], ub=box[1])
             for b in [(3.0, 4.0), (-2.0, 0.5), (0.2, -0.1), (1.0, 1.0)]]
    probs.append(dict(x0=np.array([2.0, 2.0]), terms=[(1.0, np.eye(2), np.zeros(2))], lb=np.array([2.0, 2.0]),
                      ub=INF))
    serial = [solver.solve(constraints=circle, **pr) for pr in probs]

    def evaluate(indices, requests):
        out = [circle(x, y) for x, y in requests]
        return [(c, J[:, :1], H) if i == 3 else (c, J, H) for i, (c, J, H) in zip(indices, out)]
    batch = solver.solve_batch(probs, evaluate)
    for k in range(3):
        assert batch[k].status == serial[k].status and batch[k].status.ok
        assert np.array_equal(batch[k].x, serial[k].x) and batch[k].J == serial[k].J
    assert not batch[3].status.ok and serial[3].status.ok        # broken evaluations: this one only
    assert not batch[4].status.ok and not serial[4].status.ok    # infeasible
