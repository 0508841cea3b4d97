"""The detectors of 001 sec. VII, after range-bin-shifting RBM mitigation (sec. VII-A).

Range-bin shifting (VII-A): for each motion hypothesis, chirp ``c``'s range spectrum is
shifted by the whole number of bins the hypothesis moves the target, so that the target's
energy lines up in one bin. Whole-bin shifts change the bin in which the target sits, and
with it the phase of the DFT kernel, so the slow-time phase jumps where the shift steps:
this is the paper's method and its limit (our keystone keeps the phase,
:mod:`radar.keystone`). Per range bin the aligned slow-time sequence ``z[c]`` goes to one of

* ``fft`` (VII-B): ``max_k |FFT(z)|^2``, the ML detector for ``M_p = 1``;
* ``dpt`` (VII-D, Peleg & Friedlander): the discrete polynomial-phase transform of the
  cue's motion order, order 2 ``max_f |FFT(z[n] z*[n - tau])|`` (its peak is the chirp
  rate) when an acceleration is allowed, order 1 (the zero-padded FFT) otherwise;
* ``noncoherent`` (VII-E): ``sum_c |z[c]|^2``;
* ``entropy`` (VII-F): Shannon entropy of the normalised power spectrum of ``z`` (lower
  means a signal); we report its deficit below the noise-only mean.

The hypotheses cover the cue's rate (and acceleration) window with a migration error of at
most half a bin over the dwell. Each detector's statistic over all (hypothesis, range) cells
is referred to its noise-only distribution: exponential cells for ``fft`` (and for ``dpt``,
normalised by its median cell), gamma for ``noncoherent``, and for ``entropy`` a robust
normal fit to the cells themselves (median and MAD); tests/test_detectors.py checks the
false-alarm rates by Monte Carlo.

Axis order: range-time data ``(n_chirps, n_range)``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.fft
from scipy import special, stats

from radar.profile import RadarProfile
from radar.types import RangeFix, ValidCue

PAPER_METHODS = ("fft", "dpt", "noncoherent", "entropy")


def range_time(x: np.ndarray) -> np.ndarray:
    """Range spectra of every chirp: ``S[c, r] = FFT_s x[c, s]`` (001 sec. VII)."""
    return scipy.fft.fft(x, axis=-1, workers=1)


def bin_shifts(profile: RadarProfile, rate: float, accel: float, t_ref: float) -> np.ndarray:
    """Whole-bin shift of every chirp for one (rate, acceleration) hypothesis (VII-A).

    Includes the beat-frequency (Doppler) offset of the instantaneous rate, 000 eq. 1.
    """
    t = np.arange(profile.chirps_per_dwell) * profile.chirp_interval - t_ref
    drho = rate * t + accel * t**2 / 2
    coupling = (rate + accel * t) * profile.f0 / profile.chirp_slope
    return np.rint((drho + coupling) / profile.range_bin).astype(np.int64)


def shift_align(spec: np.ndarray, shifts: np.ndarray) -> np.ndarray:
    """``S_i[c, r] = S[c, r + shift_c]`` (circular in range), aligned range-time data."""
    n_c, n_r = spec.shape
    idx = (np.arange(n_r)[None, :] + shifts[:, None]) % n_r
    return np.take_along_axis(spec, idx, axis=1)


def hypotheses(profile: RadarProfile, rate_window: tuple[float, float], accel_max: float):
    """(rate, accel) pairs with at most half a bin of migration error over the dwell."""
    half_t = profile.dwell_time / 2
    dv = profile.range_bin / half_t  # a rate error of dv / 2 moves the ends by bin / 2
    rates = np.arange(rate_window[0], rate_window[1] + dv / 2, dv)
    if accel_max > 0:
        da = 2 * profile.range_bin / half_t**2  # da / 2 moves the ends by bin / 2
        accels = np.arange(-accel_max, accel_max + da / 2, da)
    else:
        accels = np.zeros(1)
    rr, aa = np.meshgrid(rates, accels, indexing="ij")
    return rr.ravel(), aa.ravel()


# ---- per-bin slow-time statistics: z is (n_chirps, n_range) -------------------------------
def stat_fft(z: np.ndarray, pad: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``max_k |FFT_c z|^2`` per range bin and its Doppler bin (on a ``pad``x grid)."""
    p = np.abs(scipy.fft.fft(z, n=pad * z.shape[0], axis=0, workers=1)) ** 2
    k = np.argmax(p, axis=0)
    return np.take_along_axis(p, k[None], axis=0)[0], k


def stat_noncoherent(z: np.ndarray) -> np.ndarray:
    return np.sum(z.real**2 + z.imag**2, axis=0)


