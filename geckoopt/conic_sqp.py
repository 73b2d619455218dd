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
        s.presolve_enable = True      # removes the rows of infinite bounds
        s.tol_gap_abs = s.tol_gap_rel = clarabel_tol
        s.tol_feas = clarabel_tol
        s.tol_ktratio = 1e-8
        s.max_iter = 60
        s.input_sparse_dropzeros = True   # the fixed sparsity stores zeros; Clarabel's KKT
        self._settings = s                # factorisation failed on some of them
        self._structures = {}

    # ------------------------------------------------------------ pieces
    @staticmethod
    def objective(x, terms, squared):
        v = [w * (r @ r if squared else np.sqrt(r @ r)) for w, A, b in terms for r in [A @ x - b]]
        return float(sum(v))

    def _project(self, x, lb, ub, y=None, iters=8):
        """Minimum-norm Newton steps onto c = 0 over the variables not at a bound; returns
        (x, ‖c(x)‖∞, constraints(x, y)) so that the caller reuses the last evaluation.
        (Like every step of the iteration a generator: it yields (x, y) and is sent
        constraints(x, y); see ``solve`` and ``solve_batch``.)"""
        for _ in range(iters):
            ev = yield (x, y)
            c, Jc = ev[0], ev[1]
            feas = float(np.max(np.abs(c))) if c.size else 0.0
            if feas <= self.feas_tol * 1e-2:
                return x, feas, ev
            free = (x > lb + 1e-14) & (x < ub - 1e-14)
            Jf = Jc[:, free]
            try:
                dx = Jf.T @ np.linalg.solve(Jf @ Jf.T, c)
            except np.linalg.LinAlgError:
                return x, np.inf, ev
            xn = x.copy()
            xn[free] -= dx
            x = np.clip(xn, lb, ub)
        ev = yield (x, y)
        return x, (float(np.max(np.abs(ev[0]))) if ev[0].size else 0.0), ev

    def _restore(self, x, lb, ub, y=None, iters=100):
        """A feasible point near x (the start may be far off c = 0 after clipping to the
        bounds): Levenberg-Marquardt on ½‖c‖² with the bounds enforced by clipping."""
        c, Jc, _ = yield (x, None)
        f, mu = 0.5 * c @ c, 1e-3
        for _ in range(iters):
            if np.max(np.abs(c)) <= 1e-6:
                break
            g = Jc.T @ c
            while mu < 1e12:
                xt = np.clip(x - np.linalg.solve(Jc.T @ Jc + mu * np.eye(x.size), g), lb, ub)
                ct, Jt, _ = yield (xt, None)
                if 0.5 * ct @ ct < f:
                    x, c, Jc, f, mu = xt, ct, Jt, 0.5 * ct @ ct, max(mu / 10, 1e-12)
                    break
                mu *= 10
            else:
                break
        return (yield from self._project(x, lb, ub, y))

    def _structure(self, n, nc, terms, squared):
        """The subproblem matrices of one solve with their sparsity fixed: the constant
        blocks (bounds, cones, the squared terms' AᵀA) are assembled once, each iteration
        only writes ∇c and H into ``.data`` (scipy's COO → CSC conversion per iteration
        cost more than the conic solve).  Cached per structure (sizes, weights, A_k): the
        arrays are rewritten by every subproblem, which is solved before the next one is
        assembled, so problems of a batch may share them."""
        key = (n, nc, bool(squared), tuple((float(w), A.shape, A.tobytes()) for w, A, _ in terms))
        st = self._structures.get(key)
        if st is None:
            if len(self._structures) >= 256:
                self._structures.clear()
            st = self._structures[key] = _Structure(n, nc, terms, squared)
        return st

    def _subproblem(self, st, x, c, Jc, H, terms, squared, lb, ub, delta):
        n = x.size
        P, q, A = st.P, st.q, st.A
        P.data[:] = st.P_const + H[st.P_i, st.P_j]
        if squared:
            q[:n] = 0.0
            for w, Ak, bk in terms:
                q[:n] += 2 * w * (Ak.T @ (Ak @ x - bk))
        if st.nc:
            A.data[st.A_slots] = Jc.reshape(-1)[st.A_src]
        b = st.b
        b[:st.nc] = -c
        b[st.nc:st.nc + n] = np.minimum(ub - x, delta)
        b[st.nc + n:st.nc + 2 * n] = np.minimum(x - lb, delta)
        for (w, Ak, bk), sl in zip(terms, st.cone_rows):
            b[sl] = Ak @ x - bk
        sol = clarabel.DefaultSolver(P, q, A, b, st.cones, self._settings).solve()
        ok = sol.status in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)
        z = np.asarray(sol.x)
        d = z[:n]
        if squared:
            model = self.objective(x + d, terms, True) + 0.5 * d @ H @ d
        else:
            model = float(q[n:] @ z[n:]) + 0.5 * d @ H @ d
        y = np.asarray(sol.z)[:st.nc]
        return ok, str(sol.status), d, y, model

    # ------------------------------------------------------------ the iteration
    def solve(self, x0, terms, constraints, lb, ub, squared=False, y0=None, starts=()) -> ConicResult:
        """terms: [(w_k, A_k, b_k)]; constraints(x, y) -> (c, ∇c, Σ y_i ∇²c_i or None);
        starts: further start points: each start is projected onto c = 0 and the feasible
        one of least J is the first iterate (a start near the answer saves iterations; if
        the iteration from it fails, the next start is tried)."""
        gen = self._solve(x0, terms, lb, ub, squared, y0, starts)
        try:
            request = next(gen)
            while True:
                request = gen.send(constraints(*request))
        except StopIteration as stop:
            return stop.value

    def solve_batch(self, problems, evaluate) -> list:
        """Independent problems in lock step: ``problems`` are dicts of the keyword
        arguments of ``solve`` (without ``constraints``); ``evaluate(indices, requests)``
        gets the pending (x, y) of several problems at once and returns their
        constraints(x, y) (so that one vectorised call serves them all).  Each problem
        follows exactly the iteration of ``solve``; an exception in one problem becomes its
        FAILED result and does not touch the others."""
        gens, results, pending = {}, [None] * len(problems), {}

        def advance(i, value, first=False):
            try:
                pending[i] = next(gens[i]) if first else gens[i].send(value)
            except StopIteration as stop:
                results[i] = stop.value
                pending.pop(i, None)
            except Exception as err:     # recorded in its status, never silent
                results[i] = ConicResult(np.asarray(problems[i]["x0"], float), np.zeros(0), np.nan,
                                         SolveStatus(FAILED, f"{type(err).__name__}: {err}", 0), np.inf,
                                         np.nan, np.nan)
                pending.pop(i, None)
        for i, pr in enumerate(problems):
            gens[i] = self._solve(pr["x0"], pr["terms"], pr["lb"], pr["ub"], pr.get("squared", False),
                                  pr.get("y0"), pr.get("starts", ()))
            advance(i, None, first=True)
        while pending:
            idx = list(pending)
            for i, ev in zip(idx, evaluate(idx, [pending[i] for i in idx])):
                advance(i, ev)
        return results

    def _solve(self, x0, terms, lb, ub, squared=False, y0=None, starts=()):
        """The iteration of ``solve`` as a generator (yields (x, y), is sent constraints(x, y))."""
        lb, ub = np.asarray(lb, float), np.asarray(ub, float)
        delta = np.full(x0.size, np.inf) if self.delta is None else np.asarray(self.delta, float)
        y = None if y0 is None else np.asarray(y0, float)
        feasible = []
        for cand in (x0, *starts):
            xc, fc, evc = yield from self._project(np.clip(np.asarray(cand, float), lb, ub), lb, ub, y)
            if fc <= self.feas_tol:
                feasible.append((self.objective(xc, terms, squared), len(feasible), xc, fc, evc))
        if not feasible:
            x, feas, ev = yield from self._restore(np.clip(np.asarray(x0, float), lb, ub), lb, ub, y)
            if not feas <= self.feas_tol:
                return ConicResult(x, np.zeros(0), np.nan, SolveStatus(INFEASIBLE, "no feasible start", 0),
                                   feas, np.nan, np.nan)
            feasible.append((self.objective(x, terms, squared), 0, x, feas, ev))
        # least J first; a start whose iteration fails hands over to the next one
        first, its = None, 0
        for J, _, x, feas, ev in sorted(feasible, key=lambda t: t[:2]):
            res = yield from self._iterate(x, J, feas, ev, y, terms, lb, ub, squared, delta)
            its += res.status.iterations
            first = res if first is None else first
            if res.status.ok:
                if its != res.status.iterations:
                    res = ConicResult(res.x, res.y, res.J, SolveStatus(res.status.status, res.status.solver_status,
                                                                      its), res.feas, res.pred, res.step)
                return res
        return first

    def _iterate(self, x, J, feas, ev, y, terms, lb, ub, squared, delta):
        """The SQP iteration from a feasible x with J = J(x) and ev = constraints(x, y)."""
        st = self._structure(x.size, ev[0].size, terms, squared)
        pred = step = np.inf
        for it in range(1, self.max_iter + 1):
            c, Jc, Hy = ev             # evaluated at x with the current multipliers y
            if Hy is None:
                H = np.zeros((x.size, x.size))
            else:
                lam, V = np.linalg.eigh(0.5 * (Hy + Hy.T))
                H = (V * np.maximum(lam, 0.0)) @ V.T      # PSD part: the subproblem stays convex
            ok, raw, d, y_new, model = self._subproblem(st, x, c, Jc, H, terms, squared, lb, ub, delta)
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
                xt, ft, evt = yield from self._project(np.clip(x + s * d, lb, ub), lb, ub, y)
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
            x, J, feas, ev = xt, Jt, ft, evt
            if stalled:     # the interior-point noise floor of the subproblem is reached
                return ConicResult(x, y, J, SolveStatus(CONVERGED, "KKT: decrease below noise level", it),
                                   feas, pred, step)
        return ConicResult(x, y, J, SolveStatus(MAX_ITER, "maximum iterations", self.max_iter), feas, pred, step)


