"""Benchmark of the pose simulation: time per pose of each solver and of an SLSQP reference
formulation (scipy, non-smooth J, finite-difference gradients) on the same poses of real
gaits, in one run, serial and batched (PoseSimulator.step_batch); plus the Figure 11 grid (77
gaits) serial, batched and in 2 processes.  The conic route ('socp') runs with the certified
held-set fast path (the default; hinted as in a gait: the previous step of the same
fixation, else the last step) and without it; compiled (the default when a C compiler
works, geckoopt.compiled) and in numpy; with 1 and 3 start guesses.  Run: python -m benchmarks.pose_simulation 200 50"""
from __future__ import annotations

import sys
import time

import numpy as np
from scipy.optimize import minimize

from benchmarks._results import write_section
from geckoopt import kinematics
from geckoopt.held_set_newton import KKTEvaluator, native_library
from geckoopt.pose import Pose
from geckoopt.robot import FOOT_MARKER
from geckoopt.simulation import PoseSimulator, simulate_gait, simulate_gaits, stress
from geckoopt.sweep import sweep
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


def _grid():
    return np.arange(30.0, 91.0, 10.0), np.round(np.arange(-0.5, 0.51, 0.1), 1) + 0.0


def _gait_hints(probs, results):
    """The hint simulate_gait gives each step: the result of the previous step of the same
    fixation in the same gait, else of the gait's last step (None for a gait's first)."""
    hints, by_key, last = [], {}, {}
    for pr, r in zip(probs, results):
        g = pr.name.split(" step")[0] + str(pr.weights)
        key = tuple(int(v) for v in pr.fix)
        hints.append(by_key.get((g, key), last.get(g)))
        by_key[(g, key)] = last[g] = r
    return hints


