"""Fast path of the pose simulation: Newton's method on the KKT equations of a guessed
held set and active bounds, accepted only with a numerical certificate.

At the optimum of J = Σ_k w_k ‖r_k(x)‖ (MODEL.md §3; r_k affine in x) subject to the
fixed-feet equalities c(x) = 0 (equations (18)-(29)) and the bounds, some terms vanish
("held", r_k = 0, where ‖·‖ has its kink) and some bounds are active; every other term is
smooth there.  For a guess of the held set H and the active bounds B the optimum solves the
smooth KKT system of

    min Σ_{k∉H} w_k ‖r_k(x)‖   s.t.  r_k(x) = 0 (k ∈ H),  c(x) = 0,  x_B = bound_B,

    ∇_x L = 0,   L = Σ_{k∉H} w_k ‖r_k‖ + Σ_{k∈H} μ_kᵀ r_k + yᵀ c + νᵀ x_B.

The system is one CasADi Function (residual and its Jacobian, JIT-compiled when a compiler
is present) with H, B and the fixation as 0/1 parameter masks, so one Function serves all
sets; a masked-out equation reads "its multiplier = 0".  Damped Newton runs in numpy on
the 48 unknowns [x (13), y (8), μ_l (5), μ_a (5), μ_o (4), ν (13)].  A primal-dual
active-set loop corrects the guess (a violated bound joins B, a wrong-signed bound
multiplier leaves it, a free term at its kink joins H, a held term with ‖μ_k‖ > w_k
leaves it).

Certificate (``certify``): fixed feet kept to ``feas_tol``, bounds hold, every free term
non-zero, ‖μ_k‖ ≤ w_k for each held term (the subgradient condition of the non-smooth
J), bound multipliers of the right sign, the KKT residual small, and the Hessian of L
positive semidefinite on the null space of the active constraints (second-order
necessary condition).  Anything else is "not certified": the caller falls back to the
sequential conic route and never uses the uncertified point.

Newton: the free norms enter through their own multipliers, ‖r_k‖ μ_k = w_k r_k (the
primal-dual form of ∇‖r‖; Newton on r/‖r‖ itself crawls near the kink), steps stop at
the first ℓ bound they meet, which becomes active (one at a time: all violated bounds
at once over-constrain the fixed feet), a start point near a bound starts it active, and
converged iterates get up to two polishing steps (the feet then hold to rounding).

Use (issue 3, fifth round): PoseSimulator(fast_path=True) (the default) tries it first,
seeded with the previous step of the same fixation in a gait (shape, held set, bounds) or
the held set of the mirror-image step, and falls back to the conic route when it does not
certify.  On the 200 benchmark gait steps it certifies 146 (73 %; at most 60 evaluations
of F per attempt), every certified J ≤ the conic route's J·(1 + 1e-9).  A certified step
costs ~3.5 ms (interpreted F, ~54 µs per evaluation, plus numpy), not the 1 ms target;
see benchmarks/RESULTS.md.
"""
from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from . import kinematics
from .robot import FOOT_MARKER
from .solvers import maybe_jit_function

__all__ = ["NZ", "kkt_function", "KKTEvaluator", "solve_held_set"]

_DEG = 180.0 / np.pi
_NX, NZ = 13, 48
# slices of z
_X, _Y, _ML, _MA, _MO, _NU = (slice(0, 13), slice(13, 21), slice(21, 26), slice(26, 31), slice(31, 35),
                              slice(35, 48))
_MU = {"l": _ML, "a": _MA, "o": _MO}
_LENGTHS = np.arange(13) // 5 == 1      # x[5:10] = ℓ
_NPAR = 25 + 4 + 3 + 3 + 13 + 13   # p, fixation, present-and-free, held, bound mask, bound value


