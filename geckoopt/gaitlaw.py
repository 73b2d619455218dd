"""Gait laws fitted from data: the bivariate polynomial of equation (45).

A gait law maps the gait parameters (q1 step length in deg, q2 steering) to the
motion per cycle (Δε in deg, Δx forward and Δy left in cm, robot frame at the
start of the cycle, equation (44)).  Equation (45) writes each output as

    Δε, Δx, Δy = Σ_{i+j ≤ order} a_ij · q1^i · q2^j .

``GaitLawModel`` is a scikit-learn style estimator (parameters in the
constructor, ``fit``/``predict``, learned values in attributes ending with
``_``).  Internally it works on scaled variables u = (q1 − m1)/s1 ∈ [−1, 1],
v = q2/s2 ∈ [−1, 1] with the Legendre basis P_i(u)·P_j(v) (the same polynomial
space as eq. (45), but well conditioned at any order); the coefficients a_ij of
eq. (45) in the raw monomial basis are derived from it (``coef_``).

Mirror symmetry of the robot: walking the mirrored gait (q1, −q2) turns and
side-steps the other way, so Δε and Δy are odd in q2 and Δx is even.  Since
P_j(v) has the parity of j and v ∝ q2, symmetry keeps exactly the terms of the
right parity.

Without inequality constraints the fit is a (weighted) linear least-squares
problem solved by SVD.  Sign and monotonicity constraints, imposed on a grid of
check points, make it a QP solved by cvxpy with OSQP.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.polynomial import legendre as _leg
from numpy.polynomial import Legendre, Polynomial

from .h5io import atomic_h5, atomic_write_text, set_attrs, write_dataset
from .solvers import CONVERGED, FAILED, INFEASIBLE, MAX_ITER, SolveError, SolveStatus

OUTPUTS = ("deps", "dx", "dy")
"""Outputs of a gait law: Δε (deg), Δx forward (cm), Δy left (cm)."""
UNITS = {"deps": "deg", "dx": "cm", "dy": "cm"}
PARITY_IN_Q2 = {"deps": 1, "dx": 0, "dy": 1}
"""Mirror symmetry: Δε and Δy odd in q2 (parity 1), Δx even (parity 0)."""
SCHEMA = "geckoopt.gaitlaw"
SCHEMA_VERSION = 1


def exponents(order: int) -> np.ndarray:
    """Exponents (i, j) of the terms q1^i q2^j of eq. (45) with i + j ≤ order, (n, 2).

    Ordered by total degree, then by falling power of q1: (0,0), (1,0), (0,1), (2,0), ...
    """
    if int(order) != order or order < 0:
        raise ValueError(f"polynomial order must be a non-negative integer, got {order!r}")
    return np.array([(d - j, j) for d in range(int(order) + 1) for j in range(d + 1)], dtype=int)


# ---------------------------------------------------------------- constraints
_KINDS = ("nonneg", "nonpos", "increasing", "decreasing", "same_sign", "opposite_sign")


@dataclass(frozen=True)
class Constraint:
    """An inequality on one output, imposed at every check point.

    kind: 'nonneg' (output ≥ 0), 'nonpos' (≤ 0), 'increasing' / 'decreasing'
    (∂output/∂var ≥ 0 / ≤ 0), 'same_sign' / 'opposite_sign' (output·var ≥ 0 / ≤ 0);
    var: 'q1' or 'q2' (needed by all kinds but nonneg/nonpos).
    Example: Constraint('deps', 'opposite_sign', 'q2') says q2 > 0 turns clockwise.
    """

    output: str
    kind: str
    var: str | None = None

    def __post_init__(self):
        if self.output not in OUTPUTS:
            raise ValueError(f"constraint output must be one of {OUTPUTS}, got {self.output!r}")
        if self.kind not in _KINDS:
            raise ValueError(f"constraint kind must be one of {_KINDS}, got {self.kind!r}")
        if self.kind in ("nonneg", "nonpos"):
            if self.var is not None:
                raise ValueError(f"constraint {self.kind!r} takes no variable")
        elif self.var not in ("q1", "q2"):
            raise ValueError(f"constraint {self.kind!r} needs var 'q1' or 'q2', got {self.var!r}")

    @classmethod
    def parse(cls, text: str) -> "Constraint":
        """From 'OUTPUT:KIND[:VAR]', e.g. 'dx:nonneg', 'dx:increasing:q1', 'deps:opposite_sign:q2'."""
        parts = [p.strip() for p in str(text).split(":")]
        if len(parts) not in (2, 3):
            raise ValueError(f"constraint must read OUTPUT:KIND[:VAR], got {text!r}")
        return cls(parts[0], parts[1], parts[2] if len(parts) == 3 else None)

    def __str__(self):
        return f"{self.output}:{self.kind}" + (f":{self.var}" if self.var else "")


def _as_constraints(items) -> tuple[Constraint, ...]:
    out = []
    for c in items or ():
        out.append(c if isinstance(c, Constraint) else Constraint.parse(c))
    return tuple(out)


def weights_from_spread(std, n=None, floor=None) -> np.ndarray:
    """Weights 1/σ² from the per-gait spread (standard deviation over cycles).

    With ``n`` (cycles used per gait), σ is the standard error std/√n.  ``floor``
    (default: 10 % of the median σ of that output) keeps a gait measured with
    zero spread (one cycle, or repeated camera frames) from getting infinite weight.
    Returns the same shape as ``std``; a NaN spread counts as the median spread.
    """
    s = np.asarray(std, dtype=float).copy()
    if n is not None:
        nn = np.asarray(n, dtype=float)
        nn = nn[:, None] if (s.ndim == 2 and nn.ndim == 1) else nn
        s = s / np.sqrt(np.maximum(nn, 1.0))
    med = np.nanmedian(np.where(s > 0, s, np.nan), axis=0)
    med = np.where(np.isfinite(med), med, 1.0)
    if floor is None:
        floor = 0.1 * med
    s = np.where(np.isfinite(s), s, med)  # unknown spread: a typical gait's
    return 1.0 / np.maximum(s, floor) ** 2


# ---------------------------------------------------------------- the model
class GaitLawModel:
    """The gait law Δ(q1, q2) = [Δε, Δx, Δy] as bivariate polynomials, eq. (45).

    Parameters
    ----------
    order: total degree of the polynomial (i + j ≤ order).
    symmetric: impose the mirror symmetry (Δε, Δy odd in q2; Δx even).
    constraints: ``Constraint`` objects or 'OUTPUT:KIND[:VAR]' strings, imposed on a
        ``check_points`` × ``check_points`` grid over the data's (q1, q2) box.
    method: 'auto' (least squares, or cvxpy+OSQP for outputs with constraints),
        'lstsq' (refuses constraints) or 'cvxpy' (every output by cvxpy, symmetry as
        equality constraints).
    solver: the cvxpy solver ('OSQP' by default; 'CLARABEL' also works).

    Learned attributes: ``exponents_`` (n, 2), ``coef_`` (3, n) coefficients a_ij of
    eq. (45) in the raw monomial basis (units deg resp. cm per deg^i), ``scaled_coef_``
    (3, n) the Legendre coefficients actually used by ``predict``, ``q1_center_``,
    ``q1_scale_``, ``q2_scale_``, ``status_`` (one SolveStatus per output),
    ``residual_rms_`` (3,), ``n_samples_``.
    """

    def __init__(self, order: int = 2, symmetric: bool = False, constraints=(), method: str = "auto",
                 solver: str = "OSQP", check_points: int = 21):
        self.order = order
        self.symmetric = symmetric
        self.constraints = constraints
        self.method = method
        self.solver = solver
        self.check_points = check_points

    # ---------------------------------------------------------- parameters
    def get_params(self) -> dict:
        return dict(order=self.order, symmetric=self.symmetric,
                    constraints=[str(c) for c in _as_constraints(self.constraints)],
                    method=self.method, solver=self.solver, check_points=self.check_points)

    def __repr__(self):
        p = self.get_params()
        return "GaitLawModel(" + ", ".join(f"{k}={v!r}" for k, v in p.items()) + ")"

    # ---------------------------------------------------------- basis
    def _scaled(self, X):
        X = _check_X(X)
        return (X[:, 0] - self.q1_center_) / self.q1_scale_, X[:, 1] / self.q2_scale_

    def _design(self, u, v, d_du: bool = False, d_dv: bool = False) -> np.ndarray:
        """Rows P_i(u) P_j(v) for the exponents (i, j) (or their u/v-derivatives)."""
        n = int(self.order)
        Lu = _leg.legvander(u, n)
        Lv = _leg.legvander(v, n)
        if d_du:
            Lu = np.stack([_leg.legval(u, _leg.legder(np.eye(n + 1)[i])) for i in range(n + 1)], axis=1)
        if d_dv:
            Lv = np.stack([_leg.legval(v, _leg.legder(np.eye(n + 1)[j])) for j in range(n + 1)], axis=1)
        E = self.exponents_
        return Lu[:, E[:, 0]] * Lv[:, E[:, 1]]

    def _active(self, out: str) -> np.ndarray:
        """Mask of the terms an output may use (all, or those of its parity in q2)."""
        if not self.symmetric:
            return np.ones(len(self.exponents_), dtype=bool)
        return self.exponents_[:, 1] % 2 == PARITY_IN_Q2[out]

    # ---------------------------------------------------------- fit
    def fit(self, X, y, sample_weight=None) -> "GaitLawModel":
        """Fit to gaits X = [[q1, q2], ...] (deg, 1) and motions y = [[Δε, Δx, Δy], ...].

        sample_weight: (n,) or (n, 3) non-negative weights (e.g. ``weights_from_spread``).
        Rows with a NaN output are left out of that output's fit (counted in
        ``n_samples_``).  Raises ValueError when the data cannot determine the
        polynomial (fewer distinct gaits than terms) and SolveError when a
        constrained solve fails.
        """
        X = _check_X(X)
        y = np.asarray(y, dtype=float)
        if y.ndim != 2 or y.shape != (X.shape[0], 3):
            raise ValueError(f"y must have shape ({X.shape[0]}, 3) [deps, dx, dy], got {y.shape}")
        W = _check_weights(sample_weight, X.shape[0])
        method = self.method
        if method not in ("auto", "lstsq", "cvxpy"):
            raise ValueError(f"method must be 'auto', 'lstsq' or 'cvxpy', got {method!r}")
        cons = _as_constraints(self.constraints)
        if method == "lstsq" and cons:
            raise ValueError("method='lstsq' cannot impose inequality constraints; use 'auto' or 'cvxpy'")
        self.exponents_ = exponents(self.order)

        lo, hi = X[:, 0].min(), X[:, 0].max()
        self.q1_center_ = float((lo + hi) / 2)
        self.q1_scale_ = float((hi - lo) / 2) or 1.0
        self.q2_scale_ = float(np.abs(X[:, 1]).max()) or 1.0
        u, v = self._scaled(X)
        A = self._design(u, v)

        nt = len(self.exponents_)
        self.scaled_coef_ = np.zeros((3, nt))
        self.status_ = []
        self.n_samples_ = np.zeros(3, dtype=int)
        self.residual_rms_ = np.full(3, np.nan)
        for k, out in enumerate(OUTPUTS):
            ok = np.isfinite(y[:, k]) & (W[:, k] > 0)
            self.n_samples_[k] = int(ok.sum())
            act = self._active(out)
            Ak, yk, wk = A[ok], y[ok, k], np.sqrt(W[ok, k])
            n_distinct = len(np.unique(X[ok], axis=0))
            if n_distinct < act.sum():
                raise ValueError(f"order {self.order} needs at least {act.sum()} distinct gaits for {out}, "
                                 f"the data have {n_distinct}")
            my_cons = [c for c in cons if c.output == out]
            if method == "cvxpy" or my_cons:
                coef, status = self._solve_cvxpy(Ak, yk, wk, act, my_cons, X[ok])
            else:
                coef = np.zeros(nt)
                sol, _, rank, _ = np.linalg.lstsq(Ak[:, act] * wk[:, None], yk * wk, rcond=None)
                if rank < act.sum():
                    raise ValueError(f"the gaits do not determine an order-{self.order} polynomial for {out} "
                                     f"(rank {rank} < {act.sum()} terms)")
                coef[act] = sol
                status = SolveStatus(CONVERGED, "lstsq", 1)
            self.scaled_coef_[k] = coef
            self.status_.append(status)
            self.residual_rms_[k] = float(np.sqrt(np.mean((Ak @ coef - yk) ** 2)))
        self.coef_ = self._monomial_coefficients()
        self.constraints_ = cons
        return self

    def _check_grid(self, Xdata):
        n = int(self.check_points)
        q1 = np.linspace(Xdata[:, 0].min(), Xdata[:, 0].max(), n)
        q2 = np.linspace(Xdata[:, 1].min(), Xdata[:, 1].max(), n)
        Q1, Q2 = np.meshgrid(q1, q2, indexing="ij")
        return np.column_stack([Q1.ravel(), Q2.ravel()])

    def constraint_rows(self, c: Constraint, X) -> np.ndarray:
        """Matrix G with G @ scaled_coef ≥ 0 meaning constraint ``c`` holds at the points X."""
        u, v = self._scaled(X)
        Xc = _check_X(X)
        if c.kind in ("nonneg", "nonpos"):
            G = self._design(u, v)
        elif c.kind in ("increasing", "decreasing"):
            # d/dq1 = (1/s1) d/du: a positive factor, the sign is that of d/du
            G = self._design(u, v, d_du=c.var == "q1", d_dv=c.var == "q2")
        else:
            G = self._design(u, v) * Xc[:, 0 if c.var == "q1" else 1][:, None]
        return -G if c.kind in ("nonpos", "decreasing", "opposite_sign") else G

    def _solve_cvxpy(self, A, y, w, act, cons, Xdata):
        import cvxpy as cp

        nt = A.shape[1]
        # scale the output so that the QP's tolerances mean the same for deg and cm
        ys = float(np.std(y)) or float(np.abs(y).max()) or 1.0
        c = cp.Variable(nt)
        obj = cp.Minimize(cp.sum_squares(cp.multiply(w, A @ c - y / ys)))
        con = []
        if not act.all():
            con.append(c[np.flatnonzero(~act)] == 0)
        if cons:
            Xg = self._check_grid(Xdata)
            G = np.vstack([self.constraint_rows(k, Xg) for k in cons])
            # rows that vanish identically (e.g. output·q2 at q2 = 0) hold trivially and
            # only make the QP degenerate; normalised rows give the solvers one scale
            norm = np.linalg.norm(G, axis=1)
            G = G[norm > 1e-12 * norm.max()] / norm[norm > 1e-12 * norm.max(), None]
            con.append(G @ c >= 0)
        prob = cp.Problem(obj, con)
        opts = {}
        if self.solver.upper() == "OSQP":
            opts = dict(eps_abs=1e-9, eps_rel=1e-9, max_iter=200000, polishing=True)
        try:
            prob.solve(solver=self.solver.upper(), verbose=False, **opts)
        except cp.error.SolverError as e:
            raise SolveError("gait-law fit", SolveStatus(FAILED, str(e), 0)) from None
        raw = str(prob.status)
        iters = int(getattr(prob.solver_stats, "num_iters", 0) or 0)
        if raw == cp.OPTIMAL:
            status = SolveStatus(CONVERGED, raw, iters)
        elif raw in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            status = SolveStatus(INFEASIBLE, raw, iters)
        elif raw == cp.USER_LIMIT or "inaccurate" in raw:
            status = SolveStatus(MAX_ITER, raw, iters)
        else:
            status = SolveStatus(FAILED, raw, iters)
        if not status.ok:
            raise SolveError(f"constrained gait-law fit ({', '.join(map(str, cons)) or 'symmetry'})", status)
        coef = np.asarray(c.value, dtype=float) * ys
        coef[~act] = 0.0
        return coef, status

    # ---------------------------------------------------------- monomials of eq. (45)
    def _monomial_coefficients(self) -> np.ndarray:
        """a_ij of eq. (45): expand P_i((q1 − m1)/s1)·P_j(q2/s2) into powers of q1, q2."""
        n = int(self.order)
        d1 = [self.q1_center_ - self.q1_scale_, self.q1_center_ + self.q1_scale_]
        d2 = [-self.q2_scale_, self.q2_scale_]
        pu = [_pad(Legendre.basis(i, domain=d1).convert(kind=Polynomial).coef, n + 1) for i in range(n + 1)]
        pv = [_pad(Legendre.basis(j, domain=d2).convert(kind=Polynomial).coef, n + 1) for j in range(n + 1)]
        E = self.exponents_
        index = {tuple(e): t for t, e in enumerate(E)}
        out = np.zeros_like(self.scaled_coef_)
        for t, (i, j) in enumerate(E):
            M = np.outer(pu[i], pv[j])  # M[a, b] multiplies q1^a q2^b
            for a in range(i + 1):
                for b in range(j + 1):
                    if M[a, b] != 0.0:
                        out[:, index[(a, b)]] += self.scaled_coef_[:, t] * M[a, b]
        if self.symmetric:  # exact zeros where the parity forbids a term
            for k, o in enumerate(OUTPUTS):
                out[k, ~self._active(o)] = 0.0
        return out

    # ---------------------------------------------------------- predict
    def predict(self, X) -> np.ndarray:
        """Motion per cycle [Δε (deg), Δx (cm), Δy (cm)] at the gaits X, (n, 3)."""
        self._check_fitted()
        X = _check_X(X)
        if getattr(self, "scaled_coef_", None) is None:
            return self.predict_monomial(X)
        u, v = self._scaled(X)
        return self._design(u, v) @ self.scaled_coef_.T

    def predict_monomial(self, X) -> np.ndarray:
        """Eq. (45) evaluated literally from ``coef_`` (same values as ``predict``, less accurate)."""
        self._check_fitted()
        X = _check_X(X)
        E = self.exponents_
        M = X[:, [0]] ** E[:, 0] * X[:, [1]] ** E[:, 1]
        return M @ self.coef_.T

    def _check_fitted(self):
        if getattr(self, "coef_", None) is None:
            raise RuntimeError("this GaitLawModel is not fitted yet; call fit() or load()")

    def coefficient_table(self) -> list[dict]:
        """Rows {'i', 'j', 'deps', 'dx', 'dy'}: the a_ij of eq. (45)."""
        self._check_fitted()
        return [dict(i=int(i), j=int(j), **{o: float(self.coef_[k, t]) for k, o in enumerate(OUTPUTS)})
                for t, (i, j) in enumerate(self.exponents_)]

    # ---------------------------------------------------------- persistence
    def to_dict(self) -> dict:
        self._check_fitted()
        return dict(
            schema=SCHEMA, schema_version=SCHEMA_VERSION, params=self.get_params(),
            outputs=list(OUTPUTS), units=UNITS, inputs={"q1": "deg", "q2": "1"},
            equation="(45): out = sum a_ij q1^i q2^j",
            exponents=self.exponents_.tolist(), coef=self.coef_.tolist(),
            scaling=dict(q1_center=self.q1_center_, q1_scale=self.q1_scale_, q2_scale=self.q2_scale_),
            scaled_basis="legendre P_i((q1-q1_center)/q1_scale) * P_j(q2/q2_scale)",
            scaled_coef=None if getattr(self, "scaled_coef_", None) is None else self.scaled_coef_.tolist(),
            residual_rms=_tolist(getattr(self, "residual_rms_", None)),
            n_samples=_tolist(getattr(self, "n_samples_", None)),
            status=[dict(status=s.status, solver_status=s.solver_status, iterations=s.iterations)
                    for s in getattr(self, "status_", [])],
        )

    @classmethod
    def from_dict(cls, d: dict) -> "GaitLawModel":
        if d.get("schema") != SCHEMA:
            raise ValueError(f"not a geckoopt gait law (schema {d.get('schema')!r})")
        p = dict(d.get("params", {}))
        m = cls(**{k: p[k] for k in ("order", "symmetric", "constraints", "method", "solver", "check_points")
                   if k in p})
        m.exponents_ = np.asarray(d["exponents"], dtype=int).reshape(-1, 2)
        if "order" not in p:
            m.order = int(m.exponents_.sum(axis=1).max())
        if not np.array_equal(m.exponents_, exponents(m.order)):
            raise ValueError("gait law exponents do not match its order")
        m.coef_ = np.asarray(d["coef"], dtype=float).reshape(3, -1)
        s = d.get("scaling") or {}
        m.q1_center_ = float(s.get("q1_center", 0.0))
        m.q1_scale_ = float(s.get("q1_scale", 1.0))
        m.q2_scale_ = float(s.get("q2_scale", 1.0))
        sc = d.get("scaled_coef")
        m.scaled_coef_ = None if sc is None else np.asarray(sc, dtype=float).reshape(3, -1)
        m.residual_rms_ = np.asarray(d.get("residual_rms") or [np.nan] * 3, dtype=float)
        m.n_samples_ = np.asarray(d.get("n_samples") or [0] * 3, dtype=int)
        m.status_ = [SolveStatus(x["status"], x["solver_status"], int(x["iterations"])) for x in d.get("status", [])]
        m.constraints_ = _as_constraints(m.constraints)
        return m

    def save(self, path, fmt: str | None = None) -> None:
        """Write to HDF5 (.h5/.hdf5, atomically) or JSON (.json); ``fmt`` overrides the suffix."""
        path = Path(path)
        fmt = fmt or ("json" if path.suffix.lower() == ".json" else "h5")
        d = self.to_dict()
        if fmt == "json":
            atomic_write_text(path, json.dumps(d, indent=1))
            return
        with atomic_h5(path) as f:
            set_attrs(f, dict(schema=SCHEMA, schema_version=SCHEMA_VERSION, params=d["params"],
                              outputs=d["outputs"], units=d["units"], inputs=d["inputs"], equation=d["equation"],
                              scaled_basis=d["scaled_basis"], **{k: float(v) for k, v in d["scaling"].items()},
                              status=d["status"]))
            write_dataset(f, "exponents", self.exponents_, unit="1", columns="i (power of q1), j (power of q2)")
            write_dataset(f, "coef", self.coef_, unit="deg|cm|cm per q1^i q2^j (q1 in deg)",
                          rows=list(OUTPUTS), description="a_ij of equation (45), monomial basis")
            if self.scaled_coef_ is not None:
                write_dataset(f, "scaled_coef", self.scaled_coef_, unit="deg|cm|cm", rows=list(OUTPUTS),
                              description=d["scaled_basis"])
            write_dataset(f, "residual_rms", self.residual_rms_, unit="deg|cm|cm")
            write_dataset(f, "n_samples", self.n_samples_, unit="1")

    @classmethod
    def load(cls, path) -> "GaitLawModel":
        """Read a model written by ``save`` (HDF5 or JSON)."""
        path = Path(path)
        if path.suffix.lower() == ".json":
            try:
                d = json.loads(path.read_text())
            except json.JSONDecodeError as e:
                raise ValueError(f"{path}: not valid JSON ({e})") from None
            try:
                return cls.from_dict(d)
            except (KeyError, ValueError) as e:
                raise ValueError(f"{path}: {e}") from None
        import h5py

        with h5py.File(path, "r") as f:
            a = f.attrs
            if a.get("schema") != SCHEMA:
                raise ValueError(f"{path}: not a geckoopt gait law (schema {a.get('schema')!r})")
            d = dict(schema=SCHEMA, params=json.loads(a["params"]), exponents=f["exponents"][()],
                     coef=f["coef"][()],
                     scaling=dict(q1_center=a["q1_center"], q1_scale=a["q1_scale"], q2_scale=a["q2_scale"]),
                     scaled_coef=f["scaled_coef"][()] if "scaled_coef" in f else None,
                     residual_rms=f["residual_rms"][()].tolist(), n_samples=f["n_samples"][()].tolist(),
                     status=json.loads(a.get("status", "[]")))
        return cls.from_dict(d)


# ---------------------------------------------------------------- helpers
def _pad(c, n):
    out = np.zeros(n)
    out[: len(c)] = c
    return out


def _tolist(x):
    return None if x is None else np.asarray(x).tolist()


def _check_X(X) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.ndim == 1 and X.shape[0] == 2:
        X = X[None, :]
    if X.ndim != 2 or X.shape[1] != 2:
        raise ValueError(f"X must have shape (n, 2) with columns [q1 (deg), q2], got {X.shape}")
    if not np.isfinite(X).all():
        bad = int(np.flatnonzero(~np.isfinite(X).all(axis=1))[0])
        raise ValueError(f"X row {bad} is not finite: {X[bad].tolist()}")
    return X


def _check_weights(w, n) -> np.ndarray:
    if w is None:
        return np.ones((n, 3))
    w = np.asarray(w, dtype=float)
    if w.shape == (n,):
        w = np.repeat(w[:, None], 3, axis=1)
    if w.shape != (n, 3):
        raise ValueError(f"sample_weight must have shape ({n},) or ({n}, 3), got {w.shape}")
    if (w < 0).any() or not np.isfinite(w).all():
        raise ValueError("sample_weight must be finite and non-negative")
    return w

