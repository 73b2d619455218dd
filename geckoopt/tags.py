"""The tag geometry of the supplement's Section 1: equations (1)-(7) and Table 1.

All functions work on arrays of frames: the trailing axes carry the geometry,
any leading axes (frames, tags) are broadcast.  A tag that is missing in a
frame has NaN corners/centre, and everything that depends on it comes out NaN
(never a wrong number); nothing else is affected.

Conventions
-----------
* Coordinates are image pixels used directly as an x-y frame: x = column,
  y = row, the centre of the top-left pixel is (0, 0), no flip.  The lab's logs
  use the same frame, and the arc kinematics of :mod:`geckoopt.kinematics`
  hold in it as they are (lengths 79 px / 92 px).
* Corners come in the order of the ``apriltag`` library that the supplement
  used: for a tag seen upright in the image, p0 = bottom-left, p1 =
  bottom-right, p2 = top-right, p3 = top-left (counter-clockwise on screen, y
  pointing down).  Then x_i = p1 − p0 points along the tag's x axis and
  y_i = p0 − p3 along its y axis (equations (1)-(2)), and (x_i, y_i) is a
  rotation of (e_x, e_y): the tag frame has the handedness of the pixel frame.
  (OpenCV's ArUco order is top-left, top-right, bottom-right, bottom-left;
  :func:`geckoopt.vision.detect` converts.)
* Corner arrays have shape (..., 4, 2), centres (..., 2); for the robot's six
  tags (ids 0..5) (..., 6, 4, 2) and (..., 6, 2).

Equation (4), text versus formula
---------------------------------
The text says the orientation vector is the diagonal "corner points 0 and 2"
(for resolution), the formula prints o_i = p_{i,2} − p_{i,1} (an edge).  We
implement the diagonal o_i = p_{i,2} − p_{i,0} (``which='diagonal'``, the
default) because it is the stated intent and is √2 longer, so less sensitive
to corner noise; the edge is available as ``which='edge'``.  The two differ by
a fixed 45° in the tag's frame, and an actuator angle (6) is a *difference* of
two tags' orientations, so both give the same angles (up to the branch at
φ_B ± 180°).  The logs hold only shifted centres, no corners, so they cannot
tell the two apart; what they can check (tests/test_logs.py) is equation (7)
(ε from the logged positions equals the logged ε to its 0.05° rounding), the
branch φ_B = 70° (the logged aIMG3 is exactly −aIMG2 wrapped into
(−110°, 250°]), and that the logged angles, heading and OM position put the
kinematics' markers near the logged shifted positions.
"""
from __future__ import annotations

import numpy as np

__all__ = [
    "N_TAGS", "TAG_IDS", "SHIFT_X_PX", "SHIFT_Y_PX", "SHIFTS_PX", "LEFT_TAG", "RIGHT_TAG",
    "PHI_B_DEG", "HEADING_PHI_B_DEG",
    "tag_axes", "tag_centres", "shifted_positions", "orientation_vectors", "alpha_tilde",
    "actuator_angles", "heading", "measure", "tag_placement", "tag_corners",
]

N_TAGS = 6
TAG_IDS = tuple(range(N_TAGS))
"""Tag ids on the robot = marker indices (MODEL.md §1)."""

# ------------------------------------------------------------------ Table 1
SHIFT_X_PX = np.array([10.0, 0.0, -10.0, 10.0, 0.0, -12.0])
"""Table 1: x-shift s_x of tags 0..5 (px, along the tag's x axis)."""
SHIFT_Y_PX = np.array([5.0, -20.0, 5.0, -5.0, -9.0, -5.0])
"""Table 1: y-shift s_y of tags 0..5 (px, along the tag's y axis)."""
SHIFTS_PX = np.stack([SHIFT_X_PX, SHIFT_Y_PX], axis=1)
"""(6, 2): rows (s_x, s_y) of tags 0..5."""
LEFT_TAG = (0, 1, 1, 4, 4, 5)
"""Table 1: left tag of actuators 0..5 (the side clamped when the actuator is bent by 90°)."""
RIGHT_TAG = (1, 2, 4, 1, 3, 4)
"""Table 1: right tag of actuators 0..5."""

