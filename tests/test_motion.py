"""Per-gait motion, the Section 6 and 7 pipelines, the motion table and the gaitlaw CLI."""
import json

import numpy as np
import pytest
from click.testing import CliRunner

from geckoopt.cli import main
from geckoopt.gait import extreme_poses
from geckoopt.motion import (extract, fit_data, gait_motion, plot_heading_trends, plot_section6, plot_section7,
                             read_motions, recording_from_poses, section6, section7, write_motions)
from geckoopt.pose import Pose
from geckoopt.processing import displacement_robot_frame
from geckoopt.recording import write_recordings
from geckoopt.robot import get_robot


def model_walk(q1=70.0, q2=0.3, n_poses=9, deps=-9.0, step=(6.0, -1.5), eps0=90.0, unit="cm", wobble=2.0):
    """Model poses of the gait law walking with a known motion per cycle (every pose is a
    pose of the arc model, so the correction must leave them as they are)."""
    (aA, fA), (aB, fB) = extreme_poses(q1, q2)
    ell = get_robot("vS11", unit=None if unit == "cm" else unit).lengths
    poses, eps, p = [], eps0, np.zeros(2)
    for n in range(n_poses):
        a, f = (aA, fA) if n % 2 == 0 else (aB, fB)
        if n % 2 == 0:
            poses.append(Pose(a, ell, eps, p, f))
        else:  # the odd pose anywhere: it must not matter for the motion per cycle
            poses.append(Pose(a, ell, eps + deps / 2 + wobble, p + displacement_robot_frame([0, 0], np.array(step) / 2, -eps), f))
            p = p + displacement_robot_frame([0, 0], step, -eps)
            eps = eps + deps
    return poses


def test_extraction_recovers_the_walk_exactly_and_is_unit_aware():
    poses = model_walk()
    rec = recording_from_poses(poses, q=(70, 0.3, 1.0))
    g = gait_motion(rec)
    assert g.n_cycles == 3 and g.drops["cycles_first_dropped"] == 1
    assert (g.deps_deg, g.dx_cm, g.dy_cm) == pytest.approx((-9.0, 6.0, -1.5), abs=1e-9)
    assert g.deps_lstsq_deg == pytest.approx(-9.0, abs=1e-9)
    # the same walk recorded in px at 0.2 cm/px gives the same cm
    px = recording_from_poses([p.with_(p1=p.p1 / 0.2, ell=p.ell / 0.2) for p in poses], length_unit="px")
    px.cm_per_px = 0.2
    gp = gait_motion(px)
    assert (gp.dx_cm, gp.dy_cm) == pytest.approx((6.0, -1.5), abs=1e-9)
    assert gait_motion(px, cm_per_px=0.1).dx_cm == pytest.approx(3.0, abs=1e-9)


def _simulated(q1, q2, cycles):
    sim = pytest.importorskip("geckoopt.simulation")
    return sim.simulate_gait(q1, q2, c1=1.0, cycles=cycles)


@pytest.mark.parametrize("q1,q2", [(80.0, 0.3), (60.0, -0.5)])
def test_extraction_recovers_simulated_motion_with_noise_and_gaps(q1, q2):
    g = _simulated(q1, q2, cycles=5)
    assert g.ok
    rec = recording_from_poses(g.poses, q=(q1, q2, 1.0))
    exact = gait_motion(rec)
    np.testing.assert_allclose(exact.per_cycle["deps_deg"][1:], g.deps_deg[1:], atol=1e-9)
    np.testing.assert_allclose(exact.per_cycle["dx_cm"][1:], g.dx_cm[1:], atol=1e-9)
    np.testing.assert_allclose(exact.per_cycle["dy_cm"][1:], g.dy_cm[1:], atol=1e-9)
    # tag noise (0.1 cm, about 1 px of the lab's camera) and gaps
    rng = np.random.default_rng(int(q1))
    noisy = rec.select(slice(None))
    noisy.positions = rec.positions + rng.normal(0.0, 0.1, rec.positions.shape)
    lost = rng.random(len(rec)) < 0.15
    noisy.positions[lost] = np.nan
    m = gait_motion(noisy)
    assert m.drops["samples_unmeasured"] == int(lost.sum())
    assert m.n_cycles + m.drops["cycles_unmeasured"] + m.drops["cycles_first_dropped"] == m.drops["cycles"]
    assert m.n_cycles >= 2
    used = m.per_cycle["used"]
    assert abs(m.deps_deg - np.mean(g.deps_deg[used])) < 1.0
    assert abs(m.dx_cm - np.mean(g.dx_cm[used])) < 0.3
    assert abs(m.dy_cm - np.mean(g.dy_cm[used])) < 0.3


def test_section7_average_equals_mean_cycle_and_correction_keeps_model_poses():
    poses = model_walk(unit="px", step=(50.0, -12.0), wobble=0.0)
    rec = recording_from_poses(poses, length_unit="px")
    res = section7(rec)
    g = gait_motion(rec)
    assert res.drops["windows_used"] == 3 and res.drops["poses_not_corrected"] == 0
    # every window starts at the origin heading 90 deg, so the average is the mean cycle of eq. (44)
    np.testing.assert_allclose(res.motion_mean, (g.deps_deg, g.dx_cm, g.dy_cm), atol=1e-9)
    np.testing.assert_allclose(res.mean_markers[0, 1], 0.0, atol=1e-9)
    # exact model poses are fixed points of the correction NLP
    np.testing.assert_allclose(res.corrected.markers, res.mean_markers, atol=1e-4)
    np.testing.assert_allclose(res.motion_corrected, res.motion_mean, atol=1e-4)


