"""Stage-1 selection (radar.selection) and its use by the keystone and grouped searches with
the ground's locus known: contrast in range within bands of rate."""

from dataclasses import replace

import numpy as np
import pytest
from radar_fixtures import MID24, clairvoyant_db

from radar import Cue, RangeSettings, groups, keystone
from radar.beamform import beam_weights, beamform
from radar.candidates import KeystoneSizes, group_candidates, keystone_candidates
from radar.dwell import Geometry
from radar.selection import CONTRAST_GUARD, CONTRAST_REF, banded_cells, range_contrast, range_level
from sim.cube import CubeSynthesizer, Target


def _naive_level(row):
    n = row.size
    out = np.empty(n)
    for i in range(n):
        ref = [row[j] for j in range(n) if CONTRAST_GUARD < abs(j - i) <= CONTRAST_GUARD
               + CONTRAST_REF]
        out[i] = np.mean(ref) if ref else 1.0
    return out


def test_the_range_level_is_the_reference_cells_mean():
    """Against a naive loop, ends included, on a (2, n) stack."""
    rng = np.random.default_rng(0)
    v = rng.exponential(size=(2, 60))
    got = range_level(v)
    for k in range(2):
        assert got[k] == pytest.approx(_naive_level(v[k]), rel=1e-12)
    # a row too short for any reference cell has level 1
    assert range_level(np.full((1, 3), 5.0)) == pytest.approx(np.ones((1, 3)))


def test_contrast_is_one_on_a_stretch_and_the_ratio_on_a_point():
    v = np.ones(100)
    v[30:70] = 500.0  # a strong stretch of range: the ground's ridge
    v[92] = 40.0  # a point echo where the surroundings are 1
    c = range_contrast(v)
    assert c[50] == pytest.approx(1.0)
    assert c[92] == pytest.approx(40.0)
    assert np.all(range_contrast(np.zeros(10)) == 0.0)


