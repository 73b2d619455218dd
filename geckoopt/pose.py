"""The pose of the robot: bending angles α, limb lengths ℓ, heading ε, OM position p1, fixation f."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from . import kinematics, robot as _robot


def _vec(x, n, name):
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.shape != (n,):
        raise ValueError(f"{name} needs {n} values, got {np.shape(x)}")
    return a


_FEET = np.array(_robot.FOOT_MARKER)


@dataclass(frozen=True)
class Pose:
    """A pose of the 5-limb arc model.

    alpha: bending angles of limbs 0..4 (deg); ell: limb lengths (cm, or px for
    camera data); eps: heading UM → OM (deg); p1: position of OM; fix: fixation
    of feet [FL, FR, RL, RR] (1 = fixed).
    """

    alpha: np.ndarray
    ell: np.ndarray = field(default_factory=lambda: _robot.ROBOTS["vS11"].lengths)
    eps: float = 90.0
    p1: np.ndarray = field(default_factory=lambda: np.zeros(2))
    fix: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=int))

    def __post_init__(self):
        object.__setattr__(self, "alpha", _vec(self.alpha, 5, "alpha"))
        object.__setattr__(self, "ell", _vec(self.ell, 5, "ell"))
        object.__setattr__(self, "eps", float(self.eps))
        object.__setattr__(self, "p1", _vec(self.p1, 2, "p1"))
        object.__setattr__(self, "fix", _vec(self.fix, 4, "fix").astype(int))

    @classmethod
    def nominal(cls, alpha, robot="vS11", eps=90.0, p1=(0.0, 0.0), fix=(0, 0, 0, 0)):
        """A pose with the nominal limb lengths of ``robot`` (name or Robot)."""
        r = robot if isinstance(robot, _robot.Robot) else _robot.get_robot(robot)
        return cls(alpha, r.lengths, eps, p1, fix)

    @cached_property
    def markers(self) -> np.ndarray:
        """(6, 2) marker positions, equations (18)-(29) (computed once per pose, read-only:
        a gait step reads its previous pose's feet)."""
        m = kinematics.markers(self.alpha, self.ell, self.eps, self.p1)
        m.setflags(write=False)
        return m

    @property
    def feet(self) -> np.ndarray:
        """(4, 2) positions of feet FL, FR, RL, RR."""
        return self.markers[_FEET]

    @cached_property
    def foot_orientations(self) -> np.ndarray:
        """φ1..φ4 in degrees (MODEL.md §2; computed once per pose, read-only)."""
        phi = kinematics.foot_orientations(self.alpha, self.eps)
        phi.setflags(write=False)
        return phi

    def with_(self, **changes) -> "Pose":
        return replace(self, **changes)

    def mirrored(self) -> "Pose":
        """The mirror pose: left and right swapped, the torso bent the other way.

        Its markers are the mirror images of this pose's markers in the line
        through p1 along the heading ε (with left/right markers swapped).
        """
        m = list(_robot.MIRROR_LIMBS)
        return Pose(self.alpha[m] * np.array(_robot.MIRROR_LIMB_SIGN), self.ell[m], self.eps,
                    self.p1, self.fix[list(_robot.MIRROR_FEET)])

    def as_vector(self) -> np.ndarray:
        """State x = [α0..α4 (deg), ℓ0..ℓ4, ε (deg), p1x, p1y] (MODEL.md §3)."""
        return np.concatenate([self.alpha, self.ell, [self.eps], self.p1])

    @classmethod
    def from_vector(cls, x, fix=(0, 0, 0, 0)) -> "Pose":
        x = _vec(x, 13, "state")
        return cls(x[0:5], x[5:10], x[10], x[11:13], fix)
