"""Correction of measurements, Section 4.1 of the supplement (equations (8)-(15)).

Raw tag positions P and bending angles α of a frame are not a pose of the arc
model.  The correction finds the nearest model pose: the decision (12)

    m = [p̂1, β, ε̂] ∈ R⁸,   α̂ = α + β  (10),   P̂ = P̃(ℓ, α̂, ε̂, p̂1)  (13)

with the limb lengths ℓ fixed (9) and the torso measured once (8): actuators
[0, 1, 2, 4, 5] of the logger are limbs 0..4.  Both objective forms are
functions of one weighted residual vector

    r(m) = [w_x·(P̂ − P),  w_α·β,  w_ε·wrap(ε̂ − ε)]        (12 + 5 + 1 entries)

* ``form='paper'``: σ(m) = ‖r_x‖ + ‖r_α‖ + |r_ε| of equation (14), solved exactly
  as a sum of norms by solver 'socp' (below), or by the NLP solvers in the smooth
  epigraph form  min t1 + t2 + t3  s.t. t1² ≥ ‖r_x‖², t2² ≥ ‖r_α‖², t3 ≥ ±r_ε,
  t ≥ 0, which has the same minimiser (15) and no kink where a norm vanishes;
* ``form='lsq'`` (default): the squared norms ‖r_x‖² + ‖r_α‖² + r_ε².

Weights (``Weights``): w_x per length unit (px for camera data), w_α and w_ε
per degree.  The defaults (1/px, 1/deg, 1/deg) weigh one pixel of tag error
like one degree of angle error: the lab's tag noise (about 2 px) and angle
noise (about 2°) are of the same size, so these are the inverse noise
levels up to a common factor, which does not change the minimiser.

Missing values (NaN) are masked out of r.  A leg whose angle and foot tag are
both missing cannot be seen at all: its β is held at 0 and its α̂ and foot
reported as NaN (flag ``PARTIAL``); the rest of the frame is still corrected.
A frame whose remaining data do not fix p̂1, α̂2, ε̂ and the seen legs (the
masked Jacobian of r has not full rank, e.g. no tags) is flagged
``UNDERDETERMINED`` and not solved: its results are NaN, never a guess.

Solvers: ``'gn'`` is a Levenberg-Marquardt (damped Gauss-Newton) iteration of
the lsq form written as one CasADi Function per iteration (step, trial,
acceptance, damping update and convergence test for one frame), mapped over
all frames of a chunk with ``map(N, 'thread', workers)``: one call per
iteration for the whole batch, the state stays in CasADi between calls.
``'ipopt'``, ``'sqpmethod'`` (with qrqp) and ``'fatrop'`` solve the NLP (either
form) through :func:`geckoopt.solvers.build_nlpsol`, frame by frame, with one
solver instance per worker thread (CasADi releases the GIL while it solves),
so every frame has its own solver status and iteration count.

``'socp'`` (default for ``form='paper'``) solves the paper form exactly, without
the epigraph (whose constraint t2² ≥ ‖r_α‖² is degenerate at the usual minimiser
β = 0, a cone apex: ipopt reaches σ there only to ~1e-5 relative, and stalls on
some frames).  Lifting x = [m, z] with z the corrected marker coordinates and the
equalities z − P̃(ℓ, α + β, ε̂, p̂1) = 0 makes every norm of equation (14) a norm of
an affine map of x — w_x‖z_obs − P‖ (rows of missing tags removed), w_α‖β_obs‖,
w_ε|ε̂ − ε − 2πk| (the branch k of the start) — which is the problem class of
:class:`geckoopt.conic_sqp.ConicSQP` (sequential conic programming with Clarabel,
converged = a KKT certificate of the non-smooth problem), frame by frame on the
worker threads.

Everything CasADi is built once per configuration and cached.
"""
from __future__ import annotations

import functools
import shutil
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import kinematics
from .robot import FOOT_MARKER, LEG_OF_FOOT, Robot, get_robot
from .solvers import (CONVERGED, FAILED, INFEASIBLE, MAX_ITER, build_nlpsol, classify, jit_default,
                      maybe_jit_function, solver_names)

__all__ = [
    "Weights", "DEFAULT_WEIGHTS", "FORMS", "SOLVERS", "DEFAULT_SOLVER", "STATUS_NAMES", "FLAG_NAMES",
    "UNDERDETERMINED", "NOT_CONVERGED", "PARTIAL", "CorrectionResult", "Corrector",
    "limb_angles", "sigma_paper", "objective_lsq",
]

FORMS = ("lsq", "paper")
SOLVERS = ("gn", "ipopt", "sqpmethod", "fatrop", "socp")
DEFAULT_SOLVER = {"lsq": "gn", "paper": "socp"}
"""The solver used when none is given, per form."""

STATUS_NAMES = (CONVERGED, MAX_ITER, INFEASIBLE, FAILED, "not_solved")
"""Status code k of a frame is STATUS_NAMES[k]; 'not_solved' = flagged for too little data."""
_STATUS_CODE = {name: k for k, name in enumerate(STATUS_NAMES)}

UNDERDETERMINED = 1
"""Flag bit: the data of the frame do not fix the pose; not solved, results NaN."""
NOT_CONVERGED = 2
"""Flag bit: the solver did not converge (status is not 'converged')."""
PARTIAL = 4
"""Flag bit (information only): a leg with neither angle nor foot tag; its α̂ and foot are NaN."""
FLAG_NAMES = {UNDERDETERMINED: "underdetermined", NOT_CONVERGED: "not_converged", PARTIAL: "partial"}

ACTUATORS_OF_LIMBS = (0, 1, 2, 4, 5)
"""Equation (8): the logger's actuator channels kept as limbs 0..4 (channel 3 repeats the torso)."""

_NP = 41           # parameters per frame, see _layout()
_NM = 8            # decision m = [p1x, p1y, β0..β4 (rad), ε̂ (rad)]
_NR = 18           # residuals
_RAD = np.pi / 180.0


