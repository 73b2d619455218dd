"""Gait sweeps: the per-cycle motion and stress over a grid of (q1, q2), optionally c1 and
weight sets (the supplement's Sections 3 and 8), side by side in worker processes."""
from __future__ import annotations

import itertools
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from .h5io import atomic_h5, set_attrs, write_dataset
from .robot import get_weights

__all__ = ["SweepResult", "sweep", "parse_range"]


def parse_range(text: str) -> np.ndarray:
    """'a:b:s' (inclusive of b, to rounding) or 'a,b,c' or 'a' into an array of floats."""
    text = str(text).strip()
    try:
        if ":" in text:
            a, b, s = (float(v) for v in text.split(":"))
            if s <= 0:
                raise ValueError
            n = int(np.floor((b - a) / s + 1e-9)) + 1
            return np.round(a + s * np.arange(n), 10) + 0.0   # + 0.0: no negative zero
        return np.array([float(v) for v in text.split(",") if v.strip()]) + 0.0
    except ValueError:
        raise ValueError(f"expected 'start:stop:step' (step > 0) or 'a,b,c', got {text!r}") from None


@dataclass
class SweepResult:
    """Results on the grid (weights × c1 × q1 × q2), cycles along the last axis.

    deps_deg, dx_cm, dy_cm: (nw, nc, n1, n2, cycles) per-cycle motion; stress:
    (nw, nc, n1, n2, 2·cycles+1) J per pose; converged: same shape, bool; the
    parameters as given.  ``ok`` is True when every solve converged.
    """

    q1: np.ndarray
    q2: np.ndarray
    c1: np.ndarray
    weights: np.ndarray
    cycles: int
    robot: str
    solver: str
    c1_fixed_only: bool
    deps_deg: np.ndarray
    dx_cm: np.ndarray
    dy_cm: np.ndarray
    stress: np.ndarray
    converged: np.ndarray

    @property
    def ok(self) -> bool:
        return bool(self.converged.all())

    @property
    def mean_stress(self) -> np.ndarray:
        """Mean J over the simulated poses after the first, (nw, nc, n1, n2)."""
        return self.stress[..., 1:].mean(axis=-1)

    def write_h5(self, path, attrs: dict | None = None) -> None:
        """Write to HDF5 atomically, every parameter as an attribute, units on datasets;
        ``attrs``: further file attributes (e.g. a study's definitions)."""
        with atomic_h5(path) as f:
            set_attrs(f, {"kind": "geckoopt.sweep", "robot": self.robot, "solver": self.solver,
                          "cycles": self.cycles, "c1_fixed_only": int(self.c1_fixed_only),
                          "axes": ["weights", "c1", "q1", "q2", "cycle|pose"],
                          "protocol": "MODEL.md §4: start A for q2>=0, B for q2<0; eps0 = 90 deg"})
            write_dataset(f, "q1", self.q1, "deg")
            write_dataset(f, "q2", self.q2, "1")
            write_dataset(f, "c1", self.c1, "1")
            write_dataset(f, "weights", self.weights, "1", columns=["f_l", "f_o", "f_a"])
            write_dataset(f, "deps", self.deps_deg, "deg", meaning="change of heading per cycle")
            write_dataset(f, "dx", self.dx_cm, "cm", meaning="forward motion per cycle, robot frame")
            write_dataset(f, "dy", self.dy_cm, "cm", meaning="leftward motion per cycle, robot frame")
            write_dataset(f, "stress", self.stress, "1", meaning="inner stress J per pose (deg, cm units)")
            write_dataset(f, "converged", self.converged.astype(np.uint8), "1")
            set_attrs(f, attrs or {})

    @classmethod
    def read_h5(cls, path) -> "SweepResult":
        import h5py
        with h5py.File(path, "r") as f:
            a = f.attrs
            return cls(f["q1"][()], f["q2"][()], f["c1"][()], f["weights"][()], int(a["cycles"]),
                       str(a["robot"]), str(a["solver"]), bool(a["c1_fixed_only"]), f["deps"][()],
                       f["dx"][()], f["dy"][()], f["stress"][()], f["converged"][()].astype(bool))


