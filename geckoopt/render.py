"""Synthetic camera images of the robot's six AprilTags (36h11), for tests and the demo.

Given a pose (lengths in px), :func:`render_tags` draws the limbs and the tags where
:func:`geckoopt.tags.tag_placement` puts them (so that equations (3)-(7) give the
pose back) into a grey 1648 × 1232 image, with optional blur, noise and a
perspective distortion, and returns the ground truth with it.

Pixel convention (as in :mod:`geckoopt.tags`): x = column, y = row, the centre of
the top-left pixel is (0, 0).  The pose lives in an ideal top-down frame; an
optional homography ``H`` maps it to the image (identity without perspective).
Tags are drawn with 4× supersampling (area-averaged), so their edges sit at
sub-pixel accurate places.
"""
from __future__ import annotations

import functools

import cv2
import numpy as np

from . import tags as _tags
from .robot import TARGET_TAG

__all__ = ["IMAGE_SIZE", "TAG_SIDE_PX", "render_tags", "random_homography", "tag_patch"]

IMAGE_SIZE = (1648, 1232)
"""(width, height) of the lab's camera images, px."""
TAG_SIDE_PX = 36.0
"""Default side of a tag's black square in the image, px (8 cells of 4.5 px)."""
_CELLS = 8          # 36h11: 6 data cells + 1 black border cell each side
_MARGIN_CELLS = 1   # white quiet zone drawn around each tag
_SRC_CELL_PX = 8    # resolution of the source marker image
_SS = 4             # supersampling factor of the warped patch


@functools.lru_cache(maxsize=16)
def tag_patch(tag_id: int) -> np.ndarray:
    """The marker image of ``tag_id`` with its white quiet zone (uint8, cached)."""
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    m = cv2.aruco.generateImageMarker(d, int(tag_id), _CELLS * _SRC_CELL_PX, borderBits=1)
    pad = _MARGIN_CELLS * _SRC_CELL_PX
    return cv2.copyMakeBorder(m, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)


def _src_corners() -> np.ndarray:
    """The black square's corners in the source patch, in the supplement's order
    (bottom-left, bottom-right, top-right, top-left); pixel edges are at ±0.5."""
    a = _MARGIN_CELLS * _SRC_CELL_PX - 0.5
    b = a + _CELLS * _SRC_CELL_PX
    return np.array([[a, b], [b, b], [b, a], [a, a]], dtype=np.float64)


def _apply_h(H, pts):
    pts = np.asarray(pts, dtype=float)
    ph = pts @ H[:, :2].T + H[:, 2]
    return ph[..., :2] / ph[..., 2:3]


def random_homography(max_shift_px: float, rng, size=IMAGE_SIZE) -> np.ndarray:
    """A perspective distortion: the image corners moved by up to ``max_shift_px`` each."""
    w, h = size
    src = np.array([[0, 0], [w, 0], [w, h], [0, h]], dtype=np.float32)
    dst = (src + rng.uniform(-max_shift_px, max_shift_px, src.shape)).astype(np.float32)
    return cv2.getPerspectiveTransform(src, dst).astype(float)


