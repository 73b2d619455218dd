"""Arc kinematics of the GeckoBot: equations (16)-(29) of the supplement.

Every limb is a circular arc of length ℓ and bending angle α.  The symbolic
expressions here (CasADi SX, radians) are the single source from which the
correction NLP, the pose simulation, the fits and the controller are built.
The numeric wrappers at the bottom take angles in degrees and lengths in the
robot's unit (cm or px) and return numpy arrays.

Conventions (``../shared/spec/MODEL.md`` §1-2):

* limbs i = 0..4: front-left leg, front-right leg, torso, rear-left leg,
  rear-right leg;
* markers 0..5: F1 (front-left foot), OM (torso front), F2 (front-right foot),
  F3 (rear-left foot), UM (torso rear), F4 (rear-right foot);
* the pose is (α, ℓ, ε, p1): p1 is the position of OM, ε the heading UM → OM.

The front legs leave the torso at right angles (MODEL.md §2 corrects the
misprinted equations (19)-(20)).
"""
from __future__ import annotations

import functools
import threading

import casadi as ca
import numpy as np

__all__ = [
    "sinc", "arc_chord_coefficients", "arc_transform_sx", "frame_transform_sx",
    "marker_positions_sx", "foot_orientations_sx",
    "markers_state", "ARC_TRANSFORM", "FRAME_TRANSFORM", "MARKERS", "MARKERS_JACOBIAN", "FOOT_ORIENTATIONS",
    "arc_transform", "frame_transform", "markers", "marker_jacobian",
    "foot_orientations", "chord_length",
]

# Below this |x| the Taylor series of sin(x)/x is used; its truncation error
# x^10/11! is < 1e-17 there, and the series has exact derivatives at 0.
_SINC_SERIES_BELOW = 0.1


def sinc(x):
    """sin(x)/x, exact and smooth through x = 0 (series branch near 0).

    Works on CasADi SX/MX (symbolic, differentiable) and on numpy arrays.
    """
    if isinstance(x, (ca.SX, ca.MX, ca.DM)):
        x2 = x * x
        series = 1 - x2 / 6 * (1 - x2 / 20 * (1 - x2 / 42 * (1 - x2 / 72)))
        small = ca.fabs(x) < _SINC_SERIES_BELOW
        # the exact branch gets a harmless denominator where it is not used,
        # so that neither branch nor its derivative produces NaN
        safe = ca.if_else(small, 1, x)
        return ca.if_else(small, series, ca.sin(safe) / safe)
    x = np.asarray(x, dtype=float)
    return np.sinc(x / np.pi)


def arc_chord_coefficients(alpha):
    """(sin α/α, (1 − cos α)/α), written as (sinc α, sin(α/2)·sinc(α/2)).

    The second form avoids the cancellation in 1 − cos α, so both are exact to
    rounding for every α, including α = 0 where they are (1, 0).
    """
    h = alpha / 2
    if isinstance(alpha, (ca.SX, ca.MX, ca.DM)):
        return sinc(alpha), ca.sin(h) * sinc(h)
    return sinc(alpha), np.sin(h) * sinc(h)


def frame_transform_sx(eps, p):
    """T̃(ε, p) of equation (16): rotation by ε (rad), then translation p."""
    c, s = ca.cos(eps), ca.sin(eps)
    return ca.vertcat(
        ca.horzcat(c, -s, p[0]),
        ca.horzcat(s, c, p[1]),
        ca.horzcat(0, 0, 1),
    )


def arc_transform_sx(alpha, ell):
    """T(α, ℓ) of equation (17): the end frame of an arc of angle α (rad), length ℓ."""
    a, b = arc_chord_coefficients(alpha)
    c, s = ca.cos(alpha), ca.sin(alpha)
    return ca.vertcat(
        ca.horzcat(c, -s, ell * a),
        ca.horzcat(s, c, ell * b),
        ca.horzcat(0, 0, 1),
    )


def marker_positions_sx(alpha, ell, eps, p1):
    """P̃(ℓ, α, ε, p1) of equations (18)-(29) as a 2×6 SX matrix (columns = markers 0..5).

    alpha: 5 bending angles (rad); ell: 5 lengths; eps: heading (rad); p1: OM position.
    """
    T = arc_transform_sx
    O_T1 = frame_transform_sx(eps - alpha[2] / 2, p1)                       # (18)
    T1_0 = T(ca.pi / 2, 0) @ T(-alpha[0], ell[0])                            # (19), MODEL.md §2
    T1_2 = T(-ca.pi / 2, 0) @ T(alpha[1], ell[1])                            # (20), MODEL.md §2
    T1_4 = T(ca.pi, 0) @ T(alpha[2], ell[2])                                 # (21)
    T4_3 = T(-ca.pi / 2, 0) @ T(alpha[3], ell[3])                            # (22)
    T4_5 = T(ca.pi / 2, 0) @ T(-alpha[4], ell[4])                            # (23)
    O_T4 = O_T1 @ T1_4
    frames = [O_T1 @ T1_0, O_T1, O_T1 @ T1_2, O_T4 @ T4_3, O_T4, O_T4 @ T4_5]  # (24)-(28)
    return ca.horzcat(*[F[0:2, 2] for F in frames])                         # (29), transposed