@functools.lru_cache(maxsize=None)
def kkt_function(jit: bool = False) -> ca.Function:
    """(z (48), par (61)) -> [F (48) | ∂F/∂z (48×48)] as one dense 48×49 output.

    par = [p (25, the layout of simulation._inputs), fixation f (4), s (3: term l, a, o
    present and free), h (3: held), bound mask (13), bound value (13)]."""
    z = ca.SX.sym("z", NZ)
    par = ca.SX.sym("par", _NPAR)
    x, y, mu_l, mu_a, mu_o, nu = (z[s] for s in (_X, _Y, _ML, _MA, _MO, _NU))
    p, f, s, h = par[0:25], par[25:29], par[29:32], par[32:35]
    bmask, bval = par[35:48], par[48:61]
    a, ell, eps, p1 = x[0:5], x[5:10], x[10], x[11:13]
    prev_feet, prev_phi, aref, w, lnom = p[0:8], p[8:12], p[12:17], p[17:20], p[20:25]
    P = kinematics.marker_positions_sx(a, ell, eps, p1)
    feet = ca.vertcat(*[P[:, FOOT_MARKER[k]] for k in range(4)])
    f2 = ca.vertcat(*[f[k] for k in range(4) for _ in (0, 1)])
    c = f2 * (feet - prev_feet)
    phi = kinematics.foot_orientations_sx(a, eps)
    r = {"l": ell - lnom, "a": (a - aref) * _DEG, "o": f * (phi - prev_phi) * _DEG}
    wk = {"l": w[0], "o": w[1], "a": w[2]}
    L = ca.dot(y, c) + ca.dot(nu, bmask * x)
    mu = {"l": mu_l, "a": mu_a, "o": mu_o}
    held_eq = []
    for i, k in enumerate(("l", "a", "o")):
        one = f if k == "o" else ca.DM.ones(5)
        mh, ms = h[i] * one, s[i] * one
        # every present term enters ∇L as A_kᵀ μ_k; a held term adds r_k = 0, a free one
        # ‖r_k‖ μ_k = w_k r_k (μ_k = w_k ∇‖r_k‖ as its own unknown: Newton on the norm's
        # gradient r/‖r‖ itself crawls with tiny steps near the kink); the guard keeps the
        # sqrt differentiable where the term is not free (s = 0)
        L += ca.dot((mh + ms) * mu[k], r[k])
        nrm = ca.sqrt(ca.sumsqr(r[k]) + (1 - s[i]))
        held_eq.append(mh * r[k] + ms * (nrm * mu[k] - wk[k] * r[k]) + (1 - mh - ms) * mu[k])
    F = ca.vertcat(ca.gradient(L, x), c + (1 - f2) * y, *held_eq, bmask * (x - bval) + (1 - bmask) * nu)
    out = ca.densify(ca.horzcat(F, ca.jacobian(F, z)))
    return maybe_jit_function("held_set_kkt", [z, par], [out], jit=jit)


class KKTEvaluator:
    """Calls kkt_function through CasADi's buffer interface (numpy memory in and out: a
    few µs per call, against ~0.2 ms for a call with numpy arguments and ``.full()``).
    ``(z, par) -> (F, ∂F/∂z)`` as views of one output array, valid until the next call."""

    def __init__(self, jit: bool = False):
        self.function = kkt_function(jit)
        self._z, self._par = np.zeros(NZ), np.zeros(_NPAR)
        self._out = np.zeros((NZ + 1, NZ))        # column-major 48×49 = row-major 49×48
        self._buf, self._eval = self.function.buffer()
        self._buf.set_arg(0, memoryview(self._z))
        self._buf.set_arg(1, memoryview(self._par))
        self._buf.set_res(0, memoryview(self._out))
        self.calls = 0          # evaluations so far (the work of a solve, reported as iterations)

    def __call__(self, z, par):
        self.calls += 1
        self._z[:] = z
        self._par[:] = par
        self._eval()
        return self._out[0].copy(), self._out[1:].T.copy()