@dataclass(frozen=True)
class Weights:
    """Weights of equation (14): w_x per length unit (px or cm), w_alpha and w_eps per degree."""

    w_x: float = 1.0
    w_alpha: float = 1.0
    w_eps: float = 1.0

    def __post_init__(self):
        for k in ("w_x", "w_alpha", "w_eps"):
            v = float(getattr(self, k))
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"weight {k} must be positive and finite, got {v}")
            object.__setattr__(self, k, v)

    @classmethod
    def parse(cls, spec) -> "Weights":
        """From a Weights, a 'w_x,w_alpha,w_eps' string or a 3-sequence."""
        if isinstance(spec, Weights):
            return spec
        if isinstance(spec, str):
            spec = [s for s in spec.split(",") if s.strip()]
        vals = [float(v) for v in spec]
        if len(vals) != 3:
            raise ValueError(f"weights need 3 values w_x,w_alpha,w_eps, got {spec!r}")
        return cls(*vals)

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.w_x, self.w_alpha, self.w_eps)


DEFAULT_WEIGHTS = Weights()


# ------------------------------------------------------------------ symbolic side
def _wrap(x):
    """x wrapped to (−π, π], smooth except on the cut (far from any optimum)."""
    return ca.atan2(ca.sin(x), ca.cos(x))


def _symbols():
    m = ca.SX.sym("m", _NM)
    p = ca.SX.sym("p", _NP)
    return m, p


def _layout(p):
    """Split the per-frame parameter vector (41) into its parts."""
    return dict(P=p[0:12], wP=p[12:24], a=p[24:29], wa=p[29:34], e=p[34], we=p[35], ell=p[36:41])


def _residual_sx(m, p):
    """r(m) of the module docstring: 12 weighted marker, 5 angle and 1 heading residuals."""
    q = _layout(p)
    beta = m[2:7]
    Phat = kinematics.marker_positions_sx(q["a"] + beta, q["ell"], m[7], m[0:2])   # (10), (13)
    rx = q["wP"] * (ca.reshape(Phat, 12, 1) - q["P"])
    ra = q["wa"] * beta
    re = q["we"] * _wrap(m[7] - q["e"])
    return rx, ra, re


def _chol_solve_sx(A, b):
    """Solve A x = b for a small SPD SX matrix by an unrolled Cholesky factorisation."""
    n = A.shape[0]
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        s = A[j, j] - sum((L[j][k] * L[j][k] for k in range(j)), ca.SX(0))
        L[j][j] = ca.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))
            L[i][j] = s / L[j][j]
    y = [None] * n
    for i in range(n):
        y[i] = (b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))) / L[i][i]
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))) / L[i][i]
    return ca.vertcat(*x)


# Levenberg-Marquardt constants: Marquardt's scaling diag(JᵀJ), Nielsen's damping update
_LM_LAMBDA0 = 1e-3
_LM_XTOL = 1e-10          # accepted step below this (relative) and small damping: converged
_LM_FTOL = 1e-15          # predicted relative decrease below this: converged


def _chol_min_pivot_sx(A):
    """Smallest pivot of the Cholesky factorisation of a small symmetric SX matrix."""
    n = A.shape[0]
    L = [[None] * n for _ in range(n)]
    piv = []
    for j in range(n):
        d = A[j, j] - sum((L[j][k] * L[j][k] for k in range(j)), ca.SX(0))
        piv.append(d)
        L[j][j] = ca.sqrt(ca.fmax(d, 1e-300))
        for i in range(j + 1, n):
            s = A[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))
            L[i][j] = s / L[j][j]
    return ca.mmin(ca.vertcat(*piv))


@functools.lru_cache(maxsize=None)
def _base_functions(jit: bool = False):
    """CasADi Functions of one frame, built once: residual, Jacobian, objectives, rank test,
    LM iteration (the last two JIT-compiled when ``jit``)."""
    m, p = _symbols()
    rx, ra, re = _residual_sx(m, p)
    r = ca.vertcat(rx, ra, re)
    J = ca.jacobian(r, m)
    resid = ca.Function("correction_residual", [m, p], [r, J], ["m", "p"], ["r", "J"])
    sig = ca.norm_2(rx) + ca.norm_2(ra) + ca.fabs(re)
    obj = ca.Function("correction_objectives", [m, p], [sig, ca.sumsqr(r)], ["m", "p"],
                      ["sigma_paper", "objective_lsq"])

    free = ca.SX.sym("free", _NM)
    Jf = J @ ca.diag(free)
    H = Jf.T @ Jf
    d = ca.diag(H)

    # rank test: Cholesky of the unit-diagonal scaled JᵀJ over the free decisions; a
    # free decision the data do not touch has d = 0 and gives a zero pivot
    sc = ca.if_else(d > 0, 1 / ca.sqrt(ca.fmax(d, 1e-300)), 0)
    Hs = ca.diag(sc) @ H @ ca.diag(sc) + ca.diag(1 - free)
    rank = maybe_jit_function("correction_rank_test", [m, p, free], [_chol_min_pivot_sx(Hs)],
                              ["m", "p", "free"], ["min_pivot"], jit)

    # one LM iteration for one frame; the state (m, λ, iterations, done) is in and out
    lam, it, done = ca.SX.sym("lam"), ca.SX.sym("it"), ca.SX.sym("done")
    cost = ca.sumsqr(r)
    g = Jf.T @ r
    dscale = d + 1e-12 * ca.mmax(d) + 1e-300   # Marquardt scaling, kept positive
    A = H + lam * ca.diag(dscale) + ca.diag(1 - free)
    s = -_chol_solve_sx(A, g)
    rt = ca.vertcat(*_residual_sx(m + s, p))
    cost_t = ca.sumsqr(rt)
    pred = cost - ca.sumsqr(r + Jf @ s)            # decrease predicted by the linear model
    rho = (cost - cost_t) / ca.fmax(pred, 1e-300)
    accept = ca.logic_and(cost_t < cost, pred > 0)
    lam_acc = lam * ca.fmax(1.0 / 3.0, 1 - (2 * rho - 1) ** 3)
    lam_new = ca.fmin(ca.fmax(ca.if_else(accept, lam_acc, 4 * lam), 1e-16), 1e16)
    step_rel = ca.mmax(ca.fabs(s) / (ca.fabs(m) + 1.0))
    conv = ca.logic_or(
        ca.logic_and(accept, ca.logic_and(step_rel <= _LM_XTOL, lam < 1)),
        ca.logic_or(pred <= _LM_FTOL * cost, cost <= 1e-28),
    )
    active = 1 - done
    m_new = ca.if_else(ca.logic_and(accept, active), m + s, m)
    cost_new = ca.if_else(ca.logic_and(accept, active), cost_t, cost)
    lm = maybe_jit_function(
        "correction_lm_iteration", [m, lam, it, done, p, free],
        [m_new, ca.if_else(active, lam_new, lam), it + active,
         ca.if_else(active, conv, done), cost_new],
        ["m", "lam", "it", "done", "p", "free"], ["m_next", "lam_next", "it_next", "done_next", "cost"], jit)
    return dict(resid=resid, obj=obj, lm=lm, rank=rank)


