"""Stress-minimising pose simulation (MODEL.md §3) and gait simulation (MODEL.md §4).

Given the previous pose and a reference (α_ref, f), the next pose x = [α, ℓ, ε, p1]
minimises the inner stress

    J(x) = f_l·‖ℓ − ℓ_nom‖ + f_o·‖φ_fixed(x) − φ_fixed(x_prev)‖ + f_a·‖α − α_ref‖

subject to: every foot fixed in the new reference stays where it was in the previous
pose (feet positions by equations (18)-(29)), ℓ ∈ [0.9, 1.1]·ℓ_nom and α ∈ α_ref ± 100°.
J is in the paper's units: angles in degrees, lengths in the robot's unit (cm).

Formulation
-----------
``form='paper'`` (default) keeps the sums of Euclidean norms; ``form='squared'``
minimises the weighted sum of squared norms instead (a different, smooth model).

All three residuals are affine in x = [α (rad), ℓ, ε (rad), p1] (φ of MODEL.md §2 is
affine in α and ε); only the fixed-feet equalities are nonlinear.  The default solver
``'socp'`` exploits that: sequential conic programming (geckoopt.conic_sqp) keeps every
norm exact as a second-order cone (the epigraph t_k ≥ ‖r_k‖, convex, so no smoothing is
needed) and linearises only the feet equalities; Clarabel solves each subproblem and its
cone duals certify the KKT conditions of the non-smooth problem.  The nonlinear part is
one CasADi Function (feet, Jacobian, Hessian of yᵀ·feet) built once per process.
Exact J = 0 cases (the reference fits the fixed feet) are placed in closed form.  The
iteration starts from the better (lower J after projection onto the feet constraints) of
the previous pose and the reference pose rigidly placed on the fixed feet.
Fast path (``fast_path=True``, the default with 'socp'): before the conic route a step
tries Newton's method on the KKT equations of a guessed held set and active bounds
(geckoopt.held_set_newton), accepted only with its numerical certificate (subgradient,
multiplier signs, second-order condition); the guess comes from the ``hint`` (in a gait:
the previous step of the same fixation, else the last step, whose held set serves its
mirror image).  ``StepResult.route`` says which route answered ('held_set', 'socp',
'closed_form').  The fast path runs compiled C (geckoopt.held_set_newton.native_library,
built once per machine and cached by geckoopt.compiled), else numpy with the same results.
``PoseSimulator.fast_attempts`` (default 1) start guesses are tried before the conic route:
with 3 the benchmark certifies 85 % of the steps instead of 73 % (mean time 2.8 instead of
3.7 ms per pose), but 2 of its 200 steps (weights 89/10/5.9) then certify a different local
minimum of the non-convex problem with a J 22 % above the conic route's, so the default
keeps the one guess that never did.
``PoseSimulator.step_batch`` and ``simulate_gaits`` solve independent problems in lock
step (one mapped CasADi call per round for all unfinished problems, one Clarabel solve
per problem) with the same answers as ``step``; geckoopt.sweep uses them.

The alternatives ``'ipopt'``, ``'sqpmethod'`` (qrqp) and ``'fatrop'`` solve smooth
CasADi NLPs instead: for the paper form an enumeration of the "held" sets of terms fixed
at zero by equalities, with a KKT certificate (the first implementation; slower, and it
found no certified optimum on a few problems, see benchmarks/RESULTS.md).

For the nlpsol routes one NLP is built per fixation pattern (at most 16, built lazily and
shared by every simulator of the process), so that free feet contribute no constraint
rows at all (degenerate rows upset active-set QP solvers).  Everything else is a parameter of the
solver Function: previous feet positions and orientations, reference angles, weights,
nominal lengths; bounds are inputs too.  Each solve starts from the previous pose.

Failure policy
--------------
Every step reports its ``SolveStatus`` (geckoopt.solvers), iterations, the maximum
constraint violation and J.  With ``strict=True`` (the default) a solve that did not
converge raises ``SolveError``; with ``strict=False`` the result is returned with
``status.ok == False`` and the caller must check it (GaitResult.ok, SweepResult.converged).
"""
from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import kinematics
from .gait import reference_sequence
from .pose import Pose
from .robot import FOOT_MARKER, MIRROR_FEET, OM, Robot, get_robot, get_weights
from .solvers import CONVERGED, FAILED, SolveError, SolveStatus, build_nlpsol, classify

__all__ = ["PoseSimulator", "StepResult", "GaitResult", "simulate_gait", "simulate_gaits", "cycle_motion", "SOLVERS",
           "stress", "DEFAULT_SOLVER", "FORMS", "ELL_RANGE", "ALPHA_WINDOW_DEG", "FAST_PATH_DEFAULT"]

DEFAULT_SOLVER = "socp"
"""Default solver, chosen by benchmarks/pose_simulation.py (see benchmarks/RESULTS.md)."""
SOLVERS = ("socp", "ipopt", "sqpmethod", "fatrop")
"""'socp': sequential conic programming (geckoopt.conic_sqp, Clarabel subproblems) on the
exact sums of norms; the others: CasADi nlpsol on smooth held-set subproblems."""
FORMS = ("paper", "squared")
ELL_RANGE = (0.9, 1.1)
"""Bounds of the limb lengths relative to the nominal lengths (MODEL.md §3)."""
ALPHA_WINDOW_DEG = 100.0
"""Half width of the window of α around α_ref (deg)."""
FAST_PATH_DEFAULT = True
"""PoseSimulator(fast_path=None) default: try the certified held-set KKT Newton
(geckoopt.held_set_newton) before the conic route (solver 'socp', paper form)."""

_DEG = 180.0 / np.pi
_RAD = np.pi / 180.0
_FOOT_ROWS = np.array(FOOT_MARKER)
_NO_BOUND_LO, _NO_BOUND_HI = np.full(3, -np.inf), np.full(3, np.inf)
_UNIT_WEIGHTS = (1.0, 1.0, 1.0)
_NX = 13  # α(5, rad), ℓ(5), ε (rad), p1(2)
_NP = 25  # prev feet (8), prev φ (4, rad), α_ref (5, rad), weights (3), ℓ_nom (5)

# tolerances of the convergence check of a batch solve (no per-instance stats there)
_FEAS_TOL = 1e-8
_KKT_TOL = 1e-6

_SOLVER_OPTIONS = {
    # the epigraph optimum often sits at a cone apex (t_k = ‖r_k‖ = 0): keep ipopt from
    # stopping early on "acceptable" and let it use the exact Hessian
    "ipopt": {"ipopt": {"tol": 1e-10, "acceptable_iter": 0, "max_iter": 100, "constr_viol_tol": 1e-10,
                        "bound_relax_factor": 0.0}},
    "sqpmethod": {"max_iter": 60, "tol_pr": 1e-10, "tol_du": 1e-9, "min_step_size": 1e-14,
                  "convexify_strategy": "regularize"},
    "fatrop": {},
}


