"""Detection frames per second on 1648 × 1232 frames with six tags (target ≥ 30 frames/s
on 2 cores).  Side by side in one process: OpenCV's default ArucoDetector with its own
sub-pixel refinement (baseline) against geckoopt.vision.detect (single-window fast pass +
edge-fit refinement), plus the end-to-end rate reading a video file.

    python -m benchmarks.detection [--frames 40] [--repeats 3]
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from benchmarks._results import write_section
from geckoopt import tags, vision
from problems.tag_images import TagImages


def _time_interleaved(fns, images, repeats):
    """Median seconds per frame of each fn; the fns take turns on every frame, so a
    change of machine load hits all of them alike (the ratios stay fair)."""
    ts = [[] for _ in fns]
    for _ in range(repeats):
        for img in images:
            for k, fn in enumerate(fns):
                t0 = time.perf_counter()
                fn(img)
                ts[k].append(time.perf_counter() - t0)
    return [float(np.median(t)) for t in ts]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    cv2.setNumThreads(args.threads)

    P = TagImages(n=args.frames, seed=2024, blur_sigma_px=1.0, noise_sigma=3.0)
    images, truths = zip(*P)

    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    baseline = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11), params)

    def run_baseline(img):
        return baseline.detectMarkers(img)

    def accuracy(det_fn):
        perr, aerr, found = [], [], 0
        for img, t in zip(images, truths):
            ft = det_fn(img)
            found += int(ft.found[:6].sum())
            m = tags.measure(ft.centres[:6], ft.corners[:6])
            perr.append(np.nanmax(np.abs(m["positions"] - t["positions"])))
            aerr.append(np.nanmax(np.abs((m["alpha"] - t["alpha"] + 180) % 360 - 180)))
        return found, np.median(perr), np.max(perr), np.median(aerr), np.max(aerr)

    def baseline_frame(img):
        cs, ids, _ = baseline.detectMarkers(img)
        corners = np.full((7, 4, 2), np.nan)
        for c, i in zip(cs, [] if ids is None else ids.ravel()):
            if i < 7:
                corners[i] = c.reshape(4, 2)[[3, 2, 1, 0]]
        return vision.FrameTags(tuple(range(7)), tags.tag_centres(corners), corners)

    # warm up (detectors are built once and cached)
    run_baseline(images[0]); vision.detect(images[0])
    t_base, t_ours, t_norefine = _time_interleaved(
        [run_baseline, vision.detect, lambda im: vision.detect(im, refine=False)], images, args.repeats)
    acc_base, acc_ours = accuracy(baseline_frame), accuracy(vision.detect)

    # end to end: decode an MJPG video frame by frame + detect
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "walk.avi"
        h, w = images[0].shape
        vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (w, h), False)
        for img in images:
            vw.write(img)
        vw.release()
        t0 = time.perf_counter()
        track = vision.detect_source(path, progress=False)
        t_video = (time.perf_counter() - t0) / len(track.names)

    rows = [
        ("OpenCV ArucoDetector defaults + CORNER_REFINE_SUBPIX (baseline)", t_base, acc_base),
        ("geckoopt.vision.detect (fast pass + edge fit)", t_ours, acc_ours),
        ("geckoopt.vision.detect, refine=False", t_norefine, None),
    ]
    lines = [f"{args.frames} synthetic frames 1648×1232 (problems.tag_images, seed 2024, blur σ 1 px, noise σ 3), "
             f"six 36-px tags each, cv2.setNumThreads({args.threads}), {args.repeats} repeats; median per frame.",
             "",
             "| detector | ms/frame | frames/s | speed vs baseline | tags found | pos. err median / max (px) | angle err median / max (deg) |",
             "|---|---|---|---|---|---|---|"]
    for name, t, acc in rows:
        a = "–|–|–" if acc is None else f"{acc[0]}/{6 * args.frames}|{acc[1]:.3f} / {acc[2]:.3f}|{acc[3]:.3f} / {acc[4]:.3f}"
        lines.append(f"| {name} | {1e3 * t:.1f} | {1 / t:.1f} | {t_base / t:.2f}× | {a} |")
    lines.append(f"| end to end: MJPG video decode + detect (`detect_source`) | {1e3 * t_video:.1f} | "
                 f"{1 / t_video:.1f} | {t_base / t_video:.2f}× | – | – | – |")
    lines.append("")
    lines.append(f"Target ≥ 30 frames/s: {'met' if 1 / t_ours >= 30 else 'NOT met'} by `detect` "
                 f"({1 / t_ours:.1f} frames/s); the machine is shared with other work, so figures vary run to run.")
    body = "\n".join(lines)
    print(body)
    if not args.no_write:
        write_section("detection", body, command="python -m benchmarks.detection")


if __name__ == "__main__":
    main()
