"""Motion and measurement models of the per-intruder filters.

State ``x = [n, e, d, vn, ve, vd]``: the intruder's absolute position and velocity in the
scenario's local NED frame (m, m/s). Absolute rather than relative, so that ownship
manoeuvres stay out of the dynamics; every measurement model takes the ownship state at the
measurement's own time.

Motion: constant velocity driven by continuous white acceleration of intensity ``q``
(m^2/s^3), ``Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]`` per axis (Bar-Shalom, 001 ref. [32]).

Measurements (CONTRACT.md 1 angles, body frame FRD):

* camera bearing and radar DoA: ``(az, el)`` of ``R_nb^T (p - p_own)``; the azimuth residual
  is wrapped;
* radar range and range rate at the fix's ``t_ref``: ``|p - p_own|`` and
  ``(p - p_own) . (v - v_own) / |p - p_own|`` (radar phase centre at the ownship origin).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from frames import az_el_from_direction


def cv_transition(dt: float) -> np.ndarray:
    f = np.eye(6)
    f[:3, 3:] = dt * np.eye(3)
    return f


def cv_noise(dt: float, q: float) -> np.ndarray:
    """Discretised white-acceleration noise over ``dt`` for intensity ``q``."""
    dt = abs(dt)
    out = np.zeros((6, 6))
    i = np.arange(3)
    out[i, i] = q * dt**3 / 3
    out[i, i + 3] = out[i + 3, i] = q * dt**2 / 2
    out[i + 3, i + 3] = q * dt
    return out


@dataclass(frozen=True)
class OwnshipState:
    """Ownship at one instant: NED position and velocity, NED-from-body rotation."""

    t: float
    position_ned_m: np.ndarray
    velocity_ned_mps: np.ndarray
    ned_from_body: np.ndarray


def hx_bearing(x: np.ndarray, own: OwnshipState) -> np.ndarray:
    """``(az, el)`` of state(s) ``x`` (..., 6) seen from the ownship: (..., 2)."""
    rel_b = (np.asarray(x)[..., :3] - own.position_ned_m) @ own.ned_from_body  # R^T rel
    az, el = az_el_from_direction(rel_b)
    return np.stack([az, el], axis=-1)


def hx_range_rate(x: np.ndarray, own: OwnshipState) -> np.ndarray:
    """``(range, range rate)`` of state(s) ``x`` (..., 6): (..., 2)."""
    x = np.asarray(x)
    rel = x[..., :3] - own.position_ned_m
    rng = np.linalg.norm(rel, axis=-1)
    rate = np.sum(rel * (x[..., 3:] - own.velocity_ned_mps), axis=-1) / np.maximum(rng, 1e-6)
    return np.stack([rng, rate], axis=-1)


def hx_range(x: np.ndarray, own: OwnshipState) -> np.ndarray:
    return np.linalg.norm(np.asarray(x)[..., :3] - own.position_ned_m, axis=-1)[..., None]


def residual_angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a - b`` (..., 2) with the first component (azimuth) wrapped to [-pi, pi)."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d[..., 0] = (d[..., 0] + np.pi) % (2 * np.pi) - np.pi
    return d


def residual_plain(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=float) - np.asarray(b, dtype=float)


def mean_angles(sigmas: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted mean of (az, el) sigma points (..., n, 2): a circular mean for the azimuth,
    taken about the first point so that large, opposite-signed weights cancel exactly."""
    ref = sigmas[..., :1, :]
    d = residual_angles(sigmas, ref)
    return residual_angles(ref[..., 0, :] + np.einsum("...nk,n->...k", d, weights),
                           np.zeros(2))


@dataclass(frozen=True)
class MeasurementModel:
    """A measurement function with its residual and mean (for the unscented transform)."""

    name: str
    hx: object
    residual: object
    mean: object | None  # None: the plain weighted mean
    dim: int


BEARING = MeasurementModel("bearing", hx_bearing, residual_angles, mean_angles, 2)
RANGE_RATE = MeasurementModel("range_rate", hx_range_rate, residual_plain, None, 2)
RANGE = MeasurementModel("range", hx_range, residual_plain, None, 1)


def position_fix(own: OwnshipState, range_m: float, range_std_m: float, az_rad: float,
                 el_rad: float, doa_cov_rad2) -> tuple[np.ndarray, np.ndarray]:
    """NED position of a radar range + DoA fix and its first-order covariance
    ``J diag(range var, DoA cov) J^T`` with ``J = R [u, r du/daz, r du/del]`` (body az/el as
    :func:`frames.direction_from_az_el`)."""
    ca, sa, ce, se = np.cos(az_rad), np.sin(az_rad), np.cos(el_rad), np.sin(el_rad)
    u = np.array([ce * ca, ce * sa, -se])
    du_daz = np.array([-ce * sa, ce * ca, 0.0])
    du_del = np.array([-se * ca, -se * sa, -ce])
    J = own.ned_from_body @ np.column_stack([u, range_m * du_daz, range_m * du_del])
    C = np.zeros((3, 3))
    C[0, 0] = range_std_m**2
    C[1:, 1:] = np.asarray(doa_cov_rad2, dtype=float)
    return own.position_ned_m + own.ned_from_body @ (range_m * u), J @ C @ J.T