def _paste_tag(img, tag_id, corners_img):
    """Warp the tag ``tag_id`` so that its black square has ``corners_img`` (4, 2)."""
    patch = tag_patch(tag_id)
    H = cv2.getPerspectiveTransform(_src_corners().astype(np.float32), corners_img.astype(np.float32))
    n = patch.shape[0]
    outer = _apply_h(H, np.array([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]]))
    x0, y0 = np.floor(outer.min(0)).astype(int) - 1
    x1, y1 = np.ceil(outer.max(0)).astype(int) + 2
    hgt, wid = img.shape
    if x1 <= 0 or y1 <= 0 or x0 >= wid or y0 >= hgt:
        return False
    # warp into the ROI at _SS× resolution, then area-average down
    S = np.array([[_SS, 0, _SS * (-x0) + (_SS - 1) / 2], [0, _SS, _SS * (-y0) + (_SS - 1) / 2], [0, 0, 1.0]])
    Hs = S @ H
    size = ((x1 - x0) * _SS, (y1 - y0) * _SS)
    warped = cv2.warpPerspective(patch.astype(np.float32), Hs, size, flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_CONSTANT, borderValue=255)
    mask = cv2.warpPerspective(np.ones_like(patch, dtype=np.float32), Hs, size, flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    small = (x1 - x0, y1 - y0)
    warped = cv2.resize(warped, small, interpolation=cv2.INTER_AREA)
    mask = cv2.resize(mask, small, interpolation=cv2.INTER_AREA)
    # clip the ROI to the image
    cx0, cy0, cx1, cy1 = max(x0, 0), max(y0, 0), min(x1, wid), min(y1, hgt)
    sl = np.s_[cy0 - y0:cy1 - y0, cx0 - x0:cx1 - x0]
    roi = img[cy0:cy1, cx0:cx1]
    roi[...] = roi * (1 - mask[sl]) + warped[sl] * mask[sl]
    return bool(x0 >= 0 and y0 >= 0 and x1 <= wid and y1 <= hgt)


def _draw_body(img, pose, H, scale):
    from .draw import limb_curves
    grey, dark = 135, 70
    thick = max(2, int(round(0.12 * scale)))
    for curve in limb_curves(pose):
        pts = np.round(_apply_h(H, curve) * 16).astype(np.int32)  # 4 fractional bits
        cv2.polylines(img, [pts], False, grey, thick, cv2.LINE_AA, shift=4)
    feet = _apply_h(H, pose.feet)
    r = max(3, int(round(0.1 * scale)))
    for (x, y), f in zip(feet, pose.fix):
        c = (int(round(x * 16)), int(round(y * 16)))
        cv2.circle(img, c, r * 16, dark, -1 if f else 2, cv2.LINE_AA, shift=4)


def render_tags(pose_px, *, size=IMAGE_SIZE, tag_px: float = TAG_SIDE_PX, blur_sigma_px: float = 0.0,
                noise_sigma: float = 0.0, perspective_px: float = 0.0, H=None, hidden=(), target=None,
                body: bool = True, background: int = 200, seed=None):
    """Render the six tags of a robot in ``pose_px`` (a Pose whose lengths, p1 are px).

    tag_px: side of each tag's black square (px); blur_sigma_px: Gaussian blur σ (px);
    noise_sigma: Gaussian noise σ (grey levels of 0..255); perspective_px: random
    perspective (image corners moved by up to this, px), or give the homography ``H``
    (ideal frame → image) directly; hidden: tag ids not drawn (occluded); target:
    (x, y) px in the ideal frame where the target tag (id 6) is drawn, upright;
    body: draw the limbs and feet; seed: for noise and the random perspective.

    Returns (image, truth): image (height, width) uint8; truth a dict with ``pose``,
    ``H`` (3×3), ``corners`` (7, 4, 2) and ``centres`` (7, 2) in the image (row 6 =
    the target, NaN without one; rows of hidden tags hold their true, undrawn
    geometry), ``visible`` (7,) bool (drawn and fully inside the image), ``theta``
    (6,) tag x-axis angles (deg, ideal frame), ``positions`` (6, 2) the shifted
    positions = the pose's markers (ideal frame), ``alpha`` (6,) actuator angles
    α0, α1, α2, −α2, α3, α4 wrapped into the φ_B branch (deg), ``eps`` (deg, [0, 360)).
    """
    rng = np.random.default_rng(seed)
    w, h = size
    if H is None:
        H = random_homography(perspective_px, rng, size) if perspective_px > 0 else np.eye(3)
    H = np.asarray(H, dtype=float)
    img = np.full((h, w), float(background), dtype=np.float32)
    if body:
        _draw_body(img, pose_px, H, float(np.mean(pose_px.ell)))

    centres, theta = _tags.tag_placement(pose_px)
    ideal = _tags.tag_corners(centres, theta, tag_px)
    corners = np.full((7, 4, 2), np.nan)
    corners[:6] = _apply_h(H, ideal)
    if target is not None:
        corners[TARGET_TAG] = _apply_h(H, _tags.tag_corners(np.asarray(target, float), 0.0, tag_px))
    visible = np.zeros(7, dtype=bool)
    for i in range(7):
        if i in hidden or not np.isfinite(corners[i]).all():
            continue
        visible[i] = _paste_tag(img, i, corners[i])

    if blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma_px)
    if noise_sigma > 0:
        img = img + rng.normal(0.0, noise_sigma, img.shape).astype(np.float32)
    image = np.clip(np.round(img), 0, 255).astype(np.uint8)

    a = pose_px.alpha
    alpha_act = np.array([a[0], a[1], a[2], -a[2], a[3], a[4]])
    lo = _tags.PHI_B_DEG - 180.0
    alpha_act = np.where(alpha_act <= lo, alpha_act + 360.0, alpha_act)
    alpha_act = np.where(alpha_act > lo + 360.0, alpha_act - 360.0, alpha_act)
    truth = dict(pose=pose_px, H=H, corners=corners, centres=_tags.tag_centres(corners), visible=visible,
                 theta=theta, positions=pose_px.markers, alpha=alpha_act,
                 eps=float(np.mod(pose_px.eps, 360.0)), tag_px=float(tag_px))
    return image, truth
