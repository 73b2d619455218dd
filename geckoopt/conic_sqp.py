"""Sequential conic programming for sums of norms of affine maps under smooth equalities.

The problem class of the pose simulation (MODEL.md §3):

    minimise   J(x) = Σ_k w_k ‖A_k x − b_k‖          (form 'paper': second-order cones)
          or   J(x) = Σ_k w_k ‖A_k x − b_k‖²         (form 'squared': a smooth QP objective)
    subject to c(x) = 0 (smooth, nonlinear),  lb ≤ x ≤ ub.

The objective is treated exactly (it is convex and piecewise smooth); only the equalities
are linearised.  At a feasible iterate x with multipliers y the step d solves the convex
subproblem

    min_{d,t}  Σ_k w_k t_k + ½ dᵀ H d   s.t.  ‖A_k (x + d) − b_k‖ ≤ t_k,
               ∇c(x) d = −c(x),  lb ≤ x + d ≤ ub,  |d| ≤ Δ,

with H the eigenvalue-clipped (PSD) Hessian Σ_i y_i ∇²c_i(x), solved by Clarabel.  The
iterates are kept feasible: a trial point x + s·d is projected back onto c = 0 by
minimum-norm Newton steps (a second-order correction: no Maratos effect), and accepted on
sufficient decrease of J itself (Armijo on the model decrease ``pred``).

Certificate: the conic duals of the subproblem are the multipliers of the non-smooth KKT
conditions (the dual of cone k is a subgradient multiplier with ‖z_k‖ ≤ w_k).  A
subproblem at x with d ≈ 0 and model decrease ≈ 0 therefore certifies x as a KKT point of
the original problem; that, with ‖c(x)‖ ≤ the feasibility tolerance, is "converged".
"""
from __future__ import annotations

from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from .solvers import CONVERGED, FAILED, INFEASIBLE, MAX_ITER, SolveStatus

__all__ = ["ConicSQP", "ConicResult"]


@dataclass(frozen=True)
class ConicResult:
    """x: solution; y: multipliers of c; J: objective; status: SolveStatus; feas: ‖c(x)‖∞;
    pred: model decrease of the last subproblem (≈ 0 at a KKT point); step: ‖d‖∞ of it."""

    x: np.ndarray
    y: np.ndarray
    J: float
    status: SolveStatus
    feas: float
    pred: float
    step: float


