"""Camera-cued long-dwell range estimation (papers 000 and 001): ``estimate_range``.

The pipeline for one dwell, every stage on the raw cube:

1. **Cued beam** (000 sec. III-A, eq. 10): maximum-ratio combination toward the cue, with
   calibration gains when given (:mod:`radar.beamform`).
2. **Noise floor** from the data: the median of range-spectrum power over a few chirps
   (robust to targets, spurs and clutter, which are sparse in range).
3. **Search** over the motion prior, chosen by the cue (``auto``):

   * nearly constant rate (``accel_max`` small by the Lagrange bound, 001 eq. 21): the
     keystone transform with Doppler folds (:mod:`radar.keystone`), fully coherent over the
     dwell, one gather and one FFT per fold; for wide rate windows a leading fraction of
     each chirp is used so the search fits its budget, and the full data is used after;
   * accelerating targets: coherent groups of chirps with L phase hypotheses each (000
     eqs. 3-8), the groups' rates following an acceleration hypothesis and their range
     bins following the trajectory (001 sec. VII-A), combined noncoherently
     (:mod:`radar.groups`).

4. **ML refinement** (001 sec. V) of the best candidates with the polynomial or PCA motion
   model on all the data (:mod:`radar.ml`), quantised by the coherence bound (eq. 17).
5. **Detection**: the refined statistic is a unit exponential on noise for a fixed
   hypothesis; its maximum over the search is fitted by a Gumbel law whose location is
   ``ln(cells)`` plus an offset (``NULL_FITS``, Monte Carlo), ``cells`` being the
   independent range x rate (x acceleration) cells of the cue's windows. The threshold is
   that law's ``1 - pfa`` quantile, ``pfa`` being the false-alarm probability *per dwell*
   (default 1 %).
   ``range_std`` and ``range_rate_std`` are the Cramer-Rao bounds of a tone's frequency in
   fast and slow time at the measured SNR.

The paper's own detectors (slow-time FFT after range-bin shifting, DPT, noncoherent
integration, spectral entropy) are selectable methods for comparison (:mod:`radar.detectors`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.fft

from radar import detectors, groups, keystone
from radar.beamform import beam_weights, beamform
from radar.ml import ChirpModel, ChirpSpectra, MatchedFilter
from radar.motion import (
    MotionBasis,
    ncv_eigenvalue,
    pca_coefficient_bound,
    pca_components,
    polynomial_order,
)
from radar.parallel import blas_single_threaded, blocks, parallel_map
from radar.profile import SPEED_OF_LIGHT, RadarProfile
from radar.types import Calibration, Cue, RangeFix, ValidCue

METHODS = ("auto", "keystone", "groups", "ml-pca", "fft", "dpt", "noncoherent", "entropy")


#: coherent stage-1 cells at which ``RangeSettings.candidates`` applies in full (the 001
#: Fig. 3 window, +-5.8 m/s, has 1.8e7; +-50 m/s 1.4e8; track-cued windows 1e5-1e6)
CANDIDATE_CELLS = 1e7


@dataclass(frozen=True)
class RangeSettings:
    """Tuning of :func:`estimate_range`; every field has a documented default.

    pfa : false-alarm probability per dwell (noise-only cube reported as detected).
    search_cells : stage-1 budget in range x rate cells; a wider search uses a leading
        fraction of each chirp (never less than ``min_fraction``).
    candidates : stage-1 cells screened on all the data in a search of ``CANDIDATE_CELLS``
        coherent cells or more, fewer in proportion for smaller searches (never fewer than
        ``fan_candidates``). Stage 1 loses up to 3.9 dB each to range and rate straddle; at
        the UAM demand's 17 dB (+-50 m/s, 1.4e8 cells) a straddling true cell ranked up to
        about 340th: 96 candidates missed 4 of 32 such dwells, 384 one (constant velocity
        at 16 dB, +-5.8 m/s: 3 and 1).
    fan_candidates : the best screened candidates whose first PCA mode is searched over its
        eq. 26 box.
    doppler_oversample : Q of the keystone's slow-time spectra.
    jerk_max_mps3 : bound on ``|rho'''|`` for the Lagrange model-order rule (eq. 21).
    coherence_min : C_min of the quantisation rule (eq. 17).
    pca_accel_noise : q (m^2/s^3) of the NCV model behind ``ml-pca`` (eqs. 25-27).
    pca_eps_b : probability that the PCA coefficients leave their eq. 26 box; the first
        mode is searched over that box, the others refined locally.
    grid_rows : largest direct ML grid (range x rate x acceleration points, each scanned
        in rate by an FFT) searched as is, for track-cued dwells; wider cues use the
        keystone or grouped searches.
    workers : threads for independent folds and groups (None: all cores; 1: serial).
    null_fits : per-search ``(offset, scale)`` of the noise-maximum law, overriding
        ``NULL_FITS`` (fit them for a new profile with ``sim.campaign.calibrate_null``).
    """

    pfa: float = 1e-2
    search_cells: float = 200e6
    min_fraction: float = 0.4
    candidates: int = 384
    fan_candidates: int = 96
    doppler_oversample: int = 4
    jerk_max_mps3: float = 0.0
    coherence_min: float = 0.5
    pca_accel_noise: float = 1e-4
    pca_eps_b: float = 0.01
    grid_rows: int = 3000
    workers: int | None = None
    null_fits: dict | None = None

    def __post_init__(self) -> None:
        if not 0 < self.pfa < 1:
            raise ValueError(f"RangeSettings.pfa must be in (0, 1), got {self.pfa}")
        if not 0 < self.min_fraction <= 1:
            raise ValueError("RangeSettings.min_fraction must be in (0, 1]")
        if min(self.candidates, self.fan_candidates, self.doppler_oversample) < 1:
            raise ValueError("RangeSettings.candidates, fan_candidates and doppler_oversample "
                             "must be >= 1")


# ---- input checks -------------------------------------------------------------------
def check_cube(cube, profile: RadarProfile) -> None:
    """Raise ValueError naming the problem with a cube (CONTRACT.md 2-3)."""
    if not isinstance(cube, np.ndarray):
        raise ValueError(f"cube must be a numpy array, got {type(cube).__name__}")
    if cube.dtype != np.complex64:
        raise ValueError(f"cube must be complex64, got {cube.dtype}")
    if cube.ndim != 3:
        raise ValueError(f"cube must have rank 3 (n_rx, n_chirps, n_samples), got shape "
                         f"{cube.shape}")
    if cube.shape != profile.cube_shape:
        raise ValueError(f"cube shape {cube.shape} does not match the profile "
                         f"{profile.cube_shape}")


def _beam(cube, profile, vc: ValidCue, calibration: Calibration | None,
          workers: int | None) -> np.ndarray:
    with np.errstate(invalid="ignore", over="ignore"):
        x = beamform(cube, beam_weights(profile, vc.u, calibration, vc.nulls), workers)
        total = x.sum()
    if not np.isfinite(total):
        raise ValueError("cube contains non-finite values (NaN or Inf)")
    return x


def noise_floor(x: np.ndarray, n_chirps: int = 64) -> float:
    """Per-sample noise power of a beam from the median range-spectrum power of a few chirps."""
    rows = x[:: max(1, x.shape[0] // n_chirps)]
    spec = scipy.fft.fft(rows, axis=-1, workers=1)
    p = spec.real**2 + spec.imag**2
    return float(np.median(p) / math.log(2) / x.shape[1])


# ---- helpers shared by the search paths ----------------------------------------------
@dataclass(frozen=True)
class Geometry:
    """Times and scales of one dwell."""

    profile: RadarProfile
    t_ref: float
    duration: float

    @classmethod
    def of(cls, profile: RadarProfile) -> Geometry:
        tau_mid = (profile.samples_per_chirp - 1) / 2 * profile.sample_interval
        t_ref = profile.chirps_per_dwell // 2 * profile.chirp_interval + tau_mid
        return cls(profile, t_ref, profile.dwell_time)


def _crlb(profile: RadarProfile, snr: float) -> tuple[float, float]:
    """CRLB of range and rate for a tone at output SNR ``snr`` (linear).

    Frequency of a tone over N samples: var(omega) = 6 / (SNR N^2) (N >> 1). In fast time
    that is range, ``sigma = sqrt(6) / (2 pi sqrt(SNR)) * range_bin``; in slow time, rate,
    ``sigma = sqrt(6) / (2 pi sqrt(SNR)) * doppler_bin``.
    """
    k = math.sqrt(6.0) / (2 * math.pi * math.sqrt(max(snr, 1e-3)))
    return k * profile.range_bin, k * profile.doppler_bin


def _grid_candidates(profile: RadarProfile, vc: ValidCue, g: Geometry,
                     settings: RangeSettings):
    """The direct ML search of 001 sec. V on a grid quantised by eq. 17, if small.

    Range at half-bin steps; rate at steps short enough that the migration error over half
    the dwell stays under a quarter bin (and within a fold), each point's rate scanned
    +-half a step by the screen's DFT; acceleration at the eq. 17 step of ``alpha_2``.
    Returns ``(candidates, cell)`` or None when the grid has more than ``settings.grid_rows``
    points.
    """
    half_t = g.duration / 2
    dr = profile.range_bin / 2
    dv = min(profile.rate_span / 2, profile.range_bin / 2 / half_t)
    basis = MotionBasis("poly", 2, g.t_ref, g.duration)
    da = 2 * 2 * basis.quantisation(profile.f0, settings.coherence_min)[2]  # step of a
    (r0, r1), (v0, v1) = vc.range_window, vc.rate_window
    nr = int(math.ceil((r1 - r0) / dr)) + 1
    nv = int(math.ceil((v1 - v0) / dv)) + 1
    na = int(math.ceil(2 * vc.accel_max / da)) + 1 if vc.accel_max > 0 else 1
    if nr * nv * na > settings.grid_rows:
        return None
    rr = np.linspace(r0, r1, nr)
    vv = np.linspace(v0, v1, nv) if nv > 1 else np.array([0.5 * (v0 + v1)])
    aa = np.linspace(-vc.accel_max, vc.accel_max, na) if na > 1 else np.zeros(1)
    R, V, A = np.meshgrid(rr, vv, aa, indexing="ij")
    cand = Candidates(R.ravel(), V.ravel(), A.ravel(), np.zeros(R.size))
    return cand, Cell(dr / 2, (v1 - v0) / (2 * max(nv - 1, 1)) + profile.doppler_bin,
                      vc.accel_max / max(na - 1, 1) if na > 1 else 0.0)


#: Gumbel fits of the refined statistic's maximum over noise-only dwells, per search:
#: location ``ln(cells) + offset`` and ``scale``. Fitted to 64 radarlog77 noise dwells each
#: with ``sim.campaign.calibrate_null`` (keystone + 384 screened candidates + PCA
#: refinement at +-5.8 and +-50 m/s: offsets 3.56 and 3.34, scales 1.41 and 1.45, pooled to
#: 3.45 and 1.43; groups at +-2.9 m/s, |a| <= 2.8: -0.71, 1.60). The refinement's local
#: maximisation (over the PCA coefficients too) makes a cell worth more than one
#: exponential; a grouped search visits fewer independent acceleration cells than the eq.
#: 17 count. tests/test_range_estimation.py re-checks the false-alarm rate.
NULL_FITS = {"keystone": (3.45, 1.43), "groups": (-0.7, 1.6), "grid": (1.6, 1.37)}


def _threshold(cells: float, pfa: float, search: str, fits: dict | None = None) -> float:
    """``T`` with ``P(max > T) = pfa`` for the fitted Gumbel of ``search`` over ``cells``."""
    offset, scale = (fits or {}).get(search, NULL_FITS[search])
    return math.log(max(cells, 1.0)) + offset + scale * -math.log(-math.log1p(-pfa))


def _cells(profile: RadarProfile, vc: ValidCue, n_accel: float) -> float:
    """Independent range x rate (x acceleration) cells of the cue's windows."""
    n_range = (vc.range_window[1] - vc.range_window[0]) / profile.range_bin
    n_rate = (vc.rate_window[1] - vc.rate_window[0]) / profile.doppler_bin
    return max(n_range, 1.0) * max(n_rate, 1.0) * max(n_accel, 1.0)


def accel_cells(profile: RadarProfile, vc: ValidCue, settings: RangeSettings) -> float:
    """Acceleration cells of the prior at the coherence quantisation (eq. 17)."""
    if vc.accel_max == 0:
        return 1.0
    g = Geometry.of(profile)
    step = 2 * MotionBasis("poly", 2, g.t_ref, g.duration).quantisation(
        profile.f0, settings.coherence_min)[2]
    return 1.0 + 2 * vc.accel_max / 2 / step  # alpha_2 = a / 2


def model_order(profile: RadarProfile, vc: ValidCue, settings: RangeSettings) -> int:
    """Polynomial order by the Lagrange bound (eqs. 21-22) against a phase-level tolerance.

    The ML search needs the model within a quarter wavelength of round-trip phase,
    ``delta_max = lambda / 16`` of range (pi/4 of phase), so ``M_p = 1`` only for
    ``accel_max <= lambda / (2 T_m^2)``-ish; otherwise 2, or 3 when the jerk bound asks.
    """
    bounds = {2: vc.accel_max, 3: settings.jerk_max_mps3 if vc.accel_max > 0 else 0.0}
    return polynomial_order(bounds, profile.dwell_time, profile.wavelength / 16, max_order=3)


# ---- stage 1: candidates --------------------------------------------------------------
@dataclass
class Candidates:
    """Stage-1 cells as physical hypotheses at ``t_ref``: range, rate, acceleration, value."""

    range_m: np.ndarray
    rate_mps: np.ndarray
    accel_mps2: np.ndarray
    value: np.ndarray

    def top(self, k: int) -> Candidates:
        o = np.argsort(self.value)[::-1][:k]
        return Candidates(self.range_m[o], self.rate_mps[o], self.accel_mps2[o], self.value[o])


@dataclass(frozen=True)
class Cell:
    """Half-widths of a stage-1 cell about its candidate: what the screen must cover.

    ``mode`` is the eq. 26 box of the first PCA coefficient when that basis is used.
    """

    range_m: float
    rate_mps: float
    accel_mps2: float = 0.0
    mode: float = 0.0


def keystone_folds(profile: RadarProfile, rate_window) -> tuple[float, float, range]:
    """Rates the keystone search covers (the window and two Doppler bins more) and its folds."""
    margin = 2 * profile.doppler_bin
    lo, hi = rate_window[0] - margin, rate_window[1] + margin
    return lo, hi, range(int(keystone.fold_index(lo, profile)),
                         int(keystone.fold_index(hi, profile)) + 1)


def _keystone_candidates(x, profile: RadarProfile, vc: ValidCue, g: Geometry,
                         settings: RangeSettings) -> tuple[Candidates, int]:
    n_c, n_s = x.shape
    lo, hi, folds = keystone_folds(profile, vc.rate_window)
    n_range_full = n_s * (vc.range_window[1] - vc.range_window[0]) / profile.max_range
    cells = len(folds) * n_c * max(n_range_full, 1.0)
    fraction = min(1.0, max(settings.min_fraction, settings.search_cells / cells))
    # the noise cells above a given level grow with the search: so does the list
    n_keep = int(np.clip(settings.candidates * cells * fraction / CANDIDATE_CELLS,
                         settings.fan_candidates, settings.candidates))
    n_cols = scipy.fft.next_fast_len(int(round(fraction * n_s)))
    n_cols = min(n_cols, n_s)
    plan = keystone.KeystonePlan(x, profile, folds, n_cols=n_cols,
                                 oversample=settings.doppler_oversample, workers=settings.workers)
    beat_range = keystone.beat_bin_range(np.arange(n_cols), n_cols, profile)
    t_key = n_c // 2 * profile.chirp_interval  # the keystone's slow-time origin (tau = 0)
    rows = np.arange(n_c)

    def one_fold(fold: int):
        rate = keystone.rate_of_row(fold, rows, profile, n_c)
        ok = np.nonzero((rate >= lo) & (rate <= hi))[0]
        if ok.size == 0:
            return np.empty(0), np.empty(0), np.empty(0)
        fm = plan.fold_map(fold, int(ok[0]), int(ok[-1]) + 1, n_cols)
        v = keystone.rate_of_row(fold, fm.row, profile, n_c)
        rho_ref = beat_range - keystone.doppler_range_shift(v, profile) + v * (g.t_ref - t_key)
        inside = (rho_ref >= vc.range_window[0] - profile.range_bin) & (
            rho_ref <= vc.range_window[1] + profile.range_bin)
        val = fm.value
        peak = np.ones(n_cols, bool)
        peak[1:] &= val[1:] >= val[:-1]
        peak[:-1] &= val[:-1] >= val[1:]
        keep = np.nonzero(inside & peak)[0]
        best = keep[np.argsort(val[keep])[::-1][:n_keep]]
        return rho_ref[best], v[best], val[best] / (n_c * n_cols)

    ranges, rates, values = zip(*parallel_map(one_fold, folds, settings.workers), strict=True)
    cand = Candidates(np.concatenate(ranges), np.concatenate(rates),
                      np.zeros(sum(r.size for r in ranges)), np.concatenate(values))
    return cand.top(n_keep), n_cols


# ---- stage 2: refinement on all the data ------------------------------------------------
def _screen(mf: MatchedFilter, cand: Candidates, basis: MotionBasis, steps: np.ndarray,
            profile: RadarProfile, cell: Cell, fan_top: int | None = None,
            workers: int | None = 1) -> tuple[np.ndarray, np.ndarray]:
    """Each candidate at a few ranges and a fan of accelerations, rate scanned by a DFT.

    Near a hypothesis the matched filter is, to first order, a DTFT over chirps in the rate
    error and a chirp in the acceleration error (the beat frequency barely moves), so the
    per-chirp products ``y_c`` are computed once per range offset (half a range bin apart,
    covering the cell's range half-width). Their residual Doppler is
    inside the stage-1 cell, so ``y`` is summed over blocks of ``D`` chirps first (a boxcar
    whose loss at the cell edge is under 0.5 dB), dechirped for each acceleration offset
    (spaced by the eq. 17 tolerance, covering the cell's acceleration, or for the PCA basis
    the first mode's eq. 26 box if wider), and a DFT (a zero-padded FFT's bins) covers the
    cell's rate at a quarter-bin spacing. Every candidate is first screened on its own
    ``alpha_2`` (this alone removes stage 1's straddle losses); the fan then goes to all of
    them, or to the ``fan_top`` best of that first pass. The per-chirp work runs on
    ``workers`` threads over blocks of candidates. Returns the best parameter vector of
    every candidate, (K, M+1), and its screen value (K,).
    """
    order = basis.order
    n_c = profile.chirps_per_dwell
    k = len(cand.value)
    fan = order >= 2  # perturb along basis function 2 (the quadratic or first PCA mode)
    f_design = mf._design[0]
    # range offsets of one spectral bin (half a range bin): the same interpolation weights
    # at neighbouring bins; the offset's phase is a constant over the chirps (to 2e-4 cycles)
    dr = mf.spectra.bin_hz * SPEED_OF_LIGHT / (2 * profile.chirp_slope)
    n_r = int(math.ceil(cell.range_m / dr - 1e-9))
    alpha = np.repeat(seed_parameters(basis, f_design, mf.model.t_mid, cand)[:, None],
                      2 * n_r + 1, axis=1)
    alpha[:, :, 0] += np.arange(-n_r, n_r + 1) * dr
    # the fan spans the acceleration half-width, mapped onto basis function 2's scale
    t_half = profile.dwell_time / 2
    f2 = f_design[:, 2] if fan else np.zeros(n_c)
    f2_span = float(np.ptp(f2)) or 1.0
    # an acceleration error da bends the range by da t_half^2 / 2 across the dwell; along f_2
    # the same bend is d_alpha2 * ptp(f_2)
    width2 = max(cell.accel_mps2 * t_half**2 / 2 / f2_span, cell.mode) if fan else 0.0
    n_a = int(math.ceil(width2 / steps[2])) if fan else 0
    d2 = np.arange(-n_a, n_a + 1) * (steps[2] if fan else 0.0)  # offsets of alpha_2
    # residual Doppler of the cell, in cycles per chirp; block-sum by D within a quarter cycle
    nu_max = (cell.rate_mps + cell.accel_mps2 * t_half + 2 * profile.doppler_bin) / (
        profile.rate_span)
    dec = 1 << max(0, min(int(math.log2(max(0.25 / nu_max, 1.0))), int(math.log2(n_c // 64))))
    f2b = f2.reshape(-1, dec).mean(axis=1)
    # the rate cell at a quarter-bin spacing: a DFT at those few frequencies (a matrix
    # product), what a 4x zero-padded FFT would give at its bins m
    pad = 4 * n_c // dec
    half = int(math.ceil((cell.rate_mps / profile.rate_span + 1 / n_c) * pad * dec))
    m = np.arange(-half, half + 1)
    dft = np.exp(-2j * np.pi * np.outer(np.arange(n_c // dec), m) / pad).astype(np.complex64)
    # per-chirp products, block-summed, on threads over blocks of candidates; then one
    # matrix product for all of them
    y = np.empty((k, 2 * n_r + 1, n_c // dec), np.complex64)  # (K, offsets, blocks)

    def block_sums(i: slice) -> None:
        phi, beat = mf.model.phase_and_beat(alpha[i, n_r], mf._design)  # (k', n_c)
        spec = mf.spectra.spectrum(beat.T, taps=6, shifts=n_r)  # (n_c, k', offsets)
        rot = np.exp(-2j * np.pi * phi).astype(np.complex64)
        y[i] = (rot[:, None, :] * spec.transpose(1, 2, 0)).reshape(
            len(rot), 2 * n_r + 1, -1, dec).sum(axis=-1)

    parallel_map(block_sums, blocks(k, _SCREEN_BLOCK), workers)
    vals = (np.abs(y @ dft) ** 2).reshape(k, -1)
    best = np.argmax(vals, axis=1)
    value = vals[np.arange(k), best]
    off, mi = np.unravel_index(best, (2 * n_r + 1, m.size))
    ai = np.full(k, n_a)
    if n_a:
        sel = np.argsort(value)[::-1][:fan_top] if fan_top else np.arange(k)
        chirp = np.exp(-2j * np.pi * (2 * profile.f0 / SPEED_OF_LIGHT) * d2[:, None] * f2b)
        z = y[sel][:, :, None, :] * chirp.astype(np.complex64)  # (k', offsets, n_a, n_b)
        fan_vals = (np.abs(z @ dft) ** 2).reshape(sel.size, -1)
        fan_best = np.argmax(fan_vals, axis=1)
        value[sel] = fan_vals[np.arange(sel.size), fan_best]
        off[sel], ai[sel], mi[sel] = np.unravel_index(fan_best, (2 * n_r + 1, d2.size, m.size))
    out = alpha[np.arange(k), off].copy()
    out[:, 1] += m[mi] / (pad * dec) * profile.rate_span
    if fan:
        out[:, 2] += d2[ai]
    return out, value


def seed_parameters(basis: MotionBasis, f_design: np.ndarray, t: np.ndarray,
                    cand: Candidates) -> np.ndarray:
    """Basis coefficients of each candidate's trajectory ``r + v s + a s^2 / 2``, (K, M+1).

    For the polynomial basis they are read off; for the PCA basis the trajectory is
    projected onto it by least squares over the chirp times.
    """
    k = len(cand.value)
    alpha = np.zeros((k, basis.order + 1))
    if basis.kind == "poly":
        alpha[:, 0], alpha[:, 1] = cand.range_m, cand.rate_mps
        if basis.order >= 2:
            alpha[:, 2] = cand.accel_mps2 / 2
        return alpha
    # the projection is linear in (r, v, a): project the three monomials once
    s = t - basis.t_ref
    proj, *_ = np.linalg.lstsq(f_design, np.stack([np.ones_like(s), s, s**2 / 2], axis=1),
                               rcond=None)
    return np.stack([cand.range_m, cand.rate_mps, cand.accel_mps2], axis=1) @ proj.T


#: candidates per task of the screen's per-chirp work
_SCREEN_BLOCK = 64
#: screened candidates re-scored with the accurate statistic before the local refinement
_RESCORE = 8


def _refine(x, profile: RadarProfile, cand: Candidates, basis: MotionBasis, noise: float,
            settings: RangeSettings, cell: Cell) -> tuple[np.ndarray, float]:
    """Best ML fit among the candidates: screen them all, re-score the best few with the
    accurate statistic, then climb to the winner's local maximum."""
    spectra = ChirpSpectra(x, profile, workers=settings.workers)
    mf = MatchedFilter(spectra, ChirpModel.for_profile(profile, basis), noise)
    steps = basis.quantisation(profile.f0, settings.coherence_min)
    steps[0] = profile.range_bin / 4  # detection coherence: the constant is set by range
    # an acceleration cell needs its fan everywhere; the PCA wander box only on the likely
    fan_top = None if cell.accel_mps2 > 0 else settings.fan_candidates
    screened, value = _screen(mf, cand, basis, steps, profile, cell, fan_top,
                              settings.workers)
    best = screened[np.argsort(value)[::-1][:_RESCORE]]
    return mf.refine(best[int(np.argmax(mf.statistic(best)))])


def estimate_range(cube: np.ndarray, profile: RadarProfile, cue: Cue, *,
                   calibration: Calibration | None = None, method: str = "auto",
                   settings: RangeSettings | None = None) -> RangeFix:
    """Range and range rate of the target in the cued direction (CONTRACT.md 3).

    Never raises on a well-formed cube: no target is ``detected=False``. Raises ValueError
    for a malformed cube (dtype, rank, shape against the profile, non-finite values), a cue
    that is not finite or outside the field of view, bad windows, or an unknown method.
    """
    if not isinstance(profile, RadarProfile):
        raise ValueError("profile must be a RadarProfile")
    check_cube(cube, profile)
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r} (known: {', '.join(METHODS)})")
    settings = settings or RangeSettings()
    vc = cue.validated(profile)
    with blas_single_threaded():
        return _estimate(cube, profile, vc, calibration, method, settings)


def _estimate(cube, profile: RadarProfile, vc: ValidCue, calibration: Calibration | None,
              method: str, settings: RangeSettings) -> RangeFix:
    x = _beam(cube, profile, vc, calibration, settings.workers)
    noise = noise_floor(x)
    g = Geometry.of(profile)
    if vc.accel_centre:
        x = remove_acceleration(x, profile, vc.accel_centre, g.t_ref)
    elif vc.los_rate > 0:
        x = remove_los_acceleration(x, profile, vc.los_rate)
    if method in detectors.PAPER_METHODS:
        return detectors.estimate(method, x, profile, vc, g.t_ref, noise, settings.pfa)
    order = model_order(profile, vc, settings)
    grid = None if method in ("keystone", "groups") else _grid_candidates(profile, vc, g,
                                                                          settings)
    search = method if method in ("keystone", "groups") else (
        "grid" if grid is not None else "keystone" if order == 1 else "groups")
    if search == "grid":
        cand, cell = grid
        order = max(order, 2 if vc.accel_max > 0 else 1)
        label = f"ml-grid[{cand.value.size}]"
    elif search == "keystone":
        cand, n_cols = _keystone_candidates(x, profile, vc, g, settings)
        # a stage-1 range bin is n_samples / n_cols fine bins
        cell = Cell(profile.range_bin * profile.samples_per_chirp / n_cols / 2,
                    profile.doppler_bin / 2)
        label = "keystone" + ("" if n_cols == profile.samples_per_chirp else
                              f"[{n_cols}/{profile.samples_per_chirp}]")
    else:
        (rr, vv, aa, val), n, n_groups = groups.accel_search(
            x, profile, vc.rate_window, vc.accel_max, vc.range_window, g.t_ref,
            settings.candidates // 8, settings.workers)
        cand = Candidates(rr, vv, aa, val)
        # the stage-1 cell is a diamond in (rate, acceleration): a grid point can be off by a
        # whole step along its diagonal, so the screen spans a full step each way
        cell = Cell(profile.range_bin / 2, profile.rate_span / (2 * n),
                    groups.accel_step(profile, n))
        label = f"groups[{n_groups}x{n}]"
    n_accel = accel_cells(profile, vc, settings)
    if cand.value.size == 0:
        return RangeFix(False, math.nan, math.nan, g.t_ref, -math.inf, math.inf, math.inf,
                        label)
    if search == "groups":
        cand = cand.top(settings.candidates)
    if method == "ml-pca" or (method == "auto" and order == 1 and search != "grid"):
        # nearly constant velocity: the PCA basis of the NCV model (001 sec. VI-B, "the
        # better choice for practical implementations") absorbs the velocity wander that a
        # straight line cannot follow over a long dwell
        n_pca = max(1, pca_components(g.duration, profile.f0, settings.pca_accel_noise,
                                      settings.coherence_min))
        basis = MotionBasis("pca-ncv", 1 + n_pca, g.t_ref, g.duration)
        label = f"{label}+ml-pca{n_pca}"
        # the first mode is searched over its eq. 26 box (coefficient of a unit-RMS mode:
        # variance lambda_0 / T_m), which a large wander needs: the phase has lobes every
        # eq. 17 step, so a local refinement from zero stops at the wrong one
        mode = pca_coefficient_bound(
            ncv_eigenvalue(0, g.duration, settings.pca_accel_noise) / g.duration, n_pca,
            settings.pca_eps_b)
        cell = replace(cell, mode=mode)
        n_accel *= 1.0 + mode / basis.quantisation(profile.f0, settings.coherence_min)[2]
    else:
        basis = MotionBasis("poly", order, g.t_ref, g.duration)
        label = f"{label}+ml-poly{order}"
    alpha, stat = _refine(x, profile, cand, basis, noise, settings, cell)
    thr = _threshold(_cells(profile, vc, n_accel), settings.pfa, search, settings.null_fits)
    snr = max(stat - 1.0, 1e-3)
    range_std, rate_std = _crlb(profile, snr)
    h = 1e-3
    f, df = basis.values(np.array([g.t_ref, g.t_ref - h, g.t_ref + h]))
    rng = float(f[0] @ alpha)
    accel = vc.accel_centre if vc.accel_centre else rng * vc.los_rate**2
    if vc.los_rate > 0 and not vc.accel_centre:
        label += "+los"
    return RangeFix(
        detected=bool(stat > thr), range=rng, range_rate=float(df[0] @ alpha),
        t_ref=g.t_ref, snr_db=10 * math.log10(snr), range_std=range_std,
        range_rate_std=rate_std, method=label,
        accel=accel + float((df[2] - df[1]) @ alpha / (2 * h)),
        threshold_db=10 * math.log10(thr))


def remove_los_acceleration(x: np.ndarray, profile: RadarProfile, los_rate: float) -> np.ndarray:
    """Remove the geometric range acceleration ``rho w^2`` of every range bin.

    In the range domain (fast-time FFT) each bin ``rho_r`` is dechirped in slow time by
    ``exp(-j 2 pi (2 f0 / c) (rho_r w^2 / 2) s^2)``, ``s`` the chirp time about ``t_ref``,
    then transformed back. A target migrates over a few bins whose ``rho w^2`` differ by a
    negligible amount, and using ``f0`` for the whole sweep leaves ``beta / f0`` (0.5 %) of
    the quadratic phase; the quadratic migration ``rho w^2 s^2 / 2`` is far below a bin.
    """
    n_c, n_s = x.shape
    spec = scipy.fft.fft(x, axis=-1, workers=1)
    rho = np.arange(n_s) * profile.range_bin
    s = (np.arange(n_c) - n_c // 2) * profile.chirp_interval
    cycles = np.outer(s * s, rho * (los_rate**2 * profile.f0 / SPEED_OF_LIGHT))
    cycles -= np.floor(cycles)
    spec *= np.exp(-2j * np.pi * cycles).astype(np.complex64)
    return scipy.fft.ifft(spec, axis=-1, workers=1, overwrite_x=True)


def remove_acceleration(x: np.ndarray, profile: RadarProfile, accel: float,
                        t_ref: float) -> np.ndarray:
    """Remove a known range acceleration from a beam, exactly in phase and migration.

    Multiplies sample ``(c, s)`` by ``exp(-j 2 pi (2 / c) f(tau_s) a (t - t_ref)^2 / 2)``
    with ``f(tau) = f0 + beta tau / T_c``, the RF frequency of the sample: the term
    ``a s^2 / 2`` leaves the slow-time phase and, through ``f(tau)``, the beat frequency
    too (the ``t_d^2`` term of the model is below a microradian here).
    """
    n_c, n_s = x.shape
    tau = np.arange(n_s) * profile.sample_interval
    t = np.arange(n_c)[:, None] * profile.chirp_interval + tau[None, :] - t_ref
    freq = profile.f0 + profile.chirp_slope * tau
    phase = (2.0 / SPEED_OF_LIGHT) * freq[None, :] * (0.5 * accel * t * t)
    phase -= np.floor(phase)
    return x * np.exp(-2j * np.pi * phase).astype(np.complex64)

