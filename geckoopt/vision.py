"""AprilTag (36h11) detection with OpenCV's ``cv2.aruco.ArucoDetector`` on an image, a
folder of images or a video, frame by frame.

Output convention (what :mod:`geckoopt.tags` expects):

* pixel frame: x = column, y = row, the centre of the top-left pixel is (0, 0);
* corners per tag in the supplement's (``apriltag`` library) order: p0 =
  bottom-left, p1 = bottom-right, p2 = top-right, p3 = top-left of the upright
  tag (OpenCV's ArUco order top-left, top-right, bottom-right, bottom-left is
  reversed here), so that equations (1), (2) and (4) apply as printed;
* centre = intersection of the diagonals;
* a tag that is not seen in a frame gives NaN.

Corners are refined to sub-pixel accuracy by fitting lines to each tag's four
outer edges (:func:`refine_corners`); on the synthetic 36-px tags with blur and
noise this is about 4× more accurate than ``cv2.cornerSubPix`` (whose window
at a corner reaches into the data cells).  Frames are streamed: a
video is decoded one frame at a time and only the corner arrays are kept.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from . import tags as _tags
from .robot import TARGET_TAG

__all__ = ["VisionError", "FrameTags", "TagTrack", "IMAGE_SUFFIXES", "make_detector", "detect",
           "iter_frames", "detect_stream", "detect_source", "track_to_recording"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")
DEFAULT_IDS = tuple(range(TARGET_TAG + 1))
"""Tags 0..5 on the robot and the target tag 6."""
_ARUCO_TO_SUPPLEMENT = [3, 2, 1, 0]


class VisionError(RuntimeError):
    """An image or video that cannot be read; the message names the file and frame."""


@dataclass
class FrameTags:
    """Detections of one frame for the tag ids ``ids``: ``centres`` (K, 2), ``corners``
    (K, 4, 2) px, NaN for tags not seen."""

    ids: tuple
    centres: np.ndarray
    corners: np.ndarray

    @property
    def found(self) -> np.ndarray:
        return np.isfinite(self.centres[:, 0])


@dataclass
class TagTrack:
    """Detections over N frames: ``corners`` (N, K, 4, 2), ``centres`` (N, K, 2) px,
    ``names`` (source of each frame), ``time`` (N,) s (NaN when unknown)."""

    ids: tuple
    corners: np.ndarray
    centres: np.ndarray
    names: list = field(default_factory=list)
    time: np.ndarray | None = None
    source: str = ""
    fps: float = float("nan")


@functools.lru_cache(maxsize=8)
def make_detector(fast: bool = True, dictionary: int = cv2.aruco.DICT_APRILTAG_36h11) -> cv2.aruco.ArucoDetector:
    """An ArucoDetector (built once per configuration).

    ``fast``: a single adaptive-threshold window (13 px, suits tags of 25-80 px)
    instead of OpenCV's three (3, 13, 23 px), about 3× faster; :func:`detect`
    falls back to the full detector for tags the fast pass misses.  OpenCV's own
    corner refinement is off: :func:`detect` refines by fitting the tag's edges.
    """
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE
    if fast:
        params.adaptiveThreshWinSizeMin = 13
        params.adaptiveThreshWinSizeMax = 13
    return cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(dictionary), params)


def refine_corners(gray, corners, n_samples: int = 24, passes: int = 2) -> np.ndarray:
    """Sub-pixel corners by fitting straight lines to the tags' outer edges.

    corners: (K, 4, 2) rough corners, cyclic order.  Along each edge (20-80 % of
    its length) the grey profile across the edge is sampled (bilinear), the
    mid-level crossing between the black border and the white quiet zone found
    by linear interpolation, a line fitted through these points (total least
    squares) and adjacent lines intersected.  Unbiased under symmetric blur, and
    it uses the whole edge rather than a window at the corner, which the data
    cells next to a corner disturb.  Edges with too little contrast keep their
    rough corners.  Returns (K, 4, 2).
    """
    c = np.asarray(corners, dtype=float).copy()
    K = c.shape[0]
    if K == 0:
        return c
    t = np.linspace(0.2, 0.8, n_samples)
    for _ in range(passes):
        a, b = c, np.roll(c, -1, axis=1)                                  # edge k: corner k -> k+1
        side = np.linalg.norm(b - a, axis=-1)                             # (K, 4)
        hw = np.maximum(1.5, 0.6 * side.mean(axis=1) / 8)                 # half profile ≈ 0.6 cell
        d = (b - a) / side[..., None]
        nrm = np.stack([-d[..., 1], d[..., 0]], axis=-1)
        inward = np.sum((c.mean(axis=1, keepdims=True) - a) * nrm, axis=-1) > 0
        nrm = np.where(inward[..., None], -nrm, nrm)                      # outwards: dark -> light
        s = np.linspace(-1.0, 1.0, 17)[None, :] * hw[:, None]             # (K, 17)
        base = a[:, :, None, :] + t[None, None, :, None] * (b - a)[:, :, None, :]   # (K,4,T,2)
        pts = base[:, :, :, None, :] + s[:, None, None, :, None] * nrm[:, :, None, None, :]
        flat = pts.reshape(-1, s.shape[1], 2).astype(np.float32)
        prof = cv2.remap(gray, flat[..., 0], flat[..., 1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE).astype(float).reshape(pts.shape[:-1])
        lo, hi = prof[..., :3].mean(-1), prof[..., -3:].mean(-1)
        lvl = (lo + hi) / 2
        above = prof >= lvl[..., None]
        j = np.clip(np.argmax(above, axis=-1), 1, s.shape[1] - 1)
        p0 = np.take_along_axis(prof, (j - 1)[..., None], -1)[..., 0]
        p1 = np.take_along_axis(prof, j[..., None], -1)[..., 0]
        step = (s[:, 1] - s[:, 0])[:, None, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            off = s[:, None, None, 0] + (j - 1 + (lvl - p0) / (p1 - p0)) * step
        ok = (hi - lo > 20) & np.isfinite(off) & (np.abs(off) < hw[:, None, None])
        e = base + off[..., None] * nrm[:, :, None, :]                    # edge points (K,4,T,2)
        w = ok.astype(float)
        nw = w.sum(-1)                                                     # (K, 4)
        with np.errstate(invalid="ignore", divide="ignore"):
            m = (e * w[..., None]).sum(2) / nw[..., None]
            r = (e - m[:, :, None, :]) * w[..., None]
            sxx, syy = (r[..., 0] ** 2).sum(-1), (r[..., 1] ** 2).sum(-1)
            sxy = (r[..., 0] * r[..., 1]).sum(-1)
        ang = 0.5 * np.arctan2(2 * sxy, sxx - syy)                         # principal direction
        u = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
        # corner k = intersection of edge k-1 and edge k
        m1, u1 = np.roll(m, 1, axis=1), np.roll(u, 1, axis=1)
        det = u1[..., 0] * (-u[..., 1]) - u1[..., 1] * (-u[..., 0])
        rhs = m - m1
        with np.errstate(invalid="ignore", divide="ignore"):
            lam = (rhs[..., 0] * (-u[..., 1]) - rhs[..., 1] * (-u[..., 0])) / det
        new = m1 + lam[..., None] * u1
        good = (nw >= 6) & (np.roll(nw, 1, axis=1) >= 6) & np.isfinite(new).all(-1)
        good &= np.linalg.norm(new - c, axis=-1) < 2.0                    # never jump far
        tag_ok = good.all(axis=1)
        c[tag_ok] = new[tag_ok]
    return c


def _gray(image, where: str) -> np.ndarray:
    if image is None or not isinstance(image, np.ndarray) or image.size == 0:
        raise VisionError(f"{where}: no image data")
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    if image.dtype != np.uint8:
        image = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    return image


def _collect(corners_cv, found_ids, index, corners, best):
    if found_ids is None:
        return
    for c, tid in zip(corners_cv, found_ids.ravel()):
        k = index.get(int(tid))
        if k is None:
            continue
        c = c.reshape(4, 2).astype(float)
        side = float(np.mean(np.linalg.norm(c - np.roll(c, 1, axis=0), axis=1)))
        if side > best[k]:  # a repeated id (false detection) keeps the largest candidate
            best[k] = side
            corners[k] = c


def detect(image, ids=DEFAULT_IDS, refine: bool = True, fallback: bool = True, where: str = "image",
           required=_tags.TAG_IDS) -> FrameTags:
    """Detect the AprilTags ``ids`` in one image (grey or BGR array).

    Returns a FrameTags in the conventions of the module docstring.  The fast
    detector runs first; when it misses one of ``ids`` and ``fallback``, the full
    detector runs as well (only for the ``required`` ids, default the robot's tags
    0..5: an absent target does not cost a second pass).  ``refine``: sub-pixel edge fit (:func:`refine_corners`).
    """
    gray = _gray(image, where)
    ids = tuple(int(i) for i in ids)
    K = len(ids)
    index = {tid: k for k, tid in enumerate(ids)}
    corners = np.full((K, 4, 2), np.nan)
    best = np.zeros(K)
    cs, fid, _ = make_detector(True).detectMarkers(gray)
    _collect(cs, fid, index, corners, best)
    need = [index[i] for i in required if i in index]
    if fallback and not np.all(best[need] > 0):
        cs, fid, _ = make_detector(False).detectMarkers(gray)
        _collect(cs, fid, index, corners, best)
    found = best > 0
    if refine and found.any():
        corners[found] = refine_corners(gray, corners[found])
    corners = corners[:, _ARUCO_TO_SUPPLEMENT]
    return FrameTags(ids, _tags.tag_centres(corners), corners)


# --------------------------------------------------------------------- sources
def _image_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)


def _read_image(path: Path, index: int) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise VisionError(f"{path}: frame {index}: cannot read or decode the image")
    return img


def iter_frames(source, where_prefix: str | None = None):
    """Yield (index, name, time_s, gray image) for an image file, a folder of images
    (sorted by name) or a video file, one frame at a time (see :func:`count_frames`).
    Raises VisionError naming the file and the frame."""
    src = Path(source)
    if not src.exists():
        raise VisionError(f"{src}: no such file or folder")
    if src.is_dir():
        files = _image_files(src)
        if not files:
            raise VisionError(f"{src}: no image files ({', '.join(IMAGE_SUFFIXES)}) in this folder")
        for i, f in enumerate(files):
            yield i, f.name, float("nan"), _read_image(f, i)
        return
    if src.suffix.lower() in IMAGE_SUFFIXES:
        yield 0, src.name, float("nan"), _read_image(src, 0)
        return
    cap = cv2.VideoCapture(str(src))
    try:
        if not cap.isOpened():
            raise VisionError(f"{src}: frame 0: cannot open as a video")
        fps = cap.get(cv2.CAP_PROP_FPS) or float("nan")
        expected = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        i = 0
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            t = i / fps if fps and np.isfinite(fps) and fps > 0 else float("nan")
            yield i, f"{src.name}#{i}", t, _gray(frame, f"{src}: frame {i}")
            i += 1
        if i == 0:
            raise VisionError(f"{src}: frame 0: cannot decode any frame of this video")
        if expected > 0 and i < expected:
            raise VisionError(f"{src}: frame {i}: decoding failed ({expected} frames announced)")
    finally:
        cap.release()


def count_frames(source) -> int | None:
    """Number of frames of a source (None when the container does not tell)."""
    src = Path(source)
    if src.is_dir():
        return len(_image_files(src))
    if src.suffix.lower() in IMAGE_SUFFIXES:
        return 1
    cap = cv2.VideoCapture(str(src))
    try:
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0) if cap.isOpened() else 0
    finally:
        cap.release()
    return n or None


def video_fps(source) -> float:
    src = Path(source)
    if src.is_dir() or src.suffix.lower() in IMAGE_SUFFIXES:
        return float("nan")
    cap = cv2.VideoCapture(str(src))
    try:
        return float(cap.get(cv2.CAP_PROP_FPS) or "nan") if cap.isOpened() else float("nan")
    finally:
        cap.release()


def detect_stream(source, ids=DEFAULT_IDS, refine: bool = True, progress: bool = True):
    """Yield (index, name, time_s, FrameTags) for every frame of ``source``, with a tqdm
    progress bar (on stderr) when ``progress``."""
    from tqdm import tqdm

    frames = iter_frames(source)
    bar = tqdm(frames, total=count_frames(source), unit="frame", desc=Path(source).name,
               disable=not progress, leave=False)
    for i, name, t, img in bar:
        yield i, name, t, detect(img, ids, refine, where=f"{source}: frame {i}")


def detect_source(source, ids=DEFAULT_IDS, refine: bool = True, progress: bool = True) -> TagTrack:
    """Detect the tags in every frame of ``source``; only the corner arrays are kept."""
    corners, names, times = [], [], []
    for _, name, t, ft in detect_stream(source, ids, refine, progress):
        corners.append(ft.corners)
        names.append(name)
        times.append(t)
    C = np.stack(corners)
    return TagTrack(tuple(ids), C, _tags.tag_centres(C), names, np.asarray(times, float), str(source),
                    video_fps(source))


def track_to_recording(track: TagTrack, robot: str = "vS11", phi_b_deg: float = _tags.PHI_B_DEG):
    """A Recording of a TagTrack: equations (1)-(7) on tags 0..5 (positions, alpha, eps),
    the target's centre (tag 6), raw ``corners``/``centres`` as extras (px)."""
    from .recording import Recording

    ids = list(track.ids)
    missing = [i for i in _tags.TAG_IDS if i not in ids]
    if missing:
        raise ValueError(f"track lacks robot tags {missing}")
    sel = [ids.index(i) for i in _tags.TAG_IDS]
    m = _tags.measure(track.centres[:, sel], track.corners[:, sel], phi_b_deg)
    target = track.centres[:, ids.index(TARGET_TAG)] if TARGET_TAG in ids else None
    n = track.corners.shape[0]
    time = track.time if track.time is not None else np.full(n, np.nan)
    return Recording(time=time, positions=m["positions"], alpha=m["alpha"], eps=m["eps"], target=target,
                     length_unit="px", source=track.source, robot=robot,
                     meta=dict(kind="camera", tag_ids=ids, fps=track.fps,
                               phi_b_deg=phi_b_deg, orientation_vector="diagonal p2-p0",
                               corner_order="p0 bottom-left, p1 bottom-right, p2 top-right, p3 top-left",
                               pixel_origin="centre of the top-left pixel = (0, 0), x = column, y = row"),
                     extras={"corners": (track.corners, "px"), "centres": (track.centres, "px"),
                             "frame": (np.arange(n), "1"),
                             "frame_name": (np.array(track.names, dtype="S"), "")})
