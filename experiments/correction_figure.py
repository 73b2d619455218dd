"""A figure like the supplement's Figure 6: raw measurements (black) and the corrected poses
(orange) of frames from the lab's logs, overlaid.

    python experiments/correction_figure.py [-o experiments/correction_figure.png]

Uses the logs in GECKOOPT_DATA (default ../shared/data); falls back to synthetic frames.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from geckoopt.correction import Corrector  # noqa: E402
from geckoopt.draw import draw_pose  # noqa: E402
from geckoopt.pose import Pose  # noqa: E402

# raw measurement drawn as straight segments between the tags it connects (Table 1)
_RAW_EDGES = [(1, 0), (1, 2), (1, 4), (4, 3), (4, 5)]


def _frames():
    data = Path(os.environ.get("GECKOOPT_DATA", Path(__file__).resolve().parents[1] / ".." / "shared" / "data"))
    path = data / "2020_01_GaitLawExp" / "c110_redo" / "q1_80q2_-03.csv"
    try:
        from geckoopt.logs import read_log
        rec = read_log(path)
        return rec.positions, rec.alpha, rec.eps, f"{path.name} (real log)"
    except (ImportError, OSError):
        import sys
        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
        from problems.correction_frames import CorrectionFrames
        pr = CorrectionFrames(n=200, seed=0, noise_px=4.0, noise_deg=4.0)
        return pr.positions, pr.alpha, pr.eps, "synthetic frames (4 px / 4° noise)"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("-o", "--output", default=str(Path(__file__).with_name("correction_figure.png")))
    args = ap.parse_args()
    P, A, E, label = _frames()
    c = Corrector()
    res = c.correct(P, A, E)
    full = np.isfinite(P).all(axis=(1, 2)) & res.corrected
    idx = np.flatnonzero(full)
    # six frames from different moments, with the largest corrections among evenly spaced picks
    picks = idx[np.linspace(0, idx.size - 1, 60).astype(int)]
    picks = np.sort(picks[np.argsort(-res.sigma[picks])[:6]])
    fig, axes = plt.subplots(2, 3, figsize=(10.5, 7.2))
    for ax, i in zip(axes.flat, picks):
        pose = Pose(res.alpha[i], c.lengths, res.eps[i], res.p1[i])
        draw_pose(pose, ax, color="tab:orange", label="corrected", lw=2.0)
        for a, b in _RAW_EDGES:
            ax.plot(*P[i, [a, b]].T, "-", color="k", lw=1.0)
        ax.plot(P[i, :, 0], P[i, :, 1], "o", color="k", ms=4, label="raw (tags)")
        ax.set_title(f"frame {i}: σ = {res.sigma[i]:.1f}, |β|max = {np.nanmax(np.abs(res.beta[i])):.1f}°",
                     fontsize=9)
        ax.invert_yaxis()  # image coordinates: y down
        ax.set_xlabel("x (px)")
        ax.set_ylabel("y (px)")
        ax.grid(True, alpha=0.3)
    axes.flat[0].legend(loc="best", fontsize=8)
    fig.suptitle(f"Correction of measurements (Section 4.1): raw in black, corrected in orange — {label}",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(args.output, dpi=110)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