def test_banded_cells_are_each_bands_best_rate_by_contrast():
    """Against a naive reduction: every band's best row per column, scored by its contrast
    along the band; with ``keep`` the whole plane, every (band, column) comes back once, its
    row the band's argmax and its level the reference mean."""
    rng = np.random.default_rng(1)
    acc = rng.exponential(size=(21, 40)).astype(np.float32)  # 21 rows: a short last band
    rows, cols, level = banded_cells(acc, 4, keep=6 * 40)
    assert rows.size == 6 * 40
    for r, c, lv in zip(rows, cols, level, strict=True):
        b = r // 4
        band = acc[4 * b:4 * b + 4]
        assert acc[r, c] == band[:, c].max()
        assert lv == pytest.approx(_naive_level(band.max(axis=0))[c], rel=1e-6)
    assert len(set(zip(rows // 4, cols, strict=True))) == rows.size


#: a strong stretch of range at one rate (the ground's ridge) and a weaker point target in
#: the same Doppler fold and range, 1.5 m/s away (another band of the fold)
RIDGE_RATE, TARGET_RATE, TARGET_RANGE = -24.0, -22.5, 330.0


def _ridge_and_target_beam(seed=3, target_rate=TARGET_RATE):
    p = MID24
    rng = np.random.default_rng(seed)
    t_ref = Geometry.of(p).t_ref
    u = np.array([1.0, 0.0, 0.0])

    def amp(snr_db):
        return np.sqrt(10 ** ((snr_db - clairvoyant_db(p)) / 10)) * np.exp(
            2j * np.pi * rng.random())

    def mover(r0, v):
        return lambda t: r0 + v * (np.asarray(t) - t_ref)

    targets = [Target(mover(r, RIDGE_RATE), u, amp(30.0))
               for r in np.arange(290.0, 370.0, p.range_bin)]
    targets.append(Target(mover(TARGET_RANGE, target_rate), u, amp(20.0)))
    cube = CubeSynthesizer(p).synthesize(targets, seed=seed)
    return beamform(cube, beam_weights(p, u))


def _has_target(cand, tol_rate):
    """A cell within 3.5 m (MID24's stage-1 range bin is 4.7 m) and ``tol_rate`` of the
    target: the ridge's cells lie at all its ranges, 1.5 m/s away."""
    return bool(np.any((np.abs(cand.range_m - TARGET_RANGE) < 3.5)
                       & (np.abs(cand.rate_mps - TARGET_RATE) < tol_rate)))


def _keystone_search(x):
    """The keystone's stage 1 on the ridge-and-target beam ``x`` (MID24, 250-410 m,
    -27..-20 m/s, 32 cells): ``(search(contrast), sizes)``."""
    p = MID24
    vc = Cue(0.0, 0.0, range_window=(250.0, 410.0), rate_window=(-27.0, -20.0),
             accel_max=0.0).validated(p)
    s = RangeSettings()
    sizes = replace(KeystoneSizes.of(p, vc, s), n_keep=32)
    return (lambda contrast: keystone_candidates(x, sizes, vc, Geometry.of(p), s,
                                                 contrast=contrast)), sizes


def test_the_keystone_keeps_a_target_beside_a_ridge_only_by_contrast_in_bands():
    """One rate per range bin and fold, ranked by value: the ridge takes the target's range
    bins (issue 14's near target beside the ground ridge's alias). Bands and contrast: the
    target is its range block's first cell."""
    p, x = MID24, _ridge_and_target_beam()
    search, _ = _keystone_search(x)
    assert not _has_target(search(False), 2 * p.doppler_bin)
    cand = search(True)
    assert _has_target(cand, 2 * p.doppler_bin)
    best = int(np.argmax(cand.value))
    assert abs(cand.range_m[best] - TARGET_RANGE) < 3.5


def test_the_grouped_search_keeps_a_target_beside_a_ridge_by_contrast():
    """The same in the grouped search's coarse cells, whose value ranking kept the ridge."""
    p, x = MID24, _ridge_and_target_beam()
    g = Geometry.of(p)
    window = (250.0, 410.0)
    grid = groups.AccelGrid.of(p, (-27.0, -20.0), 1.0, window, 4, keep=16)
    s = replace(RangeSettings(), candidates=16)
    step = p.rate_span / grid.n
    plain = group_candidates(x, grid, g, s, window)
    assert not _has_target(plain, 2 * step)
    cand = group_candidates(x, grid, g, s, window, contrast=True)
    assert _has_target(cand, 2 * step)


def test_the_keystone_scores_each_rate_before_its_band_keeps_one():
    """The ridge 0.15 m/s (six Doppler bins) from the target, in its band: the band's best
    rate at the target's range bin is the ridge's, so a contrast of band maxima never sees
    the target (issue 14's near targets a whole number of folds from the ridge); scored
    row by row, the target is its range block's first cell."""
    p = MID24
    rate = RIDGE_RATE - 0.15
    x = _ridge_and_target_beam(target_rate=rate)
    search, sizes = _keystone_search(x)
    cand = search(True)
    near = (np.abs(cand.range_m - TARGET_RANGE) < 3.5) & (np.abs(cand.rate_mps - rate)
                                                          < 2 * p.doppler_bin)
    assert near.any() and abs(cand.range_m[np.argmax(cand.value)] - TARGET_RANGE) < 3.5
    # the unscored band maximum at the target's bin is the ridge
    plan = keystone.KeystonePlan(x, p, sizes.folds, n_cols=sizes.n_cols)
    fold = int(keystone.fold_index(rate, p))
    fm = plan.fold_map(fold, 0, p.chirps_per_dwell, sizes.n_cols)
    beat = keystone.beat_bin_range(np.arange(sizes.n_cols), sizes.n_cols, p)
    col = int(np.argmin(np.abs(beat - TARGET_RANGE)))
    best = keystone.rate_of_row(fold, fm.row[col - 1:col + 2], p, p.chirps_per_dwell)
    assert np.all(np.abs(best - RIDGE_RATE) < 0.05)