def foot_orientations_sx(alpha, eps):
    """φ1..φ4 (rad) of MODEL.md §2: direction from each foot towards its arc's centre.

    Not wrapped, so that differences between poses are continuous.
    """
    half = alpha[2] / 2
    return ca.vertcat(
        eps - half - alpha[0],
        eps - half + alpha[1],
        eps + half + alpha[3] + ca.pi,
        eps + half - alpha[4] + ca.pi,
    )


def _build():
    a = ca.SX.sym("alpha", 5)
    l = ca.SX.sym("ell", 5)
    e = ca.SX.sym("eps")
    p = ca.SX.sym("p1", 2)
    al, ll = ca.SX.sym("alpha"), ca.SX.sym("ell")
    P = marker_positions_sx(a, l, e, p)
    Pvec = ca.reshape(P, 12, 1)  # [x0, y0, x1, y1, ...]
    x = ca.vertcat(a, l, e, p)
    fns = dict(
        ARC_TRANSFORM=ca.Function("arc_transform", [al, ll], [arc_transform_sx(al, ll)],
                                  ["alpha_rad", "ell"], ["T"]),
        FRAME_TRANSFORM=ca.Function("frame_transform", [e, p], [frame_transform_sx(e, p)],
                                    ["eps_rad", "p"], ["T"]),
        MARKERS=ca.Function("markers", [a, l, e, p], [P],
                            ["alpha_rad", "ell", "eps_rad", "p1"], ["P"]),
        MARKERS_JACOBIAN=ca.Function("markers_jacobian", [a, l, e, p], [ca.jacobian(Pvec, x)],
                                     ["alpha_rad", "ell", "eps_rad", "p1"], ["dP_dx"]),
        FOOT_ORIENTATIONS=ca.Function("foot_orientations", [a, e], [foot_orientations_sx(a, e)],
                                      ["alpha_rad", "eps_rad"], ["phi_rad"]),
    )
    return fns


_F = _build()
ARC_TRANSFORM: ca.Function = _F["ARC_TRANSFORM"]
"""T(α, ℓ), equation (17); α in rad."""
FRAME_TRANSFORM: ca.Function = _F["FRAME_TRANSFORM"]
"""T̃(ε, p), equation (16); ε in rad."""
MARKERS: ca.Function = _F["MARKERS"]
"""(α[5] rad, ℓ[5], ε rad, p1[2]) → 2×6 marker positions, equations (18)-(29)."""
MARKERS_JACOBIAN: ca.Function = _F["MARKERS_JACOBIAN"]
"""Jacobian of the 12 marker coordinates [x0, y0, ..., x5, y5] w.r.t. [α (rad), ℓ, ε (rad), p1]."""
FOOT_ORIENTATIONS: ca.Function = _F["FOOT_ORIENTATIONS"]
"""(α[5] rad, ε rad) → φ1..φ4 (rad), MODEL.md §2."""


# ---------------------------------------------------------------- numeric side
@functools.lru_cache(maxsize=64)
def _mapped(name: str, n: int) -> ca.Function:
    return _F[name].map(n)


def _batch(alpha_deg, *others):
    """Columns-per-pose arrays for the mapped Functions; returns (n, batched?, arrays)."""
    alpha = np.asarray(alpha_deg, dtype=float)
    batched = alpha.ndim == 2
    alpha = np.atleast_2d(alpha)
    if alpha.shape[-1] != 5:
        raise ValueError(f"alpha must have 5 angles per pose (deg), got shape {np.shape(alpha_deg)}")
    n = alpha.shape[0]
    out = [np.radians(alpha).T]
    for arr, width in others:
        a = np.asarray(arr, dtype=float)
        if width == 1:
            a = np.broadcast_to(a.reshape(-1), (n,)).reshape(1, n)
        else:
            a = np.broadcast_to(np.atleast_2d(a), (n, width)).T
        out.append(np.ascontiguousarray(a))
    return n, batched, out


_LOCAL = threading.local()


def markers_state(x) -> np.ndarray:
    """Markers (6, 2) of one state x = [α (5, rad), ℓ (5), ε (rad), p1 (2)] (MODEL.md §3)."""
    x = np.asarray(x, dtype=float)
    return _single("MARKERS", [x[0:5], x[5:10], x[10:11], x[11:13]]).reshape(6, 2)


