"""Every target in the beam (radar.estimate_ranges), the local clutter-plus-noise threshold
(radar.threshold.cfar_threshold), and the false-alarm probability per dwell in noise and in
zero-Doppler ground clutter (sim.cube.GroundClutter), measured."""

import math

import numpy as np
import pytest
from radar_fixtures import MID24, SMALL77

from radar import PROFILES, Cue, RangeSettings, estimate_range, estimate_ranges
from radar.dwell import Geometry, beam_noise_floor, noise_floor
from radar.ml import ChirpModel, ChirpSpectra, MatchedFilter
from radar.motion import MotionBasis
from radar.threshold import NULL_FITS, cfar_threshold, local_level, threshold
from sim.cube import CubeSynthesizer, GroundClutter, Target, amplitude_for_snr
from sim.link_budget import coherent_gain_db


def _target(p, r0, v, snr_db, phase=0.3, u=(1.0, 0.0, 0.0)):
    t_ref = Geometry.of(p).t_ref
    return Target(lambda t: r0 + v * (t - t_ref), u,
                  amplitude_for_snr(snr_db - coherent_gain_db(p), phase_rad=phase))


CLUTTER = GroundClutter(clutter_to_noise_db=10.0, n_scatterers=32,
                        range_max_m=0.9 * MID24.max_range)
#: a window between the zero-Doppler clutter's folds (MID24's rate span is 6.25 m/s):
#: inside one, a stationary patch is a point at a fold's rate, for the ground-locus check
#: (radar.clutter.GroundCheck, given the platform motion) to reject, not a threshold
BETWEEN_FOLDS = Cue(0.0, 0.0, rate_window=(-5.5, -0.7), accel_max=0.0)


def test_distinct_targets_strongest_first_without_sidelobes():
    p = SMALL77
    syn = CubeSynthesizer(p)
    cue = Cue(0.0, 0.0, rate_window=(-6.0, 6.0), accel_max=0.0)
    for targets, want in (
            ([_target(p, 40.0, 2.0, 40.0)], [40.0]),  # 40 dB: its sidelobes are 20-30 dB
            ([_target(p, 55.0, -1.0, 20.0), _target(p, 40.0, 2.0, 40.0)], [40.0, 55.0]),
            ([_target(p, 40.0, 2.0, 40.0), _target(p, 41.0, 2.0, 25.0, 1.0)], [40.0, 41.0]),
            ([], [])):
        fixes = estimate_ranges(syn.synthesize(targets, seed=3), p, cue)
        assert [round(f.range) for f in fixes] == want
        assert all(f.detected for f in fixes)
        assert [f.snr_db for f in fixes] == sorted((f.snr_db for f in fixes), reverse=True)
        single = estimate_range(syn.synthesize(targets, seed=3), p, cue)
        assert single.detected == bool(want) and (not want or single == fixes[0])


def test_the_echo_removes_a_target():
    """Oracle: the matched filter's echo of a noiseless target at its own parameters
    leaves a residual 40 dB below it."""
    p = SMALL77
    x = CubeSynthesizer(p).synthesize([_target(p, 40.0, 2.0, 40.0)], noise=False)
    beam = np.tensordot(np.conj(p.steering_vector(np.array([1.0, 0, 0]))), x, 1) / np.sqrt(
        p.n_rx)
    g = Geometry.of(p)
    mf = MatchedFilter(ChirpSpectra(beam.astype(np.complex64), p),
                       ChirpModel.for_profile(p, MotionBasis("poly", 1, g.t_ref, g.duration)),
                       1.0)
    res = beam - mf.echo(np.array([40.0, 2.0]))
    assert np.sum(np.abs(res) ** 2) < 1e-4 * np.sum(np.abs(beam) ** 2)


