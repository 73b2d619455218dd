"""Tests of the measurement correction (Section 4.1, equations (8)-(15))."""
import numpy as np
import pytest
from scipy.optimize import minimize

from geckoopt import kinematics
from geckoopt.correction import (PARTIAL, STATUS_NAMES, UNDERDETERMINED, Corrector, limb_angles,
                                 objective_lsq, sigma_paper, _base_functions)
from problems.correction_frames import CorrectionFrames

LSQ = Corrector()                       # gn, lsq, defaults


def _rms(a, b):
    d = (a - b)[np.isfinite(a - b)]
    return float(np.sqrt(np.mean(d ** 2)))


def test_noisy_frames_get_closer_to_truth_and_keep_limb_lengths():
    pr = CorrectionFrames(n=400, seed=3, noise_px=2.0, noise_deg=2.0)
    res = LSQ.correct(pr.positions, pr.alpha, pr.eps)
    assert res.corrected.all()
    raw, corr = _rms(pr.positions, pr.true_markers), _rms(res.markers, pr.true_markers)
    assert corr <= 0.7 * raw, (raw, corr)
    # every corrected pose is a pose of the model: chords equal the arcs' chords of length ℓ
    P, ell = res.markers, LSQ.lengths
    for limb, (a, b) in enumerate([(1, 0), (1, 2), (1, 4), (4, 3), (4, 5)]):
        chord = np.linalg.norm(P[:, a] - P[:, b], axis=1)
        assert np.allclose(chord, kinematics.chord_length(res.alpha[:, limb], ell[limb]), atol=1e-9)
    # and the markers are the kinematics of (α̂, ε̂, p̂1)
    again = kinematics.markers(res.alpha, np.broadcast_to(ell, (400, 5)), res.eps, res.p1)
    assert np.allclose(again, P, atol=1e-9)


@pytest.mark.parametrize("solver,form", [("gn", "lsq"), ("ipopt", "lsq"), ("ipopt", "paper")])
def test_zero_noise_returns_the_true_pose(solver, form):
    pr = CorrectionFrames(n=12, seed=4, noise_px=0.0, noise_deg=0.0)
    res = Corrector(solver=solver, form=form).correct(pr.positions, pr.alpha, pr.eps)
    assert res.corrected.all()
    tol = 1e-7 if solver == "gn" else 1e-4
    assert np.abs(res.beta).max() < tol
    assert np.abs(res.sigma).max() < tol * 10
    assert np.allclose(res.alpha, pr.true_alpha, atol=tol)
    assert np.allclose(np.angle(np.exp(1j * np.radians(res.eps - pr.true_eps))), 0, atol=tol)
    assert np.allclose(res.p1, pr.true_p1, atol=tol * 100)


def test_residual_jacobian_matches_finite_differences():
    pr = CorrectionFrames(n=3, seed=5)
    par, m0, free, _ = LSQ.prepare(pr.positions, limb_angles(pr.alpha), pr.eps)
    f = _base_functions()["resid"]
    for i in range(3):
        m = m0[i] + np.array([1.0, -2.0, 0.05, -0.03, 0.1, 0.02, -0.04, 0.01])
        r, J = (np.asarray(v) for v in f(m, par[i]))
        h = 1e-6
        Jfd = np.column_stack([(np.asarray(f(m + h * e, par[i])[0]) - np.asarray(f(m - h * e, par[i])[0]))[:, 0] / (2 * h)
                               for e in np.eye(8)])
        assert np.allclose(J, Jfd, rtol=1e-6, atol=1e-5)


def test_each_form_is_optimal_for_its_own_objective():
    """lsq (LM) and paper (ipopt) optima against a derivative-free solve of each objective,
    and each is no worse than the other's optimum in its own objective."""
    pr = CorrectionFrames(n=3, seed=6)
    par, m0, free, unseen = LSQ.prepare(pr.positions, limb_angles(pr.alpha), pr.eps)
    lsq = LSQ.solve(par, m0, free, unseen)
    paper = Corrector(form="paper", solver="ipopt").solve(par, m0, free, unseen)
    assert lsq.corrected.all() and paper.corrected.all()
    for i in range(3):
        # the paper's minimiser usually sits on the kink β = 0 (a group norm), where the
        # epigraph's constraint t2² ≥ ‖r_α‖² is degenerate: ipopt gets there to ~1e-5 relative
        for obj, sol, rtol in ((objective_lsq, lsq.m[i], 1e-8), (sigma_paper, paper.m[i], 1e-4)):
            fun = lambda m: float(obj(m[None], par[i:i + 1])[0])  # noqa: E731
            df = minimize(fun, m0[i], method="Powell", options=dict(xtol=1e-10, ftol=1e-14, maxfev=40000))
            df = minimize(fun, df.x, method="Nelder-Mead",
                          options=dict(xatol=1e-10, fatol=1e-14, maxfev=40000))
            assert fun(sol) <= df.fun * (1 + rtol) + 1e-9
            assert fun(sol) >= df.fun * (1 - 1e-3)  # the same minimum, not a lower spurious one
    assert np.all(objective_lsq(lsq.m, par) <= objective_lsq(paper.m, par) * (1 + 1e-9))
    assert np.all(sigma_paper(paper.m, par) <= sigma_paper(lsq.m, par) * (1 + 1e-4))