def _residuals(x, p, pattern):
    """The three residual vectors r_l (length unit), r_o (deg), r_a (deg) of J, and the
    fixed-feet constraint rows, as SX of the state x and parameters p."""
    a, l, e, p1 = x[0:5], x[5:10], x[10], x[11:13]
    prev_feet, prev_phi, aref, lnom = p[0:8], p[8:12], p[12:17], p[20:25]
    P = kinematics.marker_positions_sx(a, l, e, p1)
    phi = kinematics.foot_orientations_sx(a, e)
    fixed = [k for k in range(4) if pattern[k]]
    g_feet = [P[:, FOOT_MARKER[k]] - prev_feet[2 * k:2 * k + 2] for k in fixed]
    r_l = l - lnom
    r_o = ca.vertcat(*[(phi[k] - prev_phi[k]) * _DEG for k in fixed]) if fixed else ca.SX(0, 1)
    r_a = (a - aref) * _DEG
    return (r_l, r_o, r_a), (ca.vertcat(*g_feet) if g_feet else ca.SX(0, 1))


GROUPS = ("l", "a", "o")
"""The three terms of J: lengths, angles, orientations of fixed feet (weights f_l, f_a, f_o)."""
_W_INDEX = {"l": 0, "o": 1, "a": 2}


@dataclass(frozen=True)
class _Problem:
    """One smooth NLP: a fixation pattern, a form, and (paper form) the set Z of terms
    held at zero by linear equalities r_k = 0 (the others enter as f_k·‖r_k‖)."""

    pattern: tuple
    form: str
    zero: tuple
    nlp: dict
    n_feet_rows: int
    group_rows: dict       # group in Z -> slice of its equality rows in g
    residuals: ca.Function  # (x, p) -> (r_l, r_a, r_o)
    jac: ca.Function        # (x, p) -> d[r_l; r_a; r_o]/dx (constant: the residuals are linear)


@functools.lru_cache(maxsize=None)
def _problem(pattern: tuple, form: str, zero: tuple = ()) -> _Problem:
    xs = ca.SX.sym("x", _NX)
    ps = ca.SX.sym("p", _NP)
    w = ps[17:20]
    (r_l, r_o, r_a), g_feet = _residuals(xs, ps, pattern)
    r = {"l": r_l, "a": r_a, "o": r_o}
    groups = [k for k in GROUPS if r[k].numel()]
    if form == "paper":
        f = sum(w[_W_INDEX[k]] * ca.norm_2(r[k]) for k in groups if k not in zero)
        rows, g, n = {}, [g_feet], g_feet.numel()
        for k in zero:
            rows[k] = slice(n, n + r[k].numel())
            g.append(r[k])
            n += r[k].numel()
        g = ca.vertcat(*g)
    elif form == "squared":
        f = sum(w[_W_INDEX[k]] * ca.sumsqr(r[k]) for k in groups)
        g, rows = g_feet, {}
    else:
        raise ValueError(f"form must be one of {FORMS}, got {form!r}")
    f = f if isinstance(f, ca.SX) else ca.SX(f)
    rr = ca.vertcat(r_l, r_a, r_o)
    return _Problem(pattern, form, zero, {"x": xs, "p": ps, "f": f, "g": g}, g_feet.numel(), rows,
                    ca.Function("residuals", [xs, ps], [r_l, r_a, r_o]),
                    ca.Function("residual_jac", [xs, ps], [ca.jacobian(rr, xs)]))


_BUILD_LOCK = threading.Lock()


@functools.lru_cache(maxsize=None)
def _solver(pattern: tuple, form: str, solver: str, options_key: tuple = (), zero: tuple = ()) -> ca.Function:
    """The solver Function of one smooth subproblem, built once per process."""
    prob = _problem(pattern, form, zero)
    opts = dict(_SOLVER_OPTIONS.get(solver, {}))
    if options_key:
        from .solvers import _merge
        opts = _merge(opts, _unfreeze(options_key))
    name = f"pose_{form}_{''.join(map(str, pattern))}_{''.join(zero) or 'none'}_{solver}"
    with _BUILD_LOCK:
        return build_nlpsol(name, prob.nlp, solver, opts)


def _freeze(d):
    return tuple(sorted((k, _freeze(v) if isinstance(v, dict) else v) for k, v in d.items()))


def _unfreeze(t):
    return {k: _unfreeze(v) if isinstance(v, tuple) and v and isinstance(v[0], tuple) else v for k, v in t}


# ------------------------------------------------------------------ conic route ('socp')
@functools.lru_cache(maxsize=None)
def _feet_function() -> ca.Function:
    """x (13) , y (8) -> feet [FL, FR, RL, RR] (8), their Jacobian (8×13) and the Hessian
    of yᵀ·feet (13×13): everything nonlinear of the pose simulation, built once."""
    xs = ca.SX.sym("x", _NX)
    ys = ca.SX.sym("y", 8)
    P = kinematics.marker_positions_sx(xs[0:5], xs[5:10], xs[10], xs[11:13])
    feet = ca.vertcat(*[P[:, FOOT_MARKER[k]] for k in range(4)])
    H = ca.hessian(ca.dot(ys, feet), xs)[0]
    # one dense output per Function: the Python call overhead, not the arithmetic, dominates
    cj = ca.densify(ca.horzcat(feet, ca.jacobian(feet, xs)))
    return (ca.Function("feet_c_J", [xs], [cj]),
            ca.Function("feet_c_J_H", [xs, ys], [ca.vertcat(cj, ca.horzcat(ca.SX.zeros(13, 1), ca.densify(H)))]))


@functools.lru_cache(maxsize=None)
def _orientation_map():
    """φ (rad) = M·α + ε + φ0 (MODEL.md §2 is affine in α and ε): (M (4×5), φ0 (4,))."""
    f = kinematics.FOOT_ORIENTATIONS
    phi0 = np.array(f(np.zeros(5), 0.0)).reshape(-1)
    M = np.stack([np.array(f(np.eye(5)[i], 0.0)).reshape(-1) - phi0 for i in range(5)], axis=1)
    return M, phi0


@functools.lru_cache(maxsize=None)
def _term_matrices(pattern):
    """The constant parts of _terms for a fixation: (A_l, A_a, A_o or None, fixed feet,
    φ0 of the fixed feet), read-only arrays shared by every call."""
    M, phi0 = _orientation_map()
    fixed = np.array([k for k in range(4) if pattern[k]], dtype=int)
    Z5 = np.zeros((5, 5))
    A_l = np.hstack([Z5, np.eye(5), np.zeros((5, 3))])
    A_a = _DEG * np.hstack([np.eye(5), Z5, np.zeros((5, 3))])
    A_o = None
    if fixed.size:
        A_o = _DEG * np.hstack([M[fixed], np.zeros((fixed.size, 5)), np.ones((fixed.size, 1)),
                                np.zeros((fixed.size, 2))])
    out = (A_l, A_a, A_o, fixed, phi0[fixed])
    for a in out:
        if a is not None:
            a.setflags(write=False)
    return out


def _terms(pattern, p, w):
    """The terms (w_k, A_k, b_k) of J with r_k = A_k x − b_k: lengths, fixed feet's
    orientations (deg), angles (deg); x = [α (rad), ℓ, ε (rad), p1]."""
    A_l, A_a, A_o, fixed, phi0 = _term_matrices(tuple(pattern))
    terms = {}
    if w[0] > 0:
        terms["l"] = (w[0], A_l, p[20:25])
    if w[2] > 0:
        terms["a"] = (w[2], A_a, _DEG * p[12:17])
    if A_o is not None and w[1] > 0:
        terms["o"] = (w[1], A_o, _DEG * (p[8:12][fixed] - phi0))
    return terms


