"""The lab's logs: every file reads, equation (7) and the φ_B branch agree with the logged
values, the kinematics hold in the logged pixel frame, and bad files fail clearly."""
import math

import numpy as np
import pytest

from geckoopt import tags
from geckoopt.kinematics import markers
from geckoopt.logs import REQUIRED_COLUMNS, LogFormatError, decimal_code, parse_params, read_log
from geckoopt.robot import get_robot


def all_logs(data_dir):
    files = sorted(data_dir.rglob("*.csv"))
    assert files
    return files


def manifest_rows(data_dir):
    rows = {}
    for line in (data_dir / "MANIFEST.md").read_text().splitlines():
        cells = [c.strip() for c in line.split("|")]
        if len(cells) > 6 and cells[1].startswith("`"):
            rows[cells[1].strip("`")] = int(cells[5])
    return rows


@pytest.fixture(scope="module")
def logs(data_dir):
    return {f: read_log(f) for f in all_logs(data_dir)}


def test_every_log_reads_with_every_row(logs, data_dir):
    rows = manifest_rows(data_dir)
    for f, rec in logs.items():
        rel = f.relative_to(data_dir).as_posix()
        if rel in rows:
            assert len(rec) == rows[rel], rel
        # no row dropped: the file's line count minus the header
        assert len(rec) == len(f.read_bytes().splitlines()) - 1
        assert rec.length_unit == "px" and rec.extras["u"][0].shape == (len(rec), 6)
        assert np.isnan(rec.positions).any()  # gaps are kept as NaN
        assert not math.isnan(rec.q1) and not math.isnan(rec.q2) and rec.c1 == 1.0


def test_eps_eq7_matches_logged_eps(logs):
    n = 0
    for f, rec in logs.items():
        e = tags.heading(rec.positions)
        ok = np.isfinite(e) & np.isfinite(rec.eps)
        d = (e[ok] - rec.eps[ok] + 180) % 360 - 180
        # logged eps is rounded to 0.1°; the positions are stored as whole pixels
        assert np.abs(d).max() <= 0.05 + 1e-6, f
        n += ok.sum()
    assert n > 10000


def test_logged_torso_angles_follow_the_phi_b_branch(logs):
    """aIMG3 is the torso seen from the other side: α̃ with the roles of tags 1 and 4
    swapped, i.e. −aIMG2 wrapped into (φ_B − 180, φ_B + 180]."""
    for f, rec in logs.items():
        a2, a3 = rec.alpha[:, 2], rec.alpha[:, 3]
        ok = np.isfinite(a2) & np.isfinite(a3)
        v = lambda a: np.stack([np.cos(np.radians(a)), np.sin(np.radians(a))], -1)
        back = tags.alpha_tilde(v(a2[ok]), v(np.zeros(ok.sum())))  # angle of tag 1 seen from tag 4
        # at the cut itself (|aIMG2| = 110.0 after rounding) either end of the range is right
        at_cut = np.abs(np.abs(a2[ok]) - (180 - tags.PHI_B_DEG)) < 0.051
        np.testing.assert_allclose(back[~at_cut], a3[ok][~at_cut], atol=0.051, err_msg=str(f))
        np.testing.assert_allclose((back[at_cut] - a3[ok][at_cut]) % 360, 0.0, atol=0.051)
        A = rec.alpha[np.isfinite(rec.alpha)]
        assert A.min() > tags.PHI_B_DEG - 180 - 0.051 and A.max() <= tags.PHI_B_DEG + 180 + 0.051


def test_kinematics_hold_in_the_logged_pixel_frame(logs):
    """Markers from the logged angles, heading and OM (79/92 px) fall near the logged
    positions; mirrored angles (a y flip) do not."""
    ell = get_robot("vS11", unit="px").lengths
    for f, rec in list(logs.items())[::4]:
        a5 = rec.alpha[:, [0, 1, 2, 4, 5]]
        ok = np.isfinite(a5).all(1) & np.isfinite(rec.eps) & np.isfinite(rec.positions).all((1, 2))
        errs = []
        for sign in (1.0, -1.0):
            M = markers(sign * a5[ok], ell, rec.eps[ok], rec.positions[ok, 1])
            feet = np.linalg.norm(M - rec.positions[ok], axis=2)[:, [0, 2, 3, 5]]
            errs.append(np.median(feet, axis=0).mean())
        # a few px of model error (the lab corrects it by eq. (15)); a flip costs tens of px
        assert errs[0] < 15.0 and errs[1] > 2 * errs[0], (f, errs)


def test_parameters_from_the_path():
    assert decimal_code("-05") == -0.5 and decimal_code("01") == 0.1 and decimal_code("10") == 1.0
    p = parse_params("x/2020_01_GaitLawExp/c110_redo/q1_50q2_-05.csv")
    assert p == dict(q1=50.0, q2=-0.5, c1=1.0)
    p = parse_params("d/c104/q1_80q2_03/2020_01_10__20_46_17-record.csv")
    assert p == dict(q1=80.0, q2=0.3, c1=0.4)
    assert all(math.isnan(v) for v in parse_params("other.csv").values())


# ------------------------------------------------------------------ bad input
HEADER = "\t".join(REQUIRED_COLUMNS)


def row(values=None):
    vals = values or {}
    return "\t".join(str(vals.get(c, "1")) for c in REQUIRED_COLUMNS)


def write(tmp_path, text, name="q1_50q2_-05.csv"):
    p = tmp_path / name
    p.write_bytes(text.encode() if isinstance(text, str) else text)
    return p


def test_small_valid_log_maps_columns(tmp_path):
    p = write(tmp_path, HEADER + "\r\n" + row({"x3": 7, "y3": 8, "eps": "", "aIMG5": "nan", "pr2": 0.4}) + "\r\n")
    rec = read_log(p)
    assert rec.positions[0, 3].tolist() == [7.0, 8.0] and np.isnan(rec.eps[0]) and np.isnan(rec.alpha[0, 5])
    assert rec.pressure_ref[0, 2] == 0.4 and (rec.q1, rec.q2) == (50.0, -0.5)


@pytest.mark.parametrize("text, line, what", [
    ("", 1, "empty"),
    ("\r\n\r\n", 1, "empty"),
    (row() + "\r\n" + row() + "\r\n", 1, "no header"),
    (HEADER.replace("\tx3\t", "\txx\t") + "\r\n" + row() + "\r\n", 1, "lacks columns x3"),
    (HEADER + "\r\n" + row() + "\r\n" + row()[:40] + "\r\n", 3, "truncated"),
    (HEADER + "\r\n" + row() + "\r\n" + row({"y4": "abc"}) + "\r\n", 3, "'y4': not a number"),
    (HEADER + "\r\n", 2, "no data rows"),
])
def test_bad_logs_name_file_and_line(tmp_path, text, line, what):
    p = write(tmp_path, text)
    with pytest.raises(LogFormatError, match=what) as e:
        read_log(p)
    assert e.value.line == line and str(p) in str(e.value) and f"line {line}" in str(e.value)


def test_binary_and_missing_files(tmp_path):
    with pytest.raises(LogFormatError, match="UTF-8"):
        read_log(write(tmp_path, b"\x89PNG\r\n\xff\xfe"))
    with pytest.raises(LogFormatError, match="cannot read"):
        read_log(tmp_path / "nope.csv")
