"""Section 3.1 of the supplement: the additional bending c1 by simulation (Figure 4, Table 2).

For step lengths q1 ∈ {60, 70, 80, 90} the gaits of the grid (steering q2 × additional
bending c1 ∈ [0, 2]) are simulated with each of the three weight sets (f_l, f_o, f_a) of
the supplement: (0.1, 1, 10) of Schiller et al. 2020, the modified (0.2, 12.1, 6.1) and
the paper's (89, 10, 5.9) (geckoopt.robot.WEIGHT_SETS), by geckoopt.sweep.sweep.

Definitions
-----------
* Gait: MODEL.md §4 protocol (heading 90° at the start, first pose A for q2 ≥ 0 and B for
  q2 < 0, the first pose the forward kinematics of its reference), ``cycles`` cycles
  (default 2), i.e. 2·cycles pose solves after the initial pose.
* Stress of a gait: the mean inner stress J (MODEL.md §3, deg/cm units) of the two poses
  reached in the LAST cycle (poses 2·cycles − 1 and 2·cycles).  The first cycle starts
  from an unstressed forward-kinematics pose and is not representative, so it is dropped,
  following the supplement's Section 5.2 ("the initial cycle is always a bit different").
* Δε per cycle: the change of heading over the last cycle (deg; > 0 counter-clockwise).
* A gait counts as converged only if every one of its solves converged (later poses start
  from earlier ones).  Non-converged gaits are masked (hatched grey in the figures),
  never shown as numbers, and counted in the printed summary.
* Table 2 (the c1 with least stress per q1): for each weight set and q1, S(c1) = mean of
  the gait stress over the steering magnitudes |q2| of the grid; the chosen c1 is argmin S
  over the c1 grid.  The gait (q1, −q2) is the mirror image of (q1, q2) (same stress; the
  sweep agrees to ~1e-5 relative), so a |q2| takes the mean of the converged gaits of ±q2
  and a single failed gait costs nothing.  So that every c1 is compared on the same gaits,
  a |q2| where both ±q2 failed for some c1 is left out of S for all c1 (counted in the
  table); no c1 candidate is ever dropped.  q2 = 0 does not depend on c1 (the term is
  c1·q1·q2), so it only shifts S.

Which c1 variant
----------------
The supplement calls c1 "additional bending for fixed legs" throughout (the title of
Section 3, Table 2's caption, Figures 4 and 5), so the study defaults to the gait-law
variant that applies the c1 term only to the legs whose feet are fixed in the pose
(``--c1-fixed-only``, default); ``--c1-all-legs`` runs the variant of MODEL.md §4's main
formula (c1 on every leg).

Outputs (in ``--out``, default experiments/out): ``c1_study.h5`` (the sweep, written
atomically by SweepResult.write_h5, plus the study's definitions as attributes),
``fig4_c1_stress.png`` and ``fig4_c1_deps.png`` (rows = weight sets, columns = q1,
heat maps over q2 × c1; stress colour scales 0–250 for the first row and 0–1500 for the
second like the supplement's, the third row's is not given there and is set from the data),
and the printed Table 2 beside the supplement's values.

    python experiments/c1_study.py [--quick] [--q2-step 0.1] [--c1-step 0.1] [--cycles 2]
                                   [--workers 2] [--out DIR] [--c1-fixed-only | --c1-all-legs]
                                   [--from-h5 FILE]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from geckoopt.robot import WEIGHT_SETS  # noqa: E402
from geckoopt.sweep import SweepResult, sweep  # noqa: E402

Q1 = (60.0, 70.0, 80.0, 90.0)
WEIGHTS = ("schiller2020", "modified", "paper")
SUPPLEMENT_TABLE2 = {  # Table 2 of the supplement, columns q1 = 60, 70, 80, 90
    "schiller2020": ("<0.6", "~0.6", "~0.7", "~0.9"),
    "modified": ("~0.2", "~0.2", "~0.3", "~0.4"),
    "paper": ("~0.2", "~0.2", "~0.3", "~0.4"),
}
STRESS_VMAX = {"schiller2020": 250.0, "modified": 1500.0}
"""Upper ends of the stress colour scales given by the supplement (rows 1 and 2)."""
QUICK = dict(q2_step=0.5, c1_step=0.5)


def grid(step: float, lo: float, hi: float) -> np.ndarray:
    """lo..hi inclusive in steps of ``step`` (rounded, no negative zero)."""
    if not step > 0:
        raise ValueError(f"step must be > 0, got {step}")
    n = int(np.floor((hi - lo) / step + 1e-9)) + 1
    return np.round(lo + step * np.arange(n), 10) + 0.0


def weight_name(w) -> str:
    """The WEIGHT_SETS name of a triple, else 'f_l,f_o,f_a'."""
    for name, v in WEIGHT_SETS.items():
        if np.allclose(v, w):
            return name
    return ",".join(f"{x:g}" for x in w)


# ------------------------------------------------------------------ derived quantities
def gait_converged(r: SweepResult) -> np.ndarray:
    """(nw, nc, n1, n2) bool: every solve of the gait converged."""
    return r.converged.all(axis=-1)


def last_cycle_poses(cycles: int) -> slice:
    """Indices (into the per-pose axis of 2·cycles + 1) of the poses reached in the last cycle."""
    return slice(2 * cycles - 1, 2 * cycles + 1)


def gait_stress(r: SweepResult) -> np.ma.MaskedArray:
    """Stress of each gait, (nw, nc, n1, n2): mean J over the poses of the last cycle;
    masked where the gait did not converge."""
    s = r.stress[..., last_cycle_poses(r.cycles)].mean(axis=-1)
    return np.ma.masked_array(s, mask=~gait_converged(r) | ~np.isfinite(s))


def gait_deps(r: SweepResult) -> np.ma.MaskedArray:
    """Δε of the last cycle (deg), (nw, nc, n1, n2); masked where the gait did not converge."""
    d = r.deps_deg[..., -1]
    return np.ma.masked_array(d, mask=~gait_converged(r) | ~np.isfinite(d))


def folded_stress(r: SweepResult) -> tuple[np.ndarray, np.ma.MaskedArray]:
    """Gait stress folded over the mirror symmetry q2 → −q2 (the gait (q1, −q2) is the mirror
    image of (q1, q2), so its stress is the same): (|q2| values (m,), (nw, nc, n1, m) masked
    array, the mean of the converged ones of ±q2; masked only where both failed)."""
    s = gait_stress(r)
    aq = np.unique(np.abs(r.q2))
    out = np.ma.masked_all(s.shape[:3] + (len(aq),))
    for j, a in enumerate(aq):
        out[..., j] = s[..., np.isclose(np.abs(r.q2), a)].mean(axis=-1)  # masked entries ignored
    return aq, out


def common_q2(r: SweepResult) -> tuple[np.ndarray, np.ndarray]:
    """(|q2| values, (nw, n1, m) bool): the |q2| that converged (at q2 or −q2) for every c1."""
    aq, f = folded_stress(r)
    return aq, ~np.ma.getmaskarray(f).any(axis=1)


def stress_per_c1(r: SweepResult) -> np.ma.MaskedArray:
    """S(c1) = mean of the folded gait stress over the |q2| in ``common_q2``, (nw, nc, n1);
    masked where that set has no |q2| > 0 (q2 = 0 does not depend on c1)."""
    aq, f = folded_stress(r)
    _, keep = common_q2(r)
    nw, nc, n1, _ = f.shape
    S = np.ma.masked_all((nw, nc, n1))
    for i in range(nw):
        for k in range(n1):
            cols = keep[i, k]
            if (cols & (aq > 0)).any():
                S[i, :, k] = f.data[i, :, k][:, cols].mean(axis=-1)
    return S


def best_c1(r: SweepResult) -> tuple[np.ndarray, np.ndarray]:
    """(c1 with least S per weight set and q1 (nw, n1), NaN where no |q2| > 0 converged for
    every c1; number of |q2| values left out of S for failed gaits (nw, n1))."""
    S = stress_per_c1(r)
    nw, _, n1 = S.shape
    best = np.full((nw, n1), np.nan)
    for i in range(nw):
        for k in range(n1):
            if S[i, :, k].count():
                best[i, k] = r.c1[int(np.ma.argmin(S[i, :, k]))]
    return best, (~common_q2(r)[1]).sum(axis=-1)


# ------------------------------------------------------------------ report
def summary(r: SweepResult) -> str:
    """Counts of converged gaits and solves, per weight set."""
    ok = gait_converged(r)
    lines = [f"grid: {len(r.weights)} weight sets × {len(r.c1)} c1 × {len(r.q1)} q1 × {len(r.q2)} q2, "
             f"{r.cycles} cycles, c1 on {'fixed legs only' if r.c1_fixed_only else 'all legs'}, "
             f"robot {r.robot}, solver {r.solver}"]
    for i, w in enumerate(r.weights):
        solves = r.converged[i, ..., 1:]
        lines.append(f"  {weight_name(w):>13} {tuple(float(x) for x in w)}: "
                     f"{(~ok[i]).sum()} of {ok[i].size} gaits NOT converged (masked); "
                     f"{(~solves).sum()} of {solves.size} solves failed")
    return "\n".join(lines)


def table2(r: SweepResult) -> str:
    """Table 2: the c1 with least stress per q1, ours beside the supplement's."""
    best, skipped = best_c1(r)
    head = "f_l, f_o, f_a".ljust(22) + "".join(f"q1={q:g}".rjust(22) for q in r.q1)
    lines = ["Table 2: c1 with least stress, ours (supplement)", head]
    for i, w in enumerate(r.weights):
        name = weight_name(w)
        sup = SUPPLEMENT_TABLE2.get(name)
        cells = []
        for k, q1 in enumerate(r.q1):
            ours = "none" if np.isnan(best[i, k]) else f"{best[i, k]:.2f}"
            if skipped[i, k]:
                ours += f"[-{skipped[i, k]} |q2|]"
            j = Q1.index(float(q1)) if sup and float(q1) in Q1 else None
            cells.append(f"{ours} ({sup[j] if j is not None else '-'})".rjust(22))
        label = ", ".join(f"{x:g}" for x in w)
        lines.append(label.ljust(22) + "".join(cells))
    lines.append(f"c1 grid {r.c1.min():g}..{r.c1.max():g} ({len(r.c1)} values); "
                 "[-n |q2|]: n values of |q2| left out because the gaits at q2 and −q2 both failed for some c1")
    return "\n".join(lines)