def _newton(F, z, par, tol, max_iter, lbx, ubx, free, limit=None):
    """Damped Newton on F(z) = 0 (backtracking on ‖F‖), bound-aware: a Newton step that
    would take a variable of ``free`` (not at an active bound) out of the box [lbx, ubx]
    stops at the first bound it meets, which the caller then activates (one at a time:
    activating every violated bound at once over-constrains the fixed feet).
    Returns (z, F(z), ∂F/∂z, state, block) with state 'ok', 'bound' or 'fail' and block
    (index, 'lb'/'ub') of the blocking bound, else None; 'fail' too once F.calls passes
    ``limit``."""
    r, Jz = F(z, par)
    nr = float(np.linalg.norm(r))
    for _ in range(max_iter):
        if nr <= tol:
            return (*_polish(F, z, r, Jz, par, nr), None)
        if limit is not None and F.calls > limit:
            return z, r, Jz, "fail", None
        try:
            dz = np.linalg.solve(Jz, -r)
        except np.linalg.LinAlgError:
            return z, r, Jz, "fail", None
        x, dx = z[_X], dz[_X]
        box = free & _LENGTHS      # the α window (±100°) only meets wild early steps: ignored here
        with np.errstate(divide="ignore", invalid="ignore"):
            tl = np.where(box & (dx < 0), (lbx - x) / dx, np.inf)
            tu = np.where(box & (dx > 0), (ubx - x) / dx, np.inf)
        i_l, i_u = int(np.argmin(tl)), int(np.argmin(tu))
        tb = min(tl[i_l], tu[i_u])
        if tb < 1.0:
            i, side = (i_l, "lb") if tl[i_l] <= tu[i_u] else (i_u, "ub")
            zt = z + max(tb, 0.0) * dz
            zt[i] = lbx[i] if side == "lb" else ubx[i]
            rt, Jt = F(zt, par)
            return zt, rt, Jt, "bound", (i, side)
        t = 1.0
        while t >= 1e-3:
            zt = z + t * dz
            rt, Jt = F(zt, par)
            nt = float(np.linalg.norm(rt))
            if np.isfinite(nt) and nt <= (1 - 1e-4 * t) * nr:
                break
            t *= 0.5
        else:
            return z, r, Jz, "fail", None
        z, r, Jz, nr = zt, rt, Jt, nt
    if nr <= tol:
        return (*_polish(F, z, r, Jz, par, nr), None)
    return z, r, Jz, "fail", None


def _polish(F, z, r, Jz, par, nr, steps=2):
    """Full Newton steps past the tolerance while ‖F‖ keeps falling (quadratic
    convergence: the fixed feet then hold to rounding, as the certificate asks)."""
    for _ in range(steps):
        try:
            zt = z - np.linalg.solve(Jz, r)
        except np.linalg.LinAlgError:
            break
        rt, Jt = F(zt, par)
        nt = float(np.linalg.norm(rt))
        if not nt < 0.5 * nr:
            break
        z, r, Jz, nr = zt, rt, Jt, nt
    return z, r, Jz, "ok"


