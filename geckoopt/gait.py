"""The gait law of MODEL.md §4: reference angles α_ref(q1, q2, c1) and the extreme poses."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

CUT = 0.001
"""Smallest leg reference angle (deg): cut(v) = max(v, 0.001)."""

POSE_A_FIX = (0, 1, 1, 0)
POSE_B_FIX = (1, 0, 0, 1)


def gait_law(q1: float, q2: float, c1: float = 1.0, fixed: tuple | None = None) -> np.ndarray:
    """Reference bending angles α_ref (deg) of MODEL.md §4.

    q1: step length (deg); q2: steering (−0.5..0.5, q2 < 0 turns counter-clockwise);
    c1: additional bending.  With ``fixed`` (the fixation [FL, FR, RL, RR] of the
    pose) the c1 term is applied only to the legs whose feet are fixed (the
    variant of the supplement's Section 3); without it, to all legs.
    """
    q1, q2, c1 = float(q1), float(q2), float(c1)
    steer = abs(q1) * q2 / 2
    extra = np.full(4, c1 * q1 * q2)
    if fixed is not None:
        extra = extra * (np.asarray(fixed, dtype=float) > 0)
    # legs FL, FR, RL, RR are limbs 0, 1, 3, 4; alpha0 = alpha3 and alpha1 = alpha4 apart from the c1 term
    a_fl = max(45 - q1 / 2 - steer + extra[0], CUT)
    a_fr = max(45 + q1 / 2 + steer + extra[1], CUT)
    a_rl = max(45 - q1 / 2 - steer + extra[2], CUT)
    a_rr = max(45 + q1 / 2 + steer + extra[3], CUT)
    return np.array([a_fl, a_fr, q1 + abs(q1) * q2, a_rl, a_rr])


def extreme_poses(q1: float, q2: float, c1: float = 1.0, c1_fixed_only: bool = False):
    """The two mirrored extreme poses of a cycle as ((α_A, f_A), (α_B, f_B)), α in deg.

    A = α(q1, q2) with f = [0, 1, 1, 0]; B = α(−q1, q2) with f = [1, 0, 0, 1].
    """
    fa = POSE_A_FIX if c1_fixed_only else None
    fb = POSE_B_FIX if c1_fixed_only else None
    return ((gait_law(q1, q2, c1, fa), np.array(POSE_A_FIX)),
            (gait_law(-q1, q2, c1, fb), np.array(POSE_B_FIX)))


class Reference(NamedTuple):
    """One reference of a gait: angles α_ref (deg), fixation [FL, FR, RL, RR], name 'A'/'B'."""

    alpha_deg: np.ndarray
    fix: np.ndarray
    name: str


def reference(q1: float, q2: float, pose: str, c1: float = 1.0, c1_fixed_only: bool = False):
    """The reference (α_ref deg, fixation) of extreme pose ``pose`` ('A' or 'B'), MODEL.md §4."""
    (aA, fA), (aB, fB) = extreme_poses(q1, q2, c1, c1_fixed_only)
    if pose == "A":
        return aA, fA
    if pose == "B":
        return aB, fB
    raise ValueError(f"pose must be 'A' or 'B', got {pose!r}")


def default_start(q2: float) -> str:
    """First pose of a gait by the Figure 11 protocol: 'A' for q2 ≥ 0, 'B' for q2 < 0."""
    return "A" if q2 >= 0 else "B"


def reference_sequence(q1: float, q2: float, c1: float = 1.0, cycles: int = 1,
                       start: str | None = None, c1_fixed_only: bool = False):
    """The references of a gait of ``cycles`` cycles: a list of 2·cycles + 1 ``Reference``.

    One cycle = two half-steps, so the sequence alternates the extreme poses
    and ends on the pose it started from: [A, B, A, B, A] for 2 cycles from A.
    ``start=None`` follows the Figure 11 protocol (MODEL.md §4): A for q2 ≥ 0,
    B for q2 < 0.
    """
    if int(cycles) != cycles or cycles < 1:
        raise ValueError(f"cycles must be a positive integer, got {cycles!r}")
    start = default_start(q2) if start is None else start
    if start not in ("A", "B"):
        raise ValueError(f"start must be 'A', 'B' or None, got {start!r}")
    other = "B" if start == "A" else "A"
    refs = {p: reference(q1, q2, p, c1, c1_fixed_only) for p in ("A", "B")}
    names = [start if k % 2 == 0 else other for k in range(2 * int(cycles) + 1)]
    return [Reference(refs[n][0].copy(), refs[n][1].copy(), n) for n in names]