# step limit per iteration (rad for α and ε, length unit for ℓ and p1): keeps the first
# steps, taken before any curvature is known, in the region where the linearisation holds
_DELTA = np.r_[np.full(5, 0.5), np.full(5, np.inf), 0.5, 5.0, 5.0]


def _start_residual(pattern, x, p):
    """Largest entry of the three residuals of J at x (unweighted: J = 0 iff it is 0)."""
    return max(float(abs(A @ x - b).max()) for _, A, b in _terms(pattern, p, _UNIT_WEIGHTS).values())


def _objective(x, terms, squared):
    """J of MODEL.md §3 from the affine residuals (terms of ``_terms``)."""
    v = 0.0
    for w, A, b in terms.values():
        r = A @ x - b
        v += w * (r @ r if squared else np.sqrt(r @ r))
    return float(v)


def _vanishing(terms, x):
    """The terms of J that vanish at x."""
    out = []
    for k in GROUPS:
        if k in terms:
            r = terms[k][1] @ x - terms[k][2]
            if math.sqrt(r @ r) <= 1e-7:
                out.append(k)
    return tuple(out)


def _active_bounds(x, lbx, ubx, tol=1e-9):
    """The bounds x sits on (to ``tol`` relative): tuple of (index, 'lb'/'ub')."""
    out = []
    for i in range(x.size):
        if np.isfinite(lbx[i]) and x[i] <= lbx[i] + tol * max(1.0, abs(lbx[i])):
            out.append((i, "lb"))
        elif np.isfinite(ubx[i]) and x[i] >= ubx[i] - tol * max(1.0, abs(ubx[i])):
            out.append((i, "ub"))
    return tuple(out)


_ORIGIN = np.zeros(3)   # ε = 0, p1 = 0


def _body_feet(alpha_rad, ell, feet=None):
    """Feet (4, 2) of the shape (α (rad), ℓ) at ε = 0, p1 = 0 (only the ``feet`` indices, if
    given), by the buffered one-pose kinematics."""
    m = kinematics.markers_state(np.concatenate([alpha_rad, ell, _ORIGIN]))
    return m[_FOOT_ROWS if feet is None else _FOOT_ROWS[feet]]     # fancy index: a copy


def _hint_for(hint, pattern):
    """The fast path's guess from the StepResult ``hint`` of an earlier step: with the same
    fixation its (α (rad), ℓ, held set, active bounds); with the mirror-image fixation
    (left and right swapped, robot.MIRROR_FEET: the other step of a gait cycle) only its
    held set, (None, None, held, ()) (its shape and bounds mirrored certified less often
    than the reference shape on the benchmark poses); None when the hint does not fit."""
    if hint is None or hint.route == "closed_form" or not hint.ok:
        return None
    fix = tuple(int(v) for v in hint.pose.fix)
    if fix == tuple(pattern):
        return np.radians(hint.pose.alpha), np.asarray(hint.pose.ell, float), hint.zero, hint.bounds
    if tuple(fix[j] for j in MIRROR_FEET) == tuple(pattern):
        return None, None, hint.zero, ()
    return None


_MAP_SIZES = (1, 2, 4, 8, 16, 32, 64, 128, 256)


@functools.lru_cache(maxsize=None)
def _mapped_feet(size: int) -> ca.Function:
    """_feet_function()[1] mapped over ``size`` columns (built once per size)."""
    return _feet_function()[1].map(size)


def _batch_evaluator(metas):
    """evaluate(indices, requests) for ConicSQP.solve_batch: the feet, their Jacobian and
    the Hessian of yᵀ·feet of all requests in one mapped call (padded to a cached size;
    a request without multipliers gets y = 0 and no Hessian)."""
    def evaluate(indices, requests):
        out = []
        for lo in range(0, len(requests), _MAP_SIZES[-1]):
            chunk = requests[lo:lo + _MAP_SIZES[-1]]
            size = next(m for m in _MAP_SIZES if m >= len(chunk))
            X = np.zeros((_NX, size))
            Y = np.zeros((8, size))
            for j, (i, (x, y)) in enumerate(zip(indices[lo:lo + len(chunk)], chunk)):
                X[:, j] = x
                if y is not None:
                    Y[metas[i][1], j] = y
            X[:, len(chunk):] = X[:, :1]
            R = np.array(_mapped_feet(size)(X, Y).nonzeros()).reshape(size * 14, 21).T
            for j, (i, (x, y)) in enumerate(zip(indices[lo:lo + len(chunk)], chunk)):
                _, rows, target = metas[i]
                blk = R[:, 14 * j:14 * j + 14]
                out.append((blk[rows, 0] - target, blk[rows, 1:], None if y is None else blk[8:, 1:]))
        return out
    return evaluate


# ------------------------------------------------------------------ the stress J
def stress(pose: Pose, prev: Pose, alpha_ref_deg, fix, weights="schiller2020", ell_nom=None,
           form: str = "paper") -> float:
    """J of MODEL.md §3 for ``pose`` following ``prev`` with reference (α_ref, fix); numpy."""
    f_l, f_o, f_a = get_weights(weights)
    ell_nom = np.asarray(prev.ell if ell_nom is None else ell_nom, dtype=float)
    fixed = np.asarray(fix).astype(bool)
    r_l = pose.ell - ell_nom
    r_o = (pose.foot_orientations - prev.foot_orientations)[fixed]
    r_a = pose.alpha - np.asarray(alpha_ref_deg, dtype=float)
    if form == "squared":
        return float(f_l * r_l @ r_l + f_o * r_o @ r_o + f_a * r_a @ r_a)
    return float(f_l * np.linalg.norm(r_l) + f_o * np.linalg.norm(r_o) + f_a * np.linalg.norm(r_a))


# ------------------------------------------------------------------ results
@dataclass(frozen=True)
class StepResult:
    """One simulated pose.

    pose: the new Pose (fix = the new fixation); stress: J at the solution (paper units,
    original non-smooth J for form='paper'); status: SolveStatus; iterations; residual:
    max violation of the constraints and bounds (length unit); zero: the terms of J
    that vanish at the solution.
    """

    pose: Pose
    stress: float
    status: SolveStatus
    iterations: int
    residual: float
    zero: tuple = ()
    """Terms of J that vanish at the solution ('l', 'a', 'o'; paper form)."""
    route: str = "socp"
    """How it was solved: 'held_set' (certified KKT Newton fast path), 'socp', 'closed_form'
    (J = 0), or the nlpsol solver's name."""
    bounds: tuple = ()
    """Active bounds at the solution: (index into x, 'lb'/'ub') (solver 'socp')."""

    @property
    def ok(self) -> bool:
        return self.status.ok


