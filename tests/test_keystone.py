import numpy as np
import pytest
import scipy.fft
from radar_fixtures import FULL77, SMALL77, clairvoyant_db, target_cube

from radar import keystone
from radar.beamform import beam_weights, beamform
from radar.dwell import Geometry
from radar.selection import range_contrast

P = SMALL77
U = np.array([1.0, 0, 0])


def beam(cube):
    return beamform(cube, beam_weights(P, U))


@pytest.mark.parametrize("v", [-33.0, -4.1, 0.9, 21.7, 46.0])
def test_fold_map_integrates_a_migrating_target_coherently(v):
    # 46 m/s moves 1.5 m = 10 bins in this dwell and folds 6 times
    snr = 30.0
    x = beam(target_cube(P, 50.0, v, snr_out_db=snr, noise=False))
    fold = int(keystone.fold_index(v, P))
    plan = keystone.KeystonePlan(x, P, range(fold - 1, fold + 2))
    fm = plan.fold_map(fold, 0, P.chirps_per_dwell, P.samples_per_chirp)
    peak = int(np.argmax(fm.value))
    gain_db = 10 * np.log10(fm.value[peak] / (P.chirps_per_dwell * P.samples_per_chirp))
    target_db = snr - clairvoyant_db(P) + 10 * np.log10(P.n_rx * P.chirps_per_dwell *
                                                          P.samples_per_chirp)
    # coherent: within the two straddle losses (3.9 dB each at worst) of the clairvoyant
    assert gain_db > target_db - 8.0
    rate = keystone.rate_of_row(fold, fm.row[peak], P, P.chirps_per_dwell)
    assert rate == pytest.approx(v, abs=P.doppler_bin)
    t_key = P.chirps_per_dwell // 2 * P.chirp_interval
    rho = keystone.beat_bin_range(peak, P.samples_per_chirp, P) - keystone.doppler_range_shift(
        rate, P) + rate * (Geometry.of(P).t_ref - t_key)
    assert rho == pytest.approx(50.0, abs=P.range_bin)



