"""The NLP solver registry shared by every optimisation in geckoopt.

One place that knows how to build each CasADi solver quietly and how to read
its status, in the spirit of osqp_benchmarks' common status table.  Build a
solver once (``build_nlpsol``) and call it many times.
"""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass

import casadi as ca

# name -> (casadi plugin, default options); every banner and print is off
SOLVERS: dict[str, tuple[str, dict]] = {
    "ipopt": ("ipopt", {
        "print_time": False,
        "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-10, "acceptable_tol": 1e-8,
                  "max_iter": 500},
    }),
    "sqpmethod": ("sqpmethod", {
        "print_time": False, "print_header": False, "print_iteration": False,
        "print_status": False, "qpsol": "qrqp",
        "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False,
                          "error_on_fail": False},
        "max_iter": 100, "tol_pr": 1e-10, "tol_du": 1e-10, "error_on_fail": False,
    }),
    "fatrop": ("fatrop", {
        "print_time": False, "structure_detection": "none", "error_on_fail": False,
        "fatrop": {"print_level": 0, "tol": 1e-10},
    }),
}

CONVERGED, MAX_ITER, INFEASIBLE, FAILED = "converged", "max_iter", "infeasible", "failed"
"""The common statuses of a solve."""


@dataclass(frozen=True)
class SolveStatus:
    """Outcome of one solve: ``ok`` is True only for a converged solve."""

    status: str
    solver_status: str
    iterations: int

    @property
    def ok(self) -> bool:
        return self.status == CONVERGED


def solver_names() -> list[str]:
    """Solvers available in this CasADi build."""
    return [n for n, (plugin, _) in SOLVERS.items() if ca.has_nlpsol(plugin)]


def _merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def build_nlpsol(name: str, nlp: dict, solver: str = "ipopt", options: dict | None = None) -> ca.Function:
    """Build the CasADi NLP solver ``solver`` for ``nlp`` (keys x, p, f, g), quiet by default."""
    if solver not in SOLVERS:
        raise ValueError(f"unknown solver {solver!r}; choose from {', '.join(SOLVERS)}")
    plugin, defaults = SOLVERS[solver]
    if not ca.has_nlpsol(plugin):
        raise ValueError(f"solver {solver!r} is not available in this CasADi build")
    opts = _merge(defaults, options or {})
    return ca.nlpsol(name, plugin, nlp, opts)


_MAX_ITER_WORDS = ("Maximum_Iterations", "MAX_ITER", "max_iter", "Maximum_CpuTime")
_INFEASIBLE_WORDS = ("Infeasible", "INFEASIBLE", "infeasible")


def classify(stats: dict) -> SolveStatus:
    """Map a CasADi solver's ``stats()`` to the common status table."""
    raw = str(stats.get("return_status", stats.get("status", "")))
    iters = int(stats.get("iter_count", -1) or -1)
    if stats.get("success", False):
        return SolveStatus(CONVERGED, raw, iters)
    if any(w in raw for w in _MAX_ITER_WORDS):
        return SolveStatus(MAX_ITER, raw, iters)
    if any(w in raw for w in _INFEASIBLE_WORDS):
        return SolveStatus(INFEASIBLE, raw, iters)
    return SolveStatus(FAILED, raw, iters)


class SolveError(RuntimeError):
    """A solve did not converge; ``.status`` holds its SolveStatus."""

    def __init__(self, message: str, status: SolveStatus):
        super().__init__(f"{message}: {status.status} ({status.solver_status}, {status.iterations} it)")
        self.status = status


# ------------------------------------------------------------------ JIT compilation
def jit_default() -> bool:
    """JIT-compile hot CasADi Functions when a C compiler is present (env GECKOOPT_JIT=0/1 overrides)."""
    env = os.environ.get("GECKOOPT_JIT")
    if env is not None:
        return env.strip() not in ("0", "false", "no", "")
    return shutil.which("gcc") is not None or shutil.which("cc") is not None


def maybe_jit_function(name, ins, outs, in_names=None, out_names=None, jit: bool = True) -> ca.Function:
    """A CasADi Function, compiled (C, -O2) if ``jit`` and a compiler works: its generated
    code is compiled once per machine and cached (geckoopt.compiled), and loaded as an
    external Function; otherwise the interpreted Function, which gives the same results."""
    names = [] if in_names is None else [in_names, out_names]
    f = ca.Function(name, ins, outs, *names)
    if not jit:
        return f
    from .compiled import casadi_source, shared_library
    path = shared_library(name, casadi_source(f))
    if path is None:     # no working compiler
        return f
    try:
        return ca.external(name, str(path))
    except RuntimeError:  # not loadable here (e.g. a cache folder shared with another machine)
        return f