class PoseSimulator:
    """The pose simulation of MODEL.md §3, built once and called for every pose.

    robot: name ('vS11', 'v40') or Robot; weights: a name of robot.WEIGHT_SETS or
    (f_l, f_o, f_a); solver: 'socp' (sequential conic programming, the default), 'ipopt',
    'sqpmethod' (with qrqp) or 'fatrop';
    form: 'paper' (sum of norms) or 'squared'; strict: raise SolveError on a failed
    solve (default) or return flagged results; solver_options: for 'socp' keyword
    arguments of geckoopt.conic_sqp.ConicSQP (max_iter, feas_tol, ...), else merged into
    the nlpsol options; fast_path: try the certified held-set Newton first (solver 'socp',
    paper form; default FAST_PATH_DEFAULT; it ignores solver_options).  The CasADi solvers are shared between simulators with the same
    (form, solver, solver_options).

    With the nlpsol solvers the paper form is solved by an active set over the three terms: a term
    whose residual vanishes at the optimum (say ℓ = ℓ_nom) is held at zero by linear
    equalities, the others enter as smooth norms f_k·‖r_k‖.  The set is right when
    every free term's residual is non-zero and every held term's multiplier λ_k
    satisfies ‖λ_k‖ ≤ f_k (its subgradient condition); otherwise the set is updated
    and the smooth subproblem solved again from the last point.  The final point is a
    KKT point of the original non-smooth problem.  The starting set is the set of
    terms that vanish at the start point (deterministic, no hidden state).
    """

    max_subproblems = 8

    def __init__(self, robot="vS11", weights="schiller2020", solver: str | None = None,
                 form: str = "paper", strict: bool = True, solver_options: dict | None = None,
                 fast_path: bool | None = None):
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        self.robot: Robot = robot if isinstance(robot, Robot) else get_robot(robot)
        self.weights = get_weights(weights)
        self.solver = DEFAULT_SOLVER if solver is None else solver
        self.form = form
        self.strict = strict
        self._opts_key = _freeze(solver_options or {})
        self.ell_nom = self.robot.lengths
        self._ell_lb, self._ell_ub = ELL_RANGE[0] * self.ell_nom, ELL_RANGE[1] * self.ell_nom
        if self.solver == "socp":
            from .conic_sqp import ConicSQP
            self._conic = ConicSQP(delta=_DELTA, **(solver_options or {}))
        else:
            self._get((0, 1, 1, 0), ())  # fail early on a bad solver name; the rest lazily
        self.fast_path = (FAST_PATH_DEFAULT if fast_path is None else bool(fast_path)) \
            and self.solver == "socp" and self.form == "paper"
        self._kkt = None

    def __repr__(self):
        return (f"PoseSimulator(robot={self.robot.name!r}, weights={self.weights}, "
                f"solver={self.solver!r}, form={self.form!r}, strict={self.strict})")

    def _get(self, pattern, zero=()):
        return _solver(tuple(int(v) for v in pattern), self.form, self.solver, self._opts_key, zero)

    def initial_pose(self, alpha_ref_deg, fix, eps_deg: float = 90.0, p1=(0.0, 0.0)) -> Pose:
        """The first pose of a gait: forward kinematics of the reference, nominal lengths."""
        return Pose(alpha_ref_deg, self.ell_nom, eps_deg, p1, fix)

    # ---- inputs
    def _inputs(self, prev: Pose, alpha_ref_deg, fix, weights, x0: Pose | None, geo=None):
        fixv = np.asarray(fix).reshape(-1)
        pattern = tuple(int(v) for v in fixv)
        if len(pattern) != 4 or any(v not in (0, 1) for v in pattern) or np.any(fixv != np.asarray(pattern)):
            raise ValueError(f"fix must be 4 flags 0/1 for FL, FR, RL, RR, got {fix!r}")
        aref = np.asarray(alpha_ref_deg, dtype=float).reshape(-1)
        if aref.shape != (5,) or not np.all(np.isfinite(aref)):
            raise ValueError(f"alpha_ref_deg needs 5 finite angles (deg), got {alpha_ref_deg!r}")
        w = self.weights if weights is None else get_weights(weights)
        if geo is None:
            # cached on the Pose (a gait's previous pose has them from its own step); the
            # same bits as the batched kinematics of step_batch
            feet, phi = prev.feet, prev.foot_orientations
        else:
            feet, phi = geo[:2]
        aref_rad = np.radians(aref)
        p = np.concatenate([np.reshape(feet, -1), np.radians(phi), aref_rad, w, self.ell_nom])
        start = prev if x0 is None else x0
        xs0 = np.concatenate([np.radians(start.alpha), start.ell, [np.radians(start.eps)], start.p1])
        win = np.radians(aref - ALPHA_WINDOW_DEG), np.radians(aref + ALPHA_WINDOW_DEG)
        lbx = np.concatenate([win[0], self._ell_lb, _NO_BOUND_LO])
        ubx = np.concatenate([win[1], self._ell_ub, _NO_BOUND_HI])
        return pattern, aref, w, p, np.clip(xs0, lbx, ubx), lbx, ubx

    def _pose(self, xs, pattern):
        return Pose(np.degrees(xs[0:5]), xs[5:10], np.degrees(xs[10]), xs[11:13], pattern)

    # ---- one pose
    def step(self, prev: Pose, alpha_ref_deg, fix, weights=None, x0: Pose | None = None,
             strict: bool | None = None, zero_hint: tuple | None = None,
             hint: "StepResult | None" = None) -> StepResult:
        """The pose after ``prev`` for the reference α_ref (deg) and fixation ``fix``.

        weights: override this simulator's weights for the call; x0: start point
        (default: ``prev``, the warm start of a gait); zero_hint: the starting set of
        vanishing terms (e.g. ``result.zero`` of the step two poses earlier in a gait;
        it changes the work, not the answer's optimality conditions).  hint: the StepResult
        of the previous step of the same fixation in a gait (or of the mirrored one) for the
        fast path (its held set, active bounds and shape seed the KKT Newton).  Raises
        SolveError on a failed solve unless strict=False (then check ``result.ok``).
        """
        pattern, aref, w, p, xs, lbx, ubx = self._inputs(prev, alpha_ref_deg, fix, weights, x0)
        if self.solver == "socp":
            fast = self._fast(pattern, xs, p, lbx, ubx, w, hint)
            if fast is not None:
                return self._result(prev, pattern, aref, w, p, lbx, ubx, *fast[:4], strict, route="held_set",
                                    bounds=fast[4])
            xs, status, its, zero = self._socp(pattern, xs, p, lbx, ubx, w)
        elif self.form == "squared":
            xs, status, its = self._solve(pattern, (), xs, p, lbx, ubx)[0:3]
            zero = ()
        else:
            xs, status, its, zero = self._active_set(pattern, xs, p, lbx, ubx, w, zero_hint)
        return self._result(prev, pattern, aref, w, p, lbx, ubx, xs, status, its, zero, strict)

    def _result(self, prev, pattern, aref, w, p, lbx, ubx, xs, status, its, zero, strict, feet=None,
                route=None, bounds=None) -> StepResult:
        """The StepResult of a solve: pose, residual check, J (as ``stress``, from the affine
        residuals); raises on failure if strict."""
        pose = self._pose(xs, pattern)
        residual = self._violation(pattern, xs, p, lbx, ubx, pose.markers if feet is None else feet)
        if status.ok and residual > 1e-7:
            status = SolveStatus(FAILED, f"constraint residual {residual:.1e}", its)
        J = 0.0 if status.solver_status.startswith("J = 0") else \
            _objective(xs, _terms(pattern, p, w), self.form == "squared")
        if route is None:
            route = "closed_form" if status.solver_status.startswith("J = 0") else self.solver
        if bounds is None:
            bounds = _active_bounds(xs, lbx, ubx)
        res = StepResult(pose, J, status, its, residual, zero, route, bounds)
        if not res.ok and (self.strict if strict is None else strict):
            raise SolveError(f"pose simulation (fix={list(pattern)}, α_ref={np.round(aref, 3).tolist()} deg)",
                             res.status)
        return res

    def step_batch(self, prevs, alpha_refs_deg, fixes, weights=None, strict: bool | None = None,
                   hints=None) -> list:
        """Independent steps solved side by side: the same answers as ``step`` for each
        (prev, α_ref, fix) (the same iteration, problem by problem), but the nonlinear
        evaluations of all unfinished problems are made in one mapped CasADi call per round,
        which removes most of the per-call overhead (solver 'socp'; the nlpsol solvers loop
        over ``step``).  ``weights``: None, one set, or one set per problem.  Every problem
        keeps its own status; with strict (the default of the simulator) the first failed
        problem raises SolveError after all are solved, else check ``result.ok``.  hints:
        None or one ``step`` hint per problem (the fast path runs problem by problem, as in
        ``step``; the problems it does not certify go to the lock-step conic route)."""
        n = len(prevs)
        hints = [None] * n if hints is None else list(hints)
        if len(hints) != n:
            raise ValueError(f"hints: None or {n} hints, got {len(hints)}")
        arefs = np.asarray(alpha_refs_deg, dtype=float).reshape(n, 5)
        fixes = np.broadcast_to(np.asarray(fixes), (n, 4))
        if weights is None or (len(weights) == 3 and not isinstance(weights, str)
                               and all(isinstance(v, (int, float, np.number)) for v in weights)) \
                or isinstance(weights, str):
            weights = [weights] * n
        if len(weights) != n:
            raise ValueError(f"weights: one set or {n} sets, got {len(weights)}")
        if self.solver != "socp":
            return [self.step(pr, a, f, w, strict=strict, zero_hint=None if h is None else h.zero)
                    for pr, a, f, w, h in zip(prevs, arefs, fixes, weights, hints)]
        # the kinematics of all problems in four vectorised calls (a CasADi call per pose
        # and quantity cost more than the solve itself)
        PA = np.array([pr.alpha for pr in prevs])
        PE = np.array([pr.eps for pr in prevs])
        feet = kinematics.markers(PA, np.array([pr.ell for pr in prevs]), PE,
                                  np.array([pr.p1 for pr in prevs])).reshape(n, 6, 2)[:, list(FOOT_MARKER)]
        phi = kinematics.foot_orientations(PA, PE).reshape(n, 4)
        aref_p = np.degrees(np.radians(arefs))   # α_ref as ``step`` recovers it from p: the same bits
        body = kinematics.markers(aref_p, np.broadcast_to(self.ell_nom, (n, 5)), np.zeros(n)).reshape(
            n, 6, 2)[:, list(FOOT_MARKER)]
        phi0 = kinematics.foot_orientations(aref_p, np.zeros(n)).reshape(n, 4)
        geos = [(feet[i], phi[i], body[i], phi0[i]) for i in range(n)]
        setups, out = [], [None] * n
        for i in range(n):
            setups.append(self._inputs(prevs[i], arefs[i], fixes[i], weights[i], None, geos[i]))
        problems, metas, index = [], [], []
        routes = [None] * n
        for i, (pattern, aref, w, p, xs, lbx, ubx) in enumerate(setups):
            fast = self._fast(pattern, xs, p, lbx, ubx, w, hints[i])
            if fast is not None:
                out[i], routes[i] = fast[:4], ("held_set", fast[4])
                continue
            prob = self._socp_problem(pattern, xs, p, lbx, ubx, w, geos[i])
            if not isinstance(prob[0], dict):       # J = 0 in closed form
                out[i] = prob
            else:
                problems.append(prob[0])
                metas.append(prob[1])
                index.append(i)
        if problems:
            evaluate = _batch_evaluator(metas)
            for i, res, (terms, rows, target) in zip(index, self._conic.solve_batch(problems, evaluate), metas):
                out[i] = (res.x, res.status, res.status.iterations, _vanishing(terms, res.x))
        X = np.array([o[0] for o in out])
        new_feet = kinematics.markers(np.degrees(X[:, 0:5]), X[:, 5:10], np.degrees(X[:, 10]), X[:, 11:13]).reshape(n, 6, 2)
        results = [self._result(prevs[i], *setups[i][:4], *setups[i][5:], *out[i], strict=False, feet=new_feet[i],
                                **({} if routes[i] is None else dict(route=routes[i][0], bounds=routes[i][1])))
                   for i in range(n)]
        if self.strict if strict is None else strict:
            for res, (pattern, aref, *_) in zip(results, setups):
                if not res.ok:
                    raise SolveError(f"pose simulation (fix={list(pattern)}, α_ref={np.round(aref, 3).tolist()} deg)",
                                     res.status)
        return results

    def _fast(self, pattern, xs, p, lbx, ubx, w, hint):
        """The fast path (geckoopt.held_set_newton): KKT Newton on a guessed held set and
        active bounds, from the hinted shape (or the reference) rigidly placed on the fixed
        feet; (x, status, evaluations, zero, bounds) of a certified point, or None (then the
        conic route solves the step; so it does for J = 0 cases and without fixed feet)."""
        if not self.fast_path or not any(pattern) or self._maybe_zero_stress(pattern, xs, p, lbx, ubx):
            return None
        from .held_set_newton import KKTEvaluator, solve_held_set
        if self._kkt is None:
            # the compiled library when there is one (cached per machine), else numpy
            self._kkt = KKTEvaluator()
        terms = _terms(pattern, p, w)
        n0 = self._kkt.calls
        out = None
        for a, ell, held, bounds in self._guesses(pattern, p, terms, hint):
            x0 = self._placed(pattern, p, a, ell, xs[10])
            # 60 evaluations: 99 % of the certified benchmark steps need fewer, failed
            # attempts ran to hundreds
            out = solve_held_set(p, pattern, terms, x0, lbx, ubx, held, self._kkt, bounds=bounds, max_evals=60)
            if out is not None:
                break
        if out is None:
            return None
        x, held, bounds, _ = out
        its = self._kkt.calls - n0
        zero = _vanishing(terms, x)
        status = SolveStatus(CONVERGED, f"held-set Newton, certified (H={{{','.join(held)}}}, "
                                        f"{len(bounds)} active bounds)", its)
        return x, status, its, zero, tuple(bounds)

    fast_attempts = 1
    """Start guesses the fast path tries before the conic route (see _guesses and the module
    docstring: more certify more steps, but may certify another local minimum)."""

    def _guesses(self, pattern, p, terms, hint):
        """Start guesses of the fast path, best first (a generator: the later ones cost
        nothing when an earlier one certifies): the hint (shape, held set and bounds of the
        previous step of the same fixation, or the held set of the mirrored step), then the
        reference shape with one term held, heaviest first, and with none held."""
        ref = p[12:17], p[20:25]
        h = _hint_for(hint, pattern)
        n = 0
        if h is not None:
            yield (ref[0] if h[0] is None else h[0], ref[1] if h[1] is None else h[1], h[2], h[3])
            n += 1
        cold = [(k,) for k in sorted(terms, key=lambda k: -terms[k][0])] + [()]
        for held in cold:
            if n >= self.fast_attempts:
                return
            if h is not None and h[0] is None and not h[3] and tuple(h[2]) == held:
                continue        # the hint was this very guess
            yield (*ref, held, ())
            n += 1

    def _maybe_zero_stress(self, pattern, xs, p, lbx, ubx):
        """Whether J = 0 may be reachable (then the conic route's closed form decides): the
        start has J = 0, or α_ref placed on the fixed feet keeps their orientations (a
        necessary condition of _zero_stress_pose, in numpy: φ is affine in α and ε) and
        the placement itself (_zero_stress_pose) keeps the feet."""
        if _start_residual(pattern, xs, p) <= 1e-9:
            return True
        fixed, phi0 = _term_matrices(pattern)[3:]
        M, _ = _orientation_map()
        e = p[8:12][fixed] - (M[fixed] @ p[12:17] + phi0)
        d = e - e[0]
        if float(abs(np.arctan2(np.sin(d), np.cos(d))).max()) > 1e-8:
            return False
        return self._zero_stress_pose(pattern, p) is not None

    def _placed(self, pattern, p, alpha_rad, ell, eps_near):
        """The shape (α (rad), ℓ) rigidly placed on the fixed feet (least squares, as
        _reference_start): x (13), a start point only (buffered kinematics call)."""
        fixed = _term_matrices(pattern)[3]
        body = _body_feet(alpha_rad, ell, fixed)
        target = p[0:8].reshape(4, 2)[fixed]
        if fixed.size == 1:
            M, phi0 = _orientation_map()
            k = int(fixed[0])
            eps = float(p[8 + k] - (M[k] @ alpha_rad + phi0[k]))
        else:
            n = fixed.size      # (ndarray methods: np.mean & co. cost ~10 µs each on tiny arrays)
            bc, tc = body - body.sum(0) / n, target - target.sum(0) / n
            eps = math.atan2(float(bc[:, 0] @ tc[:, 1] - bc[:, 1] @ tc[:, 0]), float((bc * tc).sum()))
        eps = eps_near + math.remainder(eps - eps_near, 2 * math.pi)
        c, s = math.cos(eps), math.sin(eps)
        p1 = (target - body @ np.array([[c, s], [-s, c]])).sum(0) / fixed.size
        return np.concatenate([alpha_rad, ell, [eps], p1])

    def _socp_problem(self, pattern, xs, p, lbx, ubx, w, geo=None):
        """The conic-SQP problem of one step: (problem dict of ConicSQP.solve_batch, (terms,
        constraint rows, their targets)), or the closed-form answer (x, status, 0, zero)."""
        terms = _terms(pattern, p, w)
        shortcut = self._zero_stress(pattern, xs, p, lbx, ubx, geo)
        if shortcut is not None:
            return shortcut[0], shortcut[1], 0, tuple(k for k in GROUPS if k in terms)
        rows = np.array([r for k in range(4) if pattern[k] for r in (2 * k, 2 * k + 1)], dtype=int)
        starts = [x for x in [self._reference_start(pattern, p, xs[10], geo)] if x is not None]
        problem = {"x0": xs, "terms": [terms[k] for k in terms], "lb": lbx, "ub": ubx,
                   "squared": self.form == "squared", "starts": starts}
        return problem, (terms, rows, p[0:8][rows])

    def _socp(self, pattern, xs, p, lbx, ubx, w):
        """Sequential conic programming on the exact J (geckoopt.conic_sqp)."""
        prob = self._socp_problem(pattern, xs, p, lbx, ubx, w)
        if not isinstance(prob[0], dict):          # J = 0 in closed form
            return prob
        problem, (terms, rows, target) = prob
        F_cj, F_cjh = _feet_function()

        def constraints(x, y):
            if y is None:
                cj = F_cj(x).full()
                return cj[rows, 0] - target, cj[rows, 1:], None
            y8 = np.zeros(8)
            y8[rows] = y
            out = F_cjh(x, y8).full()
            return out[rows, 0] - target, out[rows, 1:], out[8:, 1:]
        res = self._conic.solve(constraints=constraints, **problem)
        return res.x, res.status, res.status.iterations, _vanishing(terms, res.x)

    def _zero_stress(self, pattern, xs, p, lbx, ubx, geo=None):
        """J = 0 exactly (the global minimum of either form): at the start point, or at the
        reference pose placed on the fixed feet; (x, status) or None."""
        if _start_residual(pattern, xs, p) <= 1e-12 and \
                self._violation(pattern, xs, p, lbx, ubx) <= 1e-12:
            return xs, SolveStatus(CONVERGED, "J = 0 at the start point", 0)
        xz = self._zero_stress_pose(pattern, p, geo=geo)
        if xz is not None:
            return xz, SolveStatus(CONVERGED, "J = 0: the reference fits the fixed feet", 0)
        return None

    def _violation(self, pattern, xs, p, lbx, ubx, feet=None) -> float:
        """Max violation of the fixed feet (distance, length unit) and of the bounds."""
        if feet is None:
            feet = kinematics.markers_state(xs)
        fixed = _term_matrices(tuple(pattern))[3]
        v = max(float((lbx - xs).max()), float((xs - ubx).max()), 0.0)
        if fixed.size:
            d = feet[_FOOT_ROWS[fixed]] - p[0:8].reshape(4, 2)[fixed]
            v = max(v, math.sqrt(float((d * d).sum(1).max())))
        return v

    def _solve(self, pattern, zero, xs, p, lbx, ubx):
        prob = _problem(pattern, self.form, zero)
        solver = self._get(pattern, zero)
        ng = prob.nlp["g"].numel()
        sol = solver(x0=xs, p=p, lbx=lbx, ubx=ubx, lbg=np.zeros(ng), ubg=np.zeros(ng))
        status = classify(solver.stats())
        it = status.iterations if 0 <= status.iterations < 10**6 else 0  # failed early: no count
        return np.array(sol["x"]).reshape(-1), status, it, \
            np.array(sol["lam_g"]).reshape(-1), prob

    @staticmethod
    def _admissible(zero, pattern):
        """Held sets that leave the subproblem regular: with two or more fixed feet,
        holding α = α_ref and ℓ = ℓ_nom fixes the shape (generically infeasible), and
        holding α = α_ref and φ fixes ε twice (dependent rows)."""
        if sum(pattern) >= 2 and "a" in zero and ("l" in zero or "o" in zero):
            return False
        return True

    def _active_set(self, pattern, xs, p, lbx, ubx, w, hint=None):
        """Solve the paper form exactly (see the class docstring).

        The admissible held sets are few (at most 5 for two fixed feet); the hint is
        tried first and accepted when certified, otherwise every set is solved and the
        certified point of least J is returned.
        """
        prob0 = _problem(pattern, self.form, ())
        groups = [k for k in GROUPS if k != "o" or any(pattern)]
        wk = {k: w[_W_INDEX[k]] for k in groups}

        def norms(x):
            r = prob0.residuals(x, p)
            return {k: float(np.linalg.norm(np.array(v))) for k, v in zip(("l", "a", "o"), r) if k in groups}

        n0 = norms(xs)
        # exact global optimum J = 0 at a feasible start: nothing to solve
        if max(n0.values()) <= 1e-12 and self._violation(pattern, xs, p, lbx, ubx) <= 1e-12:
            return xs, SolveStatus(CONVERGED, "J = 0 at the start point", 0), 0, tuple(groups)
        # J = 0 reachable (the reference pose fits the fixed feet exactly): all terms
        # vanish, a point no smooth subproblem can certify; J ≥ 0 makes it the optimum
        xz = self._zero_stress_pose(pattern, p)
        if xz is not None:
            return xz, SolveStatus(CONVERGED, "J = 0: the reference fits the fixed feet", 0), 0, tuple(groups)
        scale = {"l": 1e-9 * float(np.max(self.ell_nom)), "a": 1e-7, "o": 1e-7}
        sets = [tuple(k for j, k in enumerate(groups) if m >> j & 1) for m in range(2 ** len(groups))]
        sets = [z for z in sets if self._admissible(z, pattern) and all(wk[k] > 0 or k in z for k in groups)]
        sets.sort(key=lambda z: (len(z) != 1, len(z)))
        if hint is not None:
            h = tuple(k for k in groups if k in hint)
            if h in sets:
                sets.remove(h)
                sets.insert(0, h)
        best, its, last = None, 0, None
        for i, zero in enumerate(sets):
            x0 = self._off_kinks(prob0, xs, p, [k for k in groups if k not in zero and n0[k] <= scale[k]],
                                 lbx, ubx)
            x, status, it, lam, prob = self._solve(pattern, zero, x0, p, lbx, ubx)
            its += it
            last = status
            if not status.ok:
                continue
            n = norms(x)
            if any(n[k] <= scale[k] for k in groups if k not in zero):
                continue        # a free term at its kink: that is another set's point
            if any(np.linalg.norm(lam[prob.group_rows[k]]) > wk[k] * (1 + 1e-6) + 1e-9 for k in zero):
                continue        # a held term would lower J if released
            J = sum(wk[k] * n[k] for k in groups)
            if best is None or J < best[0]:
                best = (J, x, zero, status)
            if i == 0 and hint is not None:
                break
        if best is None:
            st = last.solver_status if last is not None else ""
            return xs, SolveStatus(FAILED, f"no certified optimum ({st})", its), its, ()
        J, x, zero, status = best
        return x, SolveStatus(CONVERGED, f"{status.solver_status} (Z={{{','.join(zero)}}})", its), its, zero

    def _reference_start(self, pattern, p, eps_near, geo=None):
        """A second start point: the reference pose (α_ref, ℓ_nom) placed on the fixed feet
        by a least-squares rigid fit (one foot: its orientation gives ε).  A gait's steps
        swing α by ~2·q1, far more than the step limit _DELTA, so this start (near the
        answer when f_a dominates) saves the first SQP iterations; None without fixed feet."""
        ref = self._fixed_reference(pattern, p, geo)
        if ref is None:
            return None
        fixed, aref, lnom, body, phi0, target = ref
        if len(fixed) == 1:
            eps = float(p[8:12][fixed][0] - phi0[0])
        else:   # 2-D Kabsch: the rotation that best maps the centred body feet onto the targets
            bc, tc = body - body.mean(0), target - target.mean(0)
            eps = float(np.arctan2(np.sum(bc[:, 0] * tc[:, 1] - bc[:, 1] * tc[:, 0]), np.sum(bc * tc)))
        eps = float(eps_near + np.angle(np.exp(1j * (eps - eps_near))))  # φ are unwrapped: stay near ε_prev
        R = np.array([[np.cos(eps), -np.sin(eps)], [np.sin(eps), np.cos(eps)]])
        p1 = (target - body @ R.T).mean(0)
        return np.concatenate([aref, lnom, [eps], p1])

    def _fixed_reference(self, pattern, p, geo=None):
        """For the feet fixed in ``pattern``: (indices, α_ref, ℓ_nom, the reference pose's feet
        and foot orientations at ε = 0, p1 = 0, and the feet's target positions); None if no
        foot is fixed."""
        fixed = [k for k in range(4) if pattern[k]]
        if not fixed:
            return None
        aref, lnom = p[12:17], p[20:25]
        body, phi0 = self._reference_geometry(p, geo)
        return fixed, aref, lnom, body[fixed], phi0[fixed], p[0:8].reshape(4, 2)[fixed]

    def _reference_geometry(self, p, geo=None):
        """Feet (4, 2) and foot orientations (rad) of the reference pose (α_ref, ℓ_nom) at
        ε = 0, p1 = 0 (``geo[2:]`` when precomputed for a batch)."""
        if geo is not None:
            return geo[2], np.radians(geo[3])
        aref, lnom = p[12:17], p[20:25]
        return (kinematics.markers(np.degrees(aref), lnom, 0.0)[list(FOOT_MARKER)],
                np.radians(kinematics.foot_orientations(np.degrees(aref), 0.0)))

    def _zero_stress_pose(self, pattern, p, tol=1e-10, geo=None):
        """The pose α = α_ref, ℓ = ℓ_nom placed on the fixed feet, if it keeps them (to
        ``tol``) and their orientations (J = 0); else None.  Markers are
        R(ε)·P(α, ℓ, 0, 0) + p1 (equation (18)), so the placement is a 2-D rigid fit."""
        ref = self._fixed_reference(pattern, p, geo)
        if ref is None:
            return None
        fixed, aref, lnom, body, phi0, target = ref
        eps_all = p[8:12][fixed] - phi0             # heading that keeps each foot's orientation
        eps = float(eps_all[0])
        if np.max(np.abs(np.angle(np.exp(1j * (eps_all - eps))))) > tol:
            return None
        R = np.array([[np.cos(eps), -np.sin(eps)], [np.sin(eps), np.cos(eps)]])
        p1 = target[0] - R @ body[0]
        if np.max(np.linalg.norm(body @ R.T + p1 - target, axis=1)) > tol:
            return None
        return np.concatenate([aref, lnom, [eps], p1])

    @staticmethod
    def _off_kinks(prob0, x, p, kinked, lbx, ubx):
        """Move the start point off the kinks of free terms (‖r‖ is not differentiable at
        r = 0): a residual step of 1e-3 (deg or length unit) along a fixed direction."""
        if not kinked:
            return x
        A = np.array(prob0.jac(x, p))
        rows = {"l": slice(0, 5), "a": slice(5, 10), "o": slice(10, A.shape[0])}
        x = x.copy()
        for k in kinked:
            m = A[rows[k]].shape[0]
            delta = 1e-3 * np.linspace(1.0, -1.0, m) / max(np.linalg.norm(np.linspace(1.0, -1.0, m)), 1e-12) \
                if m > 1 else np.array([1e-3])
            x = x + np.linalg.lstsq(A[rows[k]], delta, rcond=None)[0]
        return np.clip(x, lbx, ubx)

    # ---- many independent poses
    def step_many(self, prevs, alpha_refs_deg, fixes, weights=None, strict: bool | None = None):
        """Independent steps (one per previous pose), each as ``step``; returns a list."""
        arefs = np.asarray(alpha_refs_deg, dtype=float).reshape(len(prevs), 5)
        fixes = np.broadcast_to(np.asarray(fixes), (len(prevs), 4))
        return [self.step(pr, a, f, weights, strict=strict) for pr, a, f in zip(prevs, arefs, fixes)]


