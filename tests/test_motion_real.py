"""The whole extraction on the lab's real gait-law grid (skipped without the data)."""
import itertools

import numpy as np
import pytest

from geckoopt.motion import extract, section6, section7


@pytest.fixture(scope="module")
def grid(data_dir):
    from geckoopt.logs import read_log

    files = sorted((data_dir / "2020_01_GaitLawExp" / "c110_redo").glob("q1_*q2_*.csv"))
    return {f.stem: read_log(f) for f in files}


def test_real_grid_extracts_all_30_gaits_none_dropped_silently(grid):
    assert len(grid) == 30
    motions = extract(grid)  # raises, naming the file, if a recording gives no usable cycle
    got = {(g.q1, g.q2) for g in motions}
    assert got == set(itertools.product([50.0, 60.0, 70.0, 80.0, 90.0], [-0.5, -0.3, -0.1, 0.1, 0.3, 0.5]))
    for g in motions:
        d = g.drops
        # every cycle is used, or counted as the dropped first cycle, or as unmeasured
        assert g.n_cycles + d["cycles_first_dropped"] + d["cycles_unmeasured"] == d["cycles"], g.name
        assert d["cycles_first_dropped"] == 1 and g.n_cycles >= 3, g.name
        # every extreme pose is in the cycles, or the one left over at the end
        assert 2 * d["cycles"] + 1 + d["extreme_pose_left_over"] == d["extreme_poses"], g.name
        assert np.isfinite([g.deps_deg, g.dx_cm, g.dy_cm, g.dx_cm_std]).all(), g.name
        # physics and conventions: q2 > 0 turns clockwise (MODEL.md §4) and the robot walks forward
        assert np.sign(g.deps_deg) == -np.sign(g.q2), g.name
        assert 2.0 < g.dx_cm < 20.0, g.name


def test_real_section7_corrects_every_averaged_pose(grid):
    res = section7(grid["q1_80q2_03"])
    assert res.drops["poses_not_corrected"] == 0 and res.drops["windows_used"] >= 5
    # the correction moves the averaged poses by a few px only
    assert np.nanmax(np.linalg.norm(res.corrected.markers - res.mean_markers, axis=-1)) < 15.0
    # the averaged cycle agrees with the per-cycle mean of eq. (44)
    g = extract({"a": grid["q1_80q2_03"]})[0]
    assert res.motion_mean[1] == pytest.approx(g.dx_cm, abs=0.3)


def test_real_section6_three_slow_runs(data_dir):
    from geckoopt.logs import read_log

    files = sorted((data_dir / "2020_01_GaitLawExp" / "c110_redo_slow" / "q1_80q2_05").glob("*.csv"))
    res = section6([read_log(f) for f in files])
    assert len(res.runs) == 3 and res.count[0] == 3
    assert res.eps_mean[0] == pytest.approx(0.0, abs=1e-9)
    # slow runs: about one extreme pose per 16.6 s, all of them found (ramped references)
    assert all(abs(np.median(np.diff(t)) - 16.6) < 1.0 for t in res.ep_t)