def _single(name, args):
    """One pose through the Function's buffer interface (numpy memory in and out, one
    evaluator per thread): ~5 µs against ~0.15 ms for a call with numpy arguments, the
    same arithmetic and so the same bits.  Returns the output's nonzeros (column-major)."""
    cache = _LOCAL.__dict__.setdefault("buffers", {})
    ev = cache.get(name)
    if ev is None:
        f = _F[name]
        ins = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        out = np.zeros(f.nnz_out(0))
        buf, call = f.buffer()
        for i, a in enumerate(ins):
            buf.set_arg(i, memoryview(a))
        buf.set_res(0, memoryview(out))
        ev = cache[name] = (ins, out, call, buf)
    ins, out, call, _ = ev
    for a, v in zip(ins, args):
        a[:] = np.asarray(v, dtype=float).reshape(-1)
    call()
    return out.copy()


def _call(name, n, args):
    f = _F[name]
    if n == 1 and f.n_out() == 1 and f.nnz_out(0) == f.numel_out(0) and \
            all(f.nnz_in(i) == f.numel_in(i) for i in range(f.n_in())):
        return _single(name, args).reshape(f.size2_out(0), f.size1_out(0)).T
    f = _F[name] if n == 1 else _mapped(name, n)
    return f(*args)


def arc_transform(alpha_deg: float, ell: float) -> np.ndarray:
    """T(α, ℓ) of equation (17) as a 3×3 array; α in degrees."""
    return np.array(ARC_TRANSFORM(np.radians(alpha_deg), ell))


def frame_transform(eps_deg: float, p) -> np.ndarray:
    """T̃(ε, p) of equation (16) as a 3×3 array; ε in degrees."""
    return np.array(FRAME_TRANSFORM(np.radians(eps_deg), np.asarray(p, dtype=float)))


def markers(alpha_deg, ell, eps_deg, p1=(0.0, 0.0)) -> np.ndarray:
    """Marker positions of equations (18)-(29).

    alpha_deg: (5,) or (N, 5) bending angles in degrees; ell: (5,) or (N, 5)
    limb lengths (their unit is the unit of the result); eps_deg: heading in
    degrees, scalar or (N,); p1: OM position, (2,) or (N, 2).
    Returns (6, 2) or (N, 6, 2): rows are markers 0..5, columns x, y.
    """
    if np.shape(alpha_deg) == (5,) and np.shape(ell) == (5,) and np.ndim(eps_deg) == 0 and np.shape(p1) == (2,):
        return _single("MARKERS", [np.radians(np.asarray(alpha_deg, dtype=float)), ell, np.radians(eps_deg),
                                   p1]).reshape(6, 2)
    n, batched, (a, l, e, p) = _batch(alpha_deg, (ell, 5), (np.radians(eps_deg), 1), (p1, 2))
    P = np.array(_call("MARKERS", n, [a, l, e, p]))          # 2 × 6n
    P = P.reshape(2, n, 6).transpose(1, 2, 0) if n > 1 else P.T[None]
    return P if batched else P[0]


def marker_jacobian(alpha_deg, ell, eps_deg, p1=(0.0, 0.0)) -> np.ndarray:
    """Jacobian of the flattened markers [x0, y0, ..., x5, y5] (12) with respect to
    [α0..α4 (per degree), ℓ0..ℓ4, ε (per degree), p1x, p1y] (13 columns).

    Shape (12, 13), or (N, 12, 13) for N poses.
    """
    n, batched, (a, l, e, p) = _batch(alpha_deg, (ell, 5), (np.radians(eps_deg), 1), (p1, 2))
    J = np.array(_call("MARKERS_JACOBIAN", n, [a, l, e, p])).reshape(12, n, 13).transpose(1, 0, 2)
    J = J.copy()
    J[:, :, 0:5] *= np.pi / 180.0
    J[:, :, 10] *= np.pi / 180.0
    return J if batched else J[0]


def foot_orientations(alpha_deg, eps_deg) -> np.ndarray:
    """φ1..φ4 of MODEL.md §2 in degrees (not wrapped); (4,) or (N, 4)."""
    if np.shape(alpha_deg) == (5,) and np.ndim(eps_deg) == 0:
        return np.degrees(_single("FOOT_ORIENTATIONS", [np.radians(np.asarray(alpha_deg, dtype=float)),
                                                        np.radians(eps_deg)]))
    n, batched, (a, e) = _batch(alpha_deg, (np.radians(eps_deg), 1))
    phi = np.degrees(np.array(_call("FOOT_ORIENTATIONS", n, [a, e]))).reshape(4, n).T
    return phi if batched else phi[0]


def chord_length(alpha_deg, ell):
    """Closed-form chord of an arc: 2ℓ·sin(α/2)/α (= ℓ at α = 0)."""
    h = np.radians(np.asarray(alpha_deg, dtype=float)) / 2
    return np.asarray(ell, dtype=float) * sinc(h)