# ------------------------------------------------------------------ figures
def _edges(v: np.ndarray) -> np.ndarray:
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    m = (v[1:] + v[:-1]) / 2
    return np.concatenate([[2 * v[0] - m[0]], m, [2 * v[-1] - m[-1]]])


def _heatmaps(r: SweepResult, data: np.ma.MaskedArray, path, title, cbar_label, limits, cmap):
    """One figure: rows = weight sets, columns = q1, heat map over (q2 → x, c1 → y);
    masked (non-converged) cells hatched grey.  limits(i, row_data) → (vmin, vmax)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    nw, n1 = data.shape[0], data.shape[2]
    xe, ye = _edges(r.q2), _edges(r.c1)
    fig, axes = plt.subplots(nw, n1, figsize=(3.1 * n1 + 1.2, 2.7 * nw + 0.6), squeeze=False,
                             sharex=True, sharey=True, constrained_layout=True)
    for i in range(nw):
        vmin, vmax = limits(i, data[i])
        for k in range(n1):
            ax = axes[i, k]
            z = data[i, :, k, :]                       # (c1, q2)
            m = ax.pcolormesh(xe, ye, z, cmap=cmap, vmin=vmin, vmax=vmax, shading="flat")
            for a, b in zip(*np.nonzero(np.ma.getmaskarray(z))):
                ax.add_patch(Rectangle((xe[b], ye[a]), xe[b + 1] - xe[b], ye[a + 1] - ye[a],
                                       facecolor="0.8", edgecolor="0.35", hatch="xxx", lw=0))
            if i == 0:
                ax.set_title(f"q1 = {r.q1[k]:g}°")
            if i == nw - 1:
                ax.set_xlabel("q2")
            if k == 0:
                ax.set_ylabel(f"{', '.join(f'{x:g}' for x in r.weights[i])}\n\nc1")
        fig.colorbar(m, ax=list(axes[i]), label=cbar_label, extend="both" if vmin < 0 else "max",
                     shrink=0.9, pad=0.01)
    nbad = int(np.ma.getmaskarray(data).sum())
    fig.suptitle(f"{title} — c1 on {'fixed legs only' if r.c1_fixed_only else 'all legs'}, "
                 f"{r.cycles} cycles; hatched: not converged ({nbad} gaits)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _nice_ceiling(v: float) -> float:
    if not np.isfinite(v) or v <= 0:
        return 1.0
    e = 10 ** np.floor(np.log10(v))
    return float(np.ceil(v / e * 2) / 2 * e)


def plot(r: SweepResult, out: Path) -> tuple[Path, Path]:
    """The two Figure-4 style PNGs (stress, Δε); returns their paths."""
    names = [weight_name(w) for w in r.weights]

    def stress_limits(i, d):
        vmax = STRESS_VMAX.get(names[i])
        if vmax is None:  # not given by the supplement: the 95th percentile of the converged cells
            vmax = _nice_ceiling(np.percentile(d.compressed(), 95)) if d.count() else 1.0
        return 0.0, vmax

    def deps_limits(i, d):
        v = _nice_ceiling(float(np.abs(d).max())) if d.count() else 1.0
        return -v, v

    ps, pd = out / "fig4_c1_stress.png", out / "fig4_c1_deps.png"
    _heatmaps(r, gait_stress(r), ps, "Inner stress J of a gait (mean over the last cycle)",
              "stress J", stress_limits, "RdYlGn_r")
    _heatmaps(r, gait_deps(r), pd, "Δε per cycle (last cycle), deg", "Δε (deg)", deps_limits, "coolwarm")
    return ps, pd


# ------------------------------------------------------------------ run
def run(q2_step=0.1, c1_step=0.1, cycles=2, workers=2, c1_fixed_only=True, q1=Q1,
        weights=WEIGHTS, progress=True, q2_values=None, c1_values=None) -> SweepResult:
    """Simulate the study grid: q1 × q2 ∈ [−0.5, 0.5] × c1 ∈ [0, 2] for every weight set
    (``q2_values`` / ``c1_values`` replace the stepped grids when given)."""
    q2 = grid(q2_step, -0.5, 0.5) if q2_values is None else q2_values
    c1 = grid(c1_step, 0.0, 2.0) if c1_values is None else c1_values
    return sweep(list(q1), q2, c1=c1, weights=list(weights), cycles=cycles,
                 c1_fixed_only=c1_fixed_only, workers=workers, progress=progress)


def write(r: SweepResult, path: Path) -> None:
    """The sweep via SweepResult.write_h5 (atomic) plus the study's definitions as attributes."""
    r.write_h5(path, attrs=dict(
        study="supplement Section 3.1 (Figure 4, Table 2): experiments/c1_study.py",
        gait_stress=(f"mean J over poses {2 * r.cycles - 1}..{2 * r.cycles} "
                     "(the last cycle); a gait converged = all its solves converged"),
        table2=("argmin over c1 of the mean gait stress over the |q2| (±q2 folded by "
                "mirror symmetry, converged gaits only) converged for every c1")))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--q2-step", type=float, default=0.1, help="step of q2 over −0.5..0.5")
    p.add_argument("--c1-step", type=float, default=0.1, help="step of c1 over 0..2")
    p.add_argument("--cycles", type=int, default=2, help="cycles per gait (the last one is evaluated)")
    p.add_argument("--workers", type=int, default=2, help="worker processes")
    p.add_argument("--out", type=Path, default=ROOT / "experiments" / "out", help="output folder")
    p.add_argument("--quick", action="store_true",
                   help=f"coarse smoke grid (q2 step {QUICK['q2_step']}, c1 step {QUICK['c1_step']})")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--c1-fixed-only", dest="c1_fixed_only", action="store_true", default=True,
                   help="apply c1 to the legs of fixed feet only (default: the supplement's 'for fixed legs')")
    g.add_argument("--c1-all-legs", dest="c1_fixed_only", action="store_false",
                   help="apply c1 to every leg (MODEL.md §4 main formula)")
    p.add_argument("--from-h5", type=Path, help="redraw and retabulate a stored c1_study.h5 (no simulation)")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    if a.cycles < 2:
        print("note: with --cycles 1 the only cycle starts from the unstressed initial pose", file=sys.stderr)
    a.out.mkdir(parents=True, exist_ok=True)
    if a.from_h5:
        r = SweepResult.read_h5(a.from_h5)
        elapsed = None
    else:
        q2s, c1s = (QUICK["q2_step"], QUICK["c1_step"]) if a.quick else (a.q2_step, a.c1_step)
        t0 = time.perf_counter()
        r = run(q2s, c1s, a.cycles, a.workers, a.c1_fixed_only, progress=not a.no_progress)
        elapsed = time.perf_counter() - t0
        h5 = a.out / ("c1_study_quick.h5" if a.quick else "c1_study.h5")
        write(r, h5)
        print(f"wrote {h5}")
    ps, pd = plot(r, a.out)
    print(f"wrote {ps}\nwrote {pd}")
    print(summary(r))
    if elapsed is not None:
        n = r.converged[..., 1:].size
        print(f"time: {elapsed:.1f} s for {gait_converged(r).size} gaits ({n} solves, "
              f"{1e3 * elapsed / n:.1f} ms per solve wall clock, {a.workers} workers)")
    print(table2(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
