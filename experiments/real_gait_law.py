"""The whole chain on the lab's real gait-law grid (c110_redo: c1 = 1.0, 30 gaits).

import (geckoopt.logs) -> correct every frame (Section 4.1) -> extract the motion per
cycle of every gait (Sections 4.5-4.8, first cycle dropped) -> fit the order-2 gait law
of eq. (45) -> per-gait table, coefficients, measured and fitted surfaces.  Also draws
Figure 7 (heading trends), Figure 9 (Section 6 on the slow runs) and Figure 10
(Section 7 on one gait).

    python experiments/real_gait_law.py [--data ../shared/data] [--out experiments/out] [--no-correct]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from geckoopt.gaitlaw import GaitLawModel, weights_from_spread  # noqa: E402
from geckoopt.logs import read_log  # noqa: E402
from geckoopt.motion import (corrected_recording, extract, fit_data, plot_heading_trends, plot_section6,  # noqa: E402
                             plot_section7, section6, section7, write_motions)


def surfaces(motions, models, path, title):
    import matplotlib.pyplot as plt

    X, y, s, n = fit_data(motions)
    q2f = np.linspace(-0.55, 0.55, 101)
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.6))
    labels = ("Δε (deg)", "Δx forward (cm)", "Δy left (cm)")
    for k in range(3):
        for c, q1 in enumerate(sorted(set(X[:, 0]))):
            sel = X[:, 0] == q1
            ax[k].errorbar(X[sel, 1], y[sel, k], yerr=s[sel, k], fmt="o", color=f"C{c}", ms=4, capsize=2,
                           label=f"q1 = {q1:g}°")
            for (name, m), ls in zip(models.items(), ("-", "--")):
                P = m.predict(np.column_stack([np.full_like(q2f, q1), q2f]))
                ax[k].plot(q2f, P[:, k], ls, color=f"C{c}", lw=1, label=name if c == 0 else None)
        ax[k].set_xlabel("q2")
        ax[k].set_ylabel(labels[k])
        ax[k].grid(alpha=0.3)
    ax[0].legend(fontsize=7, ncol=2)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", default=os.environ.get("GECKOOPT_DATA", str(ROOT.parent / "shared" / "data")))
    ap.add_argument("--out", default=str(ROOT / "experiments" / "out"))
    ap.add_argument("--no-correct", action="store_true", help="skip the correction of the frames")
    args = ap.parse_args()
    data, out = Path(args.data), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    files = sorted((data / "2020_01_GaitLawExp" / "c110_redo").glob("q1_*q2_*.csv"))
    if not files:
        sys.exit(f"no recordings in {data}/2020_01_GaitLawExp/c110_redo (set --data or GECKOOPT_DATA)")
    t0 = time.perf_counter()
    raw = {f.stem: read_log(f) for f in files}
    recs = raw
    if not args.no_correct:
        recs = {}
        for name, rec in raw.items():
            recs[name], c = corrected_recording(rec)
            if c["frames_not_corrected"]:
                print(f"{name}: {c['frames_not_corrected']} of {c['frames']} frames not corrected (left NaN)")
    t1 = time.perf_counter()
    motions = extract(recs)
    raw_motions = extract(raw)
    write_motions(out / "real_cycles.h5", motions, dict(corrected=not args.no_correct))
    print(f"{len(motions)} gaits from {len(files)} files (import + correction {t1 - t0:.1f} s)\n")
    print(f"{'gait':<13} {'q1':>4} {'q2':>5} | {'Δε/deg':>7} {'±':>5} {'Δx/cm':>6} {'±':>5} {'Δy/cm':>6} {'±':>5} "
          f"{'cyc':>3} {'unmeas':>6} | raw: {'Δε':>6} {'Δx':>6} {'Δy':>6} {'cyc':>3}")
    for g, r in zip(motions, raw_motions):
        print(f"{g.name:<13} {g.q1:4g} {g.q2:5g} | {g.deps_deg:7.2f} {g.deps_deg_std:5.2f} {g.dx_cm:6.2f} "
              f"{g.dx_cm_std:5.2f} {g.dy_cm:6.2f} {g.dy_cm_std:5.2f} {g.n_cycles:3d} "
              f"{g.drops['cycles_unmeasured']:6d} |      {r.deps_deg:6.2f} {r.dx_cm:6.2f} {r.dy_cm:6.2f} {r.n_cycles:3d}")
    X, y, s, n = fit_data(motions)
    models = {
        "order 2": GaitLawModel(order=2).fit(X, y),
        "order 2 symmetric, weighted": GaitLawModel(order=2, symmetric=True).fit(X, y, weights_from_spread(s, n)),
    }
    for name, m in models.items():
        m.save(out / f"real_law_{name.split(',')[0].replace(' ', '_')}.h5")
        print(f"\n{name}: rms residual Δε {m.residual_rms_[0]:.2f} deg, Δx {m.residual_rms_[1]:.2f} cm, "
              f"Δy {m.residual_rms_[2]:.2f} cm; coefficients a_ij of eq. (45) (q1 in deg):")
        print(f"  {'i':>2} {'j':>2} {'Δε':>12} {'Δx':>12} {'Δy':>12}")
        for row in m.coefficient_table():
            print(f"  {row['i']:2d} {row['j']:2d} {row['deps']:12.5g} {row['dx']:12.5g} {row['dy']:12.5g}")
    surfaces(motions, models, out / "real_gait_law_surfaces.png",
             "real grid c110_redo (corrected): measured mean ± std per gait, fitted order-2 laws")
    plot_heading_trends([(g.name, r.cycles) for g, r in zip(motions, raw_motions) if g.q1 in (70.0, 80.0)],
                        out / "fig7_heading_trends.png",
                        "Figure 7: ε of the extreme poses and least-squares lines, q1 = 70°, 80° (raw tags)")
    slow = sorted((data / "2020_01_GaitLawExp" / "c110_redo_slow" / "q1_80q2_05").glob("*.csv"))
    if slow:
        plot_section6(section6([read_log(f) for f in slow]), out / "fig9_section6.png",
                      "Figure 9: Section 6, three slow runs of q1 = 80°, q2 = 0.5")
    plot_section7(section7(raw["q1_80q2_03"]), out / "fig10_section7.png", "Figure 10: Section 7, q1 = 80°, q2 = 0.3")
    print(f"\nfigures and tables in {out}")


if __name__ == "__main__":
    main()