def _tracked_csc(rows, cols, shape):
    """CSC matrix of the given entries and, per stored slot, the index of its entry."""
    ids = np.arange(1, len(rows) + 1, dtype=float)
    M = sp.csc_matrix((ids, (rows, cols)), shape=shape)
    M.sort_indices()
    return M, M.data.astype(np.int64) - 1


class _Structure:
    """Subproblem matrices of fixed sparsity (see ConicSQP._structure).  Variables
    z = [d (n), t (one per cone, paper form)]; rows of A: ∇c·d = −c (zero cone),
    ±d ≤ bounds (nonnegative cone), then per term (t_k, r_k(x + d)) in a second-order cone."""

    def __init__(self, n, nc, terms, squared):
        m = len(terms)
        nt = 0 if squared else m
        nz = n + nt
        self.nc = nc
        # P: the upper triangle of the n×n block (H is dense), plus Σ 2w AᵀA (squared form)
        iu, ju = np.triu_indices(n)
        P, order = _tracked_csc(iu, ju, (nz, nz))
        self.P_i, self.P_j = iu[order], ju[order]
        Q = np.zeros((n, n))
        if squared:
            for w, Ak, _ in terms:
                Q += 2 * w * Ak.T @ Ak
        self.P_const = Q[self.P_i, self.P_j]
        self.P = P
        self.q = np.zeros(nz)
        if not squared:
            self.q[n:] = [w for w, _, _ in terms]
        # A: entries (row, col, value); the ∇c block first (its values change per iteration)
        rows, cols, vals = [], [], []
        r, cc = np.meshgrid(np.arange(nc), np.arange(n), indexing="ij")
        rows.append(r.ravel()); cols.append(cc.ravel()); vals.append(np.zeros(nc * n))
        I = np.arange(n)
        rows += [nc + I, nc + n + I]; cols += [I, I]; vals += [np.ones(n), -np.ones(n)]
        row = nc + 2 * n
        cones = ([clarabel.ZeroConeT(nc)] if nc else []) + [clarabel.NonnegativeConeT(2 * n)]
        self.cone_rows = []
        if not squared:
            for k, (w, Ak, _) in enumerate(terms):
                rows.append(np.array([row])); cols.append(np.array([n + k])); vals.append(np.array([-1.0]))
                ri, ci = np.nonzero(np.ones_like(Ak))
                rows.append(row + 1 + ri); cols.append(ci); vals.append(-Ak[ri, ci])
                self.cone_rows.append(slice(row + 1, row + 1 + Ak.shape[0]))
                cones.append(clarabel.SecondOrderConeT(1 + Ak.shape[0]))
                row += 1 + Ak.shape[0]
        rows, cols, vals = (np.concatenate(v) for v in (rows, cols, vals))
        A, order = _tracked_csc(rows, cols, (row, nz))
        A.data = vals[order]
        self.A = A
        self.A_slots = np.nonzero(order < nc * n)[0]
        self.A_src = order[self.A_slots]
        self.b = np.zeros(row)
        self.cones = cones