def test_local_level_and_cfar_threshold_against_monte_carlo():
    """Oracles: the order-statistic level of unit exponentials averages 1; the CFAR
    threshold's false-alarm probability, for a Gumbel maximum against that level, is the
    nominal one by Monte Carlo (2e5 draws), and costs under 0.6 dB over a known level."""
    rng = np.random.default_rng(3)
    levels = np.array([local_level(rng.exponential(size=256)) for _ in range(4000)])
    assert levels.mean() == pytest.approx(1.0, abs=0.01)
    cells, pfa = 1e6, 0.05
    t = cfar_threshold(cells, pfa, "keystone")
    offset, scale = NULL_FITS["keystone"]
    n = 200_000
    peak = math.log(cells) + offset + scale * rng.gumbel(size=n)
    lvl = np.array([local_level(rng.exponential(size=256)) for _ in range(2000)])
    alarms = np.mean(peak / rng.choice(lvl, n) > t)
    assert alarms == pytest.approx(pfa, rel=0.15)
    assert 0 < 10 * math.log10(t / threshold(cells, pfa, "keystone")) < 0.6


def test_the_noise_floor_ignores_clutter():
    """Stationary clutter (32 patches at 10 dB per sample) raises the median of single
    chirps' range spectra six to ten times; the range-Doppler median stays the noise."""
    p = MID24
    x = CubeSynthesizer(p).synthesize(seed=8000, clutter=CLUTTER, noise=True)
    beam = (np.tensordot(np.conj(p.steering_vector(np.array([1.0, 0, 0]))), x, 1)
            / np.sqrt(p.n_rx)).astype(np.complex64)
    assert noise_floor(beam) > 3.0
    assert beam_noise_floor(beam) == pytest.approx(1.0, abs=0.05)


def _alarms(n, seed0, clutter, pfa):
    syn = CubeSynthesizer(MID24)
    s = RangeSettings(pfa=pfa)
    return sum(bool(estimate_ranges(syn.synthesize(seed=seed0 + i, clutter=clutter), MID24,
                                    BETWEEN_FOLDS, settings=s)) for i in range(n))


@pytest.mark.parametrize("clutter", [None, CLUTTER])
def test_false_alarms_of_the_list_in_noise_and_clutter(clutter):
    """Monte Carlo at a nominal 10 %: P(> 5 of 12 | 10 %) < 0.1 %. Before the local level
    every clutter dwell reported a target (20 of 20): the clutter's sidelobes."""
    assert _alarms(12, 7000, clutter, 0.1) <= 5


@pytest.mark.slow
@pytest.mark.parametrize("clutter", [None, CLUTTER])
def test_false_alarms_of_the_list_at_one_percent(clutter):
    """P(> 3 of 80 | 1 %) < 1 %."""
    assert _alarms(80, 9000, clutter, 0.01) <= 3


def test_a_target_is_found_in_clutter():
    """16 dB clairvoyant between the clutter's folds: 15 of 16 within 1 m measured (before:
    0 of 16, the noise floor six to ten times too high and clutter sidelobes winning)."""
    syn = CubeSynthesizer(MID24)
    good = 0
    for i in range(6):
        rng = np.random.default_rng(i)
        r0, v = rng.uniform(200, 2000), rng.uniform(-5.0, -1.2)
        cube = syn.synthesize([_target(MID24, r0, v, 16.0, rng.uniform(0, 2 * np.pi))],
                              seed=8000 + i, clutter=CLUTTER)
        fix = estimate_range(cube, MID24, BETWEEN_FOLDS)
        good += fix.detected and abs(fix.range - r0) < 1.0
    assert good >= 5