@functools.lru_cache(maxsize=128)
def _mapped(name: str, n: int, workers: int, jit: bool = False) -> ca.Function:
    f = _base_functions(jit)[name]
    if n == 1:
        return f
    return f.map(n, "thread", workers) if workers > 1 else f.map(n)


def _nlp(form: str) -> dict:
    m, p = _symbols()
    rx, ra, re = _residual_sx(m, p)
    if form == "lsq":
        return dict(x=m, p=p, f=ca.sumsqr(ca.vertcat(rx, ra, re)))
    t = ca.SX.sym("t", 3)
    g = ca.vertcat(t[0] ** 2 - ca.sumsqr(rx), t[1] ** 2 - ca.sumsqr(ra), t[2] - re, t[2] + re)
    return dict(x=ca.vertcat(m, t), p=p, f=ca.sum1(t), g=g)


# one solver per (solver, form, thread): instances are not shared between threads
_TLS = threading.local()


def _nlpsol(solver: str, form: str) -> ca.Function:
    cache = getattr(_TLS, "solvers", None)
    if cache is None:
        cache = _TLS.solvers = {}
    key = (solver, form)
    if key not in cache:
        cache[key] = build_nlpsol(f"correction_{form}", _nlp(form), solver)
    return cache[key]


# ------------------------------------------------------------------ the lifted paper form ('socp')
_NZ = 12           # lifted variables z: the corrected marker coordinates P̂ (x0, y0, x1, ...)


@functools.lru_cache(maxsize=None)
def _lifted_functions():
    """The equality of the lifted paper form, built once: x = [m (8), z (12)],

        c(x) = z − P̃(ℓ, α + β, ε̂, p̂1)    (equations (10), (13)),

    with its Jacobian and the Hessian of yᵀc (only the m block is non-zero); the
    measured angles α (rad) and lengths ℓ are inputs.  σ of equation (14) is then a
    sum of norms of affine maps of x, the problem class of geckoopt.conic_sqp."""
    x = ca.SX.sym("x", _NM + _NZ)
    y = ca.SX.sym("y", _NZ)
    a = ca.SX.sym("alpha", 5)
    ell = ca.SX.sym("ell", 5)
    P = kinematics.marker_positions_sx(a + x[2:7], ell, x[7], x[0:2])
    c = x[_NM:] - ca.reshape(P, _NZ, 1)
    Jc = ca.densify(ca.jacobian(c, x))
    H = ca.densify(ca.hessian(ca.dot(y, c), x)[0])
    f_c = ca.Function("correction_lifted_c", [x, a, ell], [c, Jc], ["x", "alpha", "ell"], ["c", "Jc"])
    f_h = ca.Function("correction_lifted_ch", [x, y, a, ell], [c, Jc, H],
                      ["x", "y", "alpha", "ell"], ["c", "Jc", "Hy"])
    return f_c, f_h


def _conic_solver():
    """One ConicSQP per thread (it may keep state between calls)."""
    conic = getattr(_TLS, "conic", None)
    if conic is None:
        from .conic_sqp import ConicSQP
        conic = _TLS.conic = ConicSQP()
    return conic


def _lifted_problem(m0, par, free, weights: "Weights"):
    """Start point, terms, constraints and bounds of the lifted paper form of one frame.

    Translation invariance of the model is used to centre the frame: p̂1 and the tags
    are shifted by the start's p̂1 (px-sized coordinates near 1000 would cost the
    feasibility tolerance three digits).  Returns (x0, terms, constraints, lb, ub, shift).
    """
    f_c, f_h = _lifted_functions()
    a, ell = par[24:29], par[36:41]
    shift = m0[0:2].copy()
    m = m0.copy()
    m[0:2] = 0.0
    x0 = np.concatenate([m, np.zeros(_NZ)])
    x0[_NM:] = -np.asarray(f_c(x0, a, ell)[0]).reshape(-1)      # z = P̃(m0): a feasible start
    n = x0.size
    terms = []
    seen = np.flatnonzero(par[12:24] > 0)                         # masked tag coordinates
    if seen.size:
        A = np.zeros((seen.size, n))
        A[np.arange(seen.size), _NM + seen] = 1.0
        terms.append((weights.w_x, A, (par[0:12] - np.tile(shift, 6))[seen]))      # ‖r_x‖
    ang = np.flatnonzero(par[29:34] > 0)
    if ang.size:
        A = np.zeros((ang.size, n))
        A[np.arange(ang.size), 2 + ang] = 1.0
        terms.append((weights.w_alpha / _RAD, A, np.zeros(ang.size)))            # ‖r_α‖, per rad
    if par[35] > 0:
        # |wrap(ε̂ − ε)| is |ε̂ − ε − 2πk| on the branch k of the start (kept within ±π of ε)
        b = par[34] + 2 * np.pi * np.round((m0[7] - par[34]) / (2 * np.pi))
        A = np.zeros((1, n))
        A[0, 7] = 1.0
        terms.append((weights.w_eps / _RAD, A, np.array([b])))                   # |r_ε|
    fixed = np.concatenate([free <= 0, np.zeros(_NZ, dtype=bool)])
    lb = np.where(fixed, x0, -np.inf)
    ub = np.where(fixed, x0, np.inf)

    def constraints(x, y):
        if y is None:
            c, J = f_c(x, a, ell)
            return np.asarray(c).reshape(-1), np.asarray(J), None
        c, J, H = f_h(x, y, a, ell)
        return np.asarray(c).reshape(-1), np.asarray(J), np.asarray(H)

    return x0, terms, constraints, lb, ub, shift