def solve_held_set(p, pattern, terms, x_start, lbx, ubx, held, F, feas_tol=1e-10, kkt_tol=1e-10,
                   max_rounds=12, max_newton=30, bounds=(), bound_tol=1e-9,
                   max_evals=None):
    """Certified optimum from the guess ``held`` (term names), or None.  The bounds that
    x_start sits on start active.

    p: the parameter vector of simulation._inputs; pattern: fixation (4 flags); terms: the
    present terms {name: (w, A, b)} (r = A x − b, as simulation._terms); x_start: start
    point (rad, length unit); F: a KKTEvaluator.  Returns (x, held, bounds, detail) with
    bounds a tuple of (index, 'lb'/'ub') and detail the least reduced Hessian eigenvalue,
    or None when no certified point was found.  max_evals: give up after that many
    evaluations of F (a KKTEvaluator counts them; checked between Newton steps)."""
    fmask = np.asarray(pattern, float)
    calls0 = getattr(F, "calls", 0)
    present = set(terms)
    held = set(held) & present
    z = np.zeros(NZ)
    z[_X] = np.clip(x_start, lbx, ubx)
    # the start's variables at a bound (to bound_tol, relative) begin active, and so do the
    # hinted ones (e.g. the active bounds of the previous step of the same kind)
    tb = bound_tol * np.maximum(1.0, np.abs(np.where(np.isfinite(lbx), lbx, 0.0)))
    lower = set(np.nonzero(z[_X] <= lbx + tb)[0].tolist()) | {i for i, sd in bounds if sd == "lb"}
    upper = set(np.nonzero(z[_X] >= ubx - tb)[0].tolist()) | {i for i, sd in bounds if sd == "ub"}
    upper -= lower
    w = {k: terms[k][0] for k in terms}
    tol = kkt_tol * (1.0 + _DEG * max(w.values()))    # F's stationarity rows scale with w·180/π
    scale = {"l": 1e-9 * float(np.max(p[20:25])), "a": 1e-7, "o": 1e-7}
    for _ in range(max_rounds):
        bmask, bval = np.zeros(13), np.zeros(13)
        for i in lower:
            bmask[i], bval[i] = 1.0, lbx[i]
        for i in upper:
            bmask[i], bval[i] = 1.0, ubx[i]
        s = np.array([float(k in present and k not in held) for k in ("l", "a", "o")])
        hm = np.array([float(k in held) for k in ("l", "a", "o")])
        par = np.concatenate([p, fmask, s, hm, bmask, bval])
        z[_X] = _off_kinks(z[_X], terms, present - held, bmask)
        z = _least_squares_multipliers(F, z, par, terms, present - held)
        z, r, Jz, state, block = _newton(F, z, par, tol, max_newton, lbx, ubx, bmask == 0,
                                         None if max_evals is None else calls0 + max_evals)
        if state == "fail" or (max_evals is not None and F.calls - calls0 > max_evals):
            return None
        x = z[_X]
        changed = False
        if block is not None:
            (lower if block[1] == "lb" else upper).add(block[0])
            changed = True
        # primal: bounds
        for i in range(13):
            if i not in lower and i not in upper:
                if x[i] < lbx[i] - 1e-12:
                    lower.add(i); changed = True
                elif x[i] > ubx[i] + 1e-12:
                    upper.add(i); changed = True
        if not changed:
            # dual: bound multipliers (ν ≤ 0 at a lower bound, ≥ 0 at an upper bound)
            nu = z[_NU]
            for i in list(lower):
                if nu[i] > 1e-9:
                    lower.discard(i); changed = True
            for i in list(upper):
                if nu[i] < -1e-9:
                    upper.discard(i); changed = True
            # terms: a free term at its kink is held; a held term with ‖μ‖ > w is released
            norms = {k: float(np.linalg.norm(terms[k][1] @ x - terms[k][2])) for k in present}
            for k in present - held:
                if norms[k] <= scale[k]:
                    held.add(k); changed = True
            for k in list(held):
                if np.linalg.norm(z[_MU[k]]) > w[k] * (1 + 1e-9) + 1e-12:
                    held.discard(k); changed = True
        if changed:
            z[_X] = np.clip(x, lbx, ubx)
            for i in range(13):      # multipliers of released constraints restart at 0
                if i not in lower and i not in upper:
                    z[35 + i] = 0.0
            continue
        detail = _second_order(_hessian(Jz, x, terms, present - held), Jz, par, fmask, held)
        if detail is None:
            return None
        feet_err = float(np.max(np.abs(r[_Y]))) if fmask.any() else 0.0
        if feet_err > feas_tol or np.any(x < lbx) or np.any(x > ubx):
            return None
        bounds = tuple(sorted([(i, "lb") for i in lower] + [(i, "ub") for i in upper]))
        return x, tuple(k for k in ("l", "a", "o") if k in held), bounds, detail
    return None