def test_the_search_takes_the_echo_not_its_fold_alias(monkeypatch):
    """A strong echo's own range and Doppler sidelobes fill its reference cells, so its
    alias a fold away (weaker by its migration's mismatch, over a clean background) can
    stand further over its level (ground-acceptance's aircraft at 262 m: 41 dB over the
    noise and 20 over its level, its alias 36 and 1.4). Here the level about the echo is
    raised to 20 (standing for those sidelobes): by statistic over level the alias wins
    (the rule switched off), and the search takes the larger statistic of the winner's
    folds instead: the echo."""
    from radar import screen

    p = PROFILES["daa24"].with_(samples_per_chirp=500, sample_rate=0.5e6, name="long24")
    r0, v0 = 300.0, -40.0
    cube = CubeSynthesizer(p).synthesize([_target(p, r0, v0, 40.0)], seed=4)
    cue = Cue(0.0, 0.0, rate_window=(v0 - 10.0, v0 + 10.0), accel_max=0.0)
    real = screen.TargetSearch.level

    def raised(self, alpha, offsets=None):
        near = abs(alpha[0] - r0) < 2 * p.range_bin and abs(alpha[1] - v0) < 0.1
        return 20.0 if near else real(self, alpha, offsets)

    monkeypatch.setattr(screen.TargetSearch, "level", raised)
    fix = estimate_ranges(cube, p, cue)[0]
    assert abs(fix.range - r0) < 0.5 and abs(fix.range_rate - v0) < 0.05
    monkeypatch.setattr(screen, "fold_alias", lambda a, b, profile: np.zeros(len(b[0]), bool))
    alias = estimate_ranges(cube, p, cue)[0]
    folds = (alias.range_rate - v0) / p.rate_span
    assert round(folds) != 0 and abs(folds - round(folds)) < 0.01


def test_a_cell_that_climbs_onto_a_found_target_does_not_end_the_search(monkeypatch):
    """What a found echo's subtraction leaves about it (its residue) can rank first and
    climb back onto the found cell; the search then tries the next ranked cell instead of
    ending (ground-acceptance seed 25: a rejected ground cell's residue ended a dwell's
    search and the head-on's echo, 16.7 dB and not ground, was never tried). Here, once
    the strong target is found, one noise cell is made to rank first (its level lowered)
    and to climb onto the found target: the weak target is found with the retries and
    missed with one climb."""
    from radar import screen
    from radar.ml import MatchedFilter

    p = SMALL77
    cube = CubeSynthesizer(p).synthesize([_target(p, 40.0, 2.0, 40.0),
                                          _target(p, 55.0, -1.0, 20.0)], seed=3)
    cue = Cue(0.0, 0.0, rate_window=(-6.0, 6.0), accel_max=0.0)
    assert [round(f.range) for f in estimate_ranges(cube, p, cue)] == [40, 55]
    real_refine, real_level = MatchedFilter.refine, screen.TargetSearch.level
    found: list[np.ndarray] = []
    residue: list[np.ndarray] = []
    climbs: list[int] = []

    def climbing(self, alpha0, **kw):
        if residue and np.allclose(alpha0, residue[0]):
            climbs.append(1)
            return found[0].copy(), 1e6
        alpha, value = real_refine(self, alpha0, **kw)
        if not found and abs(alpha[0] - 40.0) < 0.5:
            found.append(alpha.copy())
        return alpha, value

    def lowered(self, alpha, offsets=None):
        if found and offsets is self._quick and abs(alpha[0] - 55.0) > 3 * p.range_bin:
            if not residue:
                residue.append(np.array(alpha, float))
            if np.allclose(alpha, residue[0]):
                return 1e-3
        return real_level(self, alpha, offsets)

    monkeypatch.setattr(MatchedFilter, "refine", climbing)
    monkeypatch.setattr(screen.TargetSearch, "level", lowered)
    monkeypatch.setattr(screen, "LEVEL_FLOOR", 1e-6)
    assert [round(f.range) for f in estimate_ranges(cube, p, cue)] == [40, 55]
    assert climbs
    found.clear(), residue.clear(), climbs.clear()
    monkeypatch.setattr(screen, "_CLIMBS", 1)
    assert [round(f.range) for f in estimate_ranges(cube, p, cue)] == [40]
    assert climbs
