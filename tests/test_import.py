"""``geckoopt import``: many logs into one HDF5 file, identical on read-back; bad input
exits non-zero and leaves no output file."""
import numpy as np
from click.testing import CliRunner

from geckoopt.cli import main
from geckoopt.logs import REQUIRED_COLUMNS, read_log
from geckoopt.recording import read_recordings

HEADER = "\t".join(REQUIRED_COLUMNS)


def make_log(path, n=4, bad_line=None):
    lines = [HEADER]
    for k in range(n):
        vals = [str(k + j) for j in range(len(REQUIRED_COLUMNS))]
        vals[REQUIRED_COLUMNS.index("eps")] = "" if k == 1 else "12.5"
        lines.append("\t".join(vals))
    if bad_line is not None:
        lines[bad_line] = lines[bad_line][:10]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\r\n".join(lines) + "\r\n")
    return path


def test_import_many_logs_round_trip(tmp_path):
    a = make_log(tmp_path / "c110_redo" / "q1_50q2_-05.csv")
    b = make_log(tmp_path / "c104" / "q1_80q2_03.csv", n=6)
    out = tmp_path / "rec.h5"
    r = CliRunner().invoke(main, ["import", str(a), str(b), "-o", str(out)])
    assert r.exit_code == 0, r.output
    back = read_recordings(out)
    assert sorted(back) == ["c104/q1_80q2_03", "c110_redo/q1_50q2_-05"]
    for name, f in (("c110_redo/q1_50q2_-05", a), ("c104/q1_80q2_03", b)):
        want, got = read_log(f), back[name]
        for field in ("time", "positions", "alpha", "eps", "fix", "pressure_ref", "target"):
            np.testing.assert_array_equal(getattr(got, field), getattr(want, field))
        np.testing.assert_array_equal(got.extras["u"][0], want.extras["u"][0])
        assert got.params == want.params and got.source == str(f)
    assert back["c104/q1_80q2_03"].c1 == 0.4 and back["c110_redo/q1_50q2_-05"].q2 == -0.5


def test_import_real_logs(data_dir, tmp_path):
    files = sorted(data_dir.rglob("*.csv"))[:3]
    out = tmp_path / "real.h5"
    r = CliRunner().invoke(main, ["import", *map(str, files), "-o", str(out)])
    assert r.exit_code == 0, r.output
    back = read_recordings(out)
    assert len(back) == 3 and all(rec.robot == "vS11" for rec in back.values())


def test_import_bad_log_exits_nonzero_without_output(tmp_path):
    good = make_log(tmp_path / "q1_50q2_01.csv")
    bad = make_log(tmp_path / "q1_60q2_01.csv", bad_line=3)
    out = tmp_path / "rec.h5"
    r = CliRunner().invoke(main, ["import", str(good), str(bad), "-o", str(out)])
    assert r.exit_code != 0
    assert str(bad) in r.output and "line 4" in r.output  # list index 3 = file line 4
    assert not out.exists() and not any(p.name.startswith(".rec.h5") for p in tmp_path.iterdir())
    empty = tmp_path / "q1_70q2_01.csv"
    empty.write_text("")
    r = CliRunner().invoke(main, ["import", str(empty), "-o", str(out)])
    assert r.exit_code != 0 and "empty" in r.output and not out.exists()