# ------------------------------------------------------------------ numeric side
def limb_angles(alpha6) -> np.ndarray:
    """Equation (8): (N, 6) actuator angles → (N, 5) limb angles (actuator 3 dropped), deg."""
    a = np.asarray(alpha6, dtype=float)
    if a.ndim != 2 or a.shape[1] != 6:
        raise ValueError(f"actuator angles must have shape (N, 6), got {a.shape}")
    return a[:, list(ACTUATORS_OF_LIMBS)]


@dataclass
class CorrectionResult:
    """Per-frame result of the correction (N frames).

    alpha: α̂ (N, 5) deg; eps: ε̂ (N,) deg in [0, 360); p1: p̂1 (N, 2); beta: β (N, 5)
    deg (NaN where no angle was measured); markers: P̂ (N, 6, 2); sigma: σ of
    equation (14) at the solution; objective: the solved form's objective;
    status: codes into STATUS_NAMES; iterations; flags: bits UNDERDETERMINED,
    NOT_CONVERGED, PARTIAL.  Lengths are in the unit of the input positions.
    """

    alpha: np.ndarray
    eps: np.ndarray
    p1: np.ndarray
    beta: np.ndarray
    markers: np.ndarray
    sigma: np.ndarray
    objective: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    flags: np.ndarray
    m: np.ndarray = field(repr=False, default=None)
    """raw decision (N, 8): p1 (2), β (rad, 5), ε̂ (rad, unwrapped)."""

    def __len__(self):
        return self.status.shape[0]

    @property
    def corrected(self) -> np.ndarray:
        """Frames with a converged correction (flags UNDERDETERMINED and NOT_CONVERGED clear)."""
        return (self.flags & (UNDERDETERMINED | NOT_CONVERGED)) == 0

    @property
    def flagged(self) -> np.ndarray:
        return ~self.corrected

    FIELDS = ("alpha", "eps", "p1", "beta", "markers", "sigma", "objective", "status", "iterations", "flags")

    @classmethod
    def concatenate(cls, parts) -> "CorrectionResult":
        parts = list(parts)
        kw = {k: np.concatenate([getattr(r, k) for r in parts]) for k in cls.FIELDS}
        return cls(**kw, m=np.concatenate([r.m for r in parts]))

    def select(self, index) -> "CorrectionResult":
        return CorrectionResult(**{k: getattr(self, k)[index] for k in self.FIELDS}, m=self.m[index])


def sigma_paper(result_or_m, params) -> np.ndarray:
    """σ(m) of equation (14) for decisions (N, 8) and parameter vectors (N, 41)."""
    m = result_or_m.m if isinstance(result_or_m, CorrectionResult) else np.asarray(result_or_m)
    n = m.shape[0]
    out = _mapped("obj", n, 1)(m.T, np.asarray(params).T)
    return np.asarray(out[0]).reshape(-1)


def objective_lsq(m, params) -> np.ndarray:
    """The least-squares objective ‖r‖² for decisions (N, 8) and parameters (N, 41)."""
    m = np.asarray(m)
    out = _mapped("obj", m.shape[0], 1)(m.T, np.asarray(params).T)
    return np.asarray(out[1]).reshape(-1)