def _run_chunk(args):
    """Worker: simulate a list of gaits with one simulator (built once per process); with
    solver 'socp' all gaits of the chunk in lock step (simulation.simulate_gaits)."""
    from .simulation import PoseSimulator, simulate_gait, simulate_gaits
    jobs, robot, solver, cycles, c1_fixed_only = args
    if solver == "socp":
        sim = PoseSimulator(robot, solver=solver, strict=False)
        gaits = simulate_gaits([dict(q1=q1, q2=q2, c1=c1, cycles=cycles, weights=w, c1_fixed_only=c1_fixed_only)
                                for _, q1, q2, c1, w in jobs], simulator=sim)
        return [(idx, g.deps_deg, g.dx_cm, g.dy_cm, g.stress, np.array([s.ok for s in g.statuses]))
                for (idx, *_), g in zip(jobs, gaits)]
    sims = {}
    out = []
    for idx, q1, q2, c1, w in jobs:
        sim = sims.get(w) or sims.setdefault(w, PoseSimulator(robot, w, solver=solver, strict=False))
        g = simulate_gait(q1, q2, c1, cycles=cycles, weights=w, c1_fixed_only=c1_fixed_only, simulator=sim)
        out.append((idx, g.deps_deg, g.dx_cm, g.dy_cm, g.stress, np.array([s.ok for s in g.statuses])))
    return out


def sweep(q1_values, q2_values, c1=1.0, weights="schiller2020", robot: str = "vS11",
          solver: str | None = None, cycles: int = 1, c1_fixed_only: bool = False,
          workers: int = 1, progress: bool = True) -> SweepResult:
    """Simulate every gait of the grid; independent gaits run side by side in ``workers``
    processes (1: in this process).  ``c1`` and ``weights`` may be one value or a list
    (weights: names, 'a,b,c' strings or triples).  Failed solves are flagged in
    ``converged`` (never silently dropped)."""
    from tqdm import tqdm

    from .simulation import DEFAULT_SOLVER
    q1 = np.atleast_1d(np.asarray(q1_values, dtype=float)) + 0.0
    q2 = np.atleast_1d(np.asarray(q2_values, dtype=float)) + 0.0
    c1s = np.atleast_1d(np.asarray(c1, dtype=float))
    if isinstance(weights, str) or (len(weights) == 3 and all(isinstance(v, (int, float, np.number)) for v in weights)):
        weights = [weights]
    ws = [tuple(get_weights(w)) for w in weights]
    solver = solver or DEFAULT_SOLVER
    shape = (len(ws), len(c1s), len(q1), len(q2))
    jobs = [(idx, q1[idx[2]], q2[idx[3]], c1s[idx[1]], ws[idx[0]])
            for idx in itertools.product(*[range(n) for n in shape])]
    npose = 2 * cycles + 1
    deps, dx, dy = (np.full(shape + (cycles,), np.nan) for _ in range(3))
    J = np.full(shape + (npose,), np.nan)
    conv = np.zeros(shape + (npose,), bool)
    workers = max(1, min(int(workers), os.cpu_count() or 1))
    # lock-step batches amortise the per-call overhead: few large chunks for 'socp'
    nchunk = max(1, min(len(jobs), workers * (2 if solver == "socp" else 8)))
    chunks = [jobs[i::nchunk] for i in range(nchunk)]
    payload = [(c, robot, solver, cycles, c1_fixed_only) for c in chunks]
    bar = tqdm(total=len(jobs), desc="gaits", unit="gait", disable=not progress)

    def collect(results):
        for idx, a, b, c, s, ok in results:
            deps[idx], dx[idx], dy[idx], J[idx], conv[idx] = a, b, c, s, ok
        bar.update(len(results))

    if workers == 1:
        for p in payload:
            collect(_run_chunk(p))
    else:
        with ProcessPoolExecutor(workers) as ex:
            for res in ex.map(_run_chunk, payload):
                collect(res)
    bar.close()
    return SweepResult(q1, q2, c1s, np.array(ws), cycles, robot, solver, c1_fixed_only,
                       deps, dx, dy, J, conv)
