"""Interacting multiple model filter over filterpy unscented Kalman filters.

Two constant-velocity models with low and high process noise (a nearly-constant-velocity
model and a manoeuvre model), each a ``filterpy.kalman.UnscentedKalmanFilter``. filterpy's
``IMMEstimator`` calls ``update(z)`` without a per-call measurement model, and this tracker
mixes camera bearings, radar range / rate and DoA in one filter, so the (short) IMM cycle of
Blom & Bar-Shalom is written here: mix, predict each model, update each with the given
measurement model, weight the models by their likelihoods, combine. The combined ``x`` and
``P`` are public, as in filterpy.
"""

from __future__ import annotations

import copy
import math

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from fusion.models import MeasurementModel, OwnshipState, cv_noise, fx_cv


def _logpdf(y: np.ndarray, s: np.ndarray) -> float:
    sign, logdet = np.linalg.slogdet(s)
    if sign <= 0:
        return -math.inf
    return float(-0.5 * (y @ np.linalg.solve(s, y) + logdet + len(y) * math.log(2 * math.pi)))


def repair(p: np.ndarray, rel: float = 1e-12, floor: float = 1e-9) -> np.ndarray:
    """Symmetric, positive definite version of a covariance: eigenvalues clipped at
    ``max(floor, rel * largest)``. A bearing update can squeeze a km-long prior to a metre
    across, and the update's subtraction then leaves round-off negative eigenvalues."""
    p = 0.5 * (p + p.T)
    w, v = np.linalg.eigh(p)
    lo = max(floor, rel * float(w[-1]))
    if w[0] >= lo:
        return p
    return (v * np.maximum(w, lo)) @ v.T


def make_ukf(x: np.ndarray, p: np.ndarray) -> UnscentedKalmanFilter:
    """A 6-state UKF; small ``alpha`` keeps sigma points near the mean (large priors)."""
    points = MerweScaledSigmaPoints(6, alpha=1e-2, beta=2.0, kappa=0.0)
    ukf = UnscentedKalmanFilter(dim_x=6, dim_z=2, dt=1.0, fx=fx_cv,
                                hx=lambda s: s[:2], points=points)
    ukf.x = np.array(x, dtype=float)
    ukf.P = np.array(p, dtype=float)
    return ukf


class IMM:
    """IMM of CV models with intensities ``qs`` (m^2/s^3); ``switch_rate`` (1/s) is the
    probability per second of leaving a model."""

    def __init__(self, x: np.ndarray, p: np.ndarray, qs=(0.3, 30.0), switch_rate: float = 0.05,
                 mu=None) -> None:
        self.qs = tuple(float(q) for q in qs)
        self.switch_rate = float(switch_rate)
        self.filters = [make_ukf(x, p) for _ in self.qs]
        self.mu = np.full(len(self.qs), 1 / len(self.qs)) if mu is None else np.array(mu)
        self.log_likelihood = 0.0
        self._combine()

    def copy(self) -> IMM:
        return copy.deepcopy(self)

    def _transition(self, dt: float) -> np.ndarray:
        n = len(self.qs)
        if n == 1:
            return np.ones((1, 1))
        stay = math.exp(-self.switch_rate * abs(dt))
        m = np.full((n, n), (1 - stay) / max(n - 1, 1))
        np.fill_diagonal(m, stay)
        return m

    def _combine(self) -> None:
        xs = np.array([f.x for f in self.filters])
        self.x = self.mu @ xs
        self.P = sum(m * (f.P + np.outer(f.x - self.x, f.x - self.x))
                     for m, f in zip(self.mu, self.filters, strict=True))

    def predict(self, dt: float) -> None:
        """Mix the models, then propagate each by ``dt`` seconds."""
        m = self._transition(dt)
        cbar = self.mu @ m
        w = (m * self.mu[:, None]) / np.maximum(cbar[None, :], 1e-300)  # w[i, j] = P(i | j)
        xs = np.array([f.x for f in self.filters])
        mixed = []
        for j in range(len(self.filters)):
            xj = w[:, j] @ xs
            pj = sum(w[i, j] * (f.P + np.outer(f.x - xj, f.x - xj))
                     for i, f in enumerate(self.filters))
            mixed.append((xj, pj))
        for (xj, pj), f, q in zip(mixed, self.filters, self.qs, strict=True):
            f.x, f.P = xj, repair(pj)
            f.Q = cv_noise(dt, q)
            f.predict(dt=dt)
        self.mu = cbar
        self._combine()

    def update(self, z: np.ndarray, r: np.ndarray, model: MeasurementModel,
               own: OwnshipState) -> float:
        """Update every model with ``z`` (covariance ``r``) through ``model``; returns the
        log likelihood of ``z`` under the mixture prediction."""
        logl = np.empty(len(self.filters))
        for i, f in enumerate(self.filters):
            # filterpy's update reuses the sigma points of the last predict; after another
            # update (camera, then radar at the same time) they are stale and the prior
            # would count twice: draw them from the current state
            f.sigmas_f = f.points_fn.sigma_points(f.x, repair(f.P))
            f.residual_z = model.residual
            f.z_mean = model.mean
            f._dim_z = model.dim
            f.update(np.asarray(z, float), R=np.asarray(r, float),
                     hx=lambda s, own=own, h=model.hx: h(s, own))
            logl[i] = _logpdf(f.y, f.S)
            f.P = repair(f.P)
        top = logl.max()
        lik = np.exp(logl - top) * self.mu
        total = lik.sum()
        self.log_likelihood = float(top + math.log(total)) if total > 0 else -math.inf
        self.mu = lik / total if total > 0 else self.mu
        self._combine()
        return self.log_likelihood