PHI_B_DEG = 70.0
"""Branch angle φ_B of equation (6) (deg): angles come out in (φ_B − 180°, φ_B + 180°] =
(−110°, 250°].  The supplement gives no value; 70° is the branch of the lab's logs
(their aIMG values span exactly (−110°, 250°], and aIMG3 = −aIMG2 wraps at −110°).
It keeps the legs' range (about −50° .. 175°) and the torso's (about ±140°) away
from the cut, i.e. angles near ±180° land on the positive side, where legs bend."""
HEADING_PHI_B_DEG = 180.0
"""Branch for the heading (7): ε in [0°, 360°), as the logs store it."""


def _unit(v):
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n


def _corners(corners):
    c = np.asarray(corners, dtype=float)
    if c.ndim < 2 or c.shape[-2:] != (4, 2):
        raise ValueError(f"corners must have shape (..., 4, 2), got {c.shape}")
    return c


def tag_axes(corners):
    """Unit axes of each tag, equations (1) and (2).

    x_i = (p_{i,1} − p_{i,0}) / |·|,  y_i = (p_{i,0} − p_{i,3}) / |·|.
    corners: (..., 4, 2) in the corner order of the module docstring.
    Returns (x, y), each (..., 2).
    """
    c = _corners(corners)
    return _unit(c[..., 1, :] - c[..., 0, :]), _unit(c[..., 0, :] - c[..., 3, :])


def tag_centres(corners):
    """Centre of each tag from its corners: the intersection of the diagonals
    (exact under perspective, like the ``apriltag`` library's centre).  (..., 2)."""
    c = _corners(corners)
    p0, p1, p2, p3 = (c[..., k, :] for k in range(4))
    d1, d2 = p2 - p0, p3 - p1
    r = p1 - p0
    den = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (r[..., 0] * d2[..., 1] - r[..., 1] * d2[..., 0]) / den
    return p0 + t[..., None] * d1


def shifted_positions(centres, corners, shifts=SHIFTS_PX):
    """Shifted position measurement, equation (3): p_i = p_{i,C} + s_{x,i} x_i + s_{y,i} y_i.

    centres: (..., K, 2) measured tag centres p_{i,C} (px); corners: (..., K, 4, 2);
    shifts: (K, 2) rows (s_x, s_y) in px, default Table 1 for the six robot tags.
    Returns (..., K, 2) px.
    """
    x, y = tag_axes(corners)
    s = np.asarray(shifts, dtype=float)
    return np.asarray(centres, dtype=float) + s[:, 0:1] * x + s[:, 1:2] * y


def orientation_vectors(corners, which: str = "diagonal"):
    """Orientation vector o_i of each tag, equation (4).

    ``which='diagonal'``: o_i = p_{i,2} − p_{i,0} (the text's "corner points 0 and 2",
    implemented by default, see the module docstring); ``'edge'``: o_i = p_{i,2} − p_{i,1}
    (the printed formula).  Returns (..., 2), not normalised (only its direction is used).
    """
    c = _corners(corners)
    if which == "diagonal":
        return c[..., 2, :] - c[..., 0, :]
    if which == "edge":
        return c[..., 2, :] - c[..., 1, :]
    raise ValueError(f"which must be 'diagonal' or 'edge', got {which!r}")


def alpha_tilde(o1, o2, phi_b_deg: float = PHI_B_DEG):
    """Angle of o2 relative to o1, equation (6), in degrees.

    õ2 = R(−atan2(o1_y, o1_x) − φ_B) o2,  α̃ = atan2(õ2_y, õ2_x) + φ_B,
    so α̃ ∈ (φ_B − 180°, φ_B + 180°]: φ_B places the branch cut at φ_B + 180°.
    o1, o2: (..., 2) vectors (broadcast); NaN in, NaN out.
    """
    o1 = np.asarray(o1, dtype=float)
    o2 = np.asarray(o2, dtype=float)
    th = -np.arctan2(o1[..., 1], o1[..., 0]) - np.radians(phi_b_deg)
    c, s = np.cos(th), np.sin(th)
    ox = c * o2[..., 0] - s * o2[..., 1]
    oy = s * o2[..., 0] + c * o2[..., 1]
    a = np.arctan2(oy, ox)
    # atan2 returns [−π, π]; map −π to +π so the range is half-open (φ_B − 180, φ_B + 180]
    a = np.where(a <= -np.pi, np.pi, a)
    return np.degrees(a) + phi_b_deg