def test_plan_rows_are_the_keystoned_dtft_of_each_column(monkeypatch):
    # oracle: the slow-time DTFT of column n, origin at chirp N_c / 2, evaluated directly at
    # the keystoned index round((Q mu N_c + shift_F(n)) (1 + kappa n)) of every fine rate
    monkeypatch.setattr(keystone, "_PLAN_COLUMNS", 7)  # task boundaries inside the columns
    rng = np.random.default_rng(11)
    x = (rng.standard_normal(P.cube_shape[1:]) + 1j * rng.standard_normal(P.cube_shape[1:]))
    n_c, n_s = x.shape
    plan = keystone.KeystonePlan(x.astype(np.complex64), P, range(-4, 3), n_cols=n_s - 5,
                                 workers=3)
    q, n = plan.q, np.arange(plan.n_cols)
    kappa = P.chirp_slope * P.sample_interval / P.f0
    c = np.arange(n_c) - n_c // 2
    for fold in (-4, 0, 2):
        shift = np.rint(q * n_c * fold * kappa * n / (1 + kappa * n))
        j = q * (np.arange(n_c)[:, None] - n_c // 2) + shift  # (fine rate, column)
        d_index = np.rint(j * (1 + kappa * n))
        want = np.einsum("cn,kcn->kn", x[:, :plan.n_cols],
                         np.exp(-2j * np.pi * d_index[:, None, :] * c[None, :, None]
                                / (q * n_c)))
        got = plan.fold_rows(fold)
        ok = np.isclose(got, want, rtol=0, atol=1e-3 * np.sqrt(n_c))
        assert ok.mean() > 0.999  # float32 rounding may break a tie the other way


def test_keystone_beats_a_plain_range_doppler_map_for_fast_targets():
    x = beam(target_cube(P, 50.0, 46.0, snr_out_db=30.0, noise=False))
    plain = np.abs(scipy.fft.fft2(x)) ** 2
    fold = int(keystone.fold_index(46.0, P))
    fm = keystone.KeystonePlan(x, P, range(fold, fold + 1)).fold_map(
        fold, 0, P.chirps_per_dwell, P.samples_per_chirp)
    assert fm.value.max() > 4 * plain.max()  # > 6 dB: plain map smears 10 bins


def test_fold_maps_are_unit_gain_on_noise():
    rng = np.random.default_rng(7)
    x = ((rng.standard_normal(P.cube_shape[1:]) + 1j * rng.standard_normal(P.cube_shape[1:]))
         / np.sqrt(2)).astype(np.complex64)
    plan = keystone.KeystonePlan(x, P, range(2, 3))
    rows = plan.fold_rows(2, 0, P.chirps_per_dwell)
    y = scipy.fft.fft(rows, axis=-1)
    cells = np.abs(y) ** 2 / (P.chirps_per_dwell * P.samples_per_chirp)
    assert cells.mean() == pytest.approx(1.0, abs=0.02)
    assert np.mean(cells > np.log(20)) == pytest.approx(0.05, abs=0.005)


def test_blocked_fold_map_equals_the_whole_map_reduced(monkeypatch):
    monkeypatch.setattr(keystone, "_BLOCK_ROWS", 20)
    rng = np.random.default_rng(3)
    x = ((rng.standard_normal(P.cube_shape[1:]) + 1j * rng.standard_normal(P.cube_shape[1:]))
         / np.sqrt(2)).astype(np.complex64)
    plan = keystone.KeystonePlan(x, P, range(-3, 4), n_cols=P.samples_per_chirp // 2)
    # the last fold's last block ends at the last stored value: no read past it
    for fold, (k_lo, k_hi) in [(-3, (5, P.chirps_per_dwell)), (2, (0, 77)),
                               (-1, (P.chirps_per_dwell - 45, P.chirps_per_dwell))]:
        y = np.abs(scipy.fft.fft(plan.fold_rows(fold, k_lo, k_hi), axis=-1)) ** 2
        fm = plan.fold_map(fold, k_lo, k_hi, plan.n_cols)
        # amplitudes carry the row in their low 7 mantissa bits: 2^-16 relative
        np.testing.assert_allclose(fm.value, y.max(axis=0), rtol=1e-4)
        cols = np.arange(plan.n_cols)
        np.testing.assert_allclose(y[fm.row - k_lo, cols], y.max(axis=0), rtol=1e-4)
        assert np.mean(fm.row - k_lo == np.argmax(y, axis=0)) > 0.99


def test_a_scored_fold_map_is_the_best_score_of_its_rows(monkeypatch):
    """With ``score``: the best of ``score(|FFT rows|^2)`` over rows, per range bin (the
    rows' contrast in range here), against the whole map scored at once."""
    monkeypatch.setattr(keystone, "_BLOCK_ROWS", 20)
    rng = np.random.default_rng(4)
    x = ((rng.standard_normal(P.cube_shape[1:]) + 1j * rng.standard_normal(P.cube_shape[1:]))
         / np.sqrt(2)).astype(np.complex64)
    plan = keystone.KeystonePlan(x, P, range(-1, 2), n_cols=P.samples_per_chirp // 2)
    for fold, (k_lo, k_hi) in [(-1, (3, 70)), (1, (0, P.chirps_per_dwell))]:
        y = range_contrast(np.abs(scipy.fft.fft(plan.fold_rows(fold, k_lo, k_hi),
                                                axis=-1)) ** 2)
        fm = plan.fold_map(fold, k_lo, k_hi, plan.n_cols, range_contrast)
        np.testing.assert_allclose(fm.value, y.max(axis=0), rtol=1e-4)
        cols = np.arange(plan.n_cols)
        np.testing.assert_allclose(y[fm.row - k_lo, cols], y.max(axis=0), rtol=1e-4)


def test_folds_are_told_apart_by_their_migration():
    # a full 1.05 s dwell: one fold of rate error mis-compensates 13.5 bins of migration
    p = FULL77
    x = beamform(target_cube(p, 150.0, 30.0, snr_out_db=30.0, noise=False),
                 beam_weights(p, U))
    fold = int(keystone.fold_index(30.0, p))
    plan = keystone.KeystonePlan(x, p, range(fold - 1, fold + 2))
    peaks = [plan.fold_map(f, 0, p.chirps_per_dwell, p.samples_per_chirp).value.max()
             for f in (fold - 1, fold, fold + 1)]
    assert peaks[1] > 5 * max(peaks[0], peaks[2])
