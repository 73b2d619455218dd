"""Synthetic camera images of the robot's tags: random poses (vS11, px) rendered by
:func:`geckoopt.render.render_tags`.  An instance is defined by its size and seed."""
from __future__ import annotations

import numpy as np

from geckoopt import tags as _tags
from geckoopt.pose import Pose
from geckoopt.render import IMAGE_SIZE, TAG_SIDE_PX, render_tags
from geckoopt.robot import get_robot


def random_pose(rng, leg_range=(-30.0, 110.0), torso_range=(-90.0, 90.0), tag_px=TAG_SIDE_PX,
                size=IMAGE_SIZE, margin_px=120.0, max_tries=1000) -> Pose:
    """A random vS11 pose in px whose six tags (with their quiet zones) do not overlap
    and lie inside the image (at least ``margin_px`` from its border)."""
    lengths = get_robot("vS11", unit="px").lengths
    w, h = size
    clear = tag_px * 10 / 8 * np.sqrt(2)  # two tags' quiet zones cannot touch beyond this
    for _ in range(max_tries):
        a = rng.uniform(*leg_range, 5)
        a[2] = rng.uniform(*torso_range)
        pose = Pose(a, lengths, rng.uniform(0.0, 360.0), rng.uniform([margin_px + 100, margin_px + 100],
                                                                     [w - margin_px - 100, h - margin_px - 100]),
                    rng.integers(0, 2, 4))
        c, _ = _tags.tag_placement(pose)
        d = np.linalg.norm(c[:, None] - c[None], axis=-1) + np.eye(6) * 1e9
        if d.min() > clear and (c > margin_px).all() and (c[:, 0] < w - margin_px).all() \
                and (c[:, 1] < h - margin_px).all():
            return pose
    raise RuntimeError("no admissible pose found; widen the ranges")


class TagImages:
    """``n`` random poses rendered with blur/noise/perspective; reproducible from ``seed``.

    ``poses`` are drawn once at construction; ``image(k)`` renders the k-th frame
    (image, truth) on demand, so a large instance never sits in memory.
    """

    def __init__(self, n: int = 10, seed: int = 0, blur_sigma_px: float = 0.8, noise_sigma: float = 3.0,
                 perspective_px: float = 0.0, tag_px: float = TAG_SIDE_PX, hidden=()):
        self.n, self.seed = int(n), int(seed)
        self.blur_sigma_px, self.noise_sigma = blur_sigma_px, noise_sigma
        self.perspective_px, self.tag_px, self.hidden = perspective_px, tag_px, tuple(hidden)
        rng = np.random.default_rng(seed)
        self.poses = [random_pose(rng, tag_px=tag_px) for _ in range(self.n)]

    def name(self) -> str:
        return f"tag_images_n{self.n}_seed{self.seed}_blur{self.blur_sigma_px:g}_noise{self.noise_sigma:g}"

    def __len__(self):
        return self.n

    def image(self, k: int):
        return render_tags(self.poses[k], tag_px=self.tag_px, blur_sigma_px=self.blur_sigma_px,
                           noise_sigma=self.noise_sigma, perspective_px=self.perspective_px,
                           hidden=self.hidden, seed=self.seed * 100003 + k)

    def __iter__(self):
        return (self.image(k) for k in range(self.n))