@pytest.mark.parametrize("solver", ["ipopt", "sqpmethod", "fatrop"])
def test_nlp_solvers_reach_the_lm_optimum(solver):
    pr = CorrectionFrames(n=8, seed=7)
    ref = LSQ.correct(pr.positions, pr.alpha, pr.eps)
    res = Corrector(solver=solver).correct(pr.positions, pr.alpha, pr.eps)
    ok = res.corrected
    assert ok.sum() >= 5
    assert np.all(np.abs(res.objective[ok] - ref.objective[ok]) <= 1e-8 * ref.objective[ok])
    # a failed frame is reported as such, never silently returned as converged
    assert np.all(res.status[~ok] != STATUS_NAMES.index("converged"))


def test_deleting_a_tag_changes_only_that_frame_and_no_tags_is_flagged():
    pr = CorrectionFrames(n=10, seed=8)
    base = LSQ.correct(pr.positions, pr.alpha, pr.eps)
    P = pr.positions.copy()
    P[4, 3] = np.nan                                   # tag 3 (rear-left foot) lost in frame 4
    P[7] = np.nan                                      # no tags at all in frame 7
    res = LSQ.correct(P, pr.alpha, pr.eps)
    others = [i for i in range(10) if i not in (4, 7)]
    for k in ("alpha", "eps", "p1", "markers", "sigma", "iterations"):
        assert np.array_equal(getattr(res, k)[others], getattr(base, k)[others])
    assert res.corrected[4] and not np.allclose(res.alpha[4], base.alpha[4], atol=1e-12, rtol=0)
    assert res.flags[7] & UNDERDETERMINED and not res.corrected[7]
    assert STATUS_NAMES[res.status[7]] == "not_solved"
    assert np.isnan(res.alpha[7]).all() and np.isnan(res.markers[7]).all()


def test_unseen_leg_is_reported_nan_and_the_rest_corrected():
    pr = CorrectionFrames(n=5, seed=9, noise_px=0.0, noise_deg=0.0)
    P, A = pr.positions.copy(), pr.alpha.copy()
    P[2, 0] = np.nan
    A[2, 0] = np.nan                                  # front-left leg: no angle, no foot
    res = LSQ.correct(P, A, pr.eps)
    assert res.corrected[2] and res.flags[2] & PARTIAL
    assert np.isnan(res.alpha[2, 0]) and np.isnan(res.markers[2, 0]).all()
    assert np.allclose(res.alpha[2, 1:], pr.true_alpha[2, 1:], atol=1e-6)


def test_heading_wrap_does_not_matter():
    pr = CorrectionFrames(n=20, seed=10)
    a = LSQ.correct(pr.positions, pr.alpha, pr.eps)
    b = LSQ.correct(pr.positions, pr.alpha, pr.eps + 360.0)
    c = LSQ.correct(pr.positions, pr.alpha, pr.eps - 720.0)
    for r in (b, c):
        assert np.allclose(r.objective, a.objective, rtol=1e-9)
        assert np.allclose(r.p1, a.p1, atol=1e-6)


def test_batch_equals_frame_by_frame_and_sequence_reaches_the_same_optimum():
    pr = CorrectionFrames(n=16, seed=11, missing=0.1)
    batch = LSQ.correct(pr.positions, pr.alpha, pr.eps)
    for i in range(16):
        one = LSQ.correct(pr.positions[i:i + 1], pr.alpha[i:i + 1], pr.eps[i:i + 1])
        for k in ("alpha", "eps", "p1", "markers", "sigma", "status", "iterations", "flags"):
            assert np.array_equal(getattr(one, k)[0], getattr(batch, k)[i], equal_nan=True), (i, k)
    seq = LSQ.correct(pr.positions, pr.alpha, pr.eps, mode="sequence")
    both = batch.corrected & seq.corrected & ((batch.flags & PARTIAL) == 0)
    assert both.sum() >= 10
    assert np.allclose(seq.objective[both], batch.objective[both], rtol=1e-8)
