import h5py
import numpy as np
import pytest

from geckoopt.simulation import cycle_motion
from geckoopt.sweep import SweepResult, parse_range, sweep


def test_parse_range():
    assert np.allclose(parse_range("-0.5:0.5:0.25"), [-0.5, -0.25, 0, 0.25, 0.5])
    assert np.allclose(parse_range("30:90:10"), np.arange(30, 91, 10))
    assert np.allclose(parse_range("1,2.5"), [1, 2.5])
    with pytest.raises(ValueError):
        parse_range("1:2:0")


def test_sweep_matches_single_gaits_and_round_trips(tmp_path):
    r = sweep([60, 80], [-0.2, 0.3], c1=[1.0], weights=["schiller2020"], progress=False)
    assert r.deps_deg.shape == (1, 1, 2, 2, 1) and r.ok
    for i, q1 in enumerate([60, 80]):
        for j, q2 in enumerate([-0.2, 0.3]):
            assert np.allclose([r.deps_deg[0, 0, i, j, 0], r.dx_cm[0, 0, i, j, 0], r.dy_cm[0, 0, i, j, 0]],
                               cycle_motion(q1, q2), atol=1e-9)
    path = tmp_path / "s.h5"
    r.write_h5(path)
    back = SweepResult.read_h5(path)
    assert np.array_equal(back.dx_cm, r.dx_cm) and np.array_equal(back.converged, r.converged)
    with h5py.File(path) as f:
        assert f["dx"].attrs["unit"] == "cm" and f["q1"].attrs["unit"] == "deg" and f.attrs["robot"] == "vS11"
