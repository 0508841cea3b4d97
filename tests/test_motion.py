import math

import numpy as np
import pytest

from radar.motion import (
    MotionBasis,
    coherence,
    lagrange_bound,
    ncp_eigen,
    ncv_eigenfunction,
    ncv_eigenvalue,
    ncv_roots,
    pca_coefficient_bound,
    pca_components,
    polynomial_order,
)
from radar.profile import SPEED_OF_LIGHT


def test_lagrange_bound_reproduces_the_papers_design_example():
    # 001 sec. VI-A-2: d2 = 10 m/s^2, d3 = 5 m/s^3, T_m = 1 s, 0.15 m bins
    assert lagrange_bound(10.0, 1, 1.0) == pytest.approx(1.25)
    assert lagrange_bound(5.0, 2, 1.0) == pytest.approx(0.104, abs=1e-3)
    assert polynomial_order({2: 10.0, 3: 5.0}, 1.0, 0.15) == 2
    assert polynomial_order({2: 0.1}, 1.0, 0.15) == 1


def exact_coherence(basis, eps, f0, n=20000):
    t = (np.arange(n) + 0.5) * basis.duration / n
    f, _ = basis.values(t)
    phase = 4 * np.pi * f0 / SPEED_OF_LIGHT * (f @ eps)
    return float(np.mean(np.cos(phase)))  # eq. 12, Re


def test_coherence_expansion_and_quantisation_rule():
    f0 = 76e9
    basis = MotionBasis("poly", 2, 0.5, 1.0)
    gram = basis.gram(f0)
    eps_max = basis.quantisation(f0, c_min=0.5)
    for k in (1, 2):
        e = np.zeros(3)
        e[k] = 0.1 * eps_max[k]
        # second order (eqs. 14-15) matches the exact eq. 12 for small errors
        assert coherence(e, gram) == pytest.approx(exact_coherence(basis, e, f0), abs=1e-4)
        # eq. 17: at the quantisation limit the expansion gives exactly C_min
        e[k] = eps_max[k]
        assert coherence(e, gram) == pytest.approx(0.5, abs=1e-9)
        assert 0.35 < exact_coherence(basis, e, f0) < 0.65
    # rate quantisation is about half a Doppler bin of a 1 s dwell
    lam = SPEED_OF_LIGHT / f0
    assert eps_max[1] == pytest.approx(lam * math.sqrt(12) / (4 * math.pi * 1.0), rel=1e-3)


def test_ncv_roots_are_the_cantilever_roots():
    np.testing.assert_allclose(ncv_roots(4), [1.87510407, 4.69409113, 7.85475744, 10.99554073],
                               rtol=1e-7)
    for r in ncv_roots(6):
        assert math.cos(r) + 1 / math.cosh(r) == pytest.approx(0, abs=1e-9)


@pytest.mark.parametrize("k", [0, 1, 2])
def test_ncv_eigenfunctions_diagonalise_the_covariance(k):
    T, n = 2.0, 1500
    t = (np.arange(n) + 0.5) * T / n
    s, u = np.meshgrid(t, t, indexing="ij")
    lo, hi = np.minimum(s, u), np.maximum(s, u)
    K = lo**2 * (3 * hi - lo) / 6  # integrated white noise of unit intensity from rest
    f, df = ncv_eigenfunction(k, t, T)
    Kf = K @ f * (T / n)
    lam = ncv_eigenvalue(k, T, 1.0)
    ratio = Kf / f  # constant iff f is an eigenfunction; the constant is omega^-4 (eq. 25)
    good = np.abs(f) > 0.2 * np.abs(f).max()
    assert np.std(ratio[good]) / np.mean(ratio[good]) < 2e-3
    assert np.mean(ratio[good]) == pytest.approx(lam, rel=5e-3)
    assert np.sqrt(np.mean(f**2)) == pytest.approx(1.0, rel=1e-3)
    f0, df0 = ncv_eigenfunction(k, np.array([0.0]), T)
    assert f0[0] == pytest.approx(0, abs=1e-12) and df0[0] == pytest.approx(0, abs=1e-12)
    np.testing.assert_allclose(np.gradient(f, t)[5:-5], df[5:-5], rtol=0, atol=2e-3 * np.abs(
        df).max())


def test_ncp_eigen_is_brownian():
    T, n = 1.0, 1000
    t = (np.arange(n) + 0.5) * T / n
    K = np.minimum.outer(t, t)
    for k in range(3):
        w, lam = ncp_eigen(k, T)
        f = np.sin(w * t)
        np.testing.assert_allclose(K @ f * (T / n), lam * f, atol=2e-3 * lam)


def test_pca_coefficient_bound_holds_its_probability():
    rng = np.random.default_rng(0)
    lam = np.array([4.0, 1.0, 0.25])
    eps_b = 0.05
    bounds = np.array([pca_coefficient_bound(v, 3, eps_b) for v in lam])
    a = rng.standard_normal((200_000, 3)) * np.sqrt(lam)
    inside = np.mean(np.all(np.abs(a) <= bounds, axis=1))
    assert inside == pytest.approx(1 - eps_b, abs=0.003)


def test_pca_component_count():
    assert pca_components(1.0, 76e9, 1e-12) == 0
    counts = [pca_components(1.0, 76e9, q) for q in (1e-6, 1e-4, 1e-2, 1.0)]
    assert counts == sorted(counts) and counts[-1] > counts[0]


def test_state_reads_range_rate_and_acceleration_at_t_ref():
    """Closed forms: the polynomial basis' ``(r, v, a / 2)`` is ``(r, v, a)``; the PCA
    basis' state is its trajectory's value, slope and curvature at ``t_ref`` (a fine
    difference of :meth:`MotionBasis.values`)."""
    poly = MotionBasis("poly", 2, 0.5, 1.0)
    r, v, a = poly.state(np.array([[300.0, -40.0, 0.75], [10.0, 2.0, 0.0]]))
    assert np.allclose(r, [300.0, 10.0]) and np.allclose(v, [-40.0, 2.0])
    assert np.allclose(a, [1.5, 0.0], atol=1e-9)
    pca = MotionBasis("pca-ncv", 3, 0.5, 1.0)
    alpha = np.array([120.0, -7.0, 0.02, -0.01])
    h = 1e-4
    f, _ = pca.values(np.array([0.5 - h, 0.5, 0.5 + h]))
    x = f @ alpha
    r, v, a = pca.state(alpha)
    assert math.isclose(r, x[1]) and math.isclose(v, (x[2] - x[0]) / (2 * h), rel_tol=1e-6)
    assert math.isclose(a, (x[2] - 2 * x[1] + x[0]) / h**2, rel_tol=1e-4, abs_tol=1e-6)