def test_section6_runs_placed_anywhere_average_to_one_run(tmp_path):
    base = model_walk(n_poses=11, deps=-12.0, step=(5.0, 1.0), wobble=0.0)
    runs = []
    for k, (phi, shift) in enumerate([(0, (0, 0)), (70, (30, -5)), (-135, (-8, 40))]):
        c, s = np.cos(np.radians(phi)), np.sin(np.radians(phi))
        R = np.array([[c, -s], [s, c]])
        moved = [p.with_(eps=p.eps + phi, p1=R @ p.p1 + shift) for p in base]
        r = recording_from_poses(moved, dt=0.1, source=f"run{k}")
        r.time = r.time + 1000 * k  # independent runs at different times
        runs.append(r)
    res = section6(runs, dt=0.05)
    full = res.count == 3
    assert full.sum() > 20
    np.testing.assert_allclose(res.eps_std[full], 0.0, atol=1e-8)
    np.testing.assert_allclose(res.xy_std[full], 0.0, atol=1e-8)
    assert res.eps_mean[0] == pytest.approx(0.0, abs=1e-9) and np.allclose(res.xy_mean[0], 0.0)
    # one cycle after the alignment the heading changed by Δε
    ep_t = res.ep_t[0]
    k = int(np.argmin(np.abs(res.t - ep_t[2])))
    assert res.t[k] == pytest.approx(ep_t[2]) and res.eps_mean[k] == pytest.approx(-12.0, abs=1e-6)
    assert all(d["samples_before_alignment"] > 0 for d in res.drops)
    plot_section6(res, tmp_path / "f9.png")
    plot_section7(section7(runs[1], correct=False), tmp_path / "f10.png")
    plot_heading_trends([("a", gait_motion(runs[0]).cycles)], tmp_path / "f7.png")
    assert all((tmp_path / f).stat().st_size > 10_000 for f in ("f9.png", "f10.png", "f7.png"))


def test_motion_table_round_trip(tmp_path):
    recs = {f"g{q2}": recording_from_poses(model_walk(q2=q2, deps=-30 * q2), q=(70, q2, 1.0)) for q2 in (-0.5, 0.3)}
    motions = extract(recs)
    write_motions(tmp_path / "c.h5", motions)
    back = read_motions(tmp_path / "c.h5")
    assert [b.name for b in back] == list(recs)
    for a, b in zip(motions, back):
        assert b.record() == a.record()
        np.testing.assert_array_equal(b.per_cycle["dx_cm"], a.per_cycle["dx_cm"])
    X, y, s, n = fit_data(back)
    np.testing.assert_allclose(X, [[70, -0.5], [70, 0.3]])
    np.testing.assert_allclose(y[:, 0], [15.0, -9.0], atol=1e-9)
    few = recording_from_poses(model_walk(n_poses=3), source="short.csv")
    with pytest.raises(ValueError, match="short.csv: 0 usable cycles"):
        extract([few])


def test_cli_extract_fit_eval(tmp_path):
    recs = {}
    truth = lambda q1, q2: (-40 * q2, 0.1 * q1 + 2 * q2 ** 2, -5 * q2)  # noqa: E731 (odd, even, odd)
    for q1 in (50, 70, 90):
        for q2 in (-0.5, -0.1, 0.3, 0.5):
            de, dx, dy = truth(q1, q2)
            recs[f"q1_{q1}q2_{q2}"] = recording_from_poses(model_walk(q1, q2, deps=de, step=(dx, dy)), q=(q1, q2, 1.0))
    write_recordings(tmp_path / "recs.h5", recs)
    run = CliRunner()
    r = run.invoke(main, ["gaitlaw", "extract", str(tmp_path / "recs.h5"), "-o", str(tmp_path / "cycles.h5")])
    assert r.exit_code == 0, r.output
    r = run.invoke(main, ["gaitlaw", "extract", str(tmp_path / "recs.h5"), "-o", str(tmp_path / "cycles.json"), "--json"])
    assert r.exit_code == 0, r.output
    records = json.loads((tmp_path / "cycles.json").read_text())
    assert json.loads(r.output) == records  # --json prints what -o .json stores
    r = run.invoke(main, ["gaitlaw", "extract", str(tmp_path / "recs.h5"), "-o", str(tmp_path / "c2.h5"), "--json"])
    assert r.exit_code == 0 and json.loads(r.output) == records
    assert read_motions(tmp_path / "c2.h5")[0].q1 == records[0]["q1"]  # -o .h5 stays HDF5 with --json
    assert len(records) == 12 and {"q1", "q2", "c1", "deps_deg", "dx_cm", "dy_cm", "n_cycles", "dx_cm_std"} <= set(records[0])
    for src in ("cycles.h5", "cycles.json"):
        r = run.invoke(main, ["gaitlaw", "fit", str(tmp_path / src), "--order", "2", "--symmetric",
                              "-o", str(tmp_path / "law.h5")])
        assert r.exit_code == 0, r.output
        r = run.invoke(main, ["gaitlaw", "fit", str(tmp_path / src), "--order", "2", "--symmetric",
                              "-o", str(tmp_path / "law.json"), "--json"])
        assert r.exit_code == 0 and json.loads(r.output)["coef"] == json.loads((tmp_path / "law.json").read_text())["coef"]
        r = run.invoke(main, ["gaitlaw", "eval", str(tmp_path / "law.h5"), "--q1", "80", "--q2", "0.2", "--json"])
        assert r.exit_code == 0, r.output
        out = json.loads(r.output)[0]
        np.testing.assert_allclose([out["deps_deg"], out["dx_cm"], out["dy_cm"]], truth(80, 0.2), atol=1e-6)
    r = run.invoke(main, ["gaitlaw", "fit", str(tmp_path / "recs.h5")])
    assert r.exit_code != 0 and "not a gait-motion table" in r.output
