"""Motion models for the ML range search (001 sec. V-VI).

The slant range over a dwell is modelled as ``rho(t) ~ sum_k alpha_k f_k(t)`` (eq. 4). Two
bases: the Taylor polynomial about ``t_ref`` (eqs. 18-20) and the principal components of a
Gaussian range process (sec. VI-B, eqs. 23-28). Both come with the paper's design rules:

* search quantisation by the coherence bound (eqs. 11-17): parameter errors ``eps`` cost
  coherence ``C ~ 1 - eps^T N eps / 2`` with ``N`` the Gram matrix of
  ``nu_k(t) = 4 pi f0 f_k(t) / c``; a grid step of ``2 |eps_k|`` with ``|eps_k|`` from eq. 17
  keeps ``C >= C_min`` everywhere;
* polynomial order by the Lagrange remainder (eqs. 21-22);
* PCA coefficient bounds (eq. 26) and the number of components (eqs. 27-28).

Times are seconds from dwell start; ``t_ref`` is where ``rho`` and its rate are reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import optimize, stats

from radar.profile import SPEED_OF_LIGHT


@dataclass(frozen=True)
class MotionBasis:
    """Basis functions ``f_k`` and their time derivatives, evaluated on demand.

    ``kind`` is ``"poly"`` (``f_k = (t - t_ref)^k``, so ``alpha_1`` is the rate and
    ``2 alpha_2`` the acceleration at ``t_ref``) or ``"pca-ncv"`` (constant, linear, then
    the nearly-constant-velocity eigenfunctions of eq. 25 on ``[0, T_m]``).
    """

    kind: str
    order: int  # highest index M: M + 1 parameters
    t_ref: float
    duration: float

    def values(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(F, dF)`` with ``F[..., k] = f_k(t)`` and ``dF = d f_k / dt``, shape (..., M+1)."""
        t = np.asarray(t, dtype=float)
        s = t - self.t_ref
        k = np.arange(self.order + 1)
        if self.kind == "poly":
            f = s[..., None] ** k
            df = np.zeros_like(f)
            df[..., 1:] = k[1:] * s[..., None] ** (k[1:] - 1)
            return f, df
        if self.kind == "pca-ncv":
            f = np.empty(s.shape + (self.order + 1,))
            df = np.empty_like(f)
            f[..., 0], df[..., 0] = 1.0, 0.0
            if self.order >= 1:
                f[..., 1], df[..., 1] = s, 1.0
            for i in range(2, self.order + 1):
                f[..., i], df[..., i] = ncv_eigenfunction(i - 2, t, self.duration)
            return f, df
        raise ValueError(f"unknown motion basis kind {self.kind!r}")

    def state(self, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(range, rate, acceleration)`` at ``t_ref`` of parameter vectors ``alpha``
        (..., M+1); the acceleration by a central difference of the rate (1 ms)."""
        h = 1e-3
        f, df = self.values(np.array([self.t_ref, self.t_ref - h, self.t_ref + h]))
        alpha = np.asarray(alpha, float)
        return alpha @ f[0], alpha @ df[0], alpha @ (df[2] - df[1]) / (2 * h)

    def gram(self, f0: float, n: int = 2048) -> np.ndarray:
        """Gram matrix ``N_kl = <nu_k nu_l>`` over the dwell (eq. 15), ``nu = 4 pi f0 f / c``."""
        t = (np.arange(n) + 0.5) * self.duration / n
        f, _ = self.values(t)
        nu = 4 * np.pi * f0 / SPEED_OF_LIGHT * f
        return nu.T @ nu / n

    def quantisation(self, f0: float, c_min: float = 0.5) -> np.ndarray:
        """Largest tolerable error per parameter (eq. 17): ``sqrt(2 (1 - C)) / sqrt(N_kk)``.

        The grid step is twice this. Entry 0 (the constant) only matters for estimation
        coherence (Re); detection coherence (abs, the note after eq. 17) ignores it.
        """
        g = np.diag(self.gram(f0))
        return np.sqrt(2 * (1 - c_min)) / np.sqrt(g)


def coherence(eps: np.ndarray, gram: np.ndarray) -> float:
    """Second-order coherence of a parameter error (eqs. 14-15): ``1 - eps^T N eps / 2``."""
    eps = np.asarray(eps, dtype=float)
    return float(1.0 - 0.5 * eps @ gram @ eps)


def lagrange_bound(d_next: float, order: int, duration: float) -> float:
    """Largest unmodelled range error of an order-``order`` Taylor model (eqs. 21-22).

    ``d_next`` bounds ``|rho^(order+1)|`` over the dwell; the expansion is about its centre.
    """
    return d_next / math.factorial(order + 1) * (duration / 2) ** (order + 1)


def polynomial_order(bounds: dict[int, float], duration: float, delta_max: float,
                     max_order: int = 4) -> int:
    """Smallest ``M_p`` whose Lagrange bound is within ``delta_max`` (001 sec. VI-A-1).

    ``bounds[l]`` bounds ``|rho^(l)|``; a missing derivative is taken as zero.
    """
    for order in range(1, max_order + 1):
        if lagrange_bound(bounds.get(order + 1, 0.0), order, duration) <= delta_max:
            return order
    return max_order


# ---- PCA of Gaussian range processes (sec. VI-B) --------------------------------------
def ncp_eigen(k: int, duration: float) -> tuple[float, float]:
    """Nearly-constant-position (Brownian) model: ``(omega_k, lambda_k)`` of eqs. 23-24.

    Eigenfunctions ``sin(omega_k t)`` with ``omega_k = (k pi + pi/2) / T_m`` and eigenvalue
    ``omega_k^-2`` (per unit diffusion intensity).
    """
    w = (k * math.pi + math.pi / 2) / duration
    return w, w**-2


def ncv_roots(count: int) -> np.ndarray:
    """The first ``count`` positive roots of ``cos(phi) + sech(phi) = 0`` (eq. 25).

    They are the cantilever-beam roots (1.8751, 4.6941, 7.8548, ...), approaching
    ``(k + 1/2) pi`` as ``sech`` vanishes.
    """
    roots = []
    for k in range(count):
        guess = (k + 0.5) * math.pi
        lo, hi = guess - 1.2, guess + 1.2
        roots.append(optimize.brentq(lambda p: math.cos(p) + 1 / math.cosh(p),
                                     max(lo, 0.5), hi))
    return np.array(roots)


def ncv_eigenfunction(k: int, t: np.ndarray, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """The ``k``-th nearly-constant-velocity eigenfunction on ``[0, T_m]`` and its derivative.

    The covariance of integrated white noise (start at rest at ``t = 0``) has eigenfunctions
    solving ``f'''' = omega^4 f`` with ``f(0) = f'(0) = f''(T) = f'''(T) = 0``: the cantilever
    modes ``(cosh - cos)(omega t) - s (sinh - sin)(omega t)``, normalised to unit RMS, with
    ``omega = phi_k / T_m`` from eq. 25 and eigenvalue ``omega^-4`` (per unit intensity).
    The paper gives only the eigenvalue condition; the mode shape is derived here.
    """
    phi = ncv_roots(k + 1)[k]
    w = phi / duration
    s = (math.cosh(phi) + math.cos(phi)) / (math.sinh(phi) + math.sin(phi))
    x = w * np.asarray(t, dtype=float)
    f = (np.cosh(x) - np.cos(x)) - s * (np.sinh(x) - np.sin(x))
    df = w * ((np.sinh(x) + np.sin(x)) - s * (np.cosh(x) - np.cos(x)))
    # unit RMS over the dwell: the mode at the free end is 2 (-1)^k for this normalisation
    xs = np.linspace(0, phi, 4097)
    ref = (np.cosh(xs) - np.cos(xs)) - s * (np.sinh(xs) - np.sin(xs))
    rms = math.sqrt(float(np.mean(ref**2)))
    return f / rms, df / rms


def ncv_eigenvalue(k: int, duration: float, intensity: float) -> float:
    """``lambda_k = q / omega_k^4`` (eq. 25) for acceleration-noise intensity ``q`` (m^2/s^3)."""
    w = ncv_roots(k + 1)[k] / duration
    return intensity / w**4


def pca_coefficient_bound(eigenvalue: float, n_components: int, eps_b: float) -> float:
    """Eq. 26: ``|a_k| <= sqrt(lambda_k) Phi^-1((1 - eps_b)^(1/M))``.

    Read as a two-sided bound: with ``p = (1 - eps_b)^(1/M)`` the probability that all ``M``
    coefficients lie inside is ``1 - eps_b`` when each interval holds ``p``, i.e. the
    normal quantile at ``(1 + p) / 2``. The paper writes ``Phi^-1(p)``, the one-sided form;
    for the search box the two-sided one is the one that delivers ``1 - eps_b``.
    """
    p = (1 - eps_b) ** (1 / n_components)
    return math.sqrt(eigenvalue) * float(stats.norm.ppf((1 + p) / 2))


def pca_components(duration: float, f0: float, accel_noise: float, c_min: float = 0.5,
                   max_components: int = 12) -> int:
    """Number of NCV components for a coherence of at least ``c_min`` (eqs. 27-28, re-derived).

    With range-acceleration noise of intensity ``accel_noise`` = q (m^2/s^3), the phase
    ``(4 pi f0 / c) rho`` has intensity ``sigma^2 = (4 pi f0 / c)^2 q`` (eq. 28's
    ``sigma_0``). Keeping ``M`` modes leaves a dwell-averaged residual phase variance
    ``sigma^2 T_m^3 sum_{k >= M} phi_k^-4`` (eq. 25 roots), and ``E|C| ~ exp(-var / 2)``, so
    ``M`` is the smallest count with ``var <= 2 ln(1 / c_min)``. For large ``M`` this is
    ``M ~ (sigma^2 T_m^3 / (6 pi^4 ln(1/c_min)))^(1/3)``. Eq. 27 as printed (a fourth root with
    ``T_h`` inside) does not reduce to a dimensionless count for a continuous-time model;
    the tail sum above is what the same argument gives.
    """
    sigma2 = (4 * math.pi * f0 / SPEED_OF_LIGHT) ** 2 * accel_noise
    budget = 2 * math.log(1 / c_min)
    roots = ncv_roots(max_components + 40)
    tail = np.cumsum((roots**-4.0)[::-1])[::-1]  # tail[m] = sum_{k >= m} phi_k^-4
    for m in range(max_components + 1):
        if sigma2 * duration**3 * tail[m] <= budget:
            return m
    return max_components
