"""The model-order study of Section 8 (Figure 11) on the simulation protocol of MODEL.md §4."""
import numpy as np
import pytest

pytest.importorskip("geckoopt.simulation")
from experiments.model_order_study import SUPPLEMENT_MM, order_errors, simulate_grid  # noqa: E402


@pytest.fixture(scope="module")
def grid():
    return simulate_grid(workers=2)


def test_order2_and_order4_errors_match_the_supplement(grid):
    X, Y, fails = grid
    assert len(X) == 77
    # failed solves are reported by the study and left out; they must stay rare
    assert len(fails) <= 8, fails
    assert np.isfinite(Y).all(axis=1).sum() == len(X) - len(fails)
    errors = order_errors(X, Y, orders=(2, 4))
    for order, ref in SUPPLEMENT_MM.items():
        mean = errors[order][1]
        assert abs(mean - ref) <= 0.15 * ref, f"order {order}: {mean:.2f} mm vs the supplement's {ref} mm"


def test_simulated_grid_has_the_mirror_symmetry(grid):
    X, Y, _ = grid
    ok = np.isfinite(Y).all(axis=1)
    idx = {(round(a, 6), round(b, 6)): k for k, (a, b) in enumerate(X)}
    pairs = [(k, idx[(round(a, 6), round(-b, 6))]) for k, (a, b) in enumerate(X) if b > 0]
    pairs = [(i, j) for i, j in pairs if ok[i] and ok[j]]
    a, b = Y[[i for i, _ in pairs]], Y[[j for _, j in pairs]]
    # the mirrored gait turns and side-steps the other way and walks as far: the basis of --symmetric
    np.testing.assert_allclose(b[:, 0], -a[:, 0], atol=0.5)
    np.testing.assert_allclose(b[:, 1], a[:, 1], atol=0.05)
    np.testing.assert_allclose(b[:, 2], -a[:, 2], atol=0.05)
