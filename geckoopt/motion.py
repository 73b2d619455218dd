"""Motion per cycle of a gait from recordings, and the processing pipelines of Sections 6 and 7.

* ``gait_motion(rec)``: for one recording of one gait (q1, q2, c1), the motion of every
  full cycle by the operators of ``geckoopt.processing`` (extreme poses eq. (37),
  heading eq. (39), displacement eq. (44)), first cycle dropped (Section 5.2), and
  its mean, spread and count: Δε (deg), Δx forward, Δy left (cm, robot frame at the
  start of the cycle).  ``extract`` does it for many recordings; ``write_motions`` /
  ``read_motions`` / ``motions_to_records`` store the table (HDF5, JSON records);
  ``fit_data`` turns it into the inputs of ``geckoopt.gaitlaw.GaitLawModel``.
* ``section6(recs)``: several independent runs of one gait, aligned at the end of the
  first cycle, first cycle dropped, mean and standard deviation over the runs at
  each time (Figure 9); ``plot_section6``.
* ``section7(rec)``: one run; every three-pose window from each cycle start moved to a
  common start, averaged, and the averaged poses corrected by the correction NLP of
  Section 4.1 (Figure 10); ``plot_section7``.
* ``plot_heading_trends``: headings of the extreme poses and their least-squares
  lines, eq. (41)-(42) (Figure 7).
* ``corrected_recording(rec)``: a recording whose tag positions are replaced by the
  corrected model poses (Section 4.1), for the whole chain on real logs.

Lengths: recordings in px are converted with their ``cm_per_px`` (0.112 cm/px for the
lab's camera) unless a scale is given.
"""
from __future__ import annotations

import contextlib
import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import processing as pr
from .h5io import atomic_h5, set_attrs, write_dataset
from .recording import Recording
from .robot import OM

COLUMNS = ("q1", "q2", "c1", "deps_deg", "dx_cm", "dy_cm", "deps_deg_std", "dx_cm_std", "dy_cm_std",
           "n_cycles", "deps_lstsq_deg")
UNITS = {"q1": "deg", "q2": "1", "c1": "1", "deps_deg": "deg", "dx_cm": "cm", "dy_cm": "cm",
         "deps_deg_std": "deg", "dx_cm_std": "cm", "dy_cm_std": "cm", "n_cycles": "1", "deps_lstsq_deg": "deg"}
SCHEMA = "geckoopt.gait_motion"


# ================================================================= per-gait motion
@dataclass
class GaitMotion:
    """Motion per cycle of one gait from one recording (see the module docstring).

    deps_deg, dx_cm, dy_cm: means over the used cycles; *_std: their standard
    deviation (ddof 1, NaN with one cycle); n_cycles: cycles used; deps_lstsq_deg: Δε by
    the line fit of eq. (41)-(43); drops: what was left out (processing's counts);
    cycles: the per-cycle result (None when read back from a file without it).
    """

    name: str
    source: str
    q1: float
    q2: float
    c1: float
    deps_deg: float
    dx_cm: float
    dy_cm: float
    deps_deg_std: float
    dx_cm_std: float
    dy_cm_std: float
    n_cycles: int
    deps_lstsq_deg: float
    drops: dict = field(default_factory=dict)
    cycles: pr.CycleMotion | None = None
    per_cycle: dict | None = None
    """{'deps_deg', 'dx_cm', 'dy_cm', 'used'}: the per-cycle values (also when read from a file)."""

    def record(self) -> dict:
        """One JSON record: q1, q2, c1, deps_deg, dx_cm, dy_cm, n_cycles, spreads, drops."""
        d = {k: _num(getattr(self, k)) for k in COLUMNS}
        d.update(name=self.name, source=self.source, drops=dict(self.drops))
        return d


def _num(v):
    v = float(v)
    if v.is_integer() and abs(v) < 2 ** 53:
        return int(v) if not np.isnan(v) else None
    return None if np.isnan(v) else v


