"""The renderer: image format, ground truth consistent with equations (3)-(7), tags drawn
exactly where the truth says, reproducible noise."""
import numpy as np

from geckoopt import tags
from geckoopt.pose import Pose
from geckoopt.render import IMAGE_SIZE, render_tags
from geckoopt.robot import get_robot

POSE = Pose([30, 70, -50, 20, 80], get_robot("vS11", unit="px").lengths, 123.0, (800.0, 600.0), (1, 0, 0, 1))


def test_image_format_and_truth_consistency():
    img, truth = render_tags(POSE)
    assert img.dtype == np.uint8 and img.shape == (IMAGE_SIZE[1], IMAGE_SIZE[0])
    assert truth["visible"][:6].all() and not truth["visible"][6]
    m = tags.measure(truth["centres"][:6], truth["corners"][:6])
    np.testing.assert_allclose(m["positions"], POSE.markers, atol=1e-9)
    np.testing.assert_allclose(m["alpha"], truth["alpha"], atol=1e-9)
    np.testing.assert_allclose(truth["alpha"], [30, 70, -50, 50, 20, 80])
    assert abs(m["eps"] - 123.0) < 1e-9 and truth["eps"] == 123.0


def sample(img, pts):
    x = np.round(pts[..., 0]).astype(int)
    y = np.round(pts[..., 1]).astype(int)
    return img[y, x].astype(float)


def test_tags_sit_where_the_truth_says():
    img, truth = render_tags(POSE, body=False)
    side = truth["tag_px"]
    for i in range(6):
        c, th = truth["centres"][i], truth["theta"][i]
        # black border ring at 7/16 of the side from the centre, white quiet zone at 9/16
        for frac, dark in ((7 / 16, True), (9 / 16, False)):
            corners = tags.tag_corners(c, th, 2 * frac * side)
            edge_mid = (corners + np.roll(corners, 1, axis=0)) / 2
            vals = sample(img, np.concatenate([corners, edge_mid]))
            assert (vals < 60).all() if dark else (vals > 195).all(), (i, frac, vals)


def test_noise_is_reproducible_and_hidden_tags_are_not_drawn():
    a, _ = render_tags(POSE, noise_sigma=5.0, blur_sigma_px=1.0, seed=4)
    b, _ = render_tags(POSE, noise_sigma=5.0, blur_sigma_px=1.0, seed=4)
    c, _ = render_tags(POSE, noise_sigma=5.0, blur_sigma_px=1.0, seed=5)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    img, truth = render_tags(POSE, hidden=(2,), body=False)
    assert not truth["visible"][2]
    assert (sample(img, truth["corners"][2]) == 200).all()  # background only
