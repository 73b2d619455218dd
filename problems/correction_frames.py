"""Synthetic instances of the measurement correction (Section 4.1): N frames of known poses.

Like a problem class of osqp_benchmarks: size, seed and noise in, the data generated
once, offered as arrays, as a Recording and as the true poses.  Poses are drawn
around the gait law's extreme poses (vS11 in px, the camera's lengths), so they
look like the lab's frames; the measurements are the kinematics of the true pose
plus Gaussian noise on tag positions (px), angles (deg) and heading (deg).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from geckoopt import kinematics
from geckoopt.gait import gait_law
from geckoopt.recording import Recording
from geckoopt.robot import get_robot


@dataclass
class CorrectionFrames:
    """N synthetic frames; ``noise_px`` on tags, ``noise_deg`` on angles and heading.

    ``missing``: probability of each tag being lost (its angles go with it, as in the
    lab's logs where an angle is computed from two tags).
    """

    n: int = 1000
    seed: int = 0
    noise_px: float = 2.0
    noise_deg: float = 2.0
    missing: float = 0.0
    robot: str = "vS11"
    unit: str = "px"
    true_alpha: np.ndarray = field(init=False, repr=False)
    true_eps: np.ndarray = field(init=False, repr=False)
    true_p1: np.ndarray = field(init=False, repr=False)
    true_markers: np.ndarray = field(init=False, repr=False)
    positions: np.ndarray = field(init=False, repr=False)
    alpha: np.ndarray = field(init=False, repr=False)
    """(N, 6) actuator angles as the logger writes them (channel 3 ≈ −channel 2)."""
    eps: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        rng = np.random.default_rng(self.seed)
        n = self.n
        lengths = get_robot(self.robot, self.unit).lengths
        q1 = rng.uniform(40, 90, n)
        q2 = rng.uniform(-0.5, 0.5, n)
        sign = np.where(rng.random(n) < 0.5, 1.0, -1.0)      # pose A or B
        base = np.array([gait_law(a * b, c) for a, b, c in zip(q1, sign, q2)])
        alpha = base + rng.normal(0, 5.0, (n, 5))              # off the gait law a little
        eps = rng.uniform(0, 360, n)
        p1 = rng.uniform([300, 300], [1300, 900], (n, 2))
        P = kinematics.markers(alpha, np.broadcast_to(lengths, (n, 5)), eps, p1).reshape(n, 6, 2)
        self.true_alpha, self.true_eps, self.true_p1, self.true_markers = alpha, eps, p1, P
        self.lengths = lengths
        meas_pos = P + rng.normal(0, self.noise_px, P.shape)
        a5 = alpha + rng.normal(0, self.noise_deg, alpha.shape)
        a6 = np.column_stack([a5[:, 0], a5[:, 1], a5[:, 2], -a5[:, 2], a5[:, 3], a5[:, 4]])
        e = np.mod(eps + rng.normal(0, self.noise_deg, n), 360.0)
        if self.missing > 0:
            lost = rng.random((n, 6)) < self.missing
            meas_pos[lost] = np.nan
            # actuator k's angle uses tags (left, right) of Table 1
            tags_of_actuator = [(0, 1), (1, 2), (1, 4), (4, 1), (4, 3), (5, 4)]
            for k, (t1, t2) in enumerate(tags_of_actuator):
                a6[lost[:, t1] | lost[:, t2], k] = np.nan
            e[lost[:, 1] | lost[:, 4]] = np.nan
        self.positions, self.alpha, self.eps = meas_pos, a6, e

    def name(self) -> str:
        return f"correction_frames(n={self.n}, seed={self.seed}, noise={self.noise_px:g}px/{self.noise_deg:g}deg)"

    def recording(self) -> Recording:
        return Recording(time=np.arange(self.n) * 0.1, positions=self.positions, alpha=self.alpha,
                         eps=self.eps, length_unit=self.unit, source=self.name(), robot=self.robot)