def gait_motion(rec: Recording, name: str | None = None, cm_per_px: float | None = None,
                drop_first: bool = True, fallback: str = "rest") -> GaitMotion:
    """Δε, Δx, Δy per full cycle of one recording with spread and count (first cycle dropped)."""
    m = pr.motion_per_cycle(rec, drop_first=drop_first, cm_per_px=cm_per_px, fallback=fallback)
    s = m.summary()
    per = dict(deps_deg=m.deps_deg, dx_cm=m.dx_cm, dy_cm=m.dy_cm, used=m.used)
    return GaitMotion(name or Path(rec.source).stem or "recording", str(rec.source), float(rec.q1),
                      float(rec.q2), float(rec.c1), s["deps_deg"], s["dx_cm"], s["dy_cm"], s["deps_deg_std"],
                      s["dx_cm_std"], s["dy_cm_std"], s["n_cycles"], s["deps_lstsq_deg"], dict(m.drops), m, per)


def extract(recordings, cm_per_px: float | None = None, drop_first: bool = True, min_cycles: int = 1,
            fallback: str = "rest") -> list[GaitMotion]:
    """``gait_motion`` for each recording (dict name -> Recording, or a list).

    A recording that yields fewer than ``min_cycles`` usable cycles is an error naming
    the recording (never silently left out of the table).
    """
    items = recordings.items() if isinstance(recordings, dict) else (
        (Path(r.source).stem or f"rec{k}", r) for k, r in enumerate(recordings))
    out = []
    for name, rec in items:
        g = gait_motion(rec, name=name, cm_per_px=cm_per_px, drop_first=drop_first, fallback=fallback)
        if g.n_cycles < min_cycles:
            raise ValueError(f"{rec.source or name}: {g.n_cycles} usable cycles (< {min_cycles}); "
                             f"drops: {g.drops}")
        out.append(g)
    return out


def fit_data(motions) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(X (n, 2) [q1, q2], y (n, 3) [Δε, Δx, Δy], std (n, 3), n_cycles (n,)) for GaitLawModel.fit."""
    X = np.array([[g.q1, g.q2] for g in motions], dtype=float)
    y = np.array([[g.deps_deg, g.dx_cm, g.dy_cm] for g in motions], dtype=float)
    s = np.array([[g.deps_deg_std, g.dx_cm_std, g.dy_cm_std] for g in motions], dtype=float)
    n = np.array([g.n_cycles for g in motions], dtype=int)
    if len(X) and not np.isfinite(X).all():
        bad = [g.name for g in motions if not (np.isfinite(g.q1) and np.isfinite(g.q2))]
        raise ValueError(f"gaits without q1/q2: {', '.join(bad)}")
    return X, y, s, n


def motions_to_records(motions) -> list[dict]:
    return [g.record() for g in motions]


def write_motions(path, motions, attrs: dict | None = None) -> None:
    """Write the per-gait table (one dataset per column, units as attributes) and each
    gait's per-cycle values (group ``cycles/<name>``) to HDF5, atomically."""
    motions = list(motions)
    with atomic_h5(path) as f:
        set_attrs(f, dict(schema=SCHEMA, schema_version=1, columns=list(COLUMNS),
                          description="motion per cycle: deps (deg), dx forward, dy left (cm), robot frame at "
                                      "the start of the cycle, eq. (44); first cycle dropped", **(attrs or {})))
        for col in COLUMNS:
            write_dataset(f, col, np.array([getattr(g, col) for g in motions], dtype=float), unit=UNITS[col])
        write_dataset(f, "name", np.array([g.name for g in motions], dtype=object).astype("S"), unit="")
        write_dataset(f, "source", np.array([g.source for g in motions], dtype=object).astype("S"), unit="")
        f.attrs["drops"] = json.dumps([g.drops for g in motions])
        grp = f.create_group("cycles")
        for k, g in enumerate(motions):
            per = g.per_cycle or {}
            sub = grp.create_group(f"{k:04d}")  # the name may hold "/"
            sub.attrs["name"] = g.name
            for key, unit in (("deps_deg", "deg"), ("dx_cm", "cm"), ("dy_cm", "cm")):
                write_dataset(sub, key, np.asarray(per.get(key, []), dtype=float), unit=unit)
            write_dataset(sub, "used", np.asarray(per.get("used", []), dtype=bool), unit="1")


