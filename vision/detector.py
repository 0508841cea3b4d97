"""Synthetic camera detector: truth in, timestamped bearings out.

Per frame and intruder: project the relative position (in the camera's mount frame: the
body frame, or a stabilised camera's level frame) into the image; nothing behind the
camera or outside the image is ever detected. The apparent
size ``span_m * f / range`` (pixels) sets the detection probability, a logistic
``pd_max / (1 + exp(-(size - size50_px) / size_scale_px))`` (small targets are the hard ones:
a 0.4 m drone is 1.5 px at 500 m through a 4K, 90 deg lens). A detected target's image
position gets Gaussian pixel noise of ``pixel_sigma_px`` and is quantised to the pixel grid,
so its bearing error variance is ``sigma^2 + 1/12`` px^2 per axis; the reported covariance
says exactly that. The reported size is the detector's box: the apparent size with a
log-normal relative error of ``size_sigma_frac``, in whole pixels, at least one (drawn from
a stream of its own, so the bearings and detections of a seed do not depend on it). False
alarms (clutter, glints, birds) arrive as a Poisson process, ``false_alarm_rate`` per
frame, uniform over the image, with scores drawn lower than targets'. Frames are stamped
with their exposure time; they are delivered ``latency_s`` later.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vision.camera import CameraModel


@dataclass(frozen=True)
class CameraDetection:
    """One detection: exposure time ``t_s``, bearing in the camera's mount frame (the body
    frame of a body-fixed camera) and its 2 x 2 covariance
    (rad^2, az/el), a score in [0, 1], apparent size and pixel. ``truth_id`` is set by the
    simulator for evaluation only; the tracker never reads it."""

    t_s: float
    az_rad: float
    el_rad: float
    cov_rad2: np.ndarray
    score: float
    size_px: float
    col: float
    row: float
    truth_id: str | None = None


@dataclass(frozen=True)
class DetectorSettings:
    """Detection and error model of :class:`SyntheticDetector` (module docstring)."""

    pd_max: float = 0.97
    size50_px: float = 2.0
    size_scale_px: float = 0.5
    pixel_sigma_px: float = 0.7
    false_alarm_rate: float = 0.2
    size_sigma_frac: float = 0.15

    def __post_init__(self) -> None:
        if not 0 < self.pd_max <= 1:
            raise ValueError("DetectorSettings.pd_max must be in (0, 1]")
        if self.size_scale_px <= 0 or self.pixel_sigma_px < 0 or self.false_alarm_rate < 0:
            raise ValueError("DetectorSettings: size_scale_px > 0, pixel_sigma_px >= 0 and "
                             "false_alarm_rate >= 0 are required")
        if not (math.isfinite(self.size_sigma_frac) and self.size_sigma_frac >= 0):
            raise ValueError("DetectorSettings.size_sigma_frac must be finite and >= 0")

    def p_detect(self, size_px):
        return self.pd_max / (1.0 + np.exp(-(np.asarray(size_px) - self.size50_px)
                                           / self.size_scale_px))


class SyntheticDetector:
    """Turns relative truth into :class:`CameraDetection` lists, frame by frame (seeded)."""

    def __init__(self, camera: CameraModel | None = None,
                 settings: DetectorSettings | None = None, seed: int = 0) -> None:
        self.camera = camera or CameraModel()
        self.settings = settings or DetectorSettings()
        self.rng = np.random.default_rng(seed)
        self.size_rng = np.random.default_rng([seed, 1])

    def frame(self, t_s: float, rel_mount_m: dict[str, np.ndarray],
              span_m: dict[str, float]) -> list[CameraDetection]:
        """Detections of one exposure at ``t_s``: ``rel_mount_m[id]`` is the intruder minus
        ownship in the camera's mount frame (m), ``span_m[id]`` its size for the apparent size."""
        cam, st, rng = self.camera, self.settings, self.rng
        var = st.pixel_sigma_px**2 + 1.0 / 12.0
        out = []
        for tid, rel in rel_mount_m.items():
            rel = np.asarray(rel, dtype=float)
            rng_m = float(np.linalg.norm(rel))
            if rng_m <= 0:
                continue
            col, row, vis = cam.project(rel / rng_m)
            if not bool(vis):
                continue
            size = span_m[tid] * cam.focal_px / rng_m
            if rng.random() >= float(st.p_detect(size)):
                continue
            c = float(np.clip(np.rint(col + st.pixel_sigma_px * rng.standard_normal()), 0,
                              cam.width_px - 1))
            r = float(np.clip(np.rint(row + st.pixel_sigma_px * rng.standard_normal()), 0,
                              cam.height_px - 1))
            az, el, cov = cam.bearing(c, r, var)
            score = float(np.clip(st.p_detect(size) * (0.8 + 0.2 * rng.random()), 0, 1))
            box = max(1.0, float(np.rint(size * math.exp(
                st.size_sigma_frac * self.size_rng.standard_normal()))))
            out.append(CameraDetection(t_s, az, el, cov, score, box, c, r, tid))
        for _ in range(rng.poisson(st.false_alarm_rate)):
            c = float(rng.integers(0, cam.width_px))
            r = float(rng.integers(0, cam.height_px))
            az, el, cov = cam.bearing(c, r, var)
            out.append(CameraDetection(t_s, az, el, cov, float(0.6 * rng.random()), 1.0, c, r))
        return out


def frame_times(camera: CameraModel, t0: float, t1: float) -> np.ndarray:
    """Exposure times in ``[t0, t1)`` at the camera's frame rate."""
    n = int(math.floor((t1 - t0) * camera.frame_rate_hz + 1e-9))
    return t0 + np.arange(max(n, 0)) / camera.frame_rate_hz
