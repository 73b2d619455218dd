"""Chunked, resumable HDF5 output and the CLI of the correction; real logs."""
import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from geckoopt.cli import main
from geckoopt.correction import Corrector, correct_file, read_corrections
from geckoopt.recording import write_recordings
from problems.correction_frames import CorrectionFrames


@pytest.fixture
def rec_file(tmp_path):
    path = tmp_path / "rec.h5"
    write_recordings(path, {"a": CorrectionFrames(n=700, seed=1, missing=0.05).recording(),
                            "b": CorrectionFrames(n=130, seed=2).recording()})
    return path


def _datasets(path):
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda n, o: out.__setitem__(n, o[()].tobytes()) if isinstance(o, h5py.Dataset) else None)
    return out


def test_resumed_run_equals_uninterrupted_run(rec_file, tmp_path):
    c = Corrector()
    full = tmp_path / "full.h5"
    correct_file(rec_file, full, c, chunk_size=200)
    resumed = tmp_path / "resumed.h5"
    with pytest.raises(KeyboardInterrupt):
        correct_file(rec_file, resumed, c, chunk_size=200, _stop_after=2)
    assert not resumed.exists()                       # nothing half-written at the final path
    parts = sorted(p.name for p in (tmp_path / "resumed.h5.parts").glob("*.h5"))
    assert len(parts) == 2
    summary = correct_file(rec_file, resumed, c, chunk_size=200)
    assert summary["frames"] == 830
    a, b = _datasets(full), _datasets(resumed)
    assert a.keys() == b.keys() and all(a[k] == b[k] for k in a)
    assert not (tmp_path / "resumed.h5.parts").exists()
    with h5py.File(full, "r") as f:
        g = f["a"]
        assert g["alpha"].shape == (700, 5) and g["markers"].shape == (700, 6, 2)
        assert g["alpha"].attrs["unit"] == "deg" and g["p1"].attrs["unit"] == "px"
        assert g.attrs["solver"] == "gn" and g.attrs["form"] == "lsq" and g.attrs["w_x_unit"] == "1/px"
        assert json.loads(g.attrs["status_names"])[0] == "converged"
        assert [s.decode() for s in f["status_names"][()]][0] == "converged"


def test_cli_json_summary(rec_file, tmp_path):
    out = tmp_path / "c.h5"
    r = CliRunner().invoke(main, ["correct", str(rec_file), "-o", str(out), "--json", "--chunk", "300"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.output.strip().splitlines()[-1])
    assert set(s) == {"frames", "corrected", "flagged", "frames_per_s"}
    assert s["frames"] == 830 and s["corrected"] + s["flagged"] == 830
    res = read_corrections(out)
    assert sum(int(v.corrected.sum()) for v in res.values()) == s["corrected"]
    r = CliRunner().invoke(main, ["correct", str(rec_file), "-o", str(out), "--solver", "gn", "--form", "paper"])
    assert r.exit_code != 0 and "lsq" in r.output


def test_cli_paper_form_uses_the_exact_conic_solver(tmp_path):
    rec = tmp_path / "small.h5"
    write_recordings(rec, {"a": CorrectionFrames(n=40, seed=3, missing=0.05).recording()})
    out = tmp_path / "c.h5"
    r = CliRunner().invoke(main, ["correct", str(rec), "-o", str(out), "--form", "paper", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.output.strip().splitlines()[-1])
    assert s["frames"] == 40 and s["corrected"] + s["flagged"] == 40
    with h5py.File(out, "r") as f:
        assert f["a"].attrs["solver"] == "socp" and f["a"].attrs["form"] == "paper"
    res = read_corrections(out)["a"]
    assert int(res.corrected.sum()) == s["corrected"]
    # every frame the data can fix is corrected (none hidden, none failed)
    assert s["flagged"] == int((res.flags & 1).astype(bool).sum())


def test_all_real_logs_are_corrected(data_dir):
    logs = pytest.importorskip("geckoopt.logs", reason="geckoopt.logs (issue 4) not available yet")
    files = sorted(Path(data_dir).rglob("*.csv"))
    assert files
    c = Corrector()
    frames = four = flagged4 = flagged = 0
    for path in files:
        rec = logs.read_log(path)
        res = c.correct_recording(rec)
        assert len(res) == len(rec)
        ok = res.corrected
        # a corrected frame is a pose; a flagged one carries no numbers
        assert np.isfinite(res.p1[ok]).all() and np.isnan(res.p1[~ok & (res.status == 4)]).all()
        tags = np.isfinite(rec.positions).all(axis=2).sum(axis=1)
        frames += len(rec)
        flagged += int((~ok).sum())
        four += int((tags >= 4).sum())
        flagged4 += int((~ok & (tags >= 4)).sum())
    share4 = flagged4 / four
    print(f"\nreal logs: {frames} frames, {flagged} flagged ({100 * flagged / frames:.2f}%); "
          f"with >= 4 tags: {four} frames, {flagged4} flagged ({100 * share4:.3f}%)")
    assert share4 < 0.01