def read_motions(path) -> list[GaitMotion]:
    """The per-gait table written by ``write_motions`` (or the CLI's ``extract``)."""
    import h5py

    path = Path(path)
    with h5py.File(path, "r") as f:
        if f.attrs.get("schema") != SCHEMA:
            raise ValueError(f"{path}: not a gait-motion table (schema {f.attrs.get('schema')!r}); "
                             f"make one with 'geckoopt gaitlaw extract'")
        cols = {c: f[c][()] for c in COLUMNS}
        names = [n.decode() for n in f["name"][()]]
        sources = [s.decode() for s in f["source"][()]]
        drops = json.loads(f.attrs.get("drops", "[]")) or [{}] * len(names)
        per = {}
        for key in f["cycles"]:
            g = f["cycles"][key]
            per[int(key)] = {k: g[k][()] for k in ("deps_deg", "dx_cm", "dy_cm", "used")}
    out = []
    for k, name in enumerate(names):
        vals = {c: float(cols[c][k]) for c in COLUMNS}
        vals["n_cycles"] = int(vals["n_cycles"])
        out.append(GaitMotion(name=name, source=sources[k], drops=drops[k], per_cycle=per.get(k), **vals))
    return out


# ================================================================= correction of a whole recording
def _default_corrector(unit: str):
    from .correction import Corrector

    return Corrector(robot="vS11", unit=unit)


def corrected_recording(rec: Recording, corrector=None) -> tuple[Recording, dict]:
    """Tag positions and heading replaced by the corrected model poses (Section 4.1).

    Frames the corrector flags (underdetermined, not converged) become NaN and are
    counted: returns (recording, {'frames', 'frames_corrected', 'frames_not_corrected'}).
    """
    corrector = corrector or _default_corrector(rec.length_unit)
    res = corrector.correct(rec.positions, rec.alpha, rec.eps)
    ok = np.asarray(res.corrected, dtype=bool)
    out = rec.select(slice(None))
    out.positions = np.where(ok[:, None, None], res.markers, np.nan)
    out.eps = np.where(ok, res.eps, np.nan)
    out.meta = dict(rec.meta, corrected=True)
    return out, dict(frames=len(ok), frames_corrected=int(ok.sum()), frames_not_corrected=int((~ok).sum()))


# ================================================================= Section 6
@dataclass
class RunsAverage:
    """Section 6: runs of one gait aligned at the end of their first cycle.

    t: common time grid (s, 0 = end of the first cycle); eps_mean/std (deg, relative
    heading), xy_mean/std (cm, OM): mean and standard deviation over the runs at each
    time; count: runs with a value at each time; runs: the aligned recordings (cm);
    ep_t: per run the times of its extreme poses; drops: per run its counts.
    """

    t: np.ndarray
    eps_mean: np.ndarray
    eps_std: np.ndarray
    xy_mean: np.ndarray
    xy_std: np.ndarray
    count: np.ndarray
    runs: list
    raw: list
    ep_t: list
    ep_index: list
    drops: list


def _interp_with_gaps(t, v, grid, max_gap):
    """Linear interpolation of the measured values on ``grid``, NaN outside the data and
    inside gaps longer than ``max_gap`` seconds (no bridging of long gaps)."""
    ok = np.isfinite(v) & np.isfinite(t)
    out = np.full(grid.shape, np.nan)
    if ok.sum() < 2:
        return out
    tt, vv = t[ok], v[ok]
    out = np.interp(grid, tt, vv, left=np.nan, right=np.nan)
    j = np.searchsorted(tt, grid)
    inside = (j > 0) & (j < len(tt))
    gap = np.zeros(grid.shape, dtype=bool)
    gap[inside] = (tt[j[inside]] - tt[j[inside] - 1]) > max_gap
    out[gap] = np.nan
    return out


