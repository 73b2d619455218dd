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

Compiled: the KKT Function's generated C code together with held_set_newton.c (the
Newton iteration and the whole of solve_held_set, line for line, with small Jacobi SVD and
eigenvalue routines for the least-squares multipliers and the certificate) is compiled once
per machine (geckoopt.compiled, cached by content; ~5 s the first time) and called through
ctypes.  The numpy code here is the reference and the fallback without a C compiler (or
with GECKOOPT_JIT=0); tests/test_held_set_newton.py checks that both give the same steps.
A KKT evaluation costs ~4 µs compiled (~54 µs interpreted), a whole certified solve ~0.2 ms
(~2.5 ms in numpy).

Use: PoseSimulator(fast_path=True) (the default) tries it first, seeded with the previous
step of the same fixation in a gait (shape, held set, bounds) or the held set of the mirror-
image step, and falls back to the conic route when it does not certify.  On the 200
benchmark gait steps it certifies 146 (73 %; at most 60 evaluations of F per attempt),
every certified J ≤ the conic route's J·(1 + 1e-9); see benchmarks/RESULTS.md for times.
"""
from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import casadi as ca
import numpy as np

from . import kinematics
from .robot import FOOT_MARKER
from .solvers import maybe_jit_function

__all__ = ["NZ", "kkt_function", "KKTEvaluator", "solve_held_set", "native_library"]

_DEG = 180.0 / np.pi
_NX, NZ = 13, 48
# slices of z
_X, _Y, _ML, _MA, _MO, _NU = (slice(0, 13), slice(13, 21), slice(21, 26), slice(26, 31), slice(31, 35),
                              slice(35, 48))
_MU = {"l": _ML, "a": _MA, "o": _MO}
_TERMS = ("l", "a", "o")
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


_C_DRIVER = Path(__file__).with_name("held_set_newton.c")
_STATES = ("ok", "bound", "fail")


@functools.lru_cache(maxsize=None)
def native_library():
    """The compiled KKT Function and Newton iteration (held_set_newton.c appended to CasADi's
    generated code of kkt_function, built once per machine by geckoopt.compiled) as a
    ctypes library, or None without a working C compiler (or with GECKOOPT_JIT=0)."""
    from .compiled import casadi_source, shared_library
    path = shared_library("held_set_newton", casadi_source(kkt_function(False)) + "\n" + _C_DRIVER.read_text())
    if path is None:
        return None
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:      # e.g. a cache folder shared with another kind of machine
        import warnings
        warnings.warn(f"geckoopt: cannot load {path} ({exc}); using the numpy fast path", RuntimeWarning,
                      stacklevel=2)
        return None
    p, ll = ctypes.c_void_p, ctypes.c_longlong
    lib.hsn_work_size.argtypes = [p, p]
    lib.hsn_work_size.restype = None
    lib.hsn_kkt.argtypes = [p, p, p, p, p]
    lib.hsn_kkt.restype = ctypes.c_int
    lib.hsn_newton.argtypes = [p, p, ctypes.c_double, ctypes.c_int, p, p, p, ll, p, p, p, p, p]
    lib.hsn_newton.restype = ctypes.c_int
    lib.hsn_solve_held_set.argtypes = [p] * 13 + [ll] + [p] * 5
    lib.hsn_solve_held_set.restype = ctypes.c_int
    return lib


class KKTEvaluator:
    """Evaluates kkt_function: ``(z, par) -> (F, ∂F/∂z)`` (copies).

    native=None (default): the compiled library (native_library) when there is one, else
    the interpreted CasADi Function through its buffer interface (numpy memory in and out: a
    few µs of overhead per call, against ~0.2 ms for a call with numpy arguments and
    ``.full()``); True: require the compiled library; False: never use it.  With the
    library ``newton`` runs the whole Newton iteration (_newton) in C."""

    def __init__(self, jit: bool = False, native: bool | None = None):
        self.lib = None if native is False else native_library()
        if native is True and self.lib is None:
            raise RuntimeError("held_set_newton: no compiled library (no C compiler found, or GECKOOPT_JIT=0)")
        self._z, self._par = np.zeros(NZ), np.zeros(_NPAR)
        self._out = np.zeros((NZ + 1, NZ))        # column-major 48×49 = row-major 49×48
        self.calls = 0          # evaluations so far (the work of a solve, reported as iterations)
        if self.lib is not None:
            nr, ni = ctypes.c_longlong(), ctypes.c_longlong()
            self.lib.hsn_work_size(ctypes.byref(nr), ctypes.byref(ni))
            self._w, self._iw = np.zeros(nr.value), np.zeros(ni.value, np.int64)
            self._lbx, self._ubx = np.zeros(_NX), np.zeros(_NX)
            self._box, self._block = np.zeros(_NX, np.int32), np.zeros(2, np.int32)
            self._ncalls = np.zeros(1, np.int64)
            # solve_held_set's arguments: p, fixation, terms (w, rows, A 3×5×13, b 3×5), start,
            # held flags, bound flags, options, results
            self._p, self._fmask, self._tw = np.zeros(25), np.zeros(4), np.zeros(3)
            self._tm, self._tA, self._tb = np.zeros(3, np.int32), np.zeros((3, 5, 13)), np.zeros((3, 5))
            self._x0, self._held, self._bnd = np.zeros(_NX), np.zeros(3, np.int32), np.zeros(_NX, np.int32)
            self._dopt, self._iopt = np.zeros(3), np.zeros(2, np.int32)
            self._xout, self._lam = np.zeros(_NX), np.zeros(1)
            ptr = lambda a: a.ctypes.data       # noqa: E731 (the arrays live as long as self)
            self._ptr = {k: ptr(v) for k, v in vars(self).items() if isinstance(v, np.ndarray)}
        else:
            self.function = kkt_function(jit)
            self._buf, self._eval = self.function.buffer()
            self._buf.set_arg(0, memoryview(self._z))
            self._buf.set_arg(1, memoryview(self._par))
            self._buf.set_res(0, memoryview(self._out))

    @property
    def native(self) -> bool:
        return self.lib is not None

    def __call__(self, z, par):
        self.calls += 1
        self._z[:] = z
        self._par[:] = par
        if self.lib is not None:
            q = self._ptr
            if self.lib.hsn_kkt(q["_z"], q["_par"], q["_out"], q["_w"], q["_iw"]):
                self._out[:] = np.nan
        else:
            self._eval()
        return self._out[0].copy(), self._out[1:].T.copy()

    def solve_held_set(self, p, pattern, terms, x_start, lbx, ubx, held, feas_tol, kkt_tol, max_rounds,
                       max_newton, bounds, bound_tol, max_evals):
        """solve_held_set in C (held_set_newton.c): the same arguments and result."""
        q = self._ptr
        self._p[:] = p
        self._fmask[:] = pattern
        self._tm[:] = 0
        for i, k in enumerate(_TERMS):
            if k in terms:
                w, A, b = terms[k]
                self._tw[i], self._tm[i] = w, A.shape[0]
                self._tA[i, :A.shape[0]] = A
                self._tb[i, :A.shape[0]] = b
        self._x0[:] = x_start
        self._lbx[:] = lbx
        self._ubx[:] = ubx
        self._held[:] = [k in held for k in _TERMS]
        self._bnd[:] = 0
        for i, side in bounds:
            self._bnd[i] = 1 if side == "lb" else 2
        self._dopt[:] = (feas_tol, kkt_tol, bound_tol)
        self._iopt[:] = (max_rounds, max_newton)
        self._ncalls[0] = self.calls
        ok = self.lib.hsn_solve_held_set(
            q["_p"], q["_fmask"], q["_tw"], q["_tm"], q["_tA"], q["_tb"], q["_x0"], q["_lbx"], q["_ubx"],
            q["_held"], q["_bnd"], q["_dopt"], q["_iopt"], -1 if max_evals is None else int(max_evals),
            q["_xout"], q["_lam"], q["_ncalls"], q["_w"], q["_iw"])
        self.calls = int(self._ncalls[0])
        if not ok:
            return None
        bnds = tuple((int(i), "lb" if self._bnd[i] == 1 else "ub") for i in np.nonzero(self._bnd)[0])
        return (self._xout.copy(), tuple(k for i, k in enumerate(_TERMS) if self._held[i]), bnds,
                float(self._lam[0]))

    def newton(self, z, par, tol, max_iter, lbx, ubx, box, limit):
        """_newton in C: the same arguments and returns ((z, F, ∂F/∂z, state, block))."""
        q = self._ptr
        self._z[:] = z
        self._par[:] = par
        self._lbx[:] = lbx
        self._ubx[:] = ubx
        self._box[:] = box
        self._ncalls[0] = self.calls
        st = self.lib.hsn_newton(q["_z"], q["_par"], float(tol), int(max_iter), q["_lbx"], q["_ubx"], q["_box"],
                                 -1 if limit is None else int(limit), q["_out"], q["_ncalls"], q["_block"],
                                 q["_w"], q["_iw"])
        self.calls = int(self._ncalls[0])
        state = _STATES[st]
        block = (int(self._block[0]), "lb" if self._block[1] == 0 else "ub") if state == "bound" else None
        return self._z.copy(), self._out[0].copy(), self._out[1:].T.copy(), state, block


def _newton(F, z, par, tol, max_iter, lbx, ubx, free, limit=None):
    """Damped Newton on F(z) = 0 (backtracking on ‖F‖), bound-aware: a Newton step that
    would take a variable of ``free`` (not at an active bound) out of the box [lbx, ubx]
    stops at the first bound it meets, which the caller then activates (one at a time:
    activating every violated bound at once over-constrains the fixed feet).
    Returns (z, F(z), ∂F/∂z, state, block) with state 'ok', 'bound' or 'fail' and block
    (index, 'lb'/'ub') of the blocking bound, else None; 'fail' too once F.calls passes
    ``limit``.  A native KKTEvaluator runs the same iteration in C (held_set_newton.c)."""
    if getattr(F, "native", False):
        return F.newton(z, par, tol, max_iter, lbx, ubx, free & _LENGTHS, limit)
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
                   max_evals=None, python=False):
    """Certified optimum from the guess ``held`` (term names), or None.  The bounds that
    x_start sits on start active.

    p: the parameter vector of simulation._inputs; pattern: fixation (4 flags); terms: the
    present terms {name: (w, A, b)} (r = A x − b, as simulation._terms); x_start: start
    point (rad, length unit); F: a KKTEvaluator.  Returns (x, held, bounds, detail) with
    bounds a tuple of (index, 'lb'/'ub') and detail the least reduced Hessian eigenvalue,
    or None when no certified point was found.  max_evals: give up after that many
    evaluations of F (a KKTEvaluator counts them; checked between Newton steps).  A native
    KKTEvaluator runs all of it in C (held_set_newton.c); ``python=True`` forces this
    reference implementation."""
    if getattr(F, "native", False) and not python:
        return F.solve_held_set(p, pattern, terms, x_start, lbx, ubx, held, feas_tol, kkt_tol, max_rounds,
                                max_newton, bounds, bound_tol, max_evals)
    fmask = np.asarray(pattern, float)
    calls0 = getattr(F, "calls", 0)
    limit = None if max_evals is None else calls0 + max_evals
    present = [k for k in _TERMS if k in terms]
    held = {k for k in held if k in terms}
    z = np.zeros(NZ)
    z[_X] = np.clip(x_start, lbx, ubx)
    # the start's variables at a bound (to bound_tol, relative) begin active, and so do the
    # hinted ones (e.g. the active bounds of the previous step of the same kind)
    tb = bound_tol * np.maximum(1.0, np.abs(np.where(np.isfinite(lbx), lbx, 0.0)))
    lower, upper = z[_X] <= lbx + tb, z[_X] >= ubx - tb
    for i, sd in bounds:
        (lower if sd == "lb" else upper)[i] = True
    upper &= ~lower
    w = {k: terms[k][0] for k in terms}
    tol = kkt_tol * (1.0 + _DEG * max(w.values()))    # F's stationarity rows scale with w·180/π
    scale = {"l": 1e-9 * float(np.max(p[20:25])), "a": 1e-7, "o": 1e-7}
    for _ in range(max_rounds):
        active = lower | upper
        bmask = active.astype(float)
        bval = np.where(lower, lbx, np.where(upper, ubx, 0.0))
        free = [k for k in present if k not in held]
        s = [float(k in terms and k not in held) for k in _TERMS]
        hm = [float(k in held) for k in _TERMS]
        par = np.concatenate([p, fmask, s, hm, bmask, bval])
        z[_X] = _off_kinks(z[_X], terms, free, active)
        z = _least_squares_multipliers(F, z, par, terms, free)
        z, r, Jz, state, block = _newton(F, z, par, tol, max_newton, lbx, ubx, ~active, limit)
        if state == "fail" or (limit is not None and F.calls > limit):
            return None
        x = z[_X]
        changed = False
        if block is not None:
            (lower if block[1] == "lb" else upper)[block[0]] = True
            changed = True
        # primal: bounds
        active = lower | upper
        lo, up = ~active & (x < lbx - 1e-12), ~active & (x > ubx + 1e-12)
        up &= ~lo
        if lo.any() or up.any():
            lower |= lo
            upper |= up
            changed = True
        if not changed:
            # dual: bound multipliers (ν ≤ 0 at a lower bound, ≥ 0 at an upper bound)
            nu = z[_NU]
            out_l, out_u = lower & (nu > 1e-9), upper & (nu < -1e-9)
            if out_l.any() or out_u.any():
                lower &= ~out_l
                upper &= ~out_u
                changed = True
            # terms: a free term at its kink is held; a held term with ‖μ‖ > w is released
            for k in free:
                rk = terms[k][1] @ x - terms[k][2]
                if np.sqrt(rk @ rk) <= scale[k]:
                    held.add(k)
                    changed = True
            for k in [k for k in present if k in held and k not in free]:
                mk = z[_MU[k]]
                if np.sqrt(mk @ mk) > w[k] * (1 + 1e-9) + 1e-12:
                    held.discard(k)
                    changed = True
        if changed:
            z[_X] = np.clip(x, lbx, ubx)
            z[35:][~(lower | upper)] = 0.0      # multipliers of released constraints restart at 0
            continue
        free = [k for k in present if k not in held]
        detail = _second_order(_hessian(Jz, x, terms, free), Jz, par, fmask, held)
        if detail is None:
            return None
        feet_err = float(np.max(np.abs(r[_Y]))) if fmask.any() else 0.0
        if feet_err > feas_tol or np.any(x < lbx) or np.any(x > ubx):
            return None
        bounds = tuple(sorted([(int(i), "lb") for i in np.nonzero(lower)[0]] +
                              [(int(i), "ub") for i in np.nonzero(upper)[0]]))
        return x, tuple(k for k in _TERMS if k in held), bounds, detail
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
        mu = w * r / max(np.sqrt(r @ r), 1e-300)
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


def _off_kinks(x, terms, free, active):
    """Move x off the kinks of the free terms (‖r_k‖ has no derivative at r_k = 0): a least-
    squares step giving r_k a size of 1e-2 (deg, or 1e-3 of the length unit) along a fixed
    direction, leaving the variables at active bounds (mask ``active``) alone."""
    cols = ~np.asarray(active, bool)
    for k in free:
        _, A, b = terms[k]
        r = A @ x - b
        size = 1e-3 if k == "l" else 1e-2
        if np.sqrt(r @ r) >= 0.1 * size:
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