def main():
    if native_library() is None:
        print("note: no compiled library (no C compiler, or GECKOOPT_JIT=0): the default rows run numpy")
    probs = gait_problems(N_POSES, seed=0)
    rows, times = [], {}
    # (label, key, solver, fast path, gait hints, variant)
    modes = [("socp + held-set fast path, compiled, gait hints (default)", "fast", "socp", True, True, None),
             ("socp + fast path, 3 start guesses (fast_attempts=3)", "fast3", "socp", True, True, "attempts"),
             ("socp + fast path in numpy (no C compiler), gait hints", "fast_np", "socp", True, True, "numpy"),
             ("socp + held-set fast path, no hints (cold)", "fast_cold", "socp", True, False, None),
             ("socp, conic route only (fast_path=False)", "socp", "socp", False, False, None),
             ("ipopt", "ipopt", "ipopt", False, False, None), ("sqpmethod", "sqpmethod", "sqpmethod", False, False, None)]
    hints = [None] * len(probs)
    stresses = {}
    for label, key, solver, fast, hinted, variant in modes:
        sims = {}
        t_all, ok, served, results = [], 0, 0, []
        for i, pr in enumerate(probs):
            if pr.weights not in sims:
                sim = sims[pr.weights] = PoseSimulator(weights=pr.weights, solver=solver, strict=False,
                                                       fast_path=fast)
                if variant == "attempts":
                    sim.fast_attempts = 3
                elif variant == "numpy":
                    sim._kkt = KKTEvaluator(native=False)
            sim = sims[pr.weights]
            h = _gait_hints(probs[:i + 1], results + [None])[-1] if hinted else None
            t = time.perf_counter()
            r = sim.step(pr.prev, pr.alpha_ref_deg, pr.fix, hint=h)
            t_all.append(time.perf_counter() - t)
            results.append(r)
            ok += r.ok
            served += r.route == "held_set"
        if key == "fast":
            hints = _gait_hints(probs, results)
        stresses[key] = [r.stress if r.ok else np.nan for r in results]
        times[key] = np.median(t_all)
        rows.append((label, key, len(probs), times[key] * 1e3, np.mean(t_all) * 1e3, 100.0 * served / len(probs),
                     100.0 * ok / len(probs)))
    # batched: the same poses (independent problems) in one lock-step call (with the fast
    # path: the same hints); time per pose = total / poses, median over repeats
    args = ([pr.prev for pr in probs], [pr.alpha_ref_deg for pr in probs], [pr.fix for pr in probs])
    ws = [pr.weights for pr in probs]
    for label, key, fast in (("socp + fast path, step_batch of all poses (total/poses)", "batch_fast", True),
                             ("socp only, step_batch of all poses (total/poses)", "batch", False)):
        sim = PoseSimulator(strict=False, fast_path=fast)
        t_rep = []
        for _ in range(3):
            t = time.perf_counter()
            out = sim.step_batch(*args, weights=ws, hints=hints if fast else None)
            t_rep.append((time.perf_counter() - t) / len(probs))
        times[key] = np.median(t_rep)
        rows.append((label, key, len(probs), times[key] * 1e3, times[key] * 1e3,
                     100.0 * sum(r.route == "held_set" for r in out) / len(probs),
                     100.0 * sum(r.ok for r in out) / len(probs)))
    t_all, ok = [], 0
    ell_nom = PoseSimulator().ell_nom
    for pr in probs[:N_SLSQP]:
        t = time.perf_counter()
        o, _ = slsqp_step(pr, ell_nom)
        t_all.append(time.perf_counter() - t)
        ok += o
    times["slsqp"] = np.median(t_all)
    rows.append(("SLSQP (scipy, FD gradients)", "slsqp", N_SLSQP, times["slsqp"] * 1e3, np.mean(t_all) * 1e3, 0.0,
                 100.0 * ok / N_SLSQP))
    q1s, q2s = _grid()
    w = (0.1, 1, 10)
    grid = {}
    for fast in (True, False):
        sim = PoseSimulator(weights=w, strict=False, fast_path=fast)
        tag = "fast path + socp" if fast else "socp only"
        t = time.perf_counter()
        gs = [simulate_gait(q1, q2, weights=w, simulator=sim) for q1 in q1s for q2 in q2s]
        served = sum(s.solver_status.startswith("held-set") for g in gs for s in g.statuses)
        grid[f"serial (simulate_gait per gait), {tag}"] = (time.perf_counter() - t, sum(not g.ok for g in gs),
                                                          served)
        t = time.perf_counter()
        gs = simulate_gaits([dict(q1=q1, q2=q2, weights=w) for q1 in q1s for q2 in q2s], simulator=sim)
        served = sum(s.solver_status.startswith("held-set") for g in gs for s in g.statuses)
        grid[f"batched (simulate_gaits, all 77 in lock step), {tag}"] = (time.perf_counter() - t,
                                                                       sum(not g.ok for g in gs), served)
    for workers in (1, 2):
        t = time.perf_counter()
        sw = sweep(q1s, q2s, weights=[w], workers=workers, progress=False)
        name = f"geckoopt.sweep, {workers} process{'es (incl. start-up)' if workers > 1 else ''} (batched, default)"
        grid[name] = (time.perf_counter() - t, int((~sw.converged).any(axis=-1).sum()), None)
    body = ["| solver | poses | median ms/pose | mean ms/pose | served by fast path % | ratio SLSQP/solver "
            "(medians) | converged % | J above the conic route's |", "|---|---|---|---|---|---|---|---|"]
    ref = np.array(stresses["socp"])
    for name, key, n, ms, mean, share, conv in rows:
        worse = ""
        if key in stresses:
            Jm = np.array(stresses[key])
            both = np.isfinite(Jm) & np.isfinite(ref)
            worse = int(np.sum(Jm[both] > ref[both] * (1 + 1e-9) + 1e-12))
        body.append(f"| {name} | {n} | {ms:.2f} | {mean:.2f} | {share:.1f} | {times['slsqp'] / times[key]:.1f} "
                    f"| {conv:.1f} | {worse} |")
    body.append("\nJ above the conic route's: poses (both converged) where this mode's J exceeds the conic "
                "route's by more than 1e-9 (relative): the problem is non-convex, a route can stop in another "
                "local minimum.")
    body.append("\nsqpmethod: its time is a time to failure (it converges on almost none of the poses), not a "
                "solve time; ipopt fails on some poses too (see converged %).")
    body.append("\nFigure 11 grid (77 gaits = 154 solved poses, weights 0.1/1/10, solver socp):\n")
    body.append("| mode | seconds | gaits with a failed solve | poses served by the fast path |")
    body.append("|---|---|---|---|")
    for name, (sec, bad, served) in grid.items():
        body.append(f"| {name} | {sec:.2f} | {bad} | {'' if served is None else served} |")
    body.append("\nPoses: the steps of random real gaits (problems/pose_simulation.gait_problems, seed 0, "
                "three weight sets in turn); every mode solves the same poses in the same process; the "
                "hinted fast path gets the hints simulate_gait would give (results of the earlier steps of the "
                "same gait in that run). SLSQP is "
                "run on the first poses only (median time per pose). The batched modes give the same poses "
                "as the serial ones bit for bit (tests/test_simulation.py).")
    text = "\n".join(body)
    print(text)
    write_section("pose_simulation", text, command=f"python -m benchmarks.pose_simulation {N_POSES} {N_SLSQP}")


if __name__ == "__main__":
    main()
