"""The first step of a dwell (000 sec. III-A): the cued beam, its noise floor, and the known
range acceleration removed before the search.

The beam is the maximum-ratio combination toward the cue (:mod:`radar.beamform`), with
calibration gains and nulls; the noise floor is measured on it
(:func:`radar.dwell.beam_noise_floor`).
A cue's predicted acceleration (``accel_window``'s centre) is removed exactly, in phase and
migration; a line-of-sight rate's geometric acceleration ``rho w^2`` range bin by range bin.
Axis order: the beam is ``(n_chirps, n_samples)``.
"""

from __future__ import annotations

import numpy as np
import scipy.fft

from radar.beamform import beam_weights, beamform
from radar.dwell import beam_noise_floor
from radar.parallel import blocks, parallel_map
from radar.profile import SPEED_OF_LIGHT, RadarProfile
from radar.types import Calibration, ValidCue

#: range bins either side of a bin whose chirps estimate its clutter covariance, and the
#: guard bins about it left out (:func:`clutter_adaptive_beam`)
ADAPT_WINDOW_BINS, ADAPT_GUARD_BINS = 16, 3
#: range bins per task of the covariance, chirps per task of the combination
_ADAPT_BLOCK_BINS, _ADAPT_BLOCK_CHIRPS = 128, 64


def cued_beam(cube, profile: RadarProfile, vc: ValidCue, calibration: Calibration | None,
              workers: int | None) -> np.ndarray:
    """The beam toward the cue; ValueError if the cube holds non-finite values."""
    with np.errstate(invalid="ignore", over="ignore"):
        return _finite(beamform(cube, beam_weights(profile, vc.u, calibration, vc.nulls),
                                workers))


def _finite(x: np.ndarray) -> np.ndarray:
    """``x``, or ValueError when it holds non-finite values (they spread from the cube)."""
    with np.errstate(invalid="ignore", over="ignore"):
        total = x.sum()
    if not np.isfinite(total):
        raise ValueError("cube contains non-finite values (NaN or Inf)")
    return x


def dwell_beam(cube, profile: RadarProfile, vc: ValidCue, calibration: Calibration | None,
               workers: int | None,
               clutter: tuple[np.ndarray, float] | None = None) -> tuple[np.ndarray, float]:
    """``(beam, per-sample noise power)``: the cued beam as received and its noise floor, the
    same for every search of the dwell. With ``clutter``, ``(the cube's range spectra,
    per-bin channel noise)``, the beam adapts range bin by range bin to the clutter around it
    (:func:`clutter_adaptive_beam`)."""
    if clutter is None:
        x = cued_beam(cube, profile, vc, calibration, workers)
    else:
        spectra, noise_bin = clutter
        _finite(spectra)
        x = clutter_adaptive_beam(spectra, np.conj(beam_weights(
            profile, vc.u, calibration, vc.nulls)), noise_bin, workers)
    return x, beam_noise_floor(x)


def prepared_beam(beam: tuple[np.ndarray, float], profile: RadarProfile, vc: ValidCue,
                  t_ref: float) -> tuple[np.ndarray, float]:
    """``(beam, noise)`` of :func:`dwell_beam` with the cue's known acceleration removed (a
    new array), or the dwell's beam itself when there is none: no search writes into its
    beam (a detection's echo is subtracted into a new one, :meth:`radar.screen.TargetSearch
    .remove`), so its searches share it."""
    x, noise = beam
    if vc.accel_centre:
        x = remove_acceleration(x, profile, vc.accel_centre, t_ref)
    elif vc.los_rate > 0:
        x = remove_los_acceleration(x, profile, vc.los_rate)
    return x, noise