def actuator_angles(corners, phi_b_deg: float = PHI_B_DEG, which: str = "diagonal"):
    """Bending angles of actuators 0..5 from the six tags, equation (5) with Table 1.

    α_i = α̃(o_{left(i)}, o_{right(i)}).  corners: (..., 6, 4, 2).  Returns (..., 6) deg.
    Actuator 3 is the torso measured from the other side (≈ −α2, wrapped by φ_B).
    """
    c = _corners(corners)
    if c.shape[-3] != N_TAGS:
        raise ValueError(f"actuator_angles needs the corners of tags 0..5, shape (..., 6, 4, 2); got {c.shape}")
    o = orientation_vectors(c, which)
    return alpha_tilde(o[..., list(LEFT_TAG), :], o[..., list(RIGHT_TAG), :], phi_b_deg)


def heading(positions):
    """Robot heading ε, equation (7): ε = α̃(e_x, p1 − p4) with φ_B = 180°, in [0°, 360°).

    positions: (..., 6, 2) shifted tag positions (px).  Returns (...) deg.
    """
    p = np.asarray(positions, dtype=float)
    d = p[..., 1, :] - p[..., 4, :]
    eps = np.mod(np.degrees(np.arctan2(d[..., 1], d[..., 0])), 360.0)
    return np.where(eps >= 360.0, 0.0, eps)  # mod can round up to 360 for tiny negatives


def measure(centres, corners, phi_b_deg: float = PHI_B_DEG, which: str = "diagonal") -> dict:
    """Equations (1)-(7) on frames of the six tags: dict of ``positions`` (..., 6, 2) px,
    ``alpha`` (..., 6) deg and ``eps`` (...) deg."""
    pos = shifted_positions(centres, corners)
    return dict(positions=pos, alpha=actuator_angles(corners, phi_b_deg, which), eps=heading(pos))


# ----------------------------------------------------- the inverse: tags of a pose
def tag_placement(pose):
    """Where the six tags sit on a robot in ``pose`` (a Pose with lengths in px).

    Returns (centres (6, 2) px, theta (6,) deg): the centre of each tag and the
    angle of its x axis.  Derived so that equations (3)-(7) give the pose back:

    * every tag turns with its limb end: the x axis of tag 1 (OM) is the torso's
      tangent at OM turned to the robot's left, ε − α2/2 + 90°; along the chain
      θ0 = θ1 − α0, θ2 = θ1 + α1, θ4 = θ1 + α2, θ3 = θ4 + α3, θ5 = θ4 − α4
      (the frames of equations (19)-(23)), so with the robot straight all six
      tags point the same way and α̃(o_left, o_right) of Table 1 returns
      (α0, α1, α2, −α2, α3, α4);
    * the x axis points to the robot's left (outward along the left legs) and
      y (= x turned by +90° in the pixel frame) backwards.  This is the reading
      of Table 1 under which every tag sits inside its marker (feet tags 10-12 px
      inward of the foot, tag 1 20 px behind OM); the logs cannot confirm it,
      since they hold only shifted positions;
    * centre = marker − s_x x_i − s_y y_i (equation (3) solved for the centre).
    """
    a = np.asarray(pose.alpha, dtype=float)
    t1 = pose.eps - a[2] / 2 + 90.0
    t4 = t1 + a[2]
    theta = np.array([t1 - a[0], t1, t1 + a[1], t4 + a[3], t4, t4 - a[4]])
    th = np.radians(theta)
    x = np.stack([np.cos(th), np.sin(th)], axis=1)
    y = np.stack([-np.sin(th), np.cos(th)], axis=1)
    centres = pose.markers - SHIFT_X_PX[:, None] * x - SHIFT_Y_PX[:, None] * y
    return centres, theta


def tag_corners(centres, theta_deg, side_px: float):
    """Corners (..., 4, 2) of square tags of side ``side_px`` (the black square) with
    centres (..., 2) and x-axis angles ``theta_deg`` (...), in the corner order above."""
    th = np.radians(np.asarray(theta_deg, dtype=float))
    x = np.stack([np.cos(th), np.sin(th)], axis=-1)
    y = np.stack([-np.sin(th), np.cos(th)], axis=-1)
    h = side_px / 2.0
    # (u, v) in the tag frame: p0 bottom-left (−h, +h), p1 (+h, +h), p2 (+h, −h), p3 (−h, −h)
    uv = np.array([[-h, h], [h, h], [h, -h], [-h, -h]])
    c = np.asarray(centres, dtype=float)[..., None, :]
    return c + uv[:, 0:1] * x[..., None, :] + uv[:, 1:2] * y[..., None, :]
