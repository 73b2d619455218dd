"""Pose-simulation problems (MODEL.md §3): size + seed -> reproducible instances.

``random_problems(n, seed)``: the step from a perturbed extreme pose of a random gait
(q1 ∈ [50, 90] deg, q2 ∈ [−0.5, 0.5]) to the other extreme pose, with random heading,
position and weight set.  ``gait_problems(n, seed)``: the first n steps met in real gaits
(Figure 11 protocol, 2 cycles), each as (prev, α_ref, fix, weights) as the simulator saw it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geckoopt.gait import reference_sequence
from geckoopt.pose import Pose
from geckoopt.robot import WEIGHT_SETS, get_robot


@dataclass(frozen=True)
class PoseProblem:
    prev: Pose
    alpha_ref_deg: np.ndarray
    fix: np.ndarray
    weights: tuple
    name: str


def random_problems(n: int = 30, seed: int = 0, robot: str = "vS11") -> list[PoseProblem]:
    rng = np.random.default_rng(seed)
    r = get_robot(robot)
    names = list(WEIGHT_SETS)
    out = []
    for i in range(n):
        q1, q2 = rng.uniform(50, 90), rng.uniform(-0.5, 0.5)
        refs = reference_sequence(q1, q2, 1.0, 1, start=str(rng.choice(["A", "B"])))
        a_prev = refs[0].alpha_deg + rng.uniform(-10, 10, 5)
        prev = Pose(a_prev, r.lengths * rng.uniform(0.97, 1.03, 5), rng.uniform(-180, 180),
                    rng.uniform(-20, 20, 2), refs[0].fix)
        w = WEIGHT_SETS[names[i % len(names)]]
        out.append(PoseProblem(prev, refs[1].alpha_deg, refs[1].fix, w,
                               f"random{seed}_{i}: q1={q1:.1f} q2={q2:.2f} w={w}"))
    return out


def gait_problems(n: int = 200, seed: int = 0, robot: str = "vS11", simulator_factory=None) -> list[PoseProblem]:
    """Steps of real gaits, recorded by simulating them (needs a working simulator)."""
    from geckoopt.simulation import PoseSimulator, simulate_gait
    rng = np.random.default_rng(seed)
    names = list(WEIGHT_SETS)
    out = []
    while len(out) < n:
        q1, q2 = float(rng.uniform(50, 90)), float(rng.uniform(-0.5, 0.5))
        w = WEIGHT_SETS[names[len(out) % len(names)]]
        sim = (simulator_factory or (lambda w: PoseSimulator(robot, w, strict=False)))(w)
        g = simulate_gait(q1, q2, cycles=2, weights=w, simulator=sim)
        refs = reference_sequence(q1, q2, cycles=2)
        for k in range(1, len(refs)):
            out.append(PoseProblem(g.poses[k - 1], refs[k].alpha_deg, refs[k].fix, w,
                                   f"gait q1={q1:.1f} q2={q2:.2f} step {k} w={w}"))
    return out[:n]