# ------------------------------------------------------------------ gaits
@dataclass
class GaitResult:
    """A simulated gait (MODEL.md §4).

    poses: one Pose per reference (the first is the forward kinematics of the first
    reference); stress: J per pose (0 for the first); statuses: SolveStatus per pose;
    markers: (n, 6, 2); names: 'A'/'B' per pose; deps_deg, dx_cm, dy_cm: per-cycle
    motion (cycle k from pose 2k to pose 2k+2: change of ε, and of OM's position rotated
    into the robot frame at the cycle's first pose: Δx forward, Δy left);
    displacement_cm: OM's global displacement from the first to the last pose (camera
    frame); deps_total_deg: total change of ε.  Lengths are in the robot's unit.
    """

    q1: float
    q2: float
    c1: float
    weights: tuple
    poses: list
    stress: np.ndarray
    statuses: list
    names: list
    residuals: np.ndarray
    iterations: np.ndarray
    markers: np.ndarray = field(init=False)
    deps_deg: np.ndarray = field(init=False)
    dx_cm: np.ndarray = field(init=False)
    dy_cm: np.ndarray = field(init=False)
    displacement_cm: np.ndarray = field(init=False)
    deps_total_deg: float = field(init=False)

    def __post_init__(self):
        self.markers = np.stack([p.markers for p in self.poses])
        eps = np.array([p.eps for p in self.poses])
        om = self.markers[:, OM]
        k = np.arange(0, len(self.poses) - 2, 2)
        self.deps_deg = eps[k + 2] - eps[k]
        d = om[k + 2] - om[k]
        c, s = np.cos(np.radians(eps[k])), np.sin(np.radians(eps[k]))
        self.dx_cm = c * d[:, 0] + s * d[:, 1]        # R(−ε_k)·d, equation (44)
        self.dy_cm = -s * d[:, 0] + c * d[:, 1]
        self.displacement_cm = om[-1] - om[0]
        self.deps_total_deg = float(eps[-1] - eps[0])

    @property
    def ok(self) -> bool:
        """True when every solve of the gait converged."""
        return all(s.ok for s in self.statuses)


