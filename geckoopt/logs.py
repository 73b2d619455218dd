"""The lab's log files (``../shared/spec/DATA.md``) read into a :class:`Recording`.

Tab-separated text, one header line, CRLF line ends, one row per sample.  Every
row is kept; an empty cell or ``nan`` becomes NaN (no dropping, no
interpolation).  Coordinates stay image pixels (x = column, y = row, no flip),
in which the kinematics of :mod:`geckoopt.kinematics` hold with 79 px / 92 px.

Field mapping: ``alpha`` = aIMG0..5 (deg, equation (5)), ``positions`` = (x0..x5,
y0..y5) (px, shifted by equation (3)), ``eps`` (deg, equation (7)), ``fix`` =
f0..f3, ``pressure_ref`` = pr0..pr5 (bar), ``target`` = (x8, y8) (px), ``time``
(s, Unix); the valve commands u0..u5 (%) are kept as the extra ``u``.
Parameters come from the path: ``q1_<Q1>q2_<Q2>`` (Q1 in deg, Q2 a decimal code:
``-05`` = −0.5) and a series
folder ``c1<D>`` (``c110`` → c1 = 1.0).
"""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from .recording import Recording
from .robot import CM_PER_PX

__all__ = ["LogFormatError", "REQUIRED_COLUMNS", "read_log", "parse_params", "decimal_code"]

REQUIRED_COLUMNS = (
    [f"aIMG{i}" for i in range(6)] + ["eps"] + [f"f{i}" for i in range(4)]
    + [f"pr{i}" for i in range(6)] + ["time"] + [f"u{i}" for i in range(6)]
    + [f"x{i}" for i in range(6)] + [f"y{i}" for i in range(6)] + ["x8", "y8"]
)
"""Columns a log must have (others, such as the unused aIMG6/7, ar0..5, x6/x7, are ignored)."""


class LogFormatError(ValueError):
    """A log that does not follow DATA.md; the message names the file and line (1 = header)."""

    def __init__(self, path, line: int | None, message: str):
        self.path, self.line = str(path), line
        where = f"{path}: line {line}" if line is not None else f"{path}"
        super().__init__(f"{where}: {message}")


def decimal_code(text: str) -> float:
    """A number written without its decimal point after the first digit: '-05' → −0.5,
    '01' → 0.1, '10' → 1.0, '5' → 5."""
    m = re.fullmatch(r"([+-]?)(\d+)", text)
    if not m:
        raise ValueError(f"not a decimal code: {text!r}")
    digits = m.group(2)
    val = int(digits) / 10 ** (len(digits) - 1)
    return -val if m.group(1) == "-" else val


def parse_params(path) -> dict:
    """q1 (deg), q2 and c1 from a log's (or a recording's source) path; NaN for what the
    path does not give.  q1 is written as is ('50', '62.5'), q2 and c1 as decimal codes."""
    s = Path(path).as_posix()
    out = dict(q1=math.nan, q2=math.nan, c1=math.nan)
    m = None
    for m in re.finditer(r"q1_([+-]?\d+(?:\.\d+)?)q2_([+-]?\d+)", s):
        pass
    if m is not None:  # the last occurrence: the file name wins over folder names
        out["q1"] = float(m.group(1))
        out["q2"] = decimal_code(m.group(2))
    c = re.findall(r"(?:^|/)c1(\d+)(?:_[^/]*)?(?=/)", s)
    if c:
        out["c1"] = decimal_code(c[-1])
    return out


def _cell(text: str, path, lineno: int, col: str) -> float:
    t = text.strip()
    if t == "" or t.lower() == "nan":
        return math.nan
    try:
        return float(t)
    except ValueError:
        raise LogFormatError(path, lineno, f"column {col!r}: not a number: {t[:40]!r}") from None


def read_log(path, robot: str = "vS11") -> Recording:
    """Read one lab log (DATA.md) into a Recording in px; every row kept, gaps NaN.

    Raises LogFormatError (naming file and line) for an empty file, a missing or
    wrong header, rows with a wrong number of cells and non-numeric cells.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise LogFormatError(path, None, f"cannot read: {e.strerror or e}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        line = raw[: e.start].count(b"\n") + 1
        raise LogFormatError(path, line, "not a text file (invalid UTF-8)") from None
    lines = text.splitlines()
    if not lines or not any(l.strip() for l in lines):
        raise LogFormatError(path, 1, "empty file (a header line and rows are expected)")
    header = [h.strip() for h in lines[0].split("\t")]
    if all(_is_number(h) for h in header if h):
        raise LogFormatError(path, 1, "no header line (the first line holds numbers)")
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise LogFormatError(path, 1, f"header lacks columns {', '.join(missing)}")
    dup = sorted({h for h in header if header.count(h) > 1 and h})
    if dup:
        raise LogFormatError(path, 1, f"header repeats columns {', '.join(dup)}")
    ncol = len(header)
    idx = {c: header.index(c) for c in REQUIRED_COLUMNS}
    rows = []
    for lineno, line in enumerate(lines[1:], start=2):
        if line.strip() == "" and lineno == len(lines):
            continue  # a trailing blank line
        cells = line.split("\t")
        if len(cells) != ncol:
            raise LogFormatError(path, lineno, f"{len(cells)} cells, the header has {ncol} (truncated row?)")
        rows.append([_cell(cells[idx[c]], path, lineno, c) for c in REQUIRED_COLUMNS])
    if not rows:
        raise LogFormatError(path, 2, "no data rows after the header")
    A = np.array(rows, dtype=float)
    col = {c: A[:, k] for k, c in enumerate(REQUIRED_COLUMNS)}

    def block(prefix, n):
        return np.stack([col[f"{prefix}{i}"] for i in range(n)], axis=1)

    positions = np.stack([block("x", 6), block("y", 6)], axis=2)
    params = parse_params(path)
    return Recording(
        time=col["time"], positions=positions, alpha=block("aIMG", 6), eps=col["eps"],
        fix=block("f", 4), pressure_ref=block("pr", 6), target=np.stack([col["x8"], col["y8"]], axis=1),
        length_unit="px", source=str(path), robot=robot, cm_per_px=CM_PER_PX, **params,
        meta=dict(kind="lab log", format="DATA.md", rows=len(rows), columns=header),
        extras={"u": (block("u", 6), "%")},
    )


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True
