"""Tests of the measurement correction (Section 4.1, equations (8)-(15))."""
import numpy as np
import pytest
from scipy.optimize import minimize

from geckoopt import kinematics
from geckoopt.correction import (PARTIAL, STATUS_NAMES, UNDERDETERMINED, Corrector, limb_angles,
                                 objective_lsq, sigma_paper, _base_functions)
from problems.correction_frames import CorrectionFrames

LSQ = Corrector()                       # gn, lsq, defaults
PAPER = Corrector(form="paper")         # socp, the paper form's default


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


@pytest.mark.parametrize("solver,form", [("gn", "lsq"), ("ipopt", "lsq"), ("ipopt", "paper"),
                                         ("socp", "paper")])
def test_zero_noise_returns_the_true_pose(solver, form):
    pr = CorrectionFrames(n=12, seed=4, noise_px=0.0, noise_deg=0.0)
    res = Corrector(solver=solver, form=form).correct(pr.positions, pr.alpha, pr.eps)
    assert res.corrected.all()
    tol = 1e-7 if solver in ("gn", "socp") else 1e-4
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
    """lsq (LM) and paper (socp, the default) optima against a derivative-free solve of each
    objective, and each is no worse than the other's optimum in its own objective.  The
    paper's minimiser usually sits on the kink β = 0 (a group norm); the conic route treats
    the norm exactly, so the same 1e-8 holds there as for the smooth lsq form (the epigraph
    route of ipopt reached it only to ~1e-5, see test_socp_paper_route_*)."""
    pr = CorrectionFrames(n=3, seed=6)
    par, m0, free, unseen = LSQ.prepare(pr.positions, limb_angles(pr.alpha), pr.eps)
    lsq = LSQ.solve(par, m0, free, unseen)
    paper = PAPER.solve(par, m0, free, unseen)
    assert lsq.corrected.all() and paper.corrected.all()
    for i in range(3):
        for obj, sol, rtol in ((objective_lsq, lsq.m[i], 1e-8), (sigma_paper, paper.m[i], 1e-8)):
            fun = lambda m: float(obj(m[None], par[i:i + 1])[0])  # noqa: E731
            df = minimize(fun, m0[i], method="Powell", options=dict(xtol=1e-10, ftol=1e-14, maxfev=40000))
            df = minimize(fun, df.x, method="Nelder-Mead",
                          options=dict(xatol=1e-10, fatol=1e-14, maxfev=40000))
            assert fun(sol) <= df.fun * (1 + rtol) + 1e-9
            assert fun(sol) >= df.fun * (1 - 1e-3)  # the same minimum, not a lower spurious one
    assert np.all(objective_lsq(lsq.m, par) <= objective_lsq(paper.m, par) * (1 + 1e-9))
    assert np.all(sigma_paper(paper.m, par) <= sigma_paper(lsq.m, par) * (1 + 1e-9))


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


def _random_directions(k, seed=0):
    d = np.random.default_rng(seed).normal(size=(k, 8))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_socp_is_the_paper_default_and_refuses_the_lsq_form():
    assert PAPER.solver == "socp" and LSQ.solver == "gn"
    with pytest.raises(ValueError, match="paper"):
        Corrector(solver="socp")


def test_socp_paper_route_converges_on_noisy_frames_to_a_local_minimum_no_worse_than_ipopt():
    """Every noisy frame converges; σ(m̂) does not drop (beyond 1e-10 relative) along any
    of 40 random directions of length 1e-6: a point off the minimum loses about |g|·1e-6
    along half of them (ipopt's epigraph solutions, ~1e-6 rad off the kink β = 0, lose up
    to 5e-6 relative on 8 of these 15 frames); σ is no higher than ipopt's
    epigraph solution on the frames where ipopt converged; and the corrected pose is a model
    pose (the lifted z are not returned: P̂ is the kinematics of m̂)."""
    pr = CorrectionFrames(n=150, seed=13)
    par, m0, free, unseen = PAPER.prepare(pr.positions, limb_angles(pr.alpha), pr.eps)
    res = PAPER.solve(par, m0, free, unseen)
    assert res.corrected.all(), np.unique(res.status, return_counts=True)
    assert np.allclose(res.sigma, sigma_paper(res.m, par), rtol=0, atol=0)
    D = _random_directions(40)
    for i in range(0, 150, 10):
        s0 = sigma_paper(res.m[i:i + 1], par[i:i + 1])[0]
        probe = sigma_paper(res.m[i] + 1e-6 * D, np.repeat(par[i:i + 1], 40, axis=0))
        assert probe.min() >= s0 * (1 - 1e-10), (i, s0 - probe.min())
    ip = Corrector(form="paper", solver="ipopt").solve(par[:40], m0[:40], free[:40], unseen[:40])
    ok = ip.corrected
    assert ok.sum() >= 30
    assert np.all(res.sigma[:40][ok] <= ip.sigma[ok] * (1 + 1e-9))
    again = kinematics.markers(res.alpha, np.broadcast_to(PAPER.lengths, (150, 5)), res.eps, res.p1)
    assert np.allclose(again, res.markers, atol=1e-9)


def test_socp_paper_route_with_missing_tags_and_unseen_legs():
    """Lost tags (and the angles computed from them): every frame with enough data
    converges, frames without are flagged; a leg with neither angle nor foot keeps β = 0
    (reported NaN) and deleting a tag changes only its frame."""
    pr = CorrectionFrames(n=120, seed=14, missing=0.12)
    res = PAPER.correct(pr.positions, pr.alpha, pr.eps)
    solvable = (res.flags & UNDERDETERMINED) == 0
    assert solvable.sum() >= 100
    assert res.corrected[solvable].all(), np.unique(res.status[solvable], return_counts=True)
    part = (res.flags & PARTIAL) > 0
    assert np.isnan(res.alpha[part]).any(axis=1).all()
    assert np.all(res.m[part & solvable][:, 2:7][np.isnan(res.alpha[part & solvable])] == 0.0)
    P = pr.positions.copy()
    i = int(np.flatnonzero(solvable & ~part & np.isfinite(P[:, 2]).all(1))[0])
    P[i, 2] = np.nan
    res2 = PAPER.correct(P, pr.alpha, pr.eps)
    others = np.arange(120) != i
    for k in ("alpha", "p1", "sigma", "iterations"):
        assert np.array_equal(getattr(res2, k)[others], getattr(res, k)[others], equal_nan=True)
    assert not np.allclose(res2.p1[i], res.p1[i], atol=1e-9, rtol=0)