def _as_simulator(simulator, robot, weights):
    if simulator is not None:
        return simulator
    return _default_simulator(robot if isinstance(robot, str) else robot, get_weights(weights))


@functools.lru_cache(maxsize=32)
def _default_simulator(robot, weights):
    return PoseSimulator(robot, weights)


def simulate_gait(q1: float, q2: float, c1: float = 1.0, cycles: int = 1, weights="schiller2020",
                  robot="vS11", start: str | None = None, c1_fixed_only: bool = False,
                  eps0_deg: float = 90.0, simulator: PoseSimulator | None = None,
                  p1=(0.0, 0.0)) -> GaitResult:
    """Simulate ``cycles`` cycles of the gait (q1, q2, c1) pose by pose (MODEL.md §4).

    The references are gait.reference_sequence (start=None: A for q2 ≥ 0, B for
    q2 < 0); the first pose is the forward kinematics of the first reference with
    nominal lengths at heading ``eps0_deg``; every following pose is a warm-started
    solve from the previous one.  ``weights`` are used for every solve (a given
    ``simulator`` supplies the robot and solver).  Failed solves raise SolveError
    unless the simulator has strict=False (then check ``result.ok``).
    """
    sim = _as_simulator(simulator, robot, weights)
    w = get_weights(weights)
    refs = reference_sequence(q1, q2, c1, cycles, start, c1_fixed_only)
    poses = [sim.initial_pose(refs[0].alpha_deg, refs[0].fix, eps0_deg, p1)]
    J, statuses, res, its = [0.0], [SolveStatus(CONVERGED, "initial pose", 0)], [0.0], [0]
    hints, last = {}, None
    for ref in refs[1:]:
        key = tuple(ref.fix)
        # the previous step of the same fixation (A→B steps alternate with B→A), else the
        # last step (the fast path mirrors it)
        hint = hints.get(key, last)
        r = sim.step(poses[-1], ref.alpha_deg, ref.fix, weights=w,
                     zero_hint=hints[key].zero if key in hints else None, hint=hint)
        hints[key] = last = r
        poses.append(r.pose)
        J.append(r.stress)
        statuses.append(r.status)
        res.append(r.residual)
        its.append(r.iterations)
    return GaitResult(float(q1), float(q2), float(c1), w, poses, np.array(J), statuses,
                      [r.name for r in refs], np.array(res), np.array(its))