def section6(recs, dt: float = 0.1, align_ep: int = 2, max_gap_s: float = 1.0,
             cm_per_px: float | None = None) -> RunsAverage:
    """The processing of Section 6 over independent runs of one gait.

    For each run: find the extreme poses (eq. 37), move it so that at extreme pose
    ``align_ep`` (2 = end of the first cycle) OM is at the origin with heading 0
    (eq. 32-36), shift time to 0 there (the first cycle is dropped), take heading
    (eq. 39, unwrapped) and OM position; then the mean and standard deviation over the
    runs on a common time grid of step ``dt`` (linear interpolation between measured
    samples, never across gaps longer than ``max_gap_s``; ``count`` says how many runs
    contribute at each time).
    """
    recs = list(recs)
    runs, raws, ep_ts, ep_idx, drops = [], [], [], [], []
    for rec in recs:
        ep = pr.extreme_pose_indices(rec)
        if len(ep) <= align_ep:
            raise ValueError(f"{rec.source or 'recording'}: only {len(ep)} extreme poses, cannot align at pose {align_ep}")
        ep_s, d = pr.extreme_pose_samples(rec, ep)
        k = int(ep_s[align_ep]) if ep_s[align_ep] >= 0 else int(ep[align_ep])
        moved, place = pr.rotate_translate(rec, k, heading_deg=0.0)
        moved.time = rec.time - rec.time[int(ep[align_ep])]
        scale = pr.length_scale_cm(rec, cm_per_px)
        moved.positions = moved.positions * scale
        moved.length_unit = "cm"
        keep = moved.time >= 0
        d.update(samples=len(rec), samples_before_alignment=int((~keep).sum()),
                 alignment_substituted=int(place.substituted))
        runs.append(moved.select(keep))
        raws.append(rec)
        ep_ts.append(moved.time[ep[align_ep:]])
        ep_idx.append(ep)
        drops.append(d)
    t_end = max(float(r.time.max()) for r in runs)
    grid = np.arange(0.0, t_end + dt / 2, dt)
    E = np.array([_interp_with_gaps(r.time, pr.unwrap_deg(pr.heading(r.positions)), grid, max_gap_s) for r in runs])
    X = np.array([[_interp_with_gaps(r.time, r.positions[:, OM, c], grid, max_gap_s) for c in (0, 1)] for r in runs])
    X = X.transpose(0, 2, 1)  # (runs, t, 2)
    count = np.isfinite(E).sum(axis=0)
    with np.errstate(invalid="ignore"), _quiet():
        eps_mean, xy_mean = np.nanmean(E, axis=0), np.nanmean(X, axis=0)
        eps_std = np.nanstd(E, axis=0, ddof=1) if len(runs) > 1 else np.full(grid.shape, np.nan)
        xy_std = np.nanstd(X, axis=0, ddof=1) if len(runs) > 1 else np.full(xy_mean.shape, np.nan)
    return RunsAverage(grid, eps_mean, eps_std, xy_mean, xy_std, count, runs, raws, ep_ts, ep_idx, drops)


