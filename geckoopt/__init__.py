"""geckoopt: models of the GeckoBot soft walking robot turned into fast, reliable optimisation.

Equation numbers in docstrings refer to the supplement "A gait pattern generator
for closed-loop position control of a soft walking robot - Supplementary Material".
Angles are in degrees at every interface, lengths in cm unless stated (px for
camera data).
"""
__version__ = "0.1.0"

from .robot import ROBOTS, WEIGHT_SETS, Robot, get_robot, get_weights  # noqa: E402
from .pose import Pose  # noqa: E402

__all__ = ["__version__", "Robot", "ROBOTS", "get_robot", "WEIGHT_SETS", "get_weights", "Pose"]
