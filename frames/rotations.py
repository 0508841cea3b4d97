"""Rotation matrices and the az/el direction convention of CONTRACT.md 1."""

from __future__ import annotations

import numpy as np


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Parent-from-child rotation for Euler angles in the aerospace z-y-x order (rad).

    ``v_parent = R @ v_child`` with ``R = Rz(yaw) Ry(pitch) Rx(roll)``: NED from body for
    an attitude, body from sensor for a mounting.
    """
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rpy_from_rotation(R: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`rotation_from_rpy` (pitch in [-pi/2, pi/2])."""
    R = np.asarray(R, dtype=float)
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    roll = float(np.arctan2(R[2, 1], R[2, 2]))
    yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    return roll, pitch, yaw


def direction_from_az_el(az, el) -> np.ndarray:
    """Unit vector(s) ``(..., 3)`` for azimuth (positive right) and elevation (positive up)."""
    az = np.asarray(az, dtype=float)
    el = np.asarray(el, dtype=float)
    ce = np.cos(el)
    return np.stack([ce * np.cos(az), ce * np.sin(az), -np.sin(el)], axis=-1)


def az_el_from_direction(u) -> tuple[np.ndarray, np.ndarray]:
    """``az = atan2(u_y, u_x)``, ``el = atan2(-u_z, hypot(u_x, u_y))`` for ``u`` (..., 3)."""
    u = np.asarray(u, dtype=float)
    return np.arctan2(u[..., 1], u[..., 0]), np.arctan2(-u[..., 2], np.hypot(u[..., 0], u[..., 1]))


def wrap_angle(a):
    """Wrap angle(s) to ``[-pi, pi)``."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