@contextlib.contextmanager
def _quiet():
    """Silence numpy's 'mean of empty slice' warnings (empty slices give NaN, as wanted)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def plot_section6(res: RunsAverage, path, title: str = "") -> None:
    """Figure 9: (a) raw OM tracks with extreme poses, (b) aligned tracks, (c) heading of
    each run, (d) mean ± standard deviation over the runs."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 4, figsize=(17, 4.2))
    for n, (raw, run, ep) in enumerate(zip(res.raw, res.runs, res.ep_index)):
        c = f"C{n % 10}"
        s = pr.length_scale_cm(raw)
        xy = raw.positions[:, OM] * s
        ax[0].plot(xy[:, 0], xy[:, 1], "-", color=c, lw=0.8, label=Path(raw.source).stem or f"run {n}")
        ax[0].plot(xy[ep, 0], xy[ep, 1], ".", color=c, ms=5)
        ax[1].plot(run.positions[:, OM, 0], run.positions[:, OM, 1], "-", color=c, lw=0.8)
        ax[2].plot(run.time, pr.unwrap_deg(pr.heading(run.positions)), ".", color=c, ms=2)
    ax[3].fill_between(res.t, res.eps_mean - res.eps_std, res.eps_mean + res.eps_std, color="C0", alpha=0.3,
                       label="± std")
    ax[3].plot(res.t, res.eps_mean, "C0-", label="mean")
    for a, t in zip(ax, ("(a) raw OM tracks, extreme poses", "(b) aligned at end of cycle 1",
                         "(c) heading ε of each run", "(d) mean and spread over runs")):
        a.set_title(t, fontsize=10)
        a.grid(alpha=0.3)
    for a in ax[:2]:
        a.set_aspect("equal", adjustable="datalim")
        a.set_xlabel("x (cm)")
        a.set_ylabel("y (cm)")
    for a in ax[2:]:
        a.set_xlabel("t (s)")
        a.set_ylabel("ε − ε0 (deg)")
    ax[0].legend(fontsize=7)
    ax[3].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_heading_trends(items, path, title: str = "") -> None:
    """Figure 7: heading of the extreme poses (deg, relative to the first used one) over
    time with the least-squares line of eq. (41)-(42), for each (label, CycleMotion)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5))
    for n, (label, m) in enumerate(items):
        c = f"C{n % 10}"
        used_ep = np.zeros(len(m.ep), dtype=bool)
        for k in np.flatnonzero(m.used):
            used_ep[2 * k: 2 * k + 3] = True
        if not used_ep.any():
            continue
        t0 = m.t_ep[used_ep][0]
        e = m.eps_ep_deg
        e0 = np.nanmean(e[used_ep][:1]) if np.isfinite(e[used_ep][:1]).all() else np.nanmin(e[used_ep])
        ax.plot(m.t_ep[used_ep] - t0, e[used_ep] - e0, "o", color=c, ms=3)
        tr = m.trend
        tt = np.array([m.t_ep[used_ep][0], m.t_ep[used_ep][-1]])
        ax.plot(tt - t0, tr.rate_deg_per_s * tt + tr.offset_deg - e0, "-", color=c, lw=1,
                label=f"{label}: Δε = {tr.deps_deg:.1f}°, ±{tr.oscillation_deg:.1f}°")
    ax.set_xlabel("t − t(first used extreme pose) (s)")
    ax.set_ylabel("ε_EP − ε_EP,0 (deg)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    ax.set_title(title or "heading of the extreme poses and least-squares lines, eq. (41)-(42)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ================================================================= Section 7
@dataclass
class WindowAverage:
    """Section 7: three-pose windows of one run moved to a common start and averaged.

    windows (n, 3, 6, 2): markers of each window's poses (recording unit), moved so
    that the first pose has OM at the origin and heading ``heading_deg``; alpha
    (n, 3, 6) deg; fix (n, 3, 4); mean_markers (3, 6, 2), mean_alpha (3, 6), mean_eps (3,)
    (deg, heading of the mean markers, eq. 39), count (3, 6): windows measuring each
    marker; corrected: the correction result of the three averaged poses (None if not
    corrected); motion: (Δε deg, Δx cm, Δy cm) from pose 0 to pose 2 of the averaged
    (and, if available, corrected) poses, eq. (44); drops: counts.
    """

    windows: np.ndarray
    alpha: np.ndarray
    fix: np.ndarray
    starts: np.ndarray
    mean_markers: np.ndarray
    mean_alpha: np.ndarray
    mean_eps: np.ndarray
    mean_fix: np.ndarray
    count: np.ndarray
    corrected: object
    motion_mean: tuple
    motion_corrected: tuple | None
    scale_cm: float
    length_unit: str
    raw: Recording
    ep: np.ndarray
    ep_sample: np.ndarray
    drops: dict


def _motion(markers, scale):
    eps = pr.unwrap_deg(pr.heading(markers))
    d = pr.displacement_robot_frame(markers[0, OM] * scale, markers[2, OM] * scale, eps[0])
    return float(eps[2] - eps[0]), float(d[0]), float(d[1])


def section7(rec: Recording, corrector=None, correct: bool = True, drop_first: bool = True,
             heading_deg: float = 90.0, cm_per_px: float | None = None) -> WindowAverage:
    """The processing of Section 7 for one run.

    1. extreme poses (eq. 37); 2. for each cycle start (every second extreme pose, the
    first cycle dropped with ``drop_first``) the next three poses; 3. moved and rotated
    so that the first starts at (0, 0) with heading ``heading_deg`` (eq. 32-36);
    4.-5. averaged over the windows (NaN-aware, ``count`` per marker); 6. the averaged
    poses corrected (Section 4.1) by ``corrector`` (default: the vS11 corrector in the
    recording's unit).  Windows whose first pose lacks the torso tags cannot be placed
    and are counted in drops['windows_unplaced'].
    """
    ep = pr.extreme_pose_indices(rec)
    ep_s, drops = pr.extreme_pose_samples(rec, ep)
    starts = np.arange(2 if drop_first else 0, len(ep) - 2, 2)
    W, A, F, used = [], [], [], []
    unplaced = 0
    for s in starts:
        k0 = ep_s[s]
        if k0 < 0:
            unplaced += 1
            continue
        moved, _ = pr.rotate_translate(rec, int(k0), heading_deg=heading_deg, search=False)
        idx = ep_s[s:s + 3]
        P = np.full((3, 6, 2), np.nan)
        P[idx >= 0] = moved.positions[idx[idx >= 0]]
        a = np.full((3, 6), np.nan)
        a[idx >= 0] = rec.alpha[idx[idx >= 0]]
        # the fixation of a pose: the feet held while moving into it (just after the previous change)
        f = rec.fix[[ep[s + j - 1] + 1 if s + j >= 1 else ep[s + j] for j in range(3)]]
        W.append(P)
        A.append(a)
        F.append(f)
        used.append(s)
    if not W:
        raise ValueError(f"{rec.source or 'recording'}: no cycle window could be placed "
                         f"({len(ep)} extreme poses, {unplaced} unplaced)")
    W, A, F = np.array(W), np.array(A), np.array(F)
    with _quiet():
        mean_m = np.nanmean(W, axis=0)
        mean_a = np.nanmean(A, axis=0)
        mean_f = np.nanmean(F, axis=0)
    count = np.isfinite(W).all(axis=3).sum(axis=0)
    scale = pr.length_scale_cm(rec, cm_per_px)
    mean_eps = pr.unwrap_deg(pr.heading(mean_m))
    drops.update(windows=len(starts), windows_used=len(W), windows_unplaced=unplaced,
                 cycles_first_dropped=int(drop_first))
    corrected, motion_c = None, None
    if correct:
        corrector = corrector or _default_corrector(rec.length_unit)
        corrected = corrector.correct(mean_m, mean_a, mean_eps)
        ok = np.asarray(corrected.corrected, dtype=bool)
        drops["poses_not_corrected"] = int((~ok).sum())
        if ok.all():
            motion_c = _motion(np.asarray(corrected.markers), scale)
    return WindowAverage(W, A, F, np.array(used), mean_m, mean_a, mean_eps, mean_f, count, corrected,
                         _motion(mean_m, scale), motion_c, scale, rec.length_unit, rec, ep, ep_s, drops)


def plot_section7(res: WindowAverage, path, title: str = "") -> None:
    """Figure 10: (a) raw OM track and extreme poses, (b) all measured extreme poses,
    (c) the windows moved to a common start, (d) their average, (e) the corrected poses."""
    import matplotlib.pyplot as plt

    from .draw import draw_pose
    from .pose import Pose

    s = res.scale_cm
    fig, ax = plt.subplots(1, 5, figsize=(21, 4.4))
    rec = res.raw
    xy = rec.positions[:, OM] * s
    ax[0].plot(xy[:, 0], xy[:, 1], "-", color="0.6", lw=0.8)
    ok = res.ep_sample >= 0
    ax[0].plot(xy[res.ep_sample[ok], 0], xy[res.ep_sample[ok], 1], "C3.", ms=6)
    P = rec.positions[res.ep_sample[ok]] * s
    for m in range(6):
        ax[1].plot(P[:, m, 0], P[:, m, 1], ".", color=f"C{m}", ms=3, label=f"tag {m}")
    for j in range(3):
        Q = res.windows[:, j] * s
        for m in range(6):
            ax[2].plot(Q[:, m, 0], Q[:, m, 1], ".", color=f"C{m}", ms=3, alpha=0.5)
        ax[3].plot(res.mean_markers[j, :, 0] * s, res.mean_markers[j, :, 1] * s, "o", color=f"C{j}", ms=5,
                   label=f"pose {j}")
    if res.corrected is not None and np.asarray(res.corrected.corrected).all():
        c = res.corrected
        for j in range(3):
            ell = np.asarray(_lengths_of(res)) * s
            pose = Pose(c.alpha[j], ell, c.eps[j], c.p1[j] * s, np.round(res.mean_fix[j]).astype(int))
            draw_pose(pose, ax[4], color=f"C{j}", lw=1.5)
            ax[4].plot(res.mean_markers[j, :, 0] * s, res.mean_markers[j, :, 1] * s, "k.", ms=4)
    titles = ("(a) raw track, extreme poses", "(b) measured extreme poses", "(c) windows moved to start",
              "(d) averaged poses", "(e) corrected poses, averaged markers (black)")
    for a, t in zip(ax, titles):
        a.set_title(t, fontsize=10)
        a.set_aspect("equal", adjustable="datalim")
        a.grid(alpha=0.3)
        a.set_xlabel("x (cm)")
    ax[0].set_ylabel("y (cm)")
    ax[1].legend(fontsize=6)
    ax[3].legend(fontsize=7)
    de, dx, dy = res.motion_corrected or res.motion_mean
    fig.suptitle((title + ": " if title else "") + f"Δε = {de:.1f}°, Δx = {dx:.2f} cm, Δy = {dy:.2f} cm per cycle "
                 f"({res.drops['windows_used']} windows)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _lengths_of(res: WindowAverage):
    from .robot import get_robot

    return get_robot("vS11", unit=res.length_unit if res.length_unit == "px" else None).lengths


# ================================================================= simulated gaits as recordings
def recording_from_poses(poses, move: int = 3, hold: int = 3, rest: int = 3, dt: float = 0.1,
                         length_unit: str = "cm", q=(np.nan, np.nan, np.nan), source: str = "simulation"
                         ) -> Recording:
    """A log-like recording of a sequence of poses (e.g. ``simulate_gait(...).poses``).

    Layout, like the lab's logger: ``rest`` samples standing with zero reference, then
    per pose ``move`` samples moving into it (markers interpolated from the previous
    pose, the pose's feet fixed), ``hold`` samples at the pose with all feet fixed and
    one with the next pose's feet, then the reference changes (eq. 37); after the last
    pose the reference returns to zero.  The pressure references are stand-ins: the
    pose's reference angles / 100 deg per channel (torso split on channels 2 and 3),
    enough for eq. (37), not a calibration.  alpha holds the pose angles per actuator.
    """
    poses = list(poses)
    M = [np.asarray(p.markers, dtype=float) for p in poses]
    P, F, R, A = [], [], [], []

    def actuators(a):
        return np.array([a[0], a[1], max(a[2], 0.0), max(-a[2], 0.0), a[3], a[4]])

    def add(markers, fix, ref, alpha):
        P.append(markers)
        F.append(np.asarray(fix, dtype=float))
        R.append(ref)
        A.append(alpha)

    first = poses[0]
    for _ in range(rest):
        add(M[0], np.zeros(4), np.zeros(6), actuators(first.alpha) * [1, 1, 1, -1, 1, 1])
    for n, pose in enumerate(poses):
        ref = actuators(pose.alpha) / 100.0
        alpha6 = np.array([pose.alpha[0], pose.alpha[1], pose.alpha[2], -pose.alpha[2], pose.alpha[3], pose.alpha[4]])
        prev = M[n - 1] if n else M[0]
        for j in range(1, move + 1):
            add(prev + (M[n] - prev) * j / (move + 1), pose.fix, ref, alpha6)
        for _ in range(hold):
            add(M[n], np.ones(4), ref, alpha6)
        nxt = poses[n + 1].fix if n + 1 < len(poses) else np.ones(4)
        add(M[n], nxt, ref, alpha6)
    for _ in range(2):
        add(M[-1], np.ones(4), np.zeros(6), A[-1])
    n = len(P)
    P = np.array(P)
    return Recording(time=dt * np.arange(n), positions=P, alpha=np.array(A), eps=pr.heading(P) % 360.0,
                     fix=np.array(F), pressure_ref=np.array(R), length_unit=length_unit, source=source,
                     q1=float(q[0]), q2=float(q[1]), c1=float(q[2]))
