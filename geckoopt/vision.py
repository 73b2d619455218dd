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

Corners are refined to sub-pixel accuracy with ``cv2.cornerSubPix``, its window
scaled to the tag's cell size (a fixed window either misses the corner on small
tags or reaches into the data cells on large ones).  Frames are streamed: a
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
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 0.001)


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
def make_detector(dictionary: int = cv2.aruco.DICT_APRILTAG_36h11) -> cv2.aruco.ArucoDetector:
    """The ArucoDetector (built once per dictionary).  Its own corner refinement is
    off; :func:`detect` refines with a window matched to each tag."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE
    return cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(dictionary), params)


def _gray(image, where: str) -> np.ndarray:
    if image is None or not isinstance(image, np.ndarray) or image.size == 0:
        raise VisionError(f"{where}: no image data")
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    if image.dtype != np.uint8:
        image = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    return image


def detect(image, ids=DEFAULT_IDS, refine: bool = True, detector=None, where: str = "image") -> FrameTags:
    """Detect the AprilTags ``ids`` in one image (grey or BGR array).

    Returns a FrameTags in the conventions of the module docstring.  A tag id seen
    more than once (a false detection) keeps the largest candidate.
    """
    gray = _gray(image, where)
    det = detector or make_detector()
    corners_cv, found_ids, _ = det.detectMarkers(gray)
    ids = tuple(int(i) for i in ids)
    K = len(ids)
    corners = np.full((K, 4, 2), np.nan)
    if found_ids is not None:
        index = {tid: k for k, tid in enumerate(ids)}
        best = np.zeros(K)
        for c, tid in zip(corners_cv, found_ids.ravel()):
            k = index.get(int(tid))
            if k is None:
                continue
            c = c.reshape(4, 2).astype(np.float32)
            side = float(np.mean(np.linalg.norm(c - np.roll(c, 1, axis=0), axis=1)))
            if side <= best[k]:
                continue
            best[k] = side
            if refine:
                # half-window ≈ 0.9 cell (8 cells across a 36h11 tag incl. its border)
                half = int(np.clip(round(0.9 * side / 8), 2, 8))
                q = c.reshape(4, 1, 2).copy()
                cv2.cornerSubPix(gray, q, (half, half), (-1, -1), _SUBPIX_CRITERIA)
                c = q.reshape(4, 2)
            corners[k] = c[_ARUCO_TO_SUPPLEMENT]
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

    det = make_detector()
    frames = iter_frames(source)
    bar = tqdm(frames, total=count_frames(source), unit="frame", desc=Path(source).name,
               disable=not progress, leave=False)
    for i, name, t, img in bar:
        yield i, name, t, detect(img, ids, refine, det, where=f"{source}: frame {i}")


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
