"""Gait-law fits of eq. (45): time and accuracy of the solvers, side by side in one run.

For orders 1-5 on the simulation grid (77 gaits) with noise: the scaled Legendre least
squares of GaitLawModel (baseline), the same model solved by cvxpy with OSQP and with
Clarabel (symmetry as equality constraints, and with sign/monotonicity constraints), and
the naive least squares on raw monomials q1^i q2^j (what eq. (45) suggests literally),
whose accuracy is compared with an exact rational solve.  Also the extraction of the
motion per cycle from one real-sized recording.  Medians of repeated runs.

    python -m benchmarks.gaitlaw_fit
"""
from __future__ import annotations

import statistics
import time

import numpy as np

from benchmarks._results import write_section
from geckoopt.gaitlaw import GaitLawModel, exponents
from problems.gait_law_fits import GaitLawFit, exact_lstsq


def median_time(fn, repeat=7):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def main():
    lines = ["| order | scaled lstsq (ms) | cvxpy OSQP sym. (×) | cvxpy Clarabel sym. (×) | OSQP + 3 constraints (×) "
             "| cond. scaled | cond. raw monomials | pred. error scaled | pred. error raw |",
             "|---|---|---|---|---|---|---|---|---|"]
    cons = ["dx:nonneg", "dx:increasing:q1", "deps:opposite_sign:q2"]
    for order in range(1, 6):
        prob = GaitLawFit(order=order, grid="sim", noise=0.5, seed=order)
        X, y = prob.X, prob.y
        t_ls = median_time(lambda: GaitLawModel(order=order, symmetric=True).fit(X, y), 15)
        t_osqp = median_time(lambda: GaitLawModel(order=order, symmetric=True, method="cvxpy").fit(X, y), 3)
        t_cla = median_time(lambda: GaitLawModel(order=order, symmetric=True, method="cvxpy",
                                                 solver="CLARABEL").fit(X, y), 3)
        t_con = median_time(lambda: GaitLawModel(order=order, constraints=cons).fit(X, y), 3)
        m = GaitLawModel(order=order).fit(X, y)
        E = exponents(order)
        u, v = m._scaled(X)
        A_s = m._design(u, v)
        A_r = X[:, [0]] ** E[:, 0] * X[:, [1]] ** E[:, 1]
        k = 1  # dx
        a_exact = np.array([float(a) for a in exact_lstsq(X, y[:, k], E)])
        p_exact = A_r @ a_exact  # float evaluation of the exact coefficients: fine at this size
        a_raw = np.linalg.lstsq(A_r, y[:, k], rcond=None)[0]
        scale = np.abs(y[:, k]).max()
        e_s = np.abs(m.predict(X)[:, k] - p_exact).max() / scale
        e_r = np.abs(A_r @ a_raw - p_exact).max() / scale
        lines.append(f"| {order} | {1e3 * t_ls:.2f} | {t_osqp / t_ls:.0f} | {t_cla / t_ls:.0f} | {t_con / t_ls:.0f} | "
                     f"{np.linalg.cond(A_s):.1e} | {np.linalg.cond(A_r):.1e} | {e_s:.1e} | {e_r:.1e} |")
        print(lines[-1], flush=True)

    # extraction of the motion per cycle: one recording of the real size (~700 samples, 12 cycles)
    from geckoopt.motion import gait_motion, recording_from_poses
    from geckoopt.pose import Pose
    from geckoopt.gait import extreme_poses

    (aA, fA), (aB, fB) = extreme_poses(70, 0.3)
    poses = [Pose.nominal(aA if n % 2 == 0 else aB, eps=90 - 7 * n, p1=(3.0 * n, n), fix=fA if n % 2 == 0 else fB)
             for n in range(27)]
    rec = recording_from_poses(poses, move=18, hold=6)
    t_ex = median_time(lambda: gait_motion(rec), 21)
    body = ("Fits of eq. (45) to 77 gaits (simulation grid) with noise; times: median, the cvxpy columns as "
            "ratio to the scaled least squares in the same run. 'pred. error' = max deviation of the fitted values "
            "from an exact rational least-squares solve, relative to max |Δx|.\n\n" + "\n".join(lines) +
            f"\n\nMotion per cycle from one recording of {len(rec)} samples (27 extreme poses): "
            f"{1e3 * t_ex:.2f} ms median.")
    print(body)
    write_section("gaitlaw_fit", body, command="python -m benchmarks.gaitlaw_fit")


if __name__ == "__main__":
    main()
