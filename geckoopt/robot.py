"""Robot descriptions: sizes, numbering (MODEL.md §1) and the named weight sets (§3)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# ------------------------------------------------------------------ numbering
LIMBS = ("front_left_leg", "front_right_leg", "torso", "rear_left_leg", "rear_right_leg")
"""Limb i of the 5-limb model."""
ACTUATOR_OF_LIMB = {0: (0,), 1: (1,), 2: (2, 3), 3: (4,), 4: (5,)}
"""Pressure channels of each limb; the torso's channel 2 bends it for α2 > 0, channel 3 for α2 < 0."""
MARKERS = ("F1", "OM", "F2", "F3", "UM", "F4")
"""Markers 0..5 (= AprilTag ids 0..5): feet FL, torso front, FR, RL, torso rear, RR."""
FEET = ("FL", "FR", "RL", "RR")
"""Feet f1..f4 (index 0..3); 1 = fixed by its suction cup."""
FOOT_MARKER = (0, 2, 3, 5)
"""Marker index of each foot."""
LEG_OF_FOOT = (0, 1, 3, 4)
"""Limb index of the leg that ends in each foot."""
OM, UM = 1, 4
TARGET_TAG = 6
"""Tag id of the target in position-control runs."""

# mirror about the robot's axis: left and right swap, the torso bends the other way
MIRROR_LIMBS = (1, 0, 2, 4, 3)
MIRROR_LIMB_SIGN = (1.0, 1.0, -1.0, 1.0, 1.0)
MIRROR_MARKERS = (2, 1, 0, 5, 4, 3)
MIRROR_FEET = (1, 0, 3, 2)


@dataclass(frozen=True)
class Robot:
    """One version of the robot: limb lengths in ``unit`` (cm or px)."""

    name: str
    leg_length: float
    torso_length: float
    unit: str = "cm"

    @property
    def lengths(self) -> np.ndarray:
        """Nominal lengths ℓ of limbs 0..4, equation (9): [ℓ_l, ℓ_l, ℓ_t, ℓ_l, ℓ_l]."""
        l, t = self.leg_length, self.torso_length
        return np.array([l, l, t, l, l], dtype=float)


CM_PER_PX = 0.112
"""Camera scale of the lab at the walking plane (about), cm per px."""

ROBOTS = {
    "vS11": Robot("vS11", 9.1, 10.3, "cm"),
    "vS11_px": Robot("vS11_px", 79.0, 92.0, "px"),
    "v40": Robot("v40", 11.9, 14.6, "cm"),
}


def get_robot(name: str = "vS11", unit: str | None = None) -> Robot:
    """The robot ``name`` ('vS11' or 'v40'); ``unit='px'`` gives the camera lengths of vS11."""
    key = name if unit in (None, "cm") else f"{name}_{unit}"
    try:
        return ROBOTS[key]
    except KeyError:
        raise ValueError(f"unknown robot {key!r}; known: {', '.join(ROBOTS)}") from None


WEIGHT_SETS = {
    "schiller2020": (0.1, 1.0, 10.0),
    "modified": (0.2, 12.1, 6.1),
    "paper": (89.0, 10.0, 5.9),
}
"""Named weights (f_l, f_o, f_a) of the pose simulation (MODEL.md §3): 'schiller2020' is
the set of Schiller et al. 2020 and of the Figure 11 protocol, 'paper' the gait-pattern paper's."""


def get_weights(spec) -> tuple[float, float, float]:
    """Weights (f_l, f_o, f_a) from a name, a 'a,b,c' string or a 3-sequence."""
    if isinstance(spec, str):
        if spec in WEIGHT_SETS:
            return WEIGHT_SETS[spec]
        try:
            vals = tuple(float(v) for v in spec.split(","))
        except ValueError:
            vals = ()
        if len(vals) != 3:
            raise ValueError(f"weights must be a name ({', '.join(WEIGHT_SETS)}) or 'f_l,f_o,f_a', got {spec!r}")
        return vals
    vals = tuple(float(v) for v in spec)
    if len(vals) != 3:
        raise ValueError(f"weights need 3 values (f_l, f_o, f_a), got {spec!r}")
    return vals
