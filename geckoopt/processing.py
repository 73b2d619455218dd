"""The data-processing operators of the supplement's Section 4.3-4.8 over recordings.

Every operator takes and returns ``geckoopt.recording.Recording`` objects (or arrays
indexed like them).  Missing measurements are NaN and stay NaN; whenever an operator
cannot use a sample, an extreme pose or a cycle, it says so in a ``drops`` count
(a dict, name -> number) of its result, so nothing is dropped silently.

* time shift, eq. (30)-(31): ``first_fixation_index``, ``time_shift``
* rotation and translation to a common start, eq. (32)-(36): ``rotate_translate``
* extreme poses from changes of the pressure references, eq. (37): ``extreme_pose_indices``
* heading from tag positions, eq. (38)-(39): ``heading``
* heading change per cycle by the derivative, eq. (40): ``heading_change_derivative``;
  by the least-squares line, eq. (41)-(43): ``heading_change_lstsq``
* displacement per cycle in the robot frame, eq. (44): ``displacement_robot_frame``,
  and all per-cycle motion of a recording: ``motion_per_cycle``.

Frames: positions are used as given (image pixels of the lab's logs are an x-y frame,
no flip); ε is the direction UM → OM in that frame, R(φ) the rotation by φ.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .recording import Recording
from .robot import OM, UM
from .tags import alpha_tilde

# ----------------------------------------------------------------- small helpers


def rot(phi_rad) -> np.ndarray:
    """Rotation matrices R(φ), shape (..., 2, 2)."""
    phi = np.asarray(phi_rad, dtype=float)
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def _name(rec: Recording) -> str:
    return rec.source or "recording"


def length_scale_cm(rec: Recording, cm_per_px: float | None = None) -> float:
    """cm per length unit of ``rec``: 1 for cm, the camera scale for px (``cm_per_px``
    overrides the recording's own, 0.112 cm/px by default)."""
    if rec.length_unit == "cm":
        return 1.0
    if rec.length_unit == "px":
        return float(cm_per_px if cm_per_px is not None else rec.cm_per_px)
    if rec.length_unit == "mm":
        return 0.1
    raise ValueError(f"{_name(rec)}: unknown length unit {rec.length_unit!r}")


def unwrap_deg(angle_deg) -> np.ndarray:
    """Unwrap angles (deg) along axis 0 across NaN gaps (NaN stay NaN)."""
    a = np.array(angle_deg, dtype=float)
    ok = np.isfinite(a)
    if ok.any():
        a[ok] = np.degrees(np.unwrap(np.radians(a[ok])))
    return a


# ----------------------------------------------------------------- eq. (38)-(39)


def angle_between(r1, r2) -> np.ndarray:
    """α̂(r1, r2) of eq. (38): the angle (deg, in (−180, 180]) from r1 to r2; (..., 2) inputs.

    Eq. (38) is α̃ of eq. (6) with φ_B = 0, so it is ``tags.alpha_tilde``."""
    return alpha_tilde(r1, r2, 0.0)


def heading(positions) -> np.ndarray:
    """Heading ε = α̂(e_x, p1 − p4) of eq. (39) in deg, from marker positions (..., 6, 2).

    NaN where OM or UM is missing.  Wrapped to (−180, 180]: unwrap before differences.
    """
    P = np.asarray(positions, dtype=float)
    return angle_between(np.broadcast_to([1.0, 0.0], P[..., OM, :].shape), P[..., OM, :] - P[..., UM, :])


# ----------------------------------------------------------------- eq. (30)-(31)


def first_fixation_index(rec: Recording, foot: int = 0) -> int:
    """Index k of the first sample where foot ``foot`` (0 = front left) is fixed, eq. (30)."""
    f = rec.fix[:, foot]
    hit = np.flatnonzero(np.isfinite(f) & (f > 0.5))
    if hit.size == 0:
        raise ValueError(f"{_name(rec)}: foot {foot} is never fixed, no time origin t0 (eq. 30)")
    return int(hit[0])


def time_shift(rec: Recording, index: int | None = None) -> tuple[Recording, float]:
    """Times shifted so that t = 0 at the first fixation of foot 0, eq. (30)-(31).

    ``index`` sets the origin sample explicitly.  Returns (recording, t0).
    """
    k = first_fixation_index(rec) if index is None else int(index)
    t0 = float(rec.time[k])
    if not np.isfinite(t0):
        raise ValueError(f"{_name(rec)}: sample {k} has no time stamp")
    out = rec.select(slice(None))
    out.time = rec.time - t0
    return out, t0


# ----------------------------------------------------------------- eq. (32)-(36)


def valid_pose_samples(rec: Recording) -> np.ndarray:
    """Mask of the samples where both torso tags (OM, UM) are measured: position and heading known."""
    P = rec.positions
    return np.isfinite(P[:, OM]).all(axis=1) & np.isfinite(P[:, UM]).all(axis=1)


@dataclass
class Placement:
    """Where a recording was moved by ``rotate_translate``: the sample used, its heading ε0
    (deg) and OM position before the move, and whether a later sample stood in for a
    missing one (``substituted``)."""

    index: int
    eps0_deg: float
    origin: np.ndarray
    substituted: bool = False


def rotate_translate(rec: Recording, index: int | None = None, heading_deg: float = 0.0,
                     to=(0.0, 0.0), search: bool = True) -> tuple[Recording, Placement]:
    """Rotate and shift a recording so that at sample ``index`` OM is at ``to`` and the
    heading is ``heading_deg``, eq. (32)-(36) (the supplement's case: heading 0, origin 0).

    ``index`` defaults to the first fixation of foot 0 (t0 of eq. 30).  When OM or UM is
    missing there, ``search`` takes the next sample that has both (``Placement.substituted``).
    Heading ε0 is taken from the tag positions (eq. 39); ``eps`` and all positions
    (markers and target) are moved; bending angles are unchanged.
    """
    k = first_fixation_index(rec) if index is None else int(index)
    ok = valid_pose_samples(rec)
    substituted = False
    if not ok[k]:
        later = np.flatnonzero(ok[k:])
        if not search or later.size == 0:
            raise ValueError(f"{_name(rec)}: sample {k} lacks the torso tags (OM, UM) needed to place the recording")
        k, substituted = k + int(later[0]), True
    eps0 = float(heading(rec.positions[k]))
    p0 = rec.positions[k, OM].copy()
    R = rot(np.radians(heading_deg - eps0))
    out = rec.select(slice(None))
    out.positions = (rec.positions - p0) @ R.T + np.asarray(to, dtype=float)
    out.target = (rec.target - p0) @ R.T + np.asarray(to, dtype=float)
    out.eps = unwrap_deg(rec.eps) - eps0 + heading_deg if np.isfinite(rec.eps).any() else rec.eps.copy()
    return out, Placement(k, eps0, p0, substituted)


# ----------------------------------------------------------------- eq. (37)


def _row_changes(r: np.ndarray) -> np.ndarray:
    """change[k] = (r[k+1] != r[k]) with NaN equal to NaN, length N-1."""
    a, b = r[1:], r[:-1]
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    return ~same.all(axis=1)


def _all_fixed(rec: Recording) -> np.ndarray:
    return np.isfinite(rec.fix).all(axis=1) & (np.nan_to_num(rec.fix) > 0.5).all(axis=1)


def extreme_pose_indices(rec: Recording, skip_rest: bool = True, mode: str = "auto") -> np.ndarray:
    """Samples k of the extreme poses: the pressure reference changes after k, eq. (37).

    mode 'change': eq. (37) literally, for step references (the fast runs).
    mode 'held': only changes after a reference that was held while all four feet were
    fixed; this is eq. (37) for logs whose references ramp from pose to pose (the slow
    runs change the reference every sample while moving, and hold it at the pose).
    mode 'auto' (default): 'held' when the recording has any all-feet-fixed sample,
    else 'change'; on step references both give the same poses.
    With ``skip_rest`` a sample whose reference is all zero (the robot standing before
    or after the walk, not an extreme pose of the gait) is not counted.
    """
    if mode not in ("auto", "change", "held"):
        raise ValueError(f"mode must be 'auto', 'change' or 'held', got {mode!r}")
    r = rec.pressure_ref
    if len(rec) < 2:
        return np.zeros(0, dtype=int)
    k = np.flatnonzero(_row_changes(r))
    allfix = _all_fixed(rec)
    if mode == "held" or (mode == "auto" and allfix.any()):
        starts = np.r_[0, k[:-1] + 1]
        held = np.array([allfix[a:b + 1].any() for a, b in zip(starts, k)], dtype=bool)
        k = k[held]
    if skip_rest:
        rest = np.nan_to_num(np.abs(r[k]), nan=1.0).max(axis=1) == 0
        k = k[~rest]
    return k.astype(int)


def extreme_pose_samples(rec: Recording, ep: np.ndarray | None = None, fallback: str = "rest"
                         ) -> tuple[np.ndarray, dict]:
    """The sample that measures each extreme pose: (indices, drops).

    The extreme pose k itself when its torso tags are measured.  Otherwise, with
    ``fallback='rest'``, the latest measured sample of the same pose at rest: after
    the move to it ended (the first sample of its reference with all four feet
    fixed) and before k; the camera often misses the last sample while the next
    pose is commanded.  -1 when no sample measures the pose.
    drops: 'extreme_poses' (found), 'extreme_poses_substituted', 'extreme_poses_missing'.
    """
    ep = extreme_pose_indices(rec) if ep is None else np.asarray(ep, dtype=int)
    if fallback not in ("rest", "none"):
        raise ValueError(f"fallback must be 'rest' or 'none', got {fallback!r}")
    ok = valid_pose_samples(rec)
    changes = np.r_[np.flatnonzero(_row_changes(rec.pressure_ref)), len(rec) - 1]
    allfix = _all_fixed(rec)
    out = np.full(len(ep), -1, dtype=int)
    n_sub = 0
    for n, k in enumerate(ep):
        if ok[k]:
            out[n] = k
            continue
        if fallback == "none":
            continue
        prev = changes[changes < k]
        start = int(prev[-1]) + 1 if prev.size else 0
        rest = np.flatnonzero(allfix[start:k + 1])
        if rest.size == 0:
            continue
        cand = np.flatnonzero(ok[start + rest[0]:k + 1])
        if cand.size:
            out[n] = start + int(rest[0]) + int(cand[-1])
            n_sub += 1
    drops = dict(extreme_poses=int(len(ep)), extreme_poses_substituted=n_sub,
                 extreme_poses_missing=int((out < 0).sum()))
    return out, drops


# ----------------------------------------------------------------- eq. (40)-(43)


def heading_change_derivative(eps_ep_deg) -> tuple[float, np.ndarray]:
    """Δε = 2 dε_EP/dn, eq. (40): (mean Δε, per-step values) in deg.

    ε_EP (deg) is unwrapped first; across a missing extreme pose the difference is
    divided by the number of steps it spans.
    """
    e = unwrap_deg(eps_ep_deg)
    n = np.flatnonzero(np.isfinite(e))
    if n.size < 2:
        return float("nan"), np.zeros(0)
    steps = 2 * np.diff(e[n]) / np.diff(n)
    return float(2 * (e[n[-1]] - e[n[0]]) / (n[-1] - n[0])), steps


@dataclass
class HeadingTrend:
    """Least-squares line ε̂(t) = rate·t + c through ε_EP, eq. (41)-(42), and Δε of eq. (43)."""

    rate_deg_per_s: float
    offset_deg: float
    deps_deg: float
    n_used: int
    n_poses: int
    oscillation_deg: float
    """RMS of ε_EP about the line: the amplitude of the robot's wobble (Figure 7)."""


def heading_change_lstsq(t_ep, eps_ep_deg) -> HeadingTrend:
    """Δε = 2 ε̇* Δt / (N − 1), eq. (43), with ε̇*, c* from the line fit of eq. (41).

    Extreme poses with NaN heading are left out of the fit (their times still count
    in Δt and N: they were taken by the robot, only not seen).  The fit is in the
    least-squares sense (the supplement writes |·| but says least squares).
    """
    t = np.asarray(t_ep, dtype=float)
    e = unwrap_deg(eps_ep_deg)
    ok = np.isfinite(e) & np.isfinite(t)
    N = int(np.isfinite(t).sum())
    if ok.sum() < 2 or N < 2:
        return HeadingTrend(np.nan, np.nan, np.nan, int(ok.sum()), N, np.nan)
    tm = float(np.mean(t[ok]))  # centred: Unix times would ruin the conditioning
    A = np.column_stack([t[ok] - tm, np.ones(ok.sum())])
    (rate, cm), *_ = np.linalg.lstsq(A, e[ok], rcond=None)
    c = cm - rate * tm
    tt = t[np.isfinite(t)]
    dt = tt.max() - tt.min()
    osc = float(np.sqrt(np.mean((A @ [rate, cm] - e[ok]) ** 2)))
    return HeadingTrend(float(rate), float(c), float(2 * rate * dt / (N - 1)), int(ok.sum()), N, osc)


# ----------------------------------------------------------------- eq. (44)


def displacement_robot_frame(x_start, x_end, eps_start_deg) -> np.ndarray:
    """Δx = R(−ε_k)(x_{k+1} − x_k), eq. (44): [forward, left] in the frame at the start.

    Broadcasts over leading axes; NaN propagates.
    """
    d = np.asarray(x_end, dtype=float) - np.asarray(x_start, dtype=float)
    R = rot(-np.radians(np.asarray(eps_start_deg, dtype=float)))
    return np.einsum("...ij,...j->...i", R, d)


@dataclass
class CycleMotion:
    """Motion of every full cycle of one recording (cycle k: extreme pose 2k → 2k + 2).

    deps_deg, dx_cm, dy_cm: per cycle (NaN where the cycle is not used); used: mask;
    ep: extreme-pose sample indices; ep_sample: the sample measuring each (-1 none);
    t_ep: their times (s); eps_ep_deg: heading at each (unwrapped, deg);
    xy_ep_cm: OM at each (cm, recording frame); drops: counts of what was left out.
    """

    deps_deg: np.ndarray
    dx_cm: np.ndarray
    dy_cm: np.ndarray
    used: np.ndarray
    ep: np.ndarray
    ep_sample: np.ndarray
    t_ep: np.ndarray
    eps_ep_deg: np.ndarray
    xy_ep_cm: np.ndarray
    trend: HeadingTrend
    drops: dict = field(default_factory=dict)

    @property
    def n_cycles(self) -> int:
        return int(self.used.sum())

    def summary(self) -> dict:
        """Mean, standard deviation (ddof 1; NaN for one cycle) and count over used cycles."""
        out = {"n_cycles": self.n_cycles}
        for name in ("deps_deg", "dx_cm", "dy_cm"):
            v = getattr(self, name)[self.used]
            out[name] = float(np.mean(v)) if v.size else float("nan")
            out[name + "_std"] = float(np.std(v, ddof=1)) if v.size > 1 else float("nan")
        out["deps_lstsq_deg"] = self.trend.deps_deg
        return out


def motion_per_cycle(rec: Recording, drop_first: bool = True, cm_per_px: float | None = None,
                     fallback: str = "rest", first_ep: int = 0) -> CycleMotion:
    """Δε (deg), Δx forward and Δy left (cm) of every full cycle of ``rec``, eq. (37)-(44).

    A cycle runs from extreme pose 2k (counting from ``first_ep``) to 2k + 2; the first
    is dropped with ``drop_first`` (Section 5.2).  A cycle whose start or end pose is
    not measured is left out and counted ('cycles_unmeasured').  Headings come from the
    tag positions, eq. (39).  Δε per cycle is the unwrapped heading change; the trend
    of eq. (41)-(43) is in ``trend``.
    """
    scale = length_scale_cm(rec, cm_per_px)
    ep = extreme_pose_indices(rec)[first_ep:]
    ep_s, drops = extreme_pose_samples(rec, ep, fallback=fallback)
    have = ep_s >= 0
    P = np.full((len(ep), 6, 2), np.nan)
    P[have] = rec.positions[ep_s[have]]
    eps_ep = unwrap_deg(heading(P))
    xy = P[:, OM] * scale
    t_ep = rec.time[ep] if len(ep) else np.zeros(0)
    n_cyc = max((len(ep) - 1) // 2, 0)
    s, e = 2 * np.arange(n_cyc), 2 * np.arange(n_cyc) + 2
    deps = eps_ep[e] - eps_ep[s]
    d = displacement_robot_frame(xy[s], xy[e], eps_ep[s])
    used = np.isfinite(deps) & np.isfinite(d).all(axis=1)
    n_unmeasured = int((~used).sum())
    if drop_first and n_cyc:
        n_unmeasured -= int(not used[0])
        used[0] = False
    drops.update(cycles=n_cyc, cycles_first_dropped=int(bool(drop_first and n_cyc)),
                 cycles_unmeasured=n_unmeasured,
                 extreme_pose_left_over=int(len(ep) - 1 - 2 * n_cyc) if len(ep) else 0,
                 samples=len(rec), samples_unmeasured=int((~valid_pose_samples(rec)).sum()))
    nan = np.where(used, 1.0, np.nan)
    # the heading trend over the poses of the used cycles only
    keep = np.zeros(len(ep), dtype=bool)
    for a, b in zip(s[used], e[used]):
        keep[a:b + 1] = True
    first = int(s[used][0]) if used.any() else 0
    last = int(e[used][-1]) if used.any() else -1
    span = slice(first, last + 1)
    trend = heading_change_lstsq(t_ep[span], np.where(keep, eps_ep, np.nan)[span])
    return CycleMotion(deps * nan, d[:, 0] * nan, d[:, 1] * nan, used, ep, ep_s, t_ep, eps_ep, xy,
                       trend, drops)