def simulate_gaits(gaits, simulator: PoseSimulator | None = None, robot="vS11") -> list:
    """Simulate independent gaits side by side: ``gaits`` is a list of dicts of the keyword
    arguments of ``simulate_gait`` (q1, q2 and optionally c1, cycles, weights, start,
    c1_fixed_only, eps0_deg, p1).  With solver 'socp' the k-th steps of all gaits are one
    ``step_batch`` (the same poses as ``simulate_gait``, gait by gait); other solvers run the
    gaits one after the other.  Returns one GaitResult per gait; failures as in
    ``simulate_gait`` (SolveError if the simulator is strict, after the round of steps)."""
    sim = simulator if simulator is not None else _default_simulator(robot, get_weights("schiller2020"))
    specs = [dict(g) for g in gaits]
    for g in specs:
        g.setdefault("weights", "schiller2020")
    if sim.solver != "socp":
        return [simulate_gait(simulator=sim, **g) for g in specs]
    ws = [get_weights(g["weights"]) for g in specs]
    refs = [reference_sequence(g["q1"], g["q2"], g.get("c1", 1.0), g.get("cycles", 1), g.get("start"),
                               g.get("c1_fixed_only", False)) for g in specs]
    poses = [[sim.initial_pose(r[0].alpha_deg, r[0].fix, g.get("eps0_deg", 90.0), g.get("p1", (0.0, 0.0)))]
             for r, g in zip(refs, specs)]
    J = [[0.0] for _ in specs]
    statuses = [[SolveStatus(CONVERGED, "initial pose", 0)] for _ in specs]
    res = [[0.0] for _ in specs]
    its = [[0] for _ in specs]
    hints, last = [{} for _ in specs], [None] * len(specs)   # as simulate_gait
    for k in range(1, max(len(r) for r in refs)):
        active = [i for i, r in enumerate(refs) if len(r) > k]
        out = sim.step_batch([poses[i][-1] for i in active], [refs[i][k].alpha_deg for i in active],
                             [refs[i][k].fix for i in active], weights=[ws[i] for i in active],
                             hints=[hints[i].get(tuple(refs[i][k].fix), last[i]) for i in active])
        for i, r in zip(active, out):
            hints[i][tuple(refs[i][k].fix)] = last[i] = r
            poses[i].append(r.pose)
            J[i].append(r.stress)
            statuses[i].append(r.status)
            res[i].append(r.residual)
            its[i].append(r.iterations)
    return [GaitResult(float(g["q1"]), float(g["q2"]), float(g.get("c1", 1.0)), w, poses[i], np.array(J[i]),
                       statuses[i], [r.name for r in refs[i]], np.array(res[i]), np.array(its[i]))
            for i, (g, w) in enumerate(zip(specs, ws))]


def cycle_motion(q1: float, q2: float, c1: float = 1.0, weights="schiller2020", robot="vS11",
                 simulator: PoseSimulator | None = None) -> tuple[float, float, float]:
    """(Δε deg, Δx cm, Δy cm) of one cycle by the Figure 11 protocol of MODEL.md §4.

    References [A, B, A] for q2 ≥ 0 and [B, A, B] for q2 < 0, heading 90° at the start,
    the first pose the forward kinematics of the first reference with nominal lengths;
    the motion is the change of ε and of OM's position (in the robot frame at the first
    pose: Δx forward, Δy left) from the first to the last pose.
    """
    g = simulate_gait(q1, q2, c1, cycles=1, weights=weights, robot=robot, start=None,
                      eps0_deg=90.0, simulator=simulator)
    return float(g.deps_deg[0]), float(g.dx_cm[0]), float(g.dy_cm[0])