class ConicSQP:
    """Solver for one problem structure (numbers of variables and constraints may vary per
    call).  ``constraints(x, y) -> (c, ∇c, Σ y_i ∇²c_i)`` is the only nonlinear input.

    Tolerances: ``feas_tol`` on ‖c‖∞ (unit of c), ``step_tol`` on ‖d‖∞ (unit of x),
    ``pred_tol`` relative to 1 + J on the model decrease.
    """

    def __init__(self, feas_tol=1e-10, step_tol=1e-8, pred_tol=1e-12, max_iter=60, delta=None,
                 clarabel_tol=1e-10):
        self.feas_tol, self.step_tol, self.pred_tol = feas_tol, step_tol, pred_tol
        self.max_iter = max_iter
        self.delta = delta
        s = clarabel.DefaultSettings()
        s.verbose = False
        s.presolve_enable = True
        s.tol_gap_abs = s.tol_gap_rel = clarabel_tol
        s.tol_feas = clarabel_tol
        s.tol_ktratio = 1e-8
        s.max_iter = 60
        self._settings = s

    # ------------------------------------------------------------ pieces
    @staticmethod
    def objective(x, terms, squared):
        v = [w * (r @ r if squared else np.sqrt(r @ r)) for w, A, b in terms for r in [A @ x - b]]
        return float(sum(v))

    def _project(self, x, constraints, lb, ub, iters=8):
        """Minimum-norm Newton steps onto c = 0 over the variables not at a bound."""
        for _ in range(iters):
            c, Jc, _ = constraints(x, None)
            if c.size == 0 or np.max(np.abs(c)) <= self.feas_tol * 1e-2:
                return x, (np.max(np.abs(c)) if c.size else 0.0)
            free = (x > lb + 1e-14) & (x < ub - 1e-14)
            Jf = Jc[:, free]
            try:
                dx = Jf.T @ np.linalg.solve(Jf @ Jf.T, c)
            except np.linalg.LinAlgError:
                return x, np.inf
            xn = x.copy()
            xn[free] -= dx
            x = np.clip(xn, lb, ub)
        c = constraints(x, None)[0]
        return x, float(np.max(np.abs(c))) if c.size else 0.0

    def _restore(self, x, constraints, lb, ub, iters=100):
        """A feasible point near x (the start may be far off c = 0 after clipping to the
        bounds): Levenberg-Marquardt on ½‖c‖² with the bounds enforced by clipping."""
        c, Jc, _ = constraints(x, None)
        f, mu = 0.5 * c @ c, 1e-3
        for _ in range(iters):
            if np.max(np.abs(c)) <= 1e-6:
                break
            g = Jc.T @ c
            while mu < 1e12:
                xt = np.clip(x - np.linalg.solve(Jc.T @ Jc + mu * np.eye(x.size), g), lb, ub)
                ct, Jt, _ = constraints(xt, None)
                if 0.5 * ct @ ct < f:
                    x, c, Jc, f, mu = xt, ct, Jt, 0.5 * ct @ ct, max(mu / 10, 1e-12)
                    break
                mu *= 10
            else:
                break
        return self._project(x, constraints, lb, ub)

    def _subproblem(self, x, c, Jc, H, terms, squared, lb, ub, delta):
        n, nc, m = x.size, c.size, len(terms)
        nt = 0 if squared else m
        nz = n + nt
        P = np.zeros((nz, nz))
        P[:n, :n] = H
        q = np.zeros(nz)
        if squared:
            for w, A, b in terms:
                r = A @ x - b
                P[:n, :n] += 2 * w * A.T @ A
                q[:n] += 2 * w * A.T @ r
        else:
            q[n:] = [w for w, _, _ in terms]
        rows, rhs, cones = [], [], []
        if nc:
            rows.append(np.hstack([Jc, np.zeros((nc, nt))]))
            rhs.append(-c)
            cones.append(clarabel.ZeroConeT(nc))
        up = np.minimum(ub - x, delta)
        lo = np.minimum(x - lb, delta)
        E = np.hstack([np.eye(n), np.zeros((n, nt))])
        rows += [E, -E]
        rhs += [up, lo]
        cones.append(clarabel.NonnegativeConeT(2 * n))
        if not squared:
            for k, (w, A, b) in enumerate(terms):
                head = np.zeros((1, nz))
                head[0, n + k] = -1.0
                rows += [head, np.hstack([-A, np.zeros((A.shape[0], nt))])]
                rhs += [np.zeros(1), A @ x - b]
                cones.append(clarabel.SecondOrderConeT(1 + A.shape[0]))
        Am = sp.csc_matrix(np.vstack(rows))
        Pm = sp.csc_matrix(np.triu(P))
        sol = clarabel.DefaultSolver(Pm, q, Am, np.concatenate(rhs), cones, self._settings).solve()
        ok = sol.status in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)
        z = np.asarray(sol.x)
        d = z[:n]
        if squared:
            model = self.objective(x + d, terms, True) + 0.5 * d @ H @ d
        else:
            model = float(q[n:] @ z[n:]) + 0.5 * d @ H @ d
        y = np.asarray(sol.z)[:nc]
        return ok, str(sol.status), d, y, model

    # ------------------------------------------------------------ the iteration
    def solve(self, x0, terms, constraints, lb, ub, squared=False, y0=None) -> ConicResult:
        """terms: [(w_k, A_k, b_k)]; constraints(x, y) -> (c, ∇c, Σ y_i ∇²c_i or None)."""
        lb, ub = np.asarray(lb, float), np.asarray(ub, float)
        delta = np.full(x0.size, np.inf) if self.delta is None else np.asarray(self.delta, float)
        x, feas = self._project(np.clip(np.asarray(x0, float), lb, ub), constraints, lb, ub)
        if not feas <= self.feas_tol:
            x, feas = self._restore(np.clip(np.asarray(x0, float), lb, ub), constraints, lb, ub)
        if not feas <= self.feas_tol:
            return ConicResult(x, np.zeros(0), np.nan, SolveStatus(INFEASIBLE, "no feasible start", 0),
                               feas, np.nan, np.nan)
        J = self.objective(x, terms, squared)
        y = None if y0 is None else np.asarray(y0, float)
        pred = step = np.inf
        for it in range(1, self.max_iter + 1):
            c, Jc, Hy = constraints(x, y)
            if Hy is None:
                H = np.zeros((x.size, x.size))
            else:
                lam, V = np.linalg.eigh(0.5 * (Hy + Hy.T))
                H = (V * np.maximum(lam, 0.0)) @ V.T      # PSD part: the subproblem stays convex
            ok, raw, d, y_new, model = self._subproblem(x, c, Jc, H, terms, squared, lb, ub, delta)
            if not ok:
                return ConicResult(x, y if y is not None else np.zeros(c.size), J,
                                   SolveStatus(FAILED, f"conic subproblem: {raw}", it), feas, pred, step)
            y = y_new
            pred = J - model
            step = float(np.max(np.abs(d))) if d.size else 0.0
            if step <= self.step_tol or pred <= self.pred_tol * (1.0 + abs(J)):
                return ConicResult(x, y, J, SolveStatus(CONVERGED, "KKT: conic subproblem step ≈ 0", it),
                                   feas, pred, step)
            s, accepted = 1.0, False
            while s >= 1e-10:
                xt, ft = self._project(np.clip(x + s * d, lb, ub), constraints, lb, ub)
                if ft <= self.feas_tol:
                    Jt = self.objective(xt, terms, squared)
                    if Jt <= J - 1e-4 * s * max(pred, 0.0):
                        accepted = True
                        break
                s *= 0.5
            if not accepted:
                # no decrease found: at the noise level of J the point is stationary
                if pred <= 1e-7 * (1.0 + abs(J)):
                    return ConicResult(x, y, J, SolveStatus(CONVERGED, "KKT: decrease below noise level", it),
                                       feas, pred, step)
                return ConicResult(x, y, J, SolveStatus(FAILED, "line search failed", it), feas, pred, step)
            stalled = J - Jt <= 1e-13 * (1.0 + abs(J)) and pred <= 1e-7 * (1.0 + abs(J))
            x, J, feas = xt, Jt, ft
            if stalled:     # the interior-point noise floor of the subproblem is reached
                return ConicResult(x, y, J, SolveStatus(CONVERGED, "KKT: decrease below noise level", it),
                                   feas, pred, step)
        return ConicResult(x, y, J, SolveStatus(MAX_ITER, "maximum iterations", self.max_iter), feas, pred, step)