def stat_entropy(z: np.ndarray) -> np.ndarray:
    """Spectral entropy (nats) of each column's power spectrum (VII-F steps 1-3)."""
    p = np.abs(scipy.fft.fft(z, axis=0, workers=1)) ** 2
    p /= p.sum(axis=0, keepdims=True)
    return -np.sum(special.xlogy(p, p), axis=0)


def stat_dpt(z: np.ndarray, order: int = 2, pad: int = 2) -> np.ndarray:
    """Order-``M`` DPT (Peleg & Friedlander): ``DP_1 = z``, ``DP_m[n] = DP_{m-1}[n]
    conj(DP_{m-1}[n - tau])`` with ``tau = N / M``, then ``max_f |FFT(DP_M)|^2`` on a
    ``pad``-times zero-padded grid, over the median power of all its cells (so that on
    noise each cell is ~ unit exponential). Order 1 is the zero-padded slow-time FFT, the
    001 Fig. 2 statement that FFT and DPT are equivalent for ``M_p = 1``."""
    n = z.shape[0]
    tau = n // order
    y = z
    for _ in range(order - 1):
        y = y[tau:] * np.conj(y[:-tau])
    p = np.abs(scipy.fft.fft(y, n=pad * n, axis=0, workers=1)) ** 2
    return p.max(axis=0) / (np.median(p) / math.log(2))


def entropy_noise_mean(n: int) -> float:
    """Mean spectral entropy of white noise: the PMF is Dirichlet(1, ..., 1), whose entropy
    has mean ``psi(n + 1) - psi(2)`` (nats)."""
    return float(special.digamma(n + 1) - special.digamma(2))


def estimate(method: str, x: np.ndarray, profile: RadarProfile, vc: ValidCue, t_ref: float,
             noise: float, pfa: float) -> RangeFix:
    """Range fix by one of the paper's detectors (``fft``, ``dpt``, ``noncoherent``,
    ``entropy``)."""
    spec = range_time(x)
    n_c, n_r = spec.shape
    rates, accels = hypotheses(profile, vc.rate_window, vc.accel_max)
    ranges = np.arange(n_r) * profile.range_bin
    inside = (ranges >= vc.range_window[0]) & (ranges <= vc.range_window[1])
    best = (-math.inf, 0, 0, 0)  # (score, hypothesis, bin, doppler bin)
    scores = []
    for i, (v, a) in enumerate(zip(rates, accels, strict=True)):
        z = shift_align(spec, bin_shifts(profile, v, a, t_ref))
        k = np.zeros(n_r, int)
        if method == "fft":
            s, k = stat_fft(z)
            s = s / (noise * n_c * n_r)
        elif method == "noncoherent":
            s = stat_noncoherent(z) / (noise * n_r)
        elif method == "entropy":
            s = entropy_noise_mean(n_c) - stat_entropy(z)
        else:  # the order of the motion the cue allows: 1 without acceleration, else 2
            s = stat_dpt(z, order=1 if vc.accel_max == 0 else 2)
        s = np.where(inside, s, -np.inf)
        scores.append(s[inside])
        j = int(np.argmax(s))
        if s[j] > best[0]:
            best = (float(s[j]), i, j, int(k[j]))
    score, i, j, k = best
    cells = float(sum(len(s) for s in scores))
    if method in ("fft", "dpt"):
        n_eff = cells * n_c  # every Doppler (or chirp-rate) bin of every hypothesis and range
        thr = -math.log(-math.expm1(math.log1p(-pfa) / n_eff))
        snr = max(score - 1.0, 1e-3)
    elif method == "noncoherent":
        thr = float(stats.gamma.isf(pfa / cells, n_c))
        snr = max(score - n_c, 1e-3)  # energy above the noise, in per-chirp noise units
    else:  # entropy: a robust normal fit to the deficits of all cells
        allv = np.concatenate(scores)
        med = float(np.median(allv))
        mad = float(np.median(np.abs(allv - med))) * 1.4826 or 1.0
        thr = med + mad * float(stats.norm.isf(pfa / cells))
        snr = max((score - med) / mad, 1e-3)
    v, a = float(rates[i]), float(accels[i])
    if method == "fft":
        # the Doppler bin refines the rate within the fold of the RBM hypothesis
        nu = k / n_c
        nu = nu - round(nu - v / profile.rate_span)
        v = nu * profile.rate_span
    # the aligned bin is the range at t_ref up to the rounding of the hypothesis' beat offset
    beat_off = float(rates[i]) * profile.f0 / profile.chirp_slope / profile.range_bin
    rho = ranges[j] + (round(beat_off) - beat_off) * profile.range_bin
    return RangeFix(bool(score > thr), float(rho), v, t_ref, 10 * math.log10(snr),
                    profile.range_bin / math.sqrt(12), profile.range_bin / profile.dwell_time,
                    f"{method}+shift", accel=a,
                    threshold_db=10 * math.log10(thr) if thr > 0 else -math.inf)