def clutter_adaptive_beam(spectra: np.ndarray, matched: np.ndarray, noise_bin: float,
                          workers: int | None = None, *, window_bins: int = ADAPT_WINDOW_BINS,
                          guard_bins: int = ADAPT_GUARD_BINS,
                          loading: float = 1.0) -> np.ndarray:
    """The beam ``(n_chirps, n_samples)`` in fast time whose weights adapt, range bin by
    range bin, to the clutter about each bin: ``w(r) = R(r)^-1 a`` (the maximum-SINR weight,
    Capon's / the sample-matrix-inversion beamformer of adaptive arrays), scaled to unit norm
    (unit noise gain, as :func:`radar.beamform.beam_weights`) and phased so that ``w(r)^H a``
    is real, so that a target migrating across bins keeps its slow-time phase.

    Why: the ground at slant range ``r`` lies at one depression ``asin(h / r)`` at every
    azimuth, and its Doppler spread over the ownship's speed covers every Doppler fold of a
    low-PRF dwell (daa24: +-25 m/s against a 6.2 m/s span), so a target at another rate
    shares its range bins with the ground of other folds, whose range-migration mismatch
    spreads but does not remove them (issue 14: a 25 dB target at 250-350 m, 35-45 m/s,
    was not among the 1536 stage-1 cells, all ground). The cue's elevation differs from the
    near ground's depression by tens of degrees, so an elevation null toward it costs the
    target a few dB and the ground 20-30; where the ground is weak against the noise
    ``w(r)`` is the matched vector, and where the ground lies in the cue's direction no
    weight separates them and ``w(r)`` stays near it too (the ground check's case).

    ``R(r)``: the channels' sample covariance over every chirp of the range bins within
    ``window_bins`` of ``r`` but outside ``guard_bins`` of it (so a target's own bins do not
    null it; the ground's spatial structure changes slowly with range), plus ``loading``
    times the per-bin channel noise ``noise_bin`` on its diagonal. ``spectra``: the cube's
    range spectra ``(n_rx, n_chirps, n_samples)`` (:func:`radar.doa.range_spectra`, a plain
    FFT, so the matched vector's beam is :func:`radar.beamform.beamform`'s); ``matched``:
    the unit-norm matched channel response toward the cue ``(n_rx,)`` (``conj`` of
    :func:`radar.beamform.beam_weights`).
    """
    n_rx, n_c, n_s = spectra.shape
    a = np.asarray(matched, np.complex128)
    raw = np.empty((n_s, n_rx, n_rx), np.complex128)

    def covariance(cols: slice) -> None:
        blk = np.ascontiguousarray(spectra[:, :, cols].transpose(2, 0, 1))
        raw[cols] = np.matmul(blk, blk.conj().transpose(0, 2, 1)) / n_c

    parallel_map(covariance, blocks(n_s, _ADAPT_BLOCK_BINS), workers)
    csum = np.concatenate([np.zeros((1, n_rx, n_rx)), np.cumsum(raw, axis=0)])
    r = np.arange(n_s)

    def window(half: int) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = np.clip(r - half, 0, n_s), np.clip(r + half + 1, 0, n_s)
        return csum[hi] - csum[lo], (hi - lo).astype(float)

    outer, n_out = window(window_bins)
    inner, n_in = window(guard_bins)
    cov = (outer - inner) / np.maximum(n_out - n_in, 1.0)[:, None, None]
    # the load keeps R invertible where the data has no noise floor (an empty or noiseless
    # cube: then w is the matched vector wherever the data are empty)
    power = float(np.mean(np.einsum("sii->s", raw).real)) / n_rx
    cov += max(loading * noise_bin, 1e-12 * power, 1e-30) * np.eye(n_rx)
    w = np.linalg.solve(cov, np.broadcast_to(a, (n_s, n_rx))[..., None])[..., 0]
    gain = w.conj() @ a  # (n_s,) w^H a
    w *= (np.conj(gain) / np.abs(gain))[:, None] / np.linalg.norm(w, axis=1)[:, None]
    wc = w.conj().T.astype(np.complex64)  # (n_rx, n_s)
    spec = np.empty((n_c, n_s), np.complex64)

    def combine(rows: slice) -> None:
        spec[rows] = np.einsum("kcs,ks->cs", spectra[:, rows], wc)

    parallel_map(combine, blocks(n_c, _ADAPT_BLOCK_CHIRPS), workers)
    return scipy.fft.ifft(spec, axis=-1, workers=1, overwrite_x=True)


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

