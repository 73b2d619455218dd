"""Drawing poses with matplotlib: arcs of the limbs, feet (fixed feet filled)."""
from __future__ import annotations

import numpy as np

from . import kinematics
from .pose import Pose
from .robot import FOOT_MARKER

_ARC_POINTS = 24


def limb_curves(pose: Pose, n: int = _ARC_POINTS) -> list[np.ndarray]:
    """Points along each limb's arc, [(n, 2)] for limbs 0..4, by the same kinematics.

    A leg's intermediate points are the feet of the same pose with that leg's
    arc shortened at constant curvature.  The torso carries the rear legs and
    sets the frame at OM (ε − α2/2), so its points are the arc (17) from OM.
    """
    s = np.linspace(0.0, 1.0, n)
    curves = []
    for limb, end in zip((0, 1, 3, 4), (0, 2, 3, 5)):
        alpha = np.tile(pose.alpha, (n, 1))
        ell = np.tile(pose.ell, (n, 1))
        alpha[:, limb] *= s
        ell[:, limb] *= s
        P = kinematics.markers(alpha, ell, np.full(n, pose.eps), np.tile(pose.p1, (n, 1)))
        curves.append(P[:, end, :])
    a2 = np.radians(pose.alpha[2]) * s
    cx, cy = kinematics.arc_chord_coefficients(a2)
    local = pose.ell[2] * s[:, None] * np.stack([cx, cy], axis=1)
    th = np.radians(pose.eps - pose.alpha[2] / 2) + np.pi
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    curves.insert(2, pose.p1 + local @ R.T)
    return curves


def draw_pose(pose: Pose, ax=None, color="C0", alpha_fill: float = 1.0, label: str | None = None,
              markers: bool = True, lw: float = 2.0):
    """Plot a pose on ``ax`` (created if None): limbs as arcs, feet as circles, fixed feet filled.

    Returns the axes.  Axis units are the pose's length unit.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(5, 5))
    for i, c in enumerate(limb_curves(pose)):
        ax.plot(c[:, 0], c[:, 1], "-", color=color, lw=lw, label=label if i == 0 else None)
    P = pose.markers
    if markers:
        size = 0.12 * float(np.mean(pose.ell))
        for foot, m in enumerate(FOOT_MARKER):
            fixed = bool(pose.fix[foot])
            ax.add_patch(plt.Circle(P[m], size, facecolor=color if fixed else "white",
                                    edgecolor=color, lw=1.5, alpha=alpha_fill, zorder=3))
        ax.plot(*P[1], "^", color=color, ms=6, zorder=4)  # OM: the robot's position
    ax.set_aspect("equal")
    return ax


def draw_poses(poses, path=None, titles=None, unit="cm", ncols=None):
    """Draw poses side by side (a strip); save to ``path`` if given. Returns the figure."""
    import matplotlib.pyplot as plt

    poses = list(poses)
    ncols = ncols or len(poses)
    nrows = int(np.ceil(len(poses) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.2 * ncols, 3.2 * nrows), squeeze=False)
    for k, (ax, pose) in enumerate(zip(axes.flat, poses)):
        draw_pose(pose, ax)
        if titles is not None:
            ax.set_title(titles[k], fontsize=9)
        ax.set_xlabel(f"x ({unit})")
        ax.set_ylabel(f"y ({unit})")
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(poses):]:
        ax.axis("off")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig
