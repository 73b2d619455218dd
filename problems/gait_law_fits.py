"""Gait-law fit instances (osqp_benchmarks style): a known polynomial surface sampled on a
grid of gaits, with noise.  Used by the tests and the benchmark of ``geckoopt.gaitlaw``.

``GaitLawFit(order, grid, noise, seed)`` draws, once, a random polynomial of total
degree ``order`` for each output (Δε in deg, Δx and Δy in cm) with the mirror symmetry
of the robot when ``symmetric`` (Δε, Δy odd in q2, Δx even) and magnitudes like the
real robot's, and samples it at the gaits of ``grid`` with Gaussian noise of standard
deviation ``noise`` (in the outputs' units).
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np

from geckoopt.gaitlaw import OUTPUTS, PARITY_IN_Q2, exponents

GRIDS = {
    # the real grid of ../shared/data/2020_01_GaitLawExp/c110_redo
    "real": (np.arange(50.0, 91.0, 10.0), np.array([-0.5, -0.3, -0.1, 0.1, 0.3, 0.5])),
    # the simulation grid of the Figure 11 protocol (MODEL.md §4)
    "sim": (np.arange(30.0, 91.0, 10.0), np.round(np.arange(-0.5, 0.51, 0.1), 10)),
    # a denser grid for timing
    "dense": (np.linspace(30.0, 90.0, 25), np.linspace(-0.5, 0.5, 21)),
}

# typical size of each output over the grid (deg, cm, cm): scales the random truth
_MAGNITUDE = {"deps": 20.0, "dx": 5.0, "dy": 2.0}


class GaitLawFit:
    """One fit instance: data (X, y) on a grid and the exact surface that made them."""

    def __init__(self, order: int = 2, grid: str | tuple = "sim", noise: float = 0.0, seed: int = 0,
                 symmetric: bool = True):
        self.order, self.noise, self.seed, self.symmetric = int(order), float(noise), int(seed), symmetric
        self.grid_name = grid if isinstance(grid, str) else "custom"
        q1, q2 = GRIDS[grid] if isinstance(grid, str) else (np.asarray(grid[0], float), np.asarray(grid[1], float))
        Q1, Q2 = np.meshgrid(q1, q2, indexing="ij")
        self.X = np.column_stack([Q1.ravel(), Q2.ravel()])
        rng = np.random.default_rng(self.seed)
        self.exponents = exponents(self.order)
        # coefficients of the surface in scaled variables, so every term matters
        m1, s1 = (q1.min() + q1.max()) / 2, (q1.max() - q1.min()) / 2 or 1.0
        s2 = np.abs(q2).max() or 1.0
        self._scaling = (m1, s1, s2)
        self.scaled_monomial_coef = np.zeros((3, len(self.exponents)))
        for k, out in enumerate(OUTPUTS):
            c = rng.normal(0.0, _MAGNITUDE[out], len(self.exponents))
            if symmetric:
                c[self.exponents[:, 1] % 2 != PARITY_IN_Q2[out]] = 0.0
            self.scaled_monomial_coef[k] = c
        self.y_true = self.truth(self.X)
        self.y = self.y_true + rng.normal(0.0, self.noise, self.y_true.shape) if self.noise > 0 else self.y_true.copy()

    def name(self) -> str:
        return f"gaitlaw_o{self.order}_{self.grid_name}_n{self.noise:g}_s{self.seed}"

    def truth(self, X) -> np.ndarray:
        """The exact surface at gaits X (n, 2): [Δε, Δx, Δy] (n, 3)."""
        X = np.asarray(X, dtype=float).reshape(-1, 2)
        m1, s1, s2 = self._scaling
        u, v = (X[:, 0] - m1) / s1, X[:, 1] / s2
        M = u[:, None] ** self.exponents[:, 0] * v[:, None] ** self.exponents[:, 1]
        return M @ self.scaled_monomial_coef.T

    def monomial_coef(self) -> np.ndarray:
        """The true a_ij of eq. (45) (3, n_terms), by exact binomial expansion."""
        from math import comb

        m1, s1, s2 = self._scaling
        idx = {tuple(e): t for t, e in enumerate(self.exponents)}
        out = np.zeros_like(self.scaled_monomial_coef)
        for t, (i, j) in enumerate(self.exponents):
            # ((q1 - m1)/s1)^i (q2/s2)^j = sum_a C(i,a) q1^a (-m1)^(i-a) / s1^i * q2^j / s2^j
            for a in range(i + 1):
                f = comb(i, a) * (-m1) ** (i - a) / s1 ** i / s2 ** j
                out[:, idx[(a, j)]] += self.scaled_monomial_coef[:, t] * f
        return out

    def cvxpy_problem(self, output: int = 1):
        """The unconstrained least-squares fit of one output as a cvxpy problem (monomial basis
        in scaled variables), with its variable: (problem, variable)."""
        import cvxpy as cp

        m1, s1, s2 = self._scaling
        u, v = (self.X[:, 0] - m1) / s1, self.X[:, 1] / s2
        A = u[:, None] ** self.exponents[:, 0] * v[:, None] ** self.exponents[:, 1]
        c = cp.Variable(A.shape[1])
        return cp.Problem(cp.Minimize(cp.sum_squares(A @ c - self.y[:, output]))), c


def exact_lstsq(X, y, E) -> list:
    """Least squares in exact rational arithmetic (normal equations, Gauss-Jordan): the
    reference the scaled fits are checked against. E: exponents (i, j); returns the a_ij
    of eq. (45) as Fractions."""
    rows = [[Fraction(q1) ** int(i) * Fraction(q2) ** int(j) for i, j in E] for q1, q2 in X]
    n = len(E)
    N = [[sum(r[a] * r[b] for r in rows) for b in range(n)] for a in range(n)]
    rhs = [sum(r[a] * Fraction(v) for r, v in zip(rows, y)) for a in range(n)]
    for c in range(n):
        p = next(r for r in range(c, n) if N[r][c] != 0)
        N[c], N[p], rhs[c], rhs[p] = N[p], N[c], rhs[p], rhs[c]
        for r in range(n):
            if r != c and N[r][c] != 0:
                f = N[r][c] / N[c][c]
                N[r] = [a - f * b for a, b in zip(N[r], N[c])]
                rhs[r] -= f * rhs[c]
    return [rhs[c] / N[c][c] for c in range(n)]
