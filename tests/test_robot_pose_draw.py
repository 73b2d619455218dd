"""Robot descriptions, the pose type, the gait law's extreme poses, drawing and the CLI."""
import numpy as np
import pytest
from click.testing import CliRunner

from geckoopt import Pose, get_robot, get_weights
from geckoopt.cli import main
from geckoopt.draw import limb_curves
from geckoopt.gait import extreme_poses, gait_law


def test_robot_sizes_and_weights():
    np.testing.assert_array_equal(get_robot("vS11").lengths, [9.1, 9.1, 10.3, 9.1, 9.1])
    np.testing.assert_array_equal(get_robot("vS11", "px").lengths, [79, 79, 92, 79, 79])
    np.testing.assert_array_equal(get_robot("v40").lengths, [11.9, 11.9, 14.6, 11.9, 11.9])
    assert get_weights("paper") == (89.0, 10.0, 5.9)
    assert get_weights("0.2,12.1,6.1") == (0.2, 12.1, 6.1)
    with pytest.raises(ValueError, match="weights"):
        get_weights("1,2")
    with pytest.raises(ValueError, match="unknown robot"):
        get_robot("vX")


def test_pose_vector_round_trip():
    p = Pose([1, 2, 3, 4, 5], [9, 9, 10, 9, 9], 12.0, [1, 2], [1, 0, 0, 1])
    q = Pose.from_vector(p.as_vector(), p.fix)
    np.testing.assert_array_equal(q.markers, p.markers)
    with pytest.raises(ValueError, match="alpha needs 5"):
        Pose([1, 2])


def test_straight_gait_extremes_are_mirror_images():
    for q1 in (50.0, 80.0, 90.0):
        (aA, fA), (aB, fB) = extreme_poses(q1, 0.0)
        A = Pose.nominal(aA, fix=fA)
        np.testing.assert_allclose(A.mirrored().alpha, aB, atol=1e-12)
        np.testing.assert_array_equal(A.mirrored().fix, fB)


def test_gait_law_values():
    np.testing.assert_allclose(gait_law(80, 0.0), [5, 85, 80, 5, 85])
    np.testing.assert_allclose(gait_law(90, 0.0), [0.001, 90, 90, 0.001, 90])  # cut at 0.001
    a = gait_law(80, 0.3, c1=1.0)
    np.testing.assert_allclose(a, [45 - 40 - 12 + 24, 45 + 40 + 12 + 24, 104, 17, 121])
    # fixed-legs-only variant: the c1 term only where the foot is fixed (pose A: FR, RL)
    b = gait_law(80, 0.3, c1=1.0, fixed=(0, 1, 1, 0))
    np.testing.assert_allclose(b, [0.001, 45 + 40 + 12 + 24, 104, 45 - 40 - 12 + 24, 45 + 40 + 12])  # 45-40-12 < 0 is cut


def test_limb_curves_end_at_markers_and_have_arc_length():
    p = Pose([30, -60, 75, 10, 100], get_robot().lengths, 20.0, [1, 1])
    P = p.markers
    ends = [0, 2, 4, 3, 5]
    for limb, c in enumerate(limb_curves(p, n=400)):
        np.testing.assert_allclose(c[-1], P[ends[limb]], atol=1e-12)
        length = np.sum(np.linalg.norm(np.diff(c, axis=0), axis=1))
        assert length == pytest.approx(p.ell[limb], rel=1e-4)


def test_cli_help_version_and_draw(tmp_path):
    r = CliRunner()
    res = r.invoke(main, ["--help"])
    assert res.exit_code == 0 and "draw" in res.output
    res = r.invoke(main, ["--version"])
    assert res.exit_code == 0 and "0.1.0" in res.output
    out = tmp_path / "p.png"
    res = r.invoke(main, ["draw", "--gait", "80,0.3", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = r.invoke(main, ["draw", "--alpha", "0,90,90", "-o", str(out)])
    assert res.exit_code != 0 and "5 comma-separated" in res.output
    res = r.invoke(main, ["draw", "-o", str(out)])
    assert res.exit_code != 0 and "exactly one" in res.output


def test_pose_geometry_is_cached_read_only_and_fresh_after_a_change():
    """Pose.markers / foot_orientations are computed once (the pose simulation reads the
    previous pose's feet every step), cannot be changed in place, and a changed pose
    (with_) computes its own."""
    from geckoopt import kinematics
    p = Pose([10, 20, 30, -40, 50], eps=30.0, p1=(1.0, 2.0))
    m = p.markers
    assert p.markers is m and np.array_equal(m, kinematics.markers(p.alpha, p.ell, p.eps, p.p1))
    with pytest.raises(ValueError):
        m[0, 0] = 1.0
    with pytest.raises(ValueError):
        p.foot_orientations[0] = 1.0
    q = p.with_(eps=31.0)
    assert not np.allclose(q.markers, m)
    assert np.allclose(q.foot_orientations, p.foot_orientations + 1.0)