class Corrector:
    """The measurement correction of Section 4.1, usable once constructed.

    robot: name ('vS11', 'v40') or Robot, with ``unit`` ('px' for camera data,
    'cm'); or give ``lengths`` (5 limb lengths ℓ of equation (9)) directly.
    weights: Weights or 'w_x,w_alpha,w_eps' (per length unit, per deg, per deg).
    form: 'lsq' (default) or 'paper'; solver: 'gn' (lsq only, default), 'socp'
    (paper only, default), 'ipopt', 'sqpmethod', 'fatrop' (lsq only); workers:
    threads.  max_iter applies to 'gn'.
    """

    def __init__(self, robot="vS11", unit: str = "px", lengths=None, weights=DEFAULT_WEIGHTS,
                 form: str = "lsq", solver: str | None = None, workers: int = 2, max_iter: int = 100,
                 rank_tol: float = 1e-12, jit: bool | None = None):
        if form not in FORMS:
            raise ValueError(f"unknown form {form!r}; choose from {', '.join(FORMS)}")
        solver = solver or DEFAULT_SOLVER[form]
        if solver not in SOLVERS:
            raise ValueError(f"unknown solver {solver!r}; choose from {', '.join(SOLVERS)}")
        if solver == "gn" and form != "lsq":
            raise ValueError("solver 'gn' (Gauss-Newton/LM) solves the 'lsq' form only; "
                             "use socp, ipopt or sqpmethod for the 'paper' form")
        if solver == "socp" and form != "paper":
            raise ValueError("solver 'socp' (sequential conic programming) solves the 'paper' form only; "
                             "use gn (or ipopt, sqpmethod, fatrop) for the 'lsq' form")
        if solver == "fatrop" and form == "paper":
            raise ValueError("fatrop does not solve the 'paper' form here (its epigraph constraints "
                             "stall it); use socp, ipopt or sqpmethod")
        if solver not in ("gn", "socp") and solver not in solver_names():
            raise ValueError(f"solver {solver!r} is not available in this CasADi build")
        if lengths is None:
            r = robot if isinstance(robot, Robot) else get_robot(robot, unit)
            lengths = r.lengths
            self.unit = r.unit
        else:
            self.unit = unit
        self.lengths = np.asarray(lengths, dtype=float).reshape(5)
        self.weights = Weights.parse(weights)
        self.form, self.solver = form, solver
        self.workers = max(1, int(workers))
        self.max_iter = int(max_iter)
        self.rank_tol = float(rank_tol)
        self.jit = jit_default() if jit is None else bool(jit)
        _base_functions(self.jit)  # build (and compile) the CasADi Functions now, once

    @property
    def config(self) -> dict:
        """What determines the results (stored as attributes of the output)."""
        w = self.weights
        return dict(form=self.form, solver=self.solver, w_x=w.w_x, w_alpha=w.w_alpha, w_eps=w.w_eps,
                    lengths=[float(v) for v in self.lengths], length_unit=self.unit,
                    max_iter=self.max_iter, rank_tol=self.rank_tol)

    # ---------------------------------------------------------- preparation
    def prepare(self, positions, alpha5, eps, alpha_fill=None):
        """Parameter vectors (N, 41), initial decisions (N, 8), free masks (N, 8) and
        per-frame information (PARTIAL legs, rank test) from measurements.

        positions (N, 6, 2); alpha5 (N, 5) deg (limbs, equation (8)); eps (N,) deg.
        alpha_fill (N, 5) deg: value used for a missing angle (default 0).
        """
        P = np.asarray(positions, dtype=float)
        A = np.asarray(alpha5, dtype=float)
        E = np.asarray(eps, dtype=float).reshape(-1)
        n = P.shape[0]
        if P.shape != (n, 6, 2) or A.shape != (n, 5) or E.shape != (n,):
            raise ValueError(f"expected positions (N, 6, 2), alpha (N, 5), eps (N,); got "
                             f"{P.shape}, {A.shape}, {E.shape}")
        tag_ok = np.isfinite(P).all(axis=2)                       # (N, 6)
        ang_ok = np.isfinite(A)
        eps_ok = np.isfinite(E)
        fill = np.zeros((n, 5)) if alpha_fill is None else np.nan_to_num(np.asarray(alpha_fill, float))
        a_deg = np.where(ang_ok, A, fill)
        w = self.weights
        par = np.zeros((n, _NP))
        par[:, 0:12] = np.where(tag_ok[:, :, None], P, 0.0).reshape(n, 12)
        par[:, 12:24] = np.repeat(tag_ok * w.w_x, 2, axis=1)
        par[:, 24:29] = a_deg * _RAD
        par[:, 29:34] = ang_ok * (w.w_alpha / _RAD)               # per rad
        par[:, 34] = np.where(eps_ok, E, 0.0) * _RAD
        par[:, 35] = eps_ok * (w.w_eps / _RAD)
        par[:, 36:41] = self.lengths

        # a leg with neither its angle nor its foot tag is invisible: hold its β at 0
        free = np.ones((n, _NM))
        unseen = np.zeros((n, 5), dtype=bool)
        for foot, leg in zip(range(4), LEG_OF_FOOT):
            unseen[:, leg] = ~ang_ok[:, leg] & ~tag_ok[:, FOOT_MARKER[foot]]
        free[:, 2:7] = ~unseen

        m0 = self._initial_guess(P, tag_ok, a_deg, E, eps_ok)
        return par, m0, free, unseen

    def _initial_guess(self, P, tag_ok, a_deg, E, eps_ok):
        """p̂1 and ε̂ by a rigid 2-D fit (Kabsch) of the model with the measured angles to the
        seen tags; with one tag the measured heading and a translation; β = 0."""
        n = P.shape[0]
        Q = kinematics.markers(a_deg, np.broadcast_to(self.lengths, (n, 5)), np.zeros(n), np.zeros((n, 2)))
        if n == 1 and Q.ndim == 2:
            Q = Q[None]
        wgt = tag_ok.astype(float)
        cnt = wgt.sum(1)
        Pz = np.where(tag_ok[:, :, None], P, 0.0)
        safe = np.maximum(cnt, 1)[:, None]
        cP = (wgt[:, :, None] * Pz).sum(1) / safe
        cQ = (wgt[:, :, None] * Q).sum(1) / safe
        dP, dQ = (Pz - cP[:, None]) * wgt[:, :, None], (Q - cQ[:, None]) * wgt[:, :, None]
        sxx = (dQ[:, :, 0] * dP[:, :, 0] + dQ[:, :, 1] * dP[:, :, 1]).sum(1)
        sxy = (dQ[:, :, 0] * dP[:, :, 1] - dQ[:, :, 1] * dP[:, :, 0]).sum(1)
        theta = np.arctan2(sxy, sxx)
        eps_meas = np.where(eps_ok, E * _RAD, 0.0)
        theta = np.where(cnt >= 2, theta, eps_meas)
        # keep ε̂ on the measured branch so that the wrapped residual starts small
        theta = np.where(eps_ok, eps_meas + np.angle(np.exp(1j * (theta - eps_meas))), theta)
        c, s = np.cos(theta), np.sin(theta)
        RcQ = np.stack([c * cQ[:, 0] - s * cQ[:, 1], s * cQ[:, 0] + c * cQ[:, 1]], axis=1)
        m0 = np.zeros((n, _NM))
        m0[:, 0:2] = np.where(cnt[:, None] > 0, cP - RcQ, 0.0)
        m0[:, 7] = theta
        return m0

    def _rank_ok(self, m0, par, free):
        """Full rank (over the free decisions) of the masked Jacobian of r at the start:
        the smallest Cholesky pivot of the unit-diagonal scaled JᵀJ above ``rank_tol``."""
        n = m0.shape[0]
        piv = _mapped("rank", n, self.workers, self.jit)(m0.T, par.T, free.T)
        return np.asarray(piv).reshape(-1) > self.rank_tol

    def _solve_gn(self, m0, par, free):
        """LM over all frames: one mapped call per iteration; when half of the frames in a
        call have converged the rest are compacted into a smaller call (power-of-two sizes,
        padded with a copy of a frame, so only a few mapped Functions are ever built)."""
        n = m0.shape[0]
        m_out = m0.T.copy()
        lam_out = np.full(n, _LM_LAMBDA0)
        it_out = np.zeros(n)
        done_out = np.zeros(n)
        active = np.arange(n)
        while active.size:
            size = 1 << int(np.ceil(np.log2(active.size))) if active.size > 1 else 1
            sel = np.concatenate([active, np.full(size - active.size, active[0])])
            f = _mapped("lm", size, self.workers, self.jit)
            m = ca.DM(m_out[:, sel])
            lam, it, done = (ca.DM(v[sel][None]) for v in (lam_out, it_out, done_out))
            P, F = ca.DM(par[sel].T), ca.DM(free[sel].T)
            left = int(self.max_iter - it_out[active].min())
            k = 0
            while k < left:
                m, lam, it, done, _ = f(m, lam, it, done, P, F)
                k += 1
                if k % 3 == 0:
                    ndone = int(np.count_nonzero(np.asarray(done)[0, :active.size] > 0.5))
                    if ndone == active.size or (size > 1 and 2 * (active.size - ndone) <= size // 2):
                        break
            m_out[:, active] = np.asarray(m)[:, :active.size]
            for dst, src in ((lam_out, lam), (it_out, it), (done_out, done)):
                dst[active] = np.asarray(src)[0, :active.size]
            active = active[(done_out[active] < 0.5) & (it_out[active] < self.max_iter)]
        done = done_out > 0.5
        status = np.where(done, _STATUS_CODE[CONVERGED], _STATUS_CODE[MAX_ITER])
        return m_out.T.copy(), status, it_out.astype(np.int32)

    def _solve_nlp_one(self, m0, par, free):
        solver = _nlpsol(self.solver, self.form)
        lbx = np.where(free > 0, -np.inf, m0)
        ubx = np.where(free > 0, np.inf, m0)
        args = dict(x0=m0, p=par, lbx=lbx, ubx=ubx)
        if self.form == "paper":
            sol0 = self._norms(m0, par)
            args.update(x0=np.concatenate([m0, sol0]), lbx=np.concatenate([lbx, np.zeros(3)]),
                        ubx=np.concatenate([ubx, np.full(3, np.inf)]), lbg=np.zeros(4),
                        ubg=np.full(4, np.inf))
        sol = solver(**args)
        st = classify(solver.stats())
        x = np.asarray(sol["x"]).reshape(-1)[:_NM]
        return x, _STATUS_CODE.get(st.status, _STATUS_CODE[FAILED]), max(st.iterations, 0)

    @staticmethod
    def _norms(m, par):
        r, _ = _base_functions()["resid"](m, par)
        r = np.asarray(r).reshape(-1)
        return np.array([np.linalg.norm(r[:12]), np.linalg.norm(r[12:17]), abs(r[17])])

    def _solve_socp_one(self, m0, par, free):
        x0, terms, constraints, lb, ub, shift = _lifted_problem(m0, par, free, self.weights)
        res = _conic_solver().solve(x0, terms, constraints, lb, ub, squared=False)
        m = res.x[:_NM].copy()
        m[0:2] += shift
        return m, _STATUS_CODE.get(res.status.status, _STATUS_CODE[FAILED]), max(res.status.iterations, 0)

    def _solve_socp(self, m0, par, free):
        return self._solve_nlp(m0, par, free, one=self._solve_socp_one)

    def _solve_nlp(self, m0, par, free, one=None):
        n = m0.shape[0]
        out_m = np.empty_like(m0)
        status = np.empty(n, dtype=np.int64)
        iters = np.empty(n, dtype=np.int32)

        one = one or self._solve_nlp_one

        def work(rows):
            for i in rows:
                out_m[i], status[i], iters[i] = one(m0[i], par[i], free[i])

        if self.workers == 1 or n < 2:
            work(range(n))
        else:
            parts = np.array_split(np.arange(n), self.workers)
            with ThreadPoolExecutor(self.workers) as ex:
                list(ex.map(work, parts))
        return out_m, status, iters

    def solve(self, par, m0, free, unseen):
        """Solve prepared frames (see ``prepare``); frames failing the rank test are not solved."""
        n = m0.shape[0]
        solvable = self._rank_ok(m0, par, free)
        m = np.full((n, _NM), np.nan)
        status = np.full(n, _STATUS_CODE["not_solved"], dtype=np.int8)
        iters = np.zeros(n, dtype=np.int32)
        idx = np.flatnonzero(solvable)
        if idx.size:
            solve = {"gn": self._solve_gn, "socp": self._solve_socp}.get(self.solver, self._solve_nlp)
            ms, st, it = solve(m0[idx], par[idx], free[idx])
            m[idx], status[idx], iters[idx] = ms, st, it
        return self._result(m, par, status, iters, solvable, unseen)

    def _result(self, m, par, status, iters, solvable, unseen):
        n = m.shape[0]
        flags = np.zeros(n, dtype=np.uint8)
        flags[~solvable] |= UNDERDETERMINED
        flags[solvable & (status != _STATUS_CODE[CONVERGED])] |= NOT_CONVERGED
        flags[unseen.any(1)] |= PARTIAL
        beta_rad = m[:, 2:7]
        alpha = (par[:, 24:29] + beta_rad) / _RAD
        alpha[unseen] = np.nan
        beta = np.where(par[:, 29:34] > 0, beta_rad / _RAD, np.nan)
        eps = np.mod(m[:, 7] / _RAD, 360.0)
        sigma = np.full(n, np.nan)
        obj = np.full(n, np.nan)
        markers = np.full((n, 6, 2), np.nan)
        idx = np.flatnonzero(solvable)
        if idx.size:
            k = idx.size
            s, o = _mapped("obj", k, 1)(m[idx].T, par[idx].T)
            sigma[idx] = np.asarray(s).reshape(-1)
            obj[idx] = np.asarray(o).reshape(-1)
            mk = kinematics.markers(np.nan_to_num(alpha[idx]), np.broadcast_to(self.lengths, (k, 5)),
                                    m[idx, 7] / _RAD, m[idx, 0:2])
            markers[idx] = mk.reshape(k, 6, 2)
            # the foot of an unseen leg is not known either
            for foot, leg in zip(range(4), LEG_OF_FOOT):
                markers[unseen[:, leg], FOOT_MARKER[foot]] = np.nan
        if self.form == "lsq":
            objective = obj
        else:
            objective = sigma
        return CorrectionResult(alpha=alpha, eps=eps, p1=m[:, 0:2].copy(), beta=beta, markers=markers,
                                sigma=sigma, objective=objective, status=status, iterations=iters,
                                flags=flags, m=m)

    # ---------------------------------------------------------- public entry points
    def correct(self, positions, alpha, eps, mode: str = "batch", previous: CorrectionResult | None = None
                ) -> CorrectionResult:
        """Correct N frames.

        positions (N, 6, 2) tag positions (unit of the robot's lengths); alpha (N, 5)
        limb angles or (N, 6) actuator angles (equation (8) is applied), deg; eps (N,)
        heading, deg (any branch, wraps are handled).  mode 'batch' solves all frames
        side by side; 'sequence' solves them in order, each warm-started from the
        previous frame's solution (``previous``: the result of the frame before the
        first, e.g. the end of the previous chunk).
        """
        alpha = np.asarray(alpha, dtype=float)
        if alpha.ndim == 2 and alpha.shape[1] == 6:
            alpha = limb_angles(alpha)
        if mode == "batch":
            return self.solve(*self.prepare(positions, alpha, eps))
        if mode != "sequence":
            raise ValueError(f"mode must be 'batch' or 'sequence', got {mode!r}")
        return self._sequence(np.asarray(positions, float), alpha, np.asarray(eps, float).reshape(-1), previous)

    def _sequence(self, P, A, E, previous):
        n = P.shape[0]
        out = []
        prev = previous.select(slice(-1, None)) if previous is not None and len(previous) else None
        for i in range(n):
            fill = None
            if prev is not None and prev.corrected[0]:
                fill = np.nan_to_num(prev.alpha, nan=0.0)
            par, m0, free, unseen = self.prepare(P[i:i + 1], A[i:i + 1], E[i:i + 1], alpha_fill=fill)
            if prev is not None and prev.corrected[0]:
                # warm start: the previous corrected pose, expressed as this frame's β
                m0 = m0.copy()
                m0[:, 0:2] = prev.p1
                a_prev = np.where(np.isfinite(prev.alpha), prev.alpha, par[:, 24:29] / _RAD)
                m0[:, 2:7] = (a_prev * _RAD - par[:, 24:29]) * free[:, 2:7]
                e_prev = prev.m[:, 7]
                if par[0, 35] > 0:  # stay on the measured heading's branch
                    e_prev = par[:, 34] + np.angle(np.exp(1j * (e_prev - par[:, 34])))
                m0[:, 7] = e_prev
            res = self.solve(par, m0, free, unseen)
            out.append(res)
            if res.corrected[0]:
                prev = res
        if not out:
            return self.solve(*self.prepare(P, A, E))
        return CorrectionResult.concatenate(out)

    def correct_recording(self, rec, mode: str = "batch") -> CorrectionResult:
        """Correct a :class:`geckoopt.recording.Recording` (positions, alpha (N, 6), eps)."""
        if rec.length_unit != self.unit:
            raise ValueError(f"recording {rec.source or '?'} has lengths in {rec.length_unit}, "
                             f"the corrector in {self.unit}")
        return self.correct(rec.positions, rec.alpha, rec.eps, mode=mode)

    def params(self, positions, alpha, eps) -> np.ndarray:
        """The parameter vectors (N, 41) of frames (for ``sigma_paper``/``objective_lsq``)."""
        alpha = np.asarray(alpha, dtype=float)
        if alpha.ndim == 2 and alpha.shape[1] == 6:
            alpha = limb_angles(alpha)
        return self.prepare(positions, alpha, eps)[0]


# ------------------------------------------------------------------ HDF5 output, chunked and resumable
_OUT_UNITS = dict(alpha="deg", eps="deg", p1=None, beta="deg", markers=None, sigma="1", objective="1",
                  status="1", iterations="1", flags="1")
_OUT_DTYPES = dict(status=np.int8, iterations=np.int32, flags=np.uint8)
_OUT_DOC = dict(alpha="corrected bending angles of limbs 0..4, equation (10)",
                eps="corrected heading in [0, 360), equation (12)",
                p1="corrected position of OM, equation (11)",
                beta="angle corrections, equation (10); NaN where no angle was measured",
                markers="corrected marker positions, equation (13)",
                sigma="sigma(m) of equation (14) at the solution",
                objective="objective of the solved form at the solution",
                status="status code, see attribute status_names",
                iterations="solver iterations",
                flags="bits: 1 underdetermined (not solved), 2 not converged, 4 partial (unseen leg)")


def _chunk_path(parts, group, k):
    return parts / f"{group.replace('/', '__')}.{k:06d}.h5"


def _write_chunk(path, res: CorrectionResult):
    from .h5io import atomic_h5
    with atomic_h5(path) as f:
        for k in CorrectionResult.FIELDS + ("m",):
            f.create_dataset(k, data=getattr(res, k))


def _read_chunk(path) -> CorrectionResult:
    import h5py
    with h5py.File(path, "r") as f:
        return CorrectionResult(**{k: f[k][()] for k in CorrectionResult.FIELDS}, m=f["m"][()])


def correct_file(in_path, out_path, corrector: Corrector, chunk_size: int = 4096, mode: str = "batch",
                 progress=None, _stop_after: int | None = None) -> dict:
    """Correct every recording of ``in_path`` (geckoopt recording HDF5) into ``out_path``.

    Chunks of ``chunk_size`` frames are written as they finish to the folder
    ``<out_path>.parts`` (each chunk file atomically); a restarted run skips the
    chunks found there (if the configuration matches) and ends with the same file
    as an uninterrupted run.  The output appears atomically when all chunks are
    done and the parts folder is removed.  ``progress(n_frames)`` is called per chunk.
    Returns a summary: frames, corrected, flagged, frames_per_s, seconds, recordings.
    """
    import hashlib
    import json
    import time
    from pathlib import Path

    from .h5io import atomic_h5, atomic_write_text, set_attrs, write_dataset
    from .recording import read_recordings

    in_path, out_path = Path(in_path), Path(out_path)
    recs = read_recordings(in_path)
    for name, rec in recs.items():
        if rec.length_unit != corrector.unit:
            raise ValueError(f"{in_path}:{name}: lengths in {rec.length_unit}, the corrector uses "
                             f"{corrector.unit} (choose --robot/--unit to match)")
    digest = hashlib.sha256(in_path.read_bytes()).hexdigest()
    run = dict(input=str(in_path.resolve()), sha256=digest, chunk_size=int(chunk_size), mode=mode,
               **corrector.config)
    parts = out_path.with_name(out_path.name + ".parts")
    if parts.exists():
        try:
            same = json.loads((parts / "run.json").read_text()) == json.loads(json.dumps(run))
        except (OSError, ValueError):
            same = False
        if not same:  # parts of another run: start over
            shutil.rmtree(parts)
    parts.mkdir(parents=True, exist_ok=True)
    atomic_write_text(parts / "run.json", json.dumps(run))

    t0 = time.perf_counter()
    solved = 0
    results = {}
    for name, rec in recs.items():
        n = len(rec)
        chunks = []
        prev = None
        for k, start in enumerate(range(0, n, chunk_size)):
            path = _chunk_path(parts, name, k)
            if path.exists():
                res = _read_chunk(path)
            else:
                if _stop_after is not None and solved >= _stop_after:
                    raise KeyboardInterrupt(f"stopped after {solved} chunks (test hook)")
                sl = slice(start, min(start + chunk_size, n))
                res = corrector.correct(rec.positions[sl], rec.alpha[sl], rec.eps[sl], mode=mode, previous=prev)
                _write_chunk(path, res)
                solved += 1
            chunks.append(res)
            prev = res
            if progress is not None:
                progress(len(res))
        results[name] = (CorrectionResult.concatenate(chunks) if chunks else None, rec)
    seconds = time.perf_counter() - t0

    with atomic_h5(out_path) as f:
        set_attrs(f, dict(schema="geckoopt.correction", source=str(in_path), **_cfg_attrs(corrector),
                          status_names=list(STATUS_NAMES), chunk_size=int(chunk_size), mode=mode))
        write_dataset(f, "status_names", np.array(STATUS_NAMES, dtype="S"), unit="1")
        for name, (res, rec) in results.items():
            g = f.create_group(name)
            set_attrs(g, dict(schema="geckoopt.correction", source=str(rec.source), robot=rec.robot,
                              length_unit=corrector.unit, frames=len(rec), q1=float(rec.q1),
                              q2=float(rec.q2), c1=float(rec.c1), **_cfg_attrs(corrector),
                              status_names=list(STATUS_NAMES),
                              flag_names=json.dumps({str(k): v for k, v in FLAG_NAMES.items()})))
            write_dataset(g, "time", rec.time, unit="s")
            if res is None:
                res = CorrectionResult(**{k: np.zeros((0,) + s) for k, s in _SHAPES.items()}, m=np.zeros((0, 8)))
            for k in CorrectionResult.FIELDS:
                data = np.asarray(getattr(res, k)).astype(_OUT_DTYPES.get(k, np.float64))
                write_dataset(g, k, data, unit=_OUT_UNITS[k] or corrector.unit, doc=_OUT_DOC[k])
    shutil.rmtree(parts, ignore_errors=True)
    frames = sum(len(r) for r, _ in results.values() if r is not None)
    corrected = sum(int(r.corrected.sum()) for r, _ in results.values() if r is not None)
    return dict(frames=frames, corrected=corrected, flagged=frames - corrected,
                frames_per_s=frames / seconds if seconds > 0 else float("inf"), seconds=seconds,
                recordings=len(results))


_SHAPES = dict(alpha=(5,), eps=(), p1=(2,), beta=(5,), markers=(6, 2), sigma=(), objective=(),
               status=(), iterations=(), flags=())


def _cfg_attrs(corrector: Corrector) -> dict:
    c = corrector.config
    return dict(form=c["form"], solver=c["solver"], w_x=c["w_x"], w_alpha=c["w_alpha"], w_eps=c["w_eps"],
                w_x_unit=f"1/{corrector.unit}", w_alpha_unit="1/deg", w_eps_unit="1/deg",
                lengths=np.asarray(c["lengths"]), max_iter=c["max_iter"], rank_tol=c["rank_tol"])


def read_corrections(path) -> dict[str, CorrectionResult]:
    """The correction groups of an output file of :func:`correct_file`, name -> result."""
    import h5py
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Group) and obj.attrs.get("schema") == "geckoopt.correction":
                out[name] = CorrectionResult(**{k: obj[k][()] for k in CorrectionResult.FIELDS},
                                             m=np.full((obj["status"].shape[0], _NM), np.nan))
        f.visititems(visit)
    return out
