"""Section 8 of the supplement: influence of the model order of the gait-law polynomial.

Simulation protocol of ../shared/spec/MODEL.md §4 (the one behind Figure 11): weights
(0.1, 1, 10), vS11 lengths, c1 = 1 on all legs, heading 90° at the start, references
[A, B, A] for q2 ≥ 0 and [B, A, B] for q2 < 0 (geckoopt.simulation.cycle_motion); grid
q1 ∈ {30, ..., 90}, q2 ∈ {−0.5, ..., 0.5}.  Fits eq. (45) of orders 1-5 to the whole
grid; the error of a gait is the position error ‖(Δx, Δy)_fit − (Δx, Δy)_sim‖ (mm), and
the mean error is the mean over q1 ≥ 40 of the mean over q2.  Prints them beside the
supplement's 9.5 mm (order 2) and 4 mm (order 4), and draws the heatmap of Figure 11.

    python experiments/model_order_study.py [--out experiments/out] [--workers 2] [--fresh]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from geckoopt.gaitlaw import GaitLawModel  # noqa: E402

Q1 = np.arange(30.0, 91.0, 10.0)
Q2 = np.round(np.arange(-0.5, 0.51, 0.1), 10) + 0.0  # + 0.0: no "-0"
SUPPLEMENT_MM = {2: 9.5, 4: 4.0}


def _simulate(args):
    from geckoopt.simulation import cycle_motion

    q1, q2 = args
    try:
        return cycle_motion(q1, q2, c1=1.0, weights="schiller2020", robot="vS11"), ""
    except Exception as e:  # a failed solve is reported, never hidden
        return (np.nan, np.nan, np.nan), f"{type(e).__name__}: {e}"


def simulate_grid(workers: int = 2):
    """(X (n, 2), Y (n, 3) [Δε deg, Δx cm, Δy cm], failures {(q1, q2): message})."""
    X = np.array([[a, b] for a in Q1 for b in Q2])
    if workers > 1:
        with ProcessPoolExecutor(workers) as ex:
            res = list(ex.map(_simulate, map(tuple, X)))
    else:
        res = [_simulate(tuple(x)) for x in X]
    Y = np.array([r[0] for r in res], dtype=float)
    fails = {tuple(x): r[1] for x, r in zip(X, res) if r[1]}
    return X, Y, fails


def order_errors(X, Y, orders=range(1, 6)):
    """Per order: (error per gait in mm (n,), mean error in mm by the protocol, Δx-only mean)."""
    ok = np.isfinite(Y).all(axis=1)
    out = {}
    for order in orders:
        m = GaitLawModel(order=order).fit(X[ok], Y[ok])
        P = m.predict(X)
        err = np.full(len(X), np.nan)
        err[ok] = 10.0 * np.linalg.norm(P[ok, 1:] - Y[ok, 1:], axis=1)  # cm -> mm
        errx = np.full(len(X), np.nan)
        errx[ok] = 10.0 * np.abs(P[ok, 1] - Y[ok, 1])
        out[order] = (err, protocol_mean(X, err), protocol_mean(X, errx))
    return out


def protocol_mean(X, err):
    """Mean over q1 ≥ 40 of the mean over q2 (MODEL.md §4)."""
    per_q1 = [np.nanmean(err[X[:, 0] == q1]) for q1 in Q1 if q1 >= 40]
    return float(np.mean(per_q1))


def heatmap(X, errors, path):
    import matplotlib.pyplot as plt

    orders = sorted(errors)
    vmax = max(np.nanmax(e[0]) for e in errors.values())
    fig, ax = plt.subplots(1, len(orders), figsize=(3.3 * len(orders) + 1, 3.6), sharey=True)
    for a, order in zip(ax, orders):
        err, mean, _ = errors[order]
        E = err.reshape(len(Q1), len(Q2))
        im = a.imshow(E, origin="lower", aspect="auto", cmap="viridis", vmin=0, vmax=vmax,
                      extent=[Q2[0] - 0.05, Q2[-1] + 0.05, Q1[0] - 5, Q1[-1] + 5])
        ref = f" (suppl. {SUPPLEMENT_MM[order]:g})" if order in SUPPLEMENT_MM else ""
        a.set_title(f"order {order}: mean {mean:.1f} mm{ref}", fontsize=9)
        a.set_xlabel("q2")
    ax[0].set_ylabel("q1 (deg)")
    fig.colorbar(im, ax=ax, label="position error |Δx_fit − Δx_sim| (mm)")
    fig.suptitle("Figure 11: fit error of eq. (45) per gait and model order (simulation, MODEL.md §4)", fontsize=10)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(ROOT / "experiments" / "out"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--fresh", action="store_true", help="re-simulate even if the grid is cached")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cache = out / "model_order_grid.h5"
    import h5py

    from geckoopt.h5io import atomic_h5, write_dataset

    if cache.exists() and not args.fresh:
        with h5py.File(cache, "r") as f:
            X, Y = f["X"][()], f["Y"][()]
            fails = {tuple(k): v for k, v in json.loads(f.attrs.get("failures", "[]"))}
        print(f"simulated grid read from {cache} (use --fresh to re-simulate)")
    else:
        t = time.perf_counter()
        X, Y, fails = simulate_grid(args.workers)
        print(f"simulated {len(X)} gaits in {time.perf_counter() - t:.1f} s ({args.workers} workers)")
        with atomic_h5(cache) as f:
            f.attrs["protocol"] = "MODEL.md §4: weights (0.1, 1, 10), vS11, c1 = 1, eps0 = 90 deg, [A,B,A] / [B,A,B]"
            write_dataset(f, "X", X, unit="deg|1", columns="q1, q2")
            write_dataset(f, "Y", Y, unit="deg|cm|cm", columns="deps, dx, dy")
            f.attrs["failures"] = json.dumps([[list(k), v] for k, v in fails.items()])
    for (q1, q2), msg in fails.items():
        print(f"  simulation failed at q1={q1:g}, q2={q2:g}: {msg}")
    n_bad = int((~np.isfinite(Y).all(axis=1)).sum())
    print(f"{len(X) - n_bad} of {len(X)} gaits simulated" + (f", {n_bad} failed (left out of the fits)" if n_bad else ""))
    errors = order_errors(X, Y)
    print(f"\n{'order':>5} {'mean error/mm':>14} {'supplement/mm':>14} {'ratio':>6} {'Δx-only/mm':>11}")
    for order, (err, mean, meanx) in errors.items():
        ref = SUPPLEMENT_MM.get(order)
        print(f"{order:5d} {mean:14.2f} {ref if ref else '':>14} {mean / ref if ref else float('nan'):6.2f} {meanx:11.2f}")
    heatmap(X, errors, out / "fig11_model_order.png")
    print(f"\nheatmap: {out / 'fig11_model_order.png'}")


if __name__ == "__main__":
    main()
