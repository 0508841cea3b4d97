"""Phase-drift correction over coherent groups of chirps (000 sec. III, eqs. 3-8).

000: a constant range rate makes the phase of a target's range bin advance by
``omega = 2 pi v T_h / (lambda / 2)`` per chirp (eq. 3, written for the round trip; the
paper's ``2 pi v_r T_c / lambda_0`` is the one-way form), aliased into ``[-pi, pi)``.
``L`` evenly spaced hypotheses ``2 pi l / L`` (eq. 5) leave a residual of at most ``pi / L``
per chirp (eqs. 6-7), so ``N`` chirps stay within ``theta_t`` of each other when
``L >= pi (N - 1) / theta_t`` (eq. 8). Each hypothesis corrects and coherently sums groups
of ``N`` chirps; the ``M / N`` groups are summed noncoherently. Applying all ``L``
hypotheses to a group of ``N`` chirps is a zero-padded ``L``-point FFT over the group.

For accelerating targets (the issue's extension of 000) the groups' hypotheses follow an
acceleration: group ``g`` at time ``t_g`` uses the rate ``v + a (t_g - t_ref)``, and its
range bin follows ``rho(t_g)`` (range-bin shifting, 001 sec. VII-A), so one (v, a)
hypothesis is a noncoherent sum along a parabola through the group maps. Within a group
the acceleration and migration are kept below the coherence tolerance by the choice of
``N`` (:func:`group_length`).

Axis order: range-time data ``(n_chirps, n_range)``; group maps ``(group, hypothesis, range)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft
from numpy.lib.stride_tricks import as_strided

from radar.parallel import blocks, n_workers, parallel_map
from radar.profile import SPEED_OF_LIGHT, RadarProfile
from radar.selection import FOLD_BANDS, banded_cells, spread_cells, spread_top

#: coarse cells per task of the fine-level re-scoring
_RESCORE_BLOCK = 64


def hypotheses_needed(n: int, theta_t: float = math.pi / 2) -> int:
    """Eq. 8: ``L >= pi (N - 1) / theta_t`` phase hypotheses for groups of ``N`` chirps."""
    return max(1, math.ceil(math.pi * (n - 1) / theta_t))


def group_spectra(range_time: np.ndarray, n: int, n_hyp: int) -> np.ndarray:
    """``|sum_c S[c, r] exp(-j 2 pi l c / L)|^2`` per group: shape (groups, L, n_range).

    ``range_time`` is ``S[c, r]`` (chirps along axis 0); the trailing chirps that do not
    fill a group are dropped.
    """
    m = range_time.shape[0] // n
    blocks = range_time[: m * n].reshape(m, n, -1)
    z = scipy.fft.fft(blocks, n=n_hyp, axis=1, workers=1)
    return z.real**2 + z.imag**2


def phase_drift_search(range_time: np.ndarray, n: int, n_hyp: int | None = None,
                       theta_t: float = math.pi / 2) -> tuple[np.ndarray, int]:
    """000's phase correction for one constant rate: best composite range spectrum.

    Returns ``(composite, l)``: the noncoherent sum over groups of the hypothesis ``l``
    whose composite spectrum has the highest peak (000 sec. III, last paragraph).
    """
    n_hyp = hypotheses_needed(n, theta_t) if n_hyp is None else n_hyp
    p = group_spectra(range_time, n, n_hyp)
    composite = p.sum(axis=0)  # (L, n_range)
    best = int(np.argmax(composite.max(axis=1)))
    return composite[best], best


def group_length(profile: RadarProfile, accel_max: float, rate_max: float) -> int:
    """Largest power-of-two group (chirps) within the coherence tolerances.

    Quadratic phase over a group ``pi a T_g^2 / (2 lambda) <= pi / 2`` (the eq. 7
    tolerance ``theta_t = pi / 2``) and migration ``rate_max T_g <= range_bin``.
    """
    t_phase = math.sqrt(profile.wavelength / max(accel_max, 1e-9))
    t_mig = profile.range_bin / max(rate_max, 1e-9)
    n = max(4, int(min(t_phase, t_mig) / profile.chirp_interval))
    n = 1 << (n.bit_length() - 1)
    return int(min(n, profile.chirps_per_dwell // 4))


def accel_step(profile: RadarProfile, n: int) -> float:
    """Fine acceleration grid of :func:`accel_search` for groups of ``n`` chirps: a rate
    drift of one fine hypothesis spacing (``rate_span / 2n``) over half the dwell."""
    return profile.rate_span / (2 * n) / (profile.dwell_time / 2)


@dataclass(frozen=True)
class AccelGrid:
    """The sizes of one :func:`accel_search`: its grids, the range columns it scores and the
    cells it keeps, so that its cost is known before it runs (:meth:`cells`, :meth:`bytes`).

    ``n`` chirps per group, ``groups`` of them; ``rates`` and ``accels`` the coarse grid
    (steps ``dv = rate_span / n`` and ``da = dv / (T / 2)``); range columns ``col0..col1``
    (the cue's window and a bin either side); ``pad`` range bins of padding for the widest
    track; ``keep`` coarse cells kept per acceleration.
    """

    profile: RadarProfile
    rate_window: tuple[float, float]
    accel_max: float
    n: int
    groups: int
    rates: np.ndarray
    accels: np.ndarray
    col0: int
    col1: int
    pad: int
    keep: int
    n_best: int

    @classmethod
    def of(cls, profile: RadarProfile, rate_window: tuple[float, float], accel_max: float,
           range_window: tuple[float, float], n_best: int, n: int | None = None,
           keep: int | None = None) -> AccelGrid:
        """The grid :func:`accel_search` uses; ``n`` (group length) and ``keep`` default to
        :func:`group_length` and ``6 n_best`` (a coarser search passes smaller ones)."""
        n_s = profile.samples_per_chirp
        rate_max = 0.5 * (rate_window[1] - rate_window[0]) + accel_max * profile.dwell_time / 2
        n = group_length(profile, accel_max, rate_max) if n is None else int(n)
        span, dr = profile.rate_span, profile.range_bin
        dv = span / n  # coarse rate step: one group Doppler cell
        da = dv / (profile.dwell_time / 2)
        accels = np.arange(-accel_max, accel_max + da / 2, da) if accel_max > 0 else np.zeros(1)
        lo, hi = rate_window
        rates = np.arange(math.floor(lo / dv), math.ceil(hi / dv) + 1) * dv
        half_t = profile.dwell_time / 2
        v_abs = max(abs(lo), abs(hi)) + accel_max * half_t
        doppler_shift = profile.f0 / profile.chirp_slope  # beat-frequency range per m/s
        # range padding for the widest track: the rate grids overhang the window by up to
        # 1.5 dv (a grid step and the fine level's half step); 2 dv is kept
        pad = int(math.ceil(((rate_max + 2 * dv) * half_t + accel_max * half_t**2 / 2
                             + (v_abs + 2 * dv) * doppler_shift) / dr)) + 2
        r_axis = np.arange(n_s) * dr
        inside = np.nonzero((r_axis >= range_window[0] - dr) & (r_axis <= range_window[1] + dr))[0]
        col0, col1 = (int(inside[0]), int(inside[-1]) + 1) if inside.size else (0, 0)
        # coarse cells per acceleration: the straddle loss of the plain N-point grid (up to
        # 3.9 dB) is recovered on the fine level
        keep = 6 * n_best if keep is None else int(keep)
        keep = max(1, min(keep, rates.size * max(col1 - col0, 1)))
        return cls(profile, tuple(rate_window), accel_max, n,
                   profile.chirps_per_dwell // n, rates, accels, col0, col1, pad, keep, n_best)

    @property
    def width(self) -> int:
        return self.profile.samples_per_chirp + 2 * self.pad

    @property
    def kept(self) -> int:
        """Coarse cells re-scored on the fine level."""
        return self.keep * self.accels.size

    def cells(self) -> float:
        """Terms summed: every coarse (rate, acceleration, range) cell over every group, and
        27 fine offsets of every kept cell over every group."""
        coarse = self.accels.size * self.rates.size * (self.col1 - self.col0)
        return float(self.groups * (coarse + 27 * self.kept))

    def bytes(self, workers: int) -> float:
        """Peak working memory (bytes), an upper bound: the ramped beam and its range spectra,
        the group spectra (complex while formed, then fine and coarse power, both padded),
        the coarse sums of ``workers`` accelerations at once, and the kept cells' grids."""
        n_c, n_s = self.profile.chirps_per_dwell, self.profile.samples_per_chirp
        cols = self.col1 - self.col0
        spectra = 8.0 * n_c * n_s * (2 + 2 + 3)  # ramp, beam copy, spectra, groups (complex)
        power = 4.0 * n_c * (2 * n_s + n_s + 2 * self.width + self.width)
        per_accel = self.rates.size * (4.0 * 2 * cols + 8.0 * cols)  # sums, gather, argpartition
        kept = 400.0 * self.kept + _RESCORE_BLOCK * 27 * self.groups * 32.0
        return spectra + power + n_workers(workers) * per_accel + kept


def accel_search(x: np.ndarray, grid: AccelGrid, t_ref: float, workers: int | None = None,
                 contrast: bool = False):
    """Best (range, rate, acceleration) cells of the grouped noncoherent search on ``grid``.

    Two levels: every (rate, acceleration) hypothesis on the coarse grid of the plain
    ``N``-point group spectra (``grid.keep`` cells kept per acceleration, in the grid's
    range columns), then each kept cell re-scored on the fine grid of the eq. 8 spectra
    (``L = 2N``, half the rate and acceleration steps, a range bin either side); the best
    ``n_best`` per acceleration are returned. Returns ``((range_m, rate_mps, accel_mps2,
    value), N, groups)`` with ``value`` normalised by the noise so that it averages
    ``groups`` on noise. The cells kept per acceleration and returned are shared among
    range blocks (:mod:`radar.selection`: the ground's near ranges would take
    them all). With ``contrast`` (a dwell with the ground's locus) the coarse level keeps
    each band of ``n / FOLD_BANDS`` rates' best rate per range bin, ranked by its contrast in
    range (:func:`radar.selection.banded_cells`), and ``value`` is the fine score over that
    coarse reference level: the coarse Doppler cells of a group gather eight times the
    ground of daa24's full dwell, and by value the ground took every cell of a 29 dB
    hovering drone 1 m/s beside its ridge (ground-acceptance).
    """
    profile, rate_window, accel_max = grid.profile, grid.rate_window, grid.accel_max
    n_best = grid.n_best
    n_c, n_s = x.shape
    # the window's centre rate migrates the target the most: remove that migration
    # coherently (a per-chirp fast-time ramp moves every range bin, phase intact), so groups
    # and range-bin shifts only handle the residual rate
    v_ref = 0.5 * (rate_window[0] + rate_window[1])
    t_c = (np.arange(n_c) - n_c // 2) * profile.chirp_interval  # chirp times about t_ref
    if v_ref != 0.0:
        shift_hz = 2 * profile.chirp_slope * v_ref * t_c / SPEED_OF_LIGHT
        ramp = np.exp(-2j * np.pi * np.outer(shift_hz, np.arange(n_s) * profile.sample_interval))
        x = x * ramp.astype(np.complex64)
        del ramp
    n = grid.n
    spec = scipy.fft.fft(x, axis=-1, workers=n_workers(workers))  # range spectra (chirp, bin)
    # eq. 8 asks for L >= 2 (N - 1) hypotheses; L = 2N also makes the even bins the plain
    # N-point group FFT, which the coarse level uses
    fine = group_spectra(spec, n, 2 * n)  # (G, 2N, n_s)
    del spec
    g = fine.shape[0]
    # unit-mean noise per cell (a near-empty beam, whose median is 0, by its mean instead)
    level = float(np.median(fine)) / math.log(2)
    fine /= level if level > 0 else max(float(np.mean(fine)), 1e-30)
    n_fine = fine.shape[1]
    coarse = np.ascontiguousarray(fine[:, ::2])  # the plain N-point group FFT
    span, dr = profile.rate_span, profile.range_bin
    s_g = (np.arange(g) * n + (n - 1) / 2) * profile.chirp_interval + (
        t_ref - profile.chirps_per_dwell // 2 * profile.chirp_interval) - t_ref
    dv = span / n
    da = dv / (profile.dwell_time / 2)
    accels, rates = grid.accels, grid.rates
    doppler_shift = profile.f0 / profile.chirp_slope  # beat-frequency range per m/s
    pad, width = grid.pad, grid.width
    c0, cols = grid.col0, grid.col1 - grid.col0

    def track(v, a, n_hyp):
        """Doppler bin and padded range index of every group for rates v, accels a."""
        v_g = v[..., None] + a[..., None] * s_g
        l_g = np.rint(v_g / span * n_hyp).astype(np.int64) % n_hyp
        shift = np.rint(((v[..., None] - v_ref) * s_g + a[..., None] * s_g**2 / 2
                         + v_g * doppler_shift) / dr).astype(np.int64) + pad
        return l_g, shift

    padded = np.zeros((g, n, width), np.float32)
    padded[:, :, pad:pad + n_s] = coarse
    flat = padded.reshape(-1)
    # rows[i] = flat[i : i + cols] for any start i: one gather copies a shifted range slice
    # of the columns inside the cue's range window
    rows = as_strided(flat, shape=(flat.size - cols + 1, cols),
                      strides=(flat.itemsize, flat.itemsize))
    group_base = (np.arange(g) * n)[None, :]
    keep = grid.keep

    def one_accel(a: float):
        l_g, shift = track(rates, np.full(rates.size, a), n)
        start = (group_base + l_g) * width + shift + c0  # (n_v, G)
        acc = np.zeros((rates.size, cols), np.float32)
        for gi in range(g):
            acc += rows[start[:, gi]]
        if contrast:
            vi, ri, level = banded_cells(acc, max(1, n // FOLD_BANDS), keep)
        else:
            vi, ri = spread_cells(acc, keep)
            level = np.ones(vi.size)
        return rates[vi], np.full(vi.size, a), ri + c0, level

    v1, a1, r1, lv = (np.concatenate(c) for c in zip(*parallel_map(one_accel, accels, workers),
                                                     strict=True))
    # fine level: half steps in rate and acceleration and a bin either side in range (a
    # coarse cell can straddle), on the eq. 8 spectra, padded in range like the coarse ones
    # (a track off the spectrum reads zeros); the track is the same for the range offsets
    off_v, off_a = (o.ravel() for o in np.meshgrid([-0.5, 0.0, 0.5], [-0.5, 0.0, 0.5],
                                                    indexing="ij"))
    off_r = np.array([-1, 0, 1])
    v2 = v1[:, None] + off_v * dv  # (K, 9)
    a2 = np.clip(a1[:, None] + off_a * da, -accel_max, accel_max)
    fine_flat = np.zeros((g, n_fine, width), np.float32)
    fine_flat[:, :, pad:pad + n_s] = fine
    fine_flat = fine_flat.reshape(-1)
    del fine
    vals = np.empty((v2.shape[0], off_v.size, off_r.size), np.float32)

    def rescore(i: slice) -> None:
        l_g, shift = track(v2[i], a2[i], n_fine)  # (k', 9, G)
        # inside the padded rows: r1 + off_r is in [-1, n_s], shift in [2, 2 pad - 2]
        pos = shift[:, :, None, :] + (r1[i, None, None, None] + off_r[:, None])  # (k', 9, 3, G)
        pos += ((np.arange(g) * n_fine + l_g) * width)[:, :, None, :]
        vals[i] = fine_flat[pos].sum(-1)

    parallel_map(rescore, blocks(v2.shape[0], _RESCORE_BLOCK), workers)
    vals = vals.reshape(v2.shape[0], -1)  # (K, 27): rate, acceleration, range offset
    best = np.argmax(vals, axis=1)
    k = np.arange(v2.shape[0])
    bv, br = np.divmod(best, off_r.size)
    out = (np.clip(r1 + off_r[br], 0, n_s - 1) * dr, v2[k, bv], a2[k, bv],
           vals[k, best].astype(float) / np.where(lv > 0, lv, np.inf))
    top = spread_top(out[0], out[3], n_best * accels.size, (c0 * dr, (c0 + cols) * dr))
    return tuple(c[top] for c in out), n, g
