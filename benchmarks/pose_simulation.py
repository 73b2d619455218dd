"""Benchmark of the pose simulation: time per pose of each solver and of an SLSQP reference
formulation (scipy, non-smooth J, finite-difference gradients) on the same poses of real
gaits, in one run; plus the Figure 11 grid (77 gaits).  Run: python -m benchmarks.pose_simulation"""
from __future__ import annotations

import sys
import time

import numpy as np
from scipy.optimize import minimize

from benchmarks._results import write_section
from geckoopt import kinematics
from geckoopt.pose import Pose
from geckoopt.robot import FOOT_MARKER
from geckoopt.simulation import PoseSimulator, simulate_gait, stress
from problems.pose_simulation import gait_problems

N_POSES = int(sys.argv[1]) if len(sys.argv) > 1 else 200
N_SLSQP = int(sys.argv[2]) if len(sys.argv) > 2 else 50


def slsqp_step(pr, ell_nom):
    """The reference formulation: SLSQP on the original non-smooth J (deg, cm units)."""
    fixed = [k for k in range(4) if pr.fix[k]]
    tf = pr.prev.feet[fixed].ravel()

    def J(x):
        return stress(Pose.from_vector(x, pr.fix), pr.prev, pr.alpha_ref_deg, pr.fix, pr.weights, ell_nom)

    def ceq(x):
        return kinematics.markers(x[0:5], x[5:10], x[10], x[11:13])[list(FOOT_MARKER)][fixed].ravel() - tf
    lo = np.r_[pr.alpha_ref_deg - 100, 0.9 * ell_nom, [-1e4] * 3]
    hi = np.r_[pr.alpha_ref_deg + 100, 1.1 * ell_nom, [1e4] * 3]
    res = minimize(J, np.clip(pr.prev.as_vector(), lo, hi), method="SLSQP", bounds=list(zip(lo, hi)),
                   constraints=[{"type": "eq", "fun": ceq}], options={"maxiter": 300, "ftol": 1e-10})
    ok = res.success and np.max(np.abs(ceq(res.x))) < 1e-6
    return ok, res.fun


def main():
    probs = gait_problems(N_POSES, seed=0)
    rows, times = [], {}
    for solver in ("socp", "ipopt", "sqpmethod"):
        sims = {}
        t_all, ok = [], 0
        for pr in probs:
            sim = sims.setdefault(pr.weights, PoseSimulator(weights=pr.weights, solver=solver, strict=False))
            t = time.perf_counter()
            r = sim.step(pr.prev, pr.alpha_ref_deg, pr.fix)
            t_all.append(time.perf_counter() - t)
            ok += r.ok
        times[solver] = np.median(t_all)
        rows.append((solver, len(probs), times[solver] * 1e3, 100.0 * ok / len(probs)))
    t_all, ok = [], 0
    ell_nom = PoseSimulator().ell_nom
    for pr in probs[:N_SLSQP]:
        t = time.perf_counter()
        o, _ = slsqp_step(pr, ell_nom)
        t_all.append(time.perf_counter() - t)
        ok += o
    times["slsqp"] = np.median(t_all)
    rows.append(("SLSQP (scipy, FD gradients)", N_SLSQP, times["slsqp"] * 1e3, 100.0 * ok / N_SLSQP))
    sim = PoseSimulator(weights=(0.1, 1, 10), strict=False)
    t = time.perf_counter()
    nbad = 0
    for q1 in range(30, 91, 10):
        for q2 in np.round(np.arange(-0.5, 0.51, 0.1), 1) + 0.0:
            nbad += not simulate_gait(q1, q2, weights=(0.1, 1, 10), simulator=sim).ok
    t_grid = time.perf_counter() - t
    from geckoopt.sweep import sweep
    t = time.perf_counter()
    sw = sweep(np.arange(30.0, 91.0, 10.0), np.round(np.arange(-0.5, 0.51, 0.1), 1) + 0.0,
               weights=[(0.1, 1, 10)], workers=2, progress=False)
    t_grid2 = time.perf_counter() - t
    body = ["| solver | poses | median ms/pose | ratio SLSQP/solver | converged % |", "|---|---|---|---|---|"]
    for name, n, ms, conv in rows:
        key = name.split()[0].lower()
        key = key if key in times else 'slsqp'
        body.append(f"| {name} | {n} | {ms:.2f} | {times['slsqp'] / times.get(key, times['slsqp']):.1f} | {conv:.1f} |")
    body.append(f"\nFigure 11 grid (77 gaits, weights 0.1/1/10, default solver {sim.solver}): serial "
                f"{t_grid:.2f} s, {nbad} gaits with a failed solve; geckoopt.sweep with 2 worker processes "
                f"(incl. process start-up) {t_grid2:.2f} s, {int((~sw.converged).sum())} failed solves.")
    body.append("\nPoses: the steps of random real gaits (problems/pose_simulation.gait_problems, seed 0, "
                "three weight sets in turn). SLSQP is run on the first poses only (its time per pose).")
    text = "\n".join(body)
    print(text)
    write_section("pose_simulation", text, command=f"python -m benchmarks.pose_simulation {N_POSES} {N_SLSQP}")


if __name__ == "__main__":
    main()
