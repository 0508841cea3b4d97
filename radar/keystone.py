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

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.fft
from numpy.lib.stride_tricks import as_strided

from radar.parallel import blocks, parallel_map
from radar.profile import SPEED_OF_LIGHT, RadarProfile
from radar.spectral import centred_fft

#: fine-rate rows per block of :meth:`KeystonePlan.fold_map` (64 x 2560 values: 1.3 MB, in L2)
_BLOCK_ROWS = 64
#: fast-time columns per task of the plan (64 x 4096 slow-time bins: 2 MB)
_PLAN_COLUMNS = 64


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
        self._shift, lo, wq = table_extent(profile, folds, m, q)
        self._j0 = lo
        # E is stored as Q phase planes per column, e[n, r, i] = E[n, lo + r + Q i]: a fold
        # reads one plane per column, so each fine-rate run is contiguous in memory
        self._wq = wq
        j = lo + np.arange(q)[:, None] + q * np.arange(wq)[None, :]
        self.e = np.empty((m, q, wq), np.complex64)
        # round(j (1 + kappa n)) = j + round(j kappa n) for integer j; the product is below
        # 100 here, so float32 rounds it right but at exact ties
        jf = j.astype(np.float32)

        def keystone_columns(cols: slice) -> None:
            # oversampled slow-time spectra of these columns (time origin at chirp n_c // 2),
            # then their keystone
            d = centred_fft(x[:, cols].T, n_c // 2, qn)
            t = np.empty_like(jf)
            idx = np.empty(j.shape, np.intp)
            for i in range(cols.start, cols.stop):
                np.rint(np.multiply(jf, np.float32(kappa * i), out=t), out=t)
                # j + round(j kappa i) in float32 is exact (integers below 2^24), and three
                # times faster than a mixed int64 + float32 add
                np.copyto(idx, np.add(jf, t, out=t), casting="unsafe")
                np.take(d[i - cols.start], idx, out=self.e[i], mode="wrap")

        parallel_map(keystone_columns, blocks(m, _PLAN_COLUMNS), workers)
        self._flat = self.e.reshape(-1)

    def _starts(self, fold: int) -> np.ndarray:
        """Flat index of ``X_F[0, n]`` in ``e`` for every column ``n``."""
        off = self._shift[fold] - self.q * self.n_c // 2 - self._j0
        return (np.arange(self.n_cols) * self.q + off % self.q) * self._wq + off // self.q

    def _rows(self, length: int) -> np.ndarray:
        """``view[k, s] = e.flat[s + k]`` for ``k < length``: fold rows by column starts."""
        flat = self._flat
        return as_strided(flat, shape=(length, flat.size - length + 1),
                          strides=(flat.itemsize, flat.itemsize))

    def fold_rows(self, fold: int, k_lo: int = 0, k_hi: int | None = None) -> np.ndarray:
        """``X_F[k, n]`` for fine-rate rows ``k_lo..k_hi``, (rows, n_cols)."""
        k_hi = self.n_c if k_hi is None else k_hi
        return self._rows(k_hi - k_lo)[:, self._starts(fold) + k_lo]

    def fold_map(self, fold: int, k_lo: int, k_hi: int, n_fft: int,
                 score: Callable[[np.ndarray], np.ndarray] | None = None) -> FoldMap:
        """Coherent map of one fold reduced over fine rate: best row per range bin.

        Equal to ``max_k |FFT_n fold_rows(fold)[k]|^2`` (amplitudes truncated to 2^-13 or
        so, see below), or with ``score`` to ``max_k score(|FFT_n fold_rows(fold)|^2)[k]``
        (a non-negative function of each row along range, e.g. its contrast in range:
        :func:`radar.selection.range_contrast`); computed in blocks of ``_BLOCK_ROWS``
        fine-rate rows that stay in cache (gather, range FFT and reduction per block),
        since the whole map of a fold is ten times the size of a core's cache. The
        reduction over rows keeps the row index in the low mantissa bits of the float32
        amplitude, so one elementwise maximum gives the best value and its row together.
        """
        bits = max(1, int(self.n_c - 1).bit_length())
        mask = np.int32((1 << bits) - 1)
        best = np.zeros(n_fft, np.int32)
        starts = self._starts(fold)
        view = self._rows(_BLOCK_ROWS)
        for k0 in range(k_lo, k_hi, _BLOCK_ROWS):
            b = min(_BLOCK_ROWS, k_hi - k0)
            rows = (view if b == _BLOCK_ROWS else self._rows(b))[:, starts + k0]
            y = np.abs(scipy.fft.fft(rows, n=n_fft, axis=1, workers=1, overwrite_x=True))
            if score is not None:
                y = np.sqrt(score(np.square(y, dtype=np.float64))).astype(np.float32)
            packed = y.view(np.int32)
            packed &= ~mask
            packed |= np.arange(k0, k0 + b, dtype=np.int32)[:, None]
            np.maximum(best, np.maximum.reduce(packed, axis=0), out=best)
        value = (best & ~mask).view(np.float32).astype(np.float64) ** 2
        return FoldMap(fold, value, (best & mask).astype(np.int64))


def table_extent(profile: RadarProfile, folds: range, n_cols: int,
                 q: int) -> tuple[dict, int, int]:
    """The keystone table of :class:`KeystonePlan`: every fold's per-column shift, the first
    fine-Doppler index stored and the planes' width (the table is ``(n_cols, q, width)``
    complex64): all fine rates and every fold shift the search will apply."""
    qn = q * profile.chirps_per_dwell
    kappa = profile.chirp_slope * profile.sample_interval / profile.f0
    n = np.arange(n_cols)
    scale = 1.0 + kappa * n
    shift = {f: np.rint(qn * f * kappa * n / scale).astype(np.int64) for f in folds}
    lo = min(int(s.min()) for s in shift.values()) - qn // 2 - 2 * q
    hi = max(int(s.max()) for s in shift.values()) + qn // 2 + 2 * q
    return shift, lo, -(-(hi - lo + q) // q)


def plan_bytes(profile: RadarProfile, folds: range, n_cols: int, q: int, workers: int) -> float:
    """Peak working memory of a :class:`KeystonePlan` and its fold maps (bytes, an upper
    bound): the table, and per thread a task's slow-time spectra or a fold's block of rows
    with its FFT and reduction."""
    _, _, wq = table_extent(profile, folds, n_cols, q)
    qn = q * profile.chirps_per_dwell
    task = _PLAN_COLUMNS * qn * 8.0 * 2 + q * wq * 12.0
    fold = _BLOCK_ROWS * n_cols * 8.0 * 3 + n_cols * 64.0
    return n_cols * q * wq * 8.0 + workers * max(task, fold)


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