def _least_squares_multipliers(F, z, par, terms, free):
    """Multipliers at the current x: μ_k = w_k r_k/‖r_k‖ of the free terms, the others
    those that best satisfy stationarity (∇_x L is affine in them; the masked-out ones
    have zero columns and stay 0): Newton on the KKT system diverges from multipliers far off."""
    z = z.copy()
    fixed = par[25:29] > 0
    cols = np.ones(NZ - 13, bool)
    for k in free:
        w, A, b = terms[k]
        r = A @ z[_X] - b
        sl = _MU[k]
        mu = w * r / max(np.linalg.norm(r), 1e-300)
        if k == "o":
            z[sl] = 0.0
            z[np.arange(sl.start, sl.stop)[fixed]] = mu
        else:
            z[sl] = mu
        cols[sl.start - 13:sl.stop - 13] = False
    r, Jz = F(z, par)
    G = Jz[:13, 13:]
    cols &= np.any(G != 0, axis=0)      # masked-out multipliers: zero columns, stay 0
    g0 = r[:13] - G[:, cols] @ z[13:][cols]
    zm = z[13:]
    zm[cols] = np.linalg.lstsq(G[:, cols], -g0, rcond=None)[0]
    return z


def _off_kinks(x, terms, free, bmask):
    """Move x off the kinks of the free terms (‖r_k‖ has no derivative at r_k = 0): a least-
    squares step giving r_k a size of 1e-2 (deg, or 1e-3 of the length unit) along a fixed
    direction, leaving the variables at active bounds alone."""
    cols = bmask == 0
    for k in free:
        _, A, b = terms[k]
        r = A @ x - b
        size = 1e-3 if k == "l" else 1e-2
        if np.linalg.norm(r) >= 0.1 * size:
            continue
        d = np.linspace(1.0, -0.5, r.size)
        d = size * d / np.linalg.norm(d) - r
        x = x.copy()
        x[cols] += np.linalg.lstsq(A[:, cols], d, rcond=None)[0]
    return x


def _hessian(Jz, x, terms, free):
    """∇²_x L: ∂F_x/∂x (the constraints' curvature yᵀc'') plus the curvature of each free
    norm, w_k A_kᵀ (I − r̂ r̂ᵀ)/‖r_k‖ A_k (F carries it in the μ_k rows, not in ∂F_x/∂x)."""
    H = Jz[:13, :13].copy()
    for k in free:
        w, A, b = terms[k]
        r = A @ x - b
        n = float(np.linalg.norm(r))
        u = r / n
        H += w / n * (A.T @ A - np.outer(A.T @ u, A.T @ u))
    return H


def _second_order(H, Jz, par, fmask, held):
    """The Hessian of L (``H``) on the null space of the active constraints' Jacobian (rows
    of ∂F/∂x) must be PSD (relative tolerance); returns its least eigenvalue or None."""
    active = np.zeros(NZ, bool)
    active[_Y] = np.repeat(fmask > 0, 2)
    for k in held:
        sl = _MU[k]
        active[sl] = fmask > 0 if k == "o" else True
    active[_NU] = par[35:48] > 0
    C = Jz[active][:, :13]
    if C.shape[0]:
        _, sv, Vt = np.linalg.svd(C)
        rank = int(np.sum(sv > 1e-10 * max(sv[0], 1.0)))
        Z = Vt[rank:].T
    else:
        Z = np.eye(13)
    if Z.shape[1] == 0:
        return 0.0
    Hz = Z.T @ (0.5 * (H + H.T)) @ Z
    lam = float(np.min(np.linalg.eigvalsh(Hz)))
    if lam < -1e-8 * max(1.0, float(np.max(np.abs(Hz)))):
        return None
    return lam
