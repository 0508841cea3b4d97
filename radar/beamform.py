"""Cued beamforming: angle-of-arrival selection toward the camera bearing (000 sec. III-A).

000 eq. 10: with the bearing known, the per-chirp cost of forming the beam is ``O(k n_s)``
(a weighted sum over receivers) instead of the ``O(m log m n_s l_a)`` of scanning. The
weights are matched to the channel response ``g_k a_k(u)`` (maximum-ratio combining: the
noise is white across receivers) and normalised to unit noise gain, so the beam's noise
power per sample equals the per-channel noise power and its SNR is ``sum_k |g_k|^2`` times
the per-channel SNR (``n_rx`` for a calibrated array).
"""

from __future__ import annotations

import numpy as np

from radar.parallel import blocks, parallel_map
from radar.profile import RadarProfile
from radar.types import Calibration


def beam_weights(profile: RadarProfile, u: np.ndarray,
                 calibration: Calibration | None = None, nulls=()) -> np.ndarray:
    """Unit-noise-gain weights ``w_k = conj(g_k a_k(u)) / sqrt(sum |g_k|^2)``, (n_rx,).

    With ``nulls`` (radar-frame unit vectors of known interferers) the matched vector is
    first projected orthogonally to their channel responses, ``P_perp = I - B (B^H B)^+ B^H``:
    zero gain toward them at the price of a little gain toward ``u`` (a null 30 deg away
    costs an 8-element 4 x 2 array about 0.3 dB). Nulls within a beamwidth of ``u`` are
    ignored (they would cancel the target).
    """
    a = profile.steering_vector(u)
    if calibration is not None:
        calibration.check(profile)
        a = a * calibration.gains
    cols = []
    for v in nulls:
        b = profile.steering_vector(np.asarray(v, float))
        if calibration is not None:
            b = b * calibration.gains
        if abs(np.vdot(b, a)) / (np.linalg.norm(a) * np.linalg.norm(b)) < 0.7:
            cols.append(b)
    if cols:
        bmat = np.array(cols).T
        a = a - bmat @ (np.linalg.pinv(bmat) @ a)
    return np.conj(a) / np.sqrt(np.sum(np.abs(a) ** 2))


def beamform(cube: np.ndarray, weights: np.ndarray, workers: int | None = 1) -> np.ndarray:
    """``x[c, s] = sum_k w_k cube[k, c, s]``: axis 0 of ``cube`` is the receiver.

    ``workers`` threads (None: all cores) combine blocks of ``_BLOCK_CHIRPS`` chirps; the
    blocks do not depend on ``workers``, so neither do the bits of the result.
    """
    n_rx, n_c = cube.shape[:2]
    w = weights.astype(np.complex64)
    x = np.empty(cube.shape[1:], np.complex64)
    parallel_map(lambda c: np.matmul(w, cube[:, c].reshape(n_rx, -1), out=x[c].reshape(-1)),
                 blocks(n_c, _BLOCK_CHIRPS), workers)
    return x


#: chirps per task of :func:`beamform` (32 x 2560 samples x 8 receivers: 5 MB read)
_BLOCK_CHIRPS = 32
