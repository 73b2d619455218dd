"""Benchmark of the measurement correction (Section 4.1): frames per second per solver and form,
on 10,000 synthetic frames and on the lab's logs, with the ratio to the scipy COBYLA
formulation of the paper's objective (per frame, as the original evaluation did), all in one run.

Run from the repo root:  python -m benchmarks.correction [--quick]
"""
from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from geckoopt.correction import Corrector, _base_functions, limb_angles
from problems.correction_frames import CorrectionFrames

from ._results import write_section


def cobyla_paper(par, m0):
    """The reference: σ(m) of equation (14) minimised per frame by COBYLA (derivative free)."""
    obj = _base_functions()["obj"]
    out = np.empty_like(m0)
    fev = 0
    for i in range(m0.shape[0]):
        p = par[i]
        res = minimize(lambda m: float(obj(m, p)[0]), m0[i], method="COBYLA",
                       options=dict(rhobeg=0.5, tol=1e-8, maxiter=20000))
        out[i], fev = res.x, fev + res.nfev
    return out, fev


def _timed(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def _real_frames(data_dir: Path):
    from geckoopt.logs import read_log
    P, A, E = [], [], []
    for path in sorted(data_dir.rglob("*.csv")):
        rec = read_log(path)
        P.append(rec.positions), A.append(rec.alpha), E.append(rec.eps)
    return np.concatenate(P), np.concatenate(A), np.concatenate(E)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer frames for the slow solvers")
    args = ap.parse_args()
    n_fast, n_slow, n_cob = 10_000, (60 if args.quick else 200), (20 if args.quick else 60)
    pr = CorrectionFrames(n=n_fast, seed=0)
    sets = {"synthetic (10,000 frames, 2 px / 2°)": (pr.positions, pr.alpha, pr.eps)}
    data = Path(os.environ.get("GECKOOPT_DATA", Path(__file__).resolve().parents[1] / ".." / "shared" / "data"))
    try:
        P, A, E = _real_frames(data.resolve())
        sets[f"real logs ({P.shape[0]} frames, {len(list(data.rglob('*.csv')))} files)"] = (P, A, E)
    except (ImportError, OSError, ValueError) as e:  # noqa: PERF203
        print(f"real logs skipped: {e}")

    rows, notes = [], []
    for label, (P, A, E) in sets.items():
        n = P.shape[0]
        ref = Corrector(solver="gn")
        par, m0, free, unseen = ref.prepare(P, limb_angles(A), E)
        solvable = ref._rank_ok(m0, par, free)
        # the slow solvers get an evenly spaced subset of the solvable frames
        sub = np.flatnonzero(solvable)[np.linspace(0, solvable.sum() - 1, n_slow).astype(int)]
        cob = sub[np.linspace(0, len(sub) - 1, n_cob).astype(int)]   # COBYLA frames ⊂ slow frames

        t_cob, (m_cob, fev) = _timed(lambda: cobyla_paper(par[cob], m0[cob]), 1)
        fps_cob = len(cob) / t_cob
        sig_cob = np.asarray(_base_functions()["obj"].map(len(cob))(m_cob.T, par[cob].T)[0]).ravel()

        configs = [("gn", "lsq", dict(jit=True), n, 5), ("gn", "lsq", dict(jit=False), n, 3),
                   ("gn", "lsq", dict(jit=True, workers=1), n, 3),
                   ("ipopt", "lsq", {}, len(sub), 1), ("sqpmethod", "lsq", {}, len(sub), 1),
                   ("fatrop", "lsq", {}, len(sub), 1), ("socp", "paper", {}, len(sub), 1),
                   ("socp", "paper", dict(workers=1), len(sub), 1), ("ipopt", "paper", {}, len(sub), 1),
                   ("sqpmethod", "paper", {}, len(sub), 1)]
        results = {}
        for solver, form, kw, count, rep in configs:
            c = Corrector(solver=solver, form=form, **kw)
            idx = np.arange(n) if count == n else sub
            pp, mm, ff, uu = par[idx], m0[idx], free[idx], unseen[idx]
            c.solve(pp[:4], mm[:4], ff[:4], uu[:4])  # warm-up: thread-local solver build
            t, res = _timed(lambda: c.solve(pp, mm, ff, uu), rep)
            name = f"{solver}{'' if kw.get('jit', True) else ' (no JIT)'}{' 1 thread' if kw.get('workers') == 1 else ''}"
            results[(name, form)] = (res, idx)
            rows.append((label, name, form, len(idx), len(idx) / t, len(idx) / t / fps_cob,
                         int(res.corrected.sum()), float(np.median(res.iterations[res.corrected])) if res.corrected.any() else float("nan")))
        # same optimum as ipopt (lsq objective, relative) on the subset both converged
        gn_res, _ = results[("gn", "lsq")]
        ip_res, ip_idx = results[("ipopt", "lsq")]
        both = ip_res.corrected & gn_res.corrected[ip_idx]
        rel = np.abs(gn_res.objective[ip_idx][both] - ip_res.objective[both]) / ip_res.objective[both]
        pap, pidx = results[("ipopt", "paper")]
        soc, _ = results[("socp", "paper")]
        # paper form: socp's σ relative to ipopt's where both converged (negative: socp lower)
        bp = soc.corrected & pap.corrected
        rp = (soc.sigma[bp] - pap.sigma[bp]) / pap.sigma[bp]
        # σ of the COBYLA frames (a subset of the slow solvers' frames) relative to socp's
        at = np.searchsorted(pidx, cob)
        rc = (sig_cob - soc.sigma[at]) / soc.sigma[at]
        notes.append(f"- {label}: gn vs ipopt (lsq) objective, max relative difference over {both.sum()} frames: "
                     f"{rel.max():.1e} (median {np.median(rel):.1e}); paper form, (σ_socp − σ_ipopt)/σ_ipopt "
                     f"over {bp.sum()} frames both converged: median {np.median(rp):+.1e}, min {rp.min():+.1e}, "
                     f"max {rp.max():+.1e}; COBYLA {len(cob)} frames, {fev / len(cob):.0f} evaluations per frame, "
                     f"(σ_COBYLA − σ_socp)/σ_socp: median {np.median(rc):+.1e}, min {rc.min():+.1e}")
        rows.append((label, "COBYLA (scipy, reference)", "paper", len(cob), fps_cob, 1.0, len(cob), float("nan")))

    lines = ["| frames | solver | form | n | frames/s | × COBYLA | converged | median iterations |",
             "|---|---|---|---|---|---|---|---|"]
    for label, name, form, k, fps, ratio, conv, it in rows:
        fps_s = f"{fps:,.0f}" if fps >= 100 else f"{fps:.3g}"
        lines.append(f"| {label} | {name} | {form} | {k} | {fps_s} | {ratio:,.0f} | {conv}/{k} | {it:g} |")
    body = ("Times are the medians of repeated runs (5 for gn with JIT, 3 for the other gn rows, "
            "1 for the slow solvers) of `Corrector.solve` on prepared frames, 2 worker threads unless noted; "
            "slow solvers and COBYLA on an evenly spaced subset of the solvable frames.\n\n"
            + "\n".join(lines) + "\n\n" + "\n".join(notes))
    print(body)
    write_section("correction", body, command="python -m benchmarks.correction" + (" --quick" if args.quick else ""))


if __name__ == "__main__":
    main()
