"""Slow, obviously-correct reference implementations the fast code is tested against."""

from __future__ import annotations

import numpy as np

from radar.profile import SPEED_OF_LIGHT as C


def naive_target_cube(profile, rho_fn, u_fn, amplitude=1.0, gains=None) -> np.ndarray:
    """CONTRACT.md 2 evaluated literally, one chirp and channel at a time, in float64."""
    p = profile
    beta, Tc, f0 = p.bandwidth, p.chirp_time, p.f0
    tau = np.arange(p.samples_per_chirp) / p.sample_rate
    out = np.zeros(p.cube_shape, complex)
    g = np.ones(p.n_rx) if gains is None else gains
    for k in range(p.n_rx):
        for c in range(p.chirps_per_dwell):
            t = c * p.chirp_interval + tau
            u = np.broadcast_to(u_fn(t), (t.size, 3))
            td = (2 * rho_fn(t) - u @ p.rx_positions[k]) / C
            out[k, c] = g[k] * amplitude * np.exp(
                2j * np.pi * (beta * td * tau / Tc - beta * td**2 / (2 * Tc) + f0 * td))
    return out
