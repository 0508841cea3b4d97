"""The clutter-adaptive beam (radar.cued_beam.clutter_adaptive_beam) against the matched
beam and the closed-form maximum-SINR weight."""

import numpy as np
import pytest
import scipy.fft

from frames import direction_from_az_el
from radar import PROFILES
from radar.beamform import beam_weights, beamform
from radar.cued_beam import ADAPT_GUARD_BINS, clutter_adaptive_beam
from radar.doa import range_spectra

P = PROFILES["daa24"]


def _noise(rng, shape, sigma2=1.0):
    return np.sqrt(sigma2 / 2) * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape))


def _steer(az_deg, el_deg):
    return P.steering_vector(direction_from_az_el(np.radians(az_deg), np.radians(el_deg)))


def test_heavy_loading_gives_the_matched_beam():
    """Loading far above the data: ``w(r)`` is the matched vector at every bin, and the beam
    is :func:`radar.beamform.beamform`'s with :func:`beam_weights` (an equivalent
    formulation, through the range FFT and back)."""
    rng = np.random.default_rng(0)
    cube = _noise(rng, (P.n_rx, 32, 256)).astype(np.complex64)
    wts = beam_weights(P, direction_from_az_el(0.1, -0.05))
    got = clutter_adaptive_beam(range_spectra(cube), np.conj(wts), 1.0, 1, loading=1e12)
    want = beamform(cube, wts, 1)
    assert np.max(np.abs(got - want)) < 1e-4 * np.max(np.abs(want))


def test_a_clutter_band_is_nulled_as_the_closed_form_weight_does():
    """Rank-one clutter 20 dB over the noise in every bin, 20 deg below a cue 5 deg below the
    horizon, and a steady target in one bin: the beam's target gain and clutter-plus-noise
    power are the maximum-SINR weight's ``w = R^-1 a`` from the true covariance (within
    0.2 dB and 5 %), the clutter more than 15 dB down against the matched beam."""
    rng = np.random.default_rng(1)
    n_c, n_s, p_c = 512, 128, 100.0
    a = _steer(0.0, -5.0)
    a /= np.linalg.norm(a)
    b = _steer(15.0, -25.0)
    spectra = _noise(rng, (P.n_rx, n_c, n_s))
    spectra += b[:, None, None] * _noise(rng, (1, n_c, n_s), p_c)
    amp, cell = 3.0, 64
    spectra[:, :, cell] += amp * a[:, None]
    x = clutter_adaptive_beam(spectra.astype(np.complex64), a, 1.0, 1)
    spec = scipy.fft.fft(x, axis=-1)
    r_true = np.eye(P.n_rx) + p_c * np.outer(b, b.conj())
    w = np.linalg.solve(r_true, a)
    w /= np.linalg.norm(w)
    gain = abs(np.vdot(w, a))
    gain_got = abs(spec[:, cell].mean()) / amp
    assert 20 * np.log10(gain_got / gain) == pytest.approx(0.0, abs=0.2)
    want_power = 1.0 + p_c * abs(np.vdot(w, b)) ** 2
    away = [c for c in range(n_s) if abs(c - cell) > ADAPT_GUARD_BINS + 16]
    got_power = float(np.mean(np.abs(spec[:, away]) ** 2))
    assert got_power == pytest.approx(want_power, rel=0.05)
    matched_power = 1.0 + p_c * abs(np.vdot(a, b)) ** 2
    assert 10 * np.log10(matched_power / got_power) > 15.0


def test_an_empty_cube_with_platform_motion_is_no_target_not_an_error():
    """An all-zero cube (no noise floor, a zero covariance) and one lone sample: the
    adaptive beam stays defined and the dwell reports nothing (CONTRACT.md 3)."""
    from radar import estimate_range
    from sim import clutter_cases as cc
    q = P.with_(samples_per_chirp=500, sample_rate=0.5e6, chirps_per_dwell=64, name="q24")
    cube = np.zeros(q.cube_shape, np.complex64)
    assert not estimate_range(cube, q, cc.clutter_cue()).detected
    cube[0, 0, 0] = 1.0
    assert not estimate_range(cube, q, cc.clutter_cue()).detected
    x = clutter_adaptive_beam(range_spectra(np.zeros((P.n_rx, 4, 64), np.complex64)),
                              np.ones(P.n_rx) / np.sqrt(P.n_rx), 0.0, 1)
    assert np.all(x == 0)


def test_a_non_finite_cube_with_platform_motion_is_a_value_error():
    """The adaptive path checks the cube as the matched one does (CONTRACT.md 3)."""
    from radar import estimate_range
    from sim import clutter_cases as cc
    q = P.with_(samples_per_chirp=500, sample_rate=0.5e6, chirps_per_dwell=64, name="q24")
    cube = _noise(np.random.default_rng(0), q.cube_shape).astype(np.complex64)
    cube[3, 5, 7] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        estimate_range(cube, q, cc.clutter_cue())
