"""Coherent range-bin-migration compensation: the keystone transform with Doppler folds.

For a constant range rate the beamformed sample ``x[c, n]`` has phase
``2 pi (2 / c) (f0 + beta n T_s / T_c) rho(c T_h + n T_s)``: in slow time, column ``n``
(one RF frequency ``f_n``) rotates at ``nu_n = nu (1 + kappa n)`` cycles per chirp, with
``nu = 2 f0 v T_h / c`` and ``kappa = beta T_s / (T_c f0)``. That ``n``-dependence *is* range
migration (001 sec. IV-B); the keystone transform removes it by evaluating each column's
slow-time spectrum at the scaled frequency. Here it is done in the Doppler domain, where
the DTFT is periodic, so aliased rates are exact too:

1. ``D[n, j]``: slow-time DTFT of every column on a ``Q``-times oversampled grid, with the
   time origin at chirp ``N_c / 2`` (integer, so folding leaves the phase alone).
2. ``E[n, j] = D[n, round(j (1 + kappa n))]``: the keystone for every fine Doppler ``j``, once.
3. A rate ``nu = F + mu`` (fold ``F``, fine ``mu``) needs ``D`` at ``(F + mu)(1 + kappa n)``,
   which is ``E`` at ``Q N_c mu + Q N_c F kappa n / (1 + kappa n)``: fold ``F`` is a
   per-column shift of ``E``, the same for every fine rate. One gather and one range FFT
   per fold give the fully coherent range / fine-rate map of that fold.

001 sec. VII-A ("range-bin shifting") shifts whole bins per chirp and so breaks slow-time
phase continuity; the keystone keeps it, which is the difference between noncoherent and
coherent integration over the dwell. The residual is the double rounding onto the ``Q``
grid (at most ``1/Q`` Doppler bins; 0.15 dB on average for ``Q = 4``).

Axis order: ``x`` is ``(n_chirps, n_samples)``; fold maps are ``(fine rate, range bin)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.fft
from numpy.lib.stride_tricks import as_strided

from radar.parallel import parallel_map
from radar.profile import SPEED_OF_LIGHT, RadarProfile


def fold_index(rate_mps, profile: RadarProfile):
    """Doppler fold of a range rate: ``round(v / rate_span)``."""
    return np.rint(np.asarray(rate_mps) / profile.rate_span).astype(int)


@dataclass
class FoldMap:
    """The best fine rate of every range bin in one fold: ``value`` is ``|Y|^2``."""

    fold: int
    value: np.ndarray  # (n_range,) float32
    row: np.ndarray  # (n_range,) int, fine-rate row (0..N_c-1, N_c/2 = zero fine rate)


class KeystonePlan:
    """Keystoned slow-time spectra of one beamformed dwell, ready for per-fold maps.

    ``n_cols`` fast-time samples (from the start of each chirp) take part; fewer than all
    of them trade SNR for speed in the acquisition search.
    """

    def __init__(self, x: np.ndarray, profile: RadarProfile, folds: range, *,
                 n_cols: int | None = None, oversample: int = 4,
                 workers: int | None = None) -> None:
        n_c, n_s = x.shape
        self.profile = profile
        self.q = q = int(oversample)
        self.n_c = n_c
        self.n_cols = m = n_s if n_cols is None else int(n_cols)
        self.folds = folds
        qn = q * n_c
        self.kappa = kappa = profile.chirp_slope * profile.sample_interval / profile.f0
        n = np.arange(m)
        scale = 1.0 + kappa * n
        # 1. oversampled slow-time spectra per column, time origin at chirp n_c // 2
        d = scipy.fft.fft(x[:, :m].T, n=qn, axis=-1, workers=workers or -1)
        d *= np.exp(2j * np.pi * np.arange(qn) * (n_c // 2) / qn).astype(np.complex64)
        # 2. keystone over all fine rates and every fold shift the search will apply
        self._shift = {f: np.rint(qn * f * kappa * n / scale).astype(np.int64) for f in folds}
        lo = min(int(s.min()) for s in self._shift.values()) - qn // 2 - 2 * q
        hi = max(int(s.max()) for s in self._shift.values()) + qn // 2 + 2 * q
        self._j0 = lo
        width = hi - lo + q
        j = np.arange(lo, lo + width, dtype=float)
        self.e = np.empty((m, width), np.complex64)

        def keystone_rows(rows: range) -> None:
            for i in rows:
                self.e[i] = d[i].take(  # noqa: F821 (runs before the del below)
                    np.rint(j * scale[i]).astype(np.intp) % qn)

        step = -(-m // 8)
        parallel_map(keystone_rows, [range(i, min(m, i + step)) for i in range(0, m, step)],
                     workers)
        del d
        flat = self.e.reshape(-1)
        isz = flat.itemsize
        self._rows = as_strided(flat, shape=(n_c, flat.size - q * (n_c - 1)),
                                strides=(q * isz, isz))
        self._width = width

    def fold_rows(self, fold: int, k_lo: int = 0, k_hi: int | None = None,
                  offset: int = 0) -> np.ndarray:
        """``X_F[k, n]`` for fine-rate rows ``k_lo..k_hi`` (offset in 1/Q rows), (rows, n_cols)."""
        k_hi = self.n_c if k_hi is None else k_hi
        n = np.arange(self.n_cols)
        base = n * self._width + (self._shift[fold] - self.q * self.n_c // 2 - self._j0 + offset)
        return self._rows[k_lo:k_hi, base]

    def fold_map(self, fold: int, k_lo: int, k_hi: int, n_fft: int) -> FoldMap:
        """Coherent map of one fold reduced over fine rate: best row per range bin."""
        y = scipy.fft.fft(self.fold_rows(fold, k_lo, k_hi), n=n_fft, axis=-1, workers=1,
                          overwrite_x=True)
        a = np.abs(y)
        row = np.argmax(a, axis=0)
        val = np.take_along_axis(a, row[None, :], axis=0)[0]
        return FoldMap(fold, val * val, row + k_lo)


def rate_of_row(fold, row, profile: RadarProfile, n_c: int):
    """Unfolded range rate (m/s) of fold ``fold`` and fine-rate row ``row`` (may be fractional)."""
    return (np.asarray(fold) + (np.asarray(row) - n_c // 2) / n_c) * profile.rate_span


def doppler_range_shift(rate_mps, profile: RadarProfile):
    """Range offset of the beat frequency caused by the intra-chirp Doppler (000 eq. 1).

    ``e_d = T_c f0 v / beta`` (m), positive for a receding target on an up-chirp.
    """
    return np.asarray(rate_mps) * profile.f0 / profile.chirp_slope


def beat_bin_range(bins, n_fft: int, profile: RadarProfile):
    """Range (m) of beat-frequency bin(s) of an ``n_fft``-point FFT of the sampled chirp."""
    return np.asarray(bins) * profile.sample_rate / n_fft * SPEED_OF_LIGHT / (
        2 * profile.chirp_slope)
