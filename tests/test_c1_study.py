"""Smoke test of experiments/c1_study.py (supplement Section 3.1) on a tiny grid."""
import copy
import importlib.util
from pathlib import Path

import h5py
import numpy as np
import pytest

from geckoopt.gait import reference_sequence
from geckoopt.simulation import simulate_gait

_PATH = Path(__file__).resolve().parents[1] / "experiments" / "c1_study.py"
spec = importlib.util.spec_from_file_location("c1_study", _PATH)
c1_study = importlib.util.module_from_spec(spec)
spec.loader.exec_module(c1_study)

Q1, Q2, C1 = [80.0], [-0.3, 0.3], [0.5, 1.5]


@pytest.fixture(scope="module")
def result():
    # the study's own defaults (variant, cycles), on a tiny grid
    return c1_study.run(q1=Q1, weights=["modified"], q2_values=Q2, c1_values=C1, workers=1, progress=False)


def test_gait_stress_is_the_last_cycle_of_the_simulated_gait(result):
    """The study's stress of a gait = mean J of poses 3 and 4 of an independent 2-cycle run,
    and Δε is that of the last cycle; the fixed-legs-only variant is the one simulated."""
    assert c1_study.gait_converged(result).all(), "tiny grid should converge"
    s, d = c1_study.gait_stress(result), c1_study.gait_deps(result)
    for ic, c1 in enumerate(C1):
        for j, q2 in enumerate(Q2):
            g = simulate_gait(Q1[0], q2, c1, cycles=2, weights="modified", c1_fixed_only=True)
            assert s[0, ic, 0, j] == pytest.approx(g.stress[3:5].mean(), rel=1e-9)
            assert d[0, ic, 0, j] == pytest.approx(g.deps_deg[1], abs=1e-9)
    # the comparison above discriminates the variants: c1 on all legs gives other references
    assert result.c1_fixed_only and result.cycles == 2
    for q2 in Q2:
        fixed = reference_sequence(Q1[0], q2, C1[1], 2, c1_fixed_only=True)
        every = reference_sequence(Q1[0], q2, C1[1], 2, c1_fixed_only=False)
        assert any(np.abs(a.alpha_deg - b.alpha_deg).max() > 1 for a, b in zip(fixed, every))


def test_table_argmin_matches_stored_array_and_masks_failures(result, tmp_path):
    path = tmp_path / "c1.h5"
    c1_study.write(result, path)
    with h5py.File(path) as f:           # recompute from the stored file, independently
        assert "gait_stress" in f.attrs and f["stress"].attrs["unit"] == "1"
        J, conv, c1 = f["stress"][()], f["converged"][()].astype(bool), f["c1"][()]
    assert conv.all()                    # the plain mean below is valid only without failed solves
    S = J[..., 3:5].mean(-1).mean(-1)    # (w, c1, q1): mean over q2 of last-cycle stress
    best, skipped = c1_study.best_c1(result)
    assert best[0, 0] == c1[np.argmin(S[0, :, 0])] and skipped[0, 0] == 0
    assert f"{best[0, 0]:.2f}" in c1_study.table2(result)

    # a failed solve masks its gait; Table 2 then takes the mirror gait (q1, −q2) alone
    bad = copy.deepcopy(result)
    ib = int(np.argmin(S[0, :, 0]))
    bad.converged[0, ib, 0, 0, 2] = False
    bad.stress[0, ib, 0, 0, :] = -1e9   # a garbage number must not enter anything
    st = c1_study.gait_stress(bad)
    assert st.mask[0, ib, 0, 0] and st.mask.sum() == 1 and c1_study.gait_deps(bad).mask.sum() == 1
    L = J[0, :, 0, :, 3:5].mean(-1)      # (c1, q2) last-cycle stress from the file
    expect = [L[ic, 1] if ic == ib else L[ic].mean() for ic in range(len(C1))]
    best2, skipped2 = c1_study.best_c1(bad)
    assert best2[0, 0] == c1[np.argmin(expect)] and skipped2[0, 0] == 0
    assert "1 of 4 gaits NOT converged" in c1_study.summary(bad)
    bad.converged[0, ib, 0, 1, 4] = False   # both ±q2 failed for one c1: no |q2| left to compare
    assert np.isnan(c1_study.best_c1(bad)[0][0, 0]) and "none[-1 |q2|]" in c1_study.table2(bad)

    ps, pd = c1_study.plot(bad, tmp_path)
    assert ps.stat().st_size > 0 and pd.stat().st_size > 0
