"""Round trip render → detect → equations (1)-(7); hidden tags; perspective; streams from
folders and videos; unreadable input fails clearly; ``geckoopt detect``."""
import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from geckoopt import tags, vision
from geckoopt.cli import main
from geckoopt.recording import read_recordings
from geckoopt.render import render_tags
from problems.tag_images import TagImages


def wrap(d):
    return (np.asarray(d) + 180.0) % 360.0 - 180.0


@pytest.fixture(scope="module")
def noisy():
    return TagImages(n=5, seed=11, blur_sigma_px=1.0, noise_sigma=4.0)


def test_round_trip_positions_angles_heading(noisy):
    for image, truth in noisy:
        ft = vision.detect(image)
        assert ft.found[:6].all()
        m = tags.measure(ft.centres[:6], ft.corners[:6])
        assert np.abs(m["positions"] - truth["positions"]).max() < 0.5
        assert np.abs(wrap(m["alpha"] - truth["alpha"])).max() < 1.0
        assert abs(wrap(m["eps"] - truth["eps"])) < 0.5
        # the corner order is the supplement's: p0 bottom-left ... p3 top-left
        assert np.abs(ft.corners[:6] - truth["corners"][:6]).max() < 0.5


def test_hidden_tag_gives_nan_for_exactly_what_needs_it():
    P = TagImages(n=1, seed=3, hidden=(4,))
    image, truth = P.image(0)
    ft = vision.detect(image)
    assert ft.found.tolist() == [True, True, True, True, False, True, False]
    m = tags.measure(ft.centres[:6], ft.corners[:6])
    assert np.isnan(m["positions"]).any(1).tolist() == [False] * 4 + [True, False]
    assert np.isnan(m["alpha"]).tolist() == [False, False, True, True, True, True]
    assert np.isnan(m["eps"])
    assert np.abs(wrap(m["alpha"][:2] - truth["alpha"][:2])).max() < 1.0


def test_perspective_corners_match_the_projected_truth():
    P = TagImages(n=2, seed=5, perspective_px=60.0, blur_sigma_px=0.7, noise_sigma=2.0)
    for image, truth in P:
        assert not np.allclose(truth["H"], np.eye(3))
        ft = vision.detect(image)
        assert ft.found[:6].all()
        assert np.abs(ft.corners[:6] - truth["corners"][:6]).max() < 0.5
        assert np.abs(ft.centres[:6] - truth["centres"][:6]).max() < 0.3


def test_target_tag_and_colour_input():
    P = TagImages(n=1, seed=2)
    img, truth = render_tags(P.poses[0], target=(200.0, 150.0), seed=0)
    ft = vision.detect(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    assert ft.found.all()
    np.testing.assert_allclose(ft.centres[6], [200.0, 150.0], atol=0.3)


def test_refinement_is_sub_pixel():
    image, truth = TagImages(n=1, seed=8, blur_sigma_px=1.0, noise_sigma=3.0).image(0)
    rough = vision.detect(image, refine=False).corners[:6]
    fine = vision.detect(image).corners[:6]
    e_rough = np.abs(rough - truth["corners"][:6]).mean()
    e_fine = np.abs(fine - truth["corners"][:6]).mean()
    assert e_fine < 0.2 and e_fine < 0.5 * e_rough


# ------------------------------------------------------------------- sources
@pytest.fixture(scope="module")
def frames(noisy):
    return [noisy.image(k) for k in range(3)]


def test_folder_stream_and_cli_detect(tmp_path, frames):
    folder = tmp_path / "imgs"
    folder.mkdir()
    for k, (img, _) in enumerate(frames):
        cv2.imwrite(str(folder / f"f{k:03d}.png"), img)
    (folder / "notes.txt").write_text("ignored")
    track = vision.detect_source(folder, progress=False)
    assert track.corners.shape == (3, 7, 4, 2) and track.names == ["f000.png", "f001.png", "f002.png"]
    out = tmp_path / "tags.h5"
    r = CliRunner().invoke(main, ["detect", str(folder), "-o", str(out), "--no-progress"])
    assert r.exit_code == 0, r.output
    rec = read_recordings(out)["imgs"]
    np.testing.assert_array_equal(rec.extras["corners"][0], track.corners)
    for k, (_, truth) in enumerate(frames):
        assert np.abs(rec.positions[k] - truth["positions"]).max() < 0.5
        assert abs(wrap(rec.eps[k] - truth["eps"])) < 0.5
    assert np.isnan(rec.target).all()  # no target tag in these frames


def test_video_stream(tmp_path, frames):
    path = tmp_path / "walk.avi"
    h, w = frames[0][0].shape
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (w, h), False)
    assert vw.isOpened()
    for img, _ in frames:
        vw.write(img)
    vw.release()
    track = vision.detect_source(path, progress=False)
    assert track.corners.shape[0] == 3
    np.testing.assert_allclose(track.time, [0.0, 0.1, 0.2])
    for k, (_, truth) in enumerate(frames):  # JPEG compression: looser than the lossless round trip
        assert np.abs(track.centres[k, :6] - truth["centres"][:6]).max() < 1.0


@pytest.mark.parametrize("kind", ["image", "folder", "video", "missing"])
def test_unreadable_input_names_file_and_frame(tmp_path, kind, frames):
    if kind == "image":
        src = bad = tmp_path / "frame.png"
        bad.write_bytes(b"not a png at all")
        frame = 0
    elif kind == "folder":
        src = tmp_path / "imgs"
        src.mkdir()
        cv2.imwrite(str(src / "a.png"), frames[0][0])
        bad = src / "b.png"
        bad.write_bytes(b"\x89PNG broken")
        frame = 1
    elif kind == "video":
        src = bad = tmp_path / "walk.avi"
        bad.write_bytes(b"RIFF....AVI garbage" * 10)
        frame = 0
    else:
        src = bad = tmp_path / "nothing.avi"
        frame = None
    with pytest.raises(vision.VisionError) as e:
        vision.detect_source(src, progress=False)
    assert str(bad) in str(e.value)
    if frame is not None:
        assert f"frame {frame}" in str(e.value)
    out = tmp_path / "tags.h5"
    r = CliRunner().invoke(main, ["detect", str(src), "-o", str(out), "--no-progress"])
    assert r.exit_code != 0 and str(bad) in r.output
    assert not out.exists() and not any(p.name.startswith(".tags.h5") for p in tmp_path.iterdir())
