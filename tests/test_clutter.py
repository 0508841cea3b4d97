"""Ground-clutter rejection of the cued dwell (radar.clutter): the test's geometry against
closed forms, and end to end on the issue-14 clutter cubes (sim.clutter_cases)."""

import math
from dataclasses import replace

import numpy as np
import pytest
from test_clutter_cases import COARSE, QUICK

from frames import direction_from_az_el
from radar import PROFILES, Cue, RangeSettings, clutter, estimate_range, estimate_ranges
from radar.clutter import GroundCheck, span_residual, target_residual
from radar.doa import channel_amplitudes, steering
from radar.dwell import Geometry
from radar.ground import ground_directions, ground_rate, ground_rate_span
from sim import clutter_cases as cc
from sim.cube import CubeSynthesizer, Target, amplitude_for_snr
from sim.link_budget import coherent_gain_db

H, V = 100.0, np.array([25.0, 0.0, 0.0])
DOWN = np.array([0.0, 0.0, 1.0])


def _check() -> GroundCheck:
    cube = np.zeros(QUICK.cube_shape, np.complex64)
    return GroundCheck.of(cube, QUICK, cc.clutter_cue().validated(QUICK), None)


def _noise(rng, n, sigma2=1.0):
    return np.sqrt(sigma2 / 2) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))


def test_hypotheses_solve_the_rate_closed_form():
    """Every hypothesis of a cell is ground at its own range and rate: ``-v . u`` is its
    rate, ``asin(h / r)`` its depression (inside the ridge; beyond it within the tolerance,
    the ridge's direction), its folds ``k rate_span`` apart in rate and coupled in range."""
    check = _check()
    p = QUICK
    coupling = p.f0 * p.chirp_time / p.bandwidth
    for r in (150.0, 300.0, 900.0):
        psi = math.asin(H / r)
        for rate in (-20.0 * math.cos(psi), -5.0, 3.0, 24.0 * math.cos(psi)):
            k, rr, vv, u, ok = check.hypotheses(r, rate)
            # a closing cell's own ground is in front; an opening one's is behind (left out)
            assert (0 in k) == (rate < 0) and len(k) >= 9
            assert np.allclose(rr - (r - k * p.rate_span * coupling), np.rint(
                (rr - (r - k * p.rate_span * coupling)) / p.range_bin) * p.range_bin)
            inside = np.abs(vv) <= 25.0 * np.sqrt(1 - (H / rr) ** 2)
            for i in np.nonzero(inside)[0]:
                assert np.allclose(ground_rate(u[i][ok[i]], V), vv[i])
                assert np.allclose(np.arcsin(u[i][ok[i]] @ DOWN), math.asin(H / rr[i]))
                assert np.all(u[i][ok[i]][:, 0] > 0)  # in front
    # nearer than the ground: nothing; fold 0 only when asked
    assert len(check.hypotheses(90.0, -5.0, folds=False)[0]) == 0
    assert set(check.hypotheses(300.0, -5.0, folds=False)[0]) == {0}


def test_the_span_residual_is_the_least_squares_one():
    """:func:`span_residual` (Gram closed form) against numpy's least squares on each pair,
    on random channel vectors and a cell's hypotheses (merged pairs included)."""
    check, rng = _check(), np.random.default_rng(1)
    for r, rate in ((200.0, -15.0), (300.0, -23.65), (600.0, 2.0)):
        *_, u, ok = check.hypotheses(r, rate)
        a = steering(QUICK, u)
        y = _noise(rng, QUICK.n_rx)
        want = math.inf
        for ah, oh in zip(a, ok, strict=True):
            m = ah[oh].T
            coef, *_ = np.linalg.lstsq(m, y, rcond=1e-6)
            want = min(want, float(np.sum(np.abs(y - m @ coef) ** 2)))
        assert span_residual(y, a, ok) == pytest.approx(want, rel=1e-6)
    assert span_residual(y, np.zeros((0, 2, QUICK.n_rx)), np.zeros((0, 2), bool)) == math.inf


def test_a_channel_vector_from_the_ground_locus_is_rejected():
    """Two mirror ground patches at the cell, any amplitudes, 20 dB over the noise."""
    check, rng = _check(), np.random.default_rng(3)
    for r, rate in ((200.0, -15.0), (260.0, -22.0), (180.0, -3.0)):
        psi = math.asin(H / r)
        phi = math.acos(-rate / (25.0 * math.cos(psi)))
        a = steering(QUICK, ground_directions(r, H, np.array([phi, -phi]), DOWN))
        y = (10 * _noise(rng, 2)) @ a + _noise(rng, QUICK.n_rx)
        r_g = check.ground_residual(y, r, rate)
        assert r_g <= target_residual(y, check.a_cue)
        # the residual of the exact span is the noise's outside it: 6 of 8 dimensions
        assert r_g < 6 * 4


def test_a_source_at_the_cue_is_kept_and_its_ground_residual_is_the_closed_form():
    """A noiseless source in the cue's direction at the ground's Doppler (on the ridge at
    300 m, where the ground is straight ahead 19.5 deg down, the cue 5 deg): R_t = 0 and
    R_g = min_h (|a|^2 - a^H P_h a) |b|^2, P_h the projector on hypothesis h's span."""
    check = _check()
    r = 300.0
    ridge = -25.0 * math.cos(math.asin(H / r))
    a = steering(QUICK, direction_from_az_el(0.0, math.radians(cc.CUE_EL_DEG)))
    *_, u, ok = check.hypotheses(r, ridge)
    hyp = steering(QUICK, u)
    y = 3.0 * a
    assert target_residual(y, check.a_cue) == pytest.approx(0.0, abs=1e-9)
    closed = min(9.0 * float(np.sum(np.abs(a - m @ np.linalg.lstsq(m, a, rcond=1e-6)[0]) ** 2))
                 for m in (h[o].T for h, o in zip(hyp, ok, strict=True)))
    assert check.ground_residual(y, r, ridge) == pytest.approx(closed, rel=1e-6)
    assert not check.in_cone(r, ridge)
    # the ground at that range is 14.5 deg lower: a part of the target's power is outside
    # every hypothesis' span (two rows at lambda / 2 in elevation)
    assert 0.03 < closed / (9.0 * QUICK.n_rx) < 0.2
    # with noise at 20 dB per channel vector (SNR |b|^2 N / sigma^2 = 100) the target stays
    rng = np.random.default_rng(5)
    kept = 0
    for _ in range(50):
        y = math.sqrt(100 / QUICK.n_rx) * np.exp(2j * np.pi * rng.random()) * a + _noise(
            rng, QUICK.n_rx)
        kept += check.ground_residual(y, r, ridge) > target_residual(y, check.a_cue)
    assert kept >= 48


def test_ground_passes_the_margin_no_more_often_than_its_exponential_bound():
    """Monte Carlo against the bound the margin is set by (RangeSettings.ground_margin): a
    ground patch whose direction is one of the cell's hypotheses, 8 deg below a cue 5 deg
    down (where two rows at lambda / 2 hardly tell them apart), 15 dB per channel vector
    over the noise: ``R_g - R_t`` over the noise exceeds ``m`` in at most ``exp(-m)`` of the
    draws (the GLRT of one direction's two parameters: a unit exponential at high SNR; the
    cue's cone and the mirror's vector only lower it), for m = 1, 2 and 4."""
    check, rng = _check(), np.random.default_rng(11)
    u = direction_from_az_el(np.radians([4.0, -4.0]), np.radians([-13.0, -13.0]))
    a = steering(QUICK, u)
    n = 4000
    amp = math.sqrt(10 ** 1.5 / QUICK.n_rx) * np.exp(2j * np.pi * rng.random(n))
    diff = np.empty(n)
    for i in range(n):
        y = amp[i] * a[0] + _noise(rng, QUICK.n_rx)
        diff[i] = (span_residual(y, a[None], np.ones((1, 2), bool))
                   - target_residual(y, check.a_cue))
    for m in (1.0, 2.0, 4.0):
        bound = math.exp(-m)
        assert np.mean(diff > m) <= bound + 3 * math.sqrt(bound / n)
    # the mirror's second vector absorbs a noise dimension too, so the law sits about ten
    # times under the bound (4 % at m = 1); never so far under that the test is empty
    assert np.mean(diff > 1.0) > 0.01


def test_the_ground_in_the_cues_cone_is_ground():
    """Where the cell's own ground lies within the cue's cone (the cue 5 deg down meets the
    ground at 1147 m: the ridge there, straight ahead) no channel vector can tell a target
    from it: the cell is ground; 60 deg off in azimuth it is not."""
    check = _check()
    r = cc.HEIGHT_M / math.sin(math.radians(-cc.CUE_EL_DEG))
    ridge = -25.0 * math.cos(math.radians(cc.CUE_EL_DEG))
    assert check.in_cone(r, ridge)
    assert not check.in_cone(r, ridge * math.cos(math.radians(60)))


def test_a_cue_without_platform_motion_has_no_check():
    cube = np.zeros(QUICK.cube_shape, np.complex64)
    vc = Cue(0.0, math.radians(-5)).validated(QUICK)
    assert GroundCheck.of(cube, QUICK, vc, None) is None


@pytest.mark.parametrize("field,value", [("max_ground_cells", -1), ("max_ground_cells", 2.5),
                                         ("ground_cone_deg", math.nan),
                                         ("ground_ridge_mps", -1.0)])
def test_settings_are_validated(field, value):
    with pytest.raises(ValueError, match=field):
        RangeSettings(**{field: value})


def test_quick_clutter_cubes_lose_most_of_their_false_targets():
    """End to end on the quick profile's clutter-only cubes: without the platform's motion
    the local CFAR reports 7-10 ground cells per dwell (a cell's Doppler-fold aliases count
    once); with it none in seeds 0-2, and the candidates and cells taken for ground are
    counted in ``method``."""
    for seed in range(3):
        case = cc.clutter_only(seed, QUICK, COARSE)
        bare = estimate_ranges(case.cube, QUICK, replace(case.cue, platform_velocity=None,
                                                        height_agl_m=None))
        assert len(bare) >= 7
        fix = estimate_range(case.cube, QUICK, case.cue)
        assert not fix.detected and "candidates" in fix.method and "cells rejected" in fix.method


def test_a_pair_whose_first_vector_is_behind_the_radar_keeps_its_second():
    """``valid`` (False, True): the residual is the second vector's alone, never nan (a nan
    once made every comparison false and let such ground through)."""
    rng = np.random.default_rng(2)
    a = steering(QUICK, direction_from_az_el(np.radians([10.0, -20.0]), np.radians([-5.0,
                                                                                   -8.0])))
    y = 2.0 * a[1] + _noise(rng, QUICK.n_rx)
    got = span_residual(y, a[None], np.array([[False, True]]))
    m = a[1][:, None]
    want = float(np.sum(np.abs(y - m @ np.linalg.lstsq(m, y, rcond=None)[0]) ** 2))
    assert got == pytest.approx(want, rel=1e-9)


def _daa24_found(kind: str, seeds=range(12)) -> int:
    hits = 0
    for seed in seeds:
        case = getattr(cc, kind)(seed)
        fixes = estimate_ranges(case.cube, case.profile, case.cue)
        hits += bool(fixes) if case.range_m is None else any(
            abs(f.range - case.range_m) < 1.0 and abs(f.range_rate - case.rate_mps) < 1.0
            for f in fixes)
    return hits


@pytest.mark.slow
def test_issue_14_clutter_demands_on_daa24():
    """Issue 14's clutter demands, daa24, on seeds 0-11 (docs/range_estimation.md):
    clutter-only dwells report a target in at most 1 of 12 (measured 0 on seeds 0-29); a
    22 dB target nearer than the ground, inside its Doppler, found within 1 m in >= 11 of
    12 (measured 12; 7 before the bands and contrast of radar.selection, 11 before the
    check's fold-alias test, radar.clutter "Folds"; 29 of 30 on seeds 0-29)."""
    assert _daa24_found("clutter_only") <= 1
    assert _daa24_found("near_target") >= 11


@pytest.mark.slow
def test_issue_14_fast_target_demand_on_daa24():
    """A 25 dB target among the ground's ranges closing at 35-45 m/s: >= 10 of 12 (seeds
    0-11, measured 12; 10 before the rows' contrast and the fold-alias test)."""
    assert _daa24_found("fast_target") >= 10


def test_ground_just_off_the_ridge_in_a_cell_beyond_it_is_ground(monkeypatch):
    """A cell three Doppler bins beyond the ridge at 677 m (the ground 8.5 deg down there,
    the cue's cone reaching 8 deg) whose channel vector comes from the ground 3.5 deg off
    the ridge's azimuth: with the ridge band's hypotheses it is ground in every draw;
    tested against the ridge's direction alone (its neighbouring bins are beyond the ridge
    too: no mirror pair there) it passes as a target in most (the case a
    ground-acceptance dwell reported)."""
    p = PROFILES["daa24"]  # its Doppler bins (6 mm/s) are what make the band matter
    r = H / math.sin(math.radians(8.5))
    psi = math.asin(H / r)
    ridge = -25.0 * math.cos(psi)
    rate = ridge - 3 * p.doppler_bin  # beyond the ridge by more than the cell's bin
    u = ground_directions(r, H, np.array([math.radians(3.5)]), DOWN)
    a = steering(p, u)[0]

    def kept(check) -> int:
        rng = np.random.default_rng(7)
        n = 0
        for _ in range(100):
            y = math.sqrt(10 ** 2.5 / p.n_rx) * np.exp(2j * np.pi * rng.random()) * a
            y = y + _noise(rng, p.n_rx)
            n += not check._verdicts(y[None], r, rate, 0.0, check.margin)[0]
        return n

    # the check's geometry only: no cube is read (its noise is set to the draws' unit)
    check = GroundCheck.of(np.zeros((p.n_rx, 1, 1), np.complex64), p,
                           cc.clutter_cue().validated(p), None)
    check.__dict__["noise"] = 1.0
    assert kept(check) == 0
    monkeypatch.setattr("radar.clutter.RIDGE_BAND_STEPS", 0)
    assert kept(check) > 50


#: daa24's 1024 chirps (folds 6.4 m of migration apart) with 500 samples (to 600 m)
LONG = PROFILES["daa24"].with_(samples_per_chirp=500, sample_rate=0.5e6, name="long24")


def _ridge_alias_dwell(with_target: bool):
    """A ridge of 20 dB points straight ahead at the ground's depression and ridge rate,
    ``ridge(r) = -25 cos(asin(100 / r))``, every range bin from 400 to 520 m, and (or not) a
    22 dB point target at 460 m two folds and 0.1 m/s beyond the ridge there (inside the
    aliases' ridge band, where the check tests the ridge's direction), at a cue 10 deg down
    (the ridge 12.6 deg down there: two rows hardly tell them apart). Returns the check,
    the target's ``(range, rate)`` and a ridge alias's cell in the target's fold, at 430 m."""
    p = LONG
    rng = np.random.default_rng(5)
    t_ref = Geometry.of(p).t_ref

    def ridge(r):
        return -25.0 * math.cos(math.asin(H / r))

    def amp(snr_db):
        return amplitude_for_snr(snr_db - coherent_gain_db(p), phase_rad=2 * math.pi
                                 * rng.random())

    def point(r0, v, u, snr_db):
        return Target(lambda t, r0=r0, v=v: r0 + v * (np.asarray(t) - t_ref), u, amp(snr_db))

    targets = [point(r, ridge(r), ground_directions(r, H, 0.0, DOWN), 20.0)
               for r in np.arange(400.0, 520.0, p.range_bin)]
    cue = Cue(0.0, math.radians(-10.0), platform_velocity=tuple(V), height_agl_m=H)
    r_t = 460.0
    v_t = ridge(r_t) + 2 * p.rate_span - 0.1
    if with_target:
        targets.append(point(r_t, v_t, cue.validated(p).u, 22.0))
    cube = CubeSynthesizer(p).synthesize(targets, seed=5)
    check = GroundCheck.of(cube, p, cue.validated(p), None)
    return check, (r_t, v_t), (430.0, ridge(430.0) + 2 * p.rate_span)


def _ground(check, cell) -> bool:
    y, _ = channel_amplitudes(check.cube, check.profile, cell[0], cell[1], 0.0, None)
    return bool(check._verdicts(y[None], cell[0], cell[1], 0.0, check.margin)[0])


def test_a_point_on_a_ridge_alias_is_a_target_and_the_alias_is_ground():
    """The fold-alias blindness (module docstring, "Folds"): the target's cell is ground by
    the residuals alone (the alias hypothesis' ridge direction fits it as well as the cue),
    a target once it stands out (:meth:`GroundCheck.stands_out`); a cell of the ridge's
    alias stays ground either way, with the target there or not."""
    check, target, alias = _ridge_alias_dwell(with_target=True)
    assert check.stands_out(*target, 0.0)[0] and not _ground(check, target)
    assert not check.stands_out(*alias, 0.0)[0] and _ground(check, alias)
    blind = replace(check, locus_min=math.inf)
    assert _ground(blind, target)
    empty, _, alias = _ridge_alias_dwell(with_target=False)
    assert _ground(empty, target) and _ground(empty, alias)


def test_stage_1_cells_are_judged_at_their_own_acceleration(monkeypatch):
    """The beam of a cue with a line of sight rate has each range bin's geometric
    acceleration ``rho w^2`` removed, so its stage-1 cells hold accelerations relative to
    it: the check reads the cube, so it gets theirs plus ``rho w^2`` (at 0 a drone's cell
    was smeared into the ground's fit and lost: enc-1-0060, issue 15)."""
    seen = []
    real = GroundCheck.on_ground

    def spy(self, range_m, rate_mps, accel_mps2):
        seen.append((np.asarray(range_m), np.asarray(accel_mps2)))
        return real(self, range_m, rate_mps, accel_mps2)

    monkeypatch.setattr(GroundCheck, "on_ground", spy)
    case = cc.clutter_only(0, QUICK, COARSE)
    w = 0.02
    estimate_ranges(case.cube, QUICK, replace(case.cue, los_rate=w, accel_max=0.0))
    assert seen
    for r, a in seen:
        assert np.allclose(a, r * w**2)


def test_one_source_near_the_cue_fits_within_fit_max_as_often_as_its_quantile():
    """Monte Carlo of :attr:`GroundCheck.fit_max`: a source 20 dB per channel inside the
    cue's cone plus unit noise leaves a residual over it in about ``1 - FIT_QUANTILE`` of
    draws (at most; the cone's search fits some noise), a source 10 deg off the cue in
    most."""
    p = PROFILES["daa24"]
    check = GroundCheck.of(np.zeros((p.n_rx, 1, 1), np.complex64), p,
                           cc.clutter_cue().validated(p), None)
    check.__dict__["noise"] = 1.0
    rng = np.random.default_rng(11)
    cue = cc.clutter_cue()
    inside = steering(p, direction_from_az_el(cue.az + math.radians(1.0),
                                              cue.el - math.radians(1.0))[None])[0]
    off = steering(p, direction_from_az_el(cue.az + math.radians(10.0), cue.el)[None])[0]
    n = 4000
    over = sum(target_residual(10.0 * np.exp(2j * np.pi * rng.random()) * inside
                               + _noise(rng, p.n_rx), check.a_cue) > check.fit_max
               for _ in range(n))
    assert over <= 3 * n * (1 - clutter.FIT_QUANTILE) + 3
    far = sum(target_residual(10.0 * off + _noise(rng, p.n_rx), check.a_cue) > check.fit_max
              for _ in range(200))
    assert far > 150


def test_a_stage_1_cell_off_a_points_peak_gets_no_verdict():
    """A coarse search's cell can lie Doppler bins from a point's full-dwell peak (the grouped
    search's rate step is a fraction of a fold: 8 Doppler bins on daa24 at a quarter of it),
    where the point's echo is gone: its channel vector is noise, which both hypotheses fit
    alike, so the margin alone called it ground and the point was lost before the screen
    could find its peak (ground-acceptance's head-on aircraft). Such a cell is kept
    (:attr:`GroundCheck.echo_min`); the peak is a target; on noise alone a cell is ground
    no more often than noise passes ``echo_min``."""
    p = LONG
    rng = np.random.default_rng(8)
    t_ref = Geometry.of(p).t_ref
    cue = Cue(0.0, math.radians(-3.0), platform_velocity=tuple(V), height_agl_m=H)
    r0, v0 = 450.0, -40.0
    amp = amplitude_for_snr(25.0 - coherent_gain_db(p), phase_rad=2 * math.pi * rng.random())
    point = Target(lambda t: r0 + v0 * (np.asarray(t) - t_ref), cue.validated(p).u, amp)
    check = GroundCheck.of(CubeSynthesizer(p).synthesize([point], seed=8), p,
                           cue.validated(p), None)
    off = (r0, v0 + 2 * p.doppler_bin)  # a null of the point's Doppler response
    y, _ = channel_amplitudes(check.cube, p, *off, 0.0, None)
    assert np.vdot(y, y).real < check.echo_min
    assert check._verdicts(y[None], *off, 0.0, check.screen_margin)[0]  # why: the margin
    assert not check.on_ground(np.array([off[0], r0]), np.array([off[1], v0]),
                               np.zeros(2)).any()
    # noise alone: cells on the ground's locus at 300-500 m
    empty = GroundCheck.of(CubeSynthesizer(p).synthesize([], seed=9), p, cue.validated(p),
                           None)
    r = rng.uniform(300.0, 500.0, 400)
    v = ground_rate(ground_directions(r, H, rng.uniform(-0.5, 0.5, r.size), DOWN), V)
    assert empty.on_ground(r, v, np.zeros(r.size)).sum() <= 3 * r.size * (
        1 - clutter.FIT_QUANTILE) + 3


def test_noise_passes_echo_min_as_often_as_its_quantile():
    """Monte Carlo of :attr:`GroundCheck.echo_min`: unit noise channel vectors pass it in
    ``1 - FIT_QUANTILE`` of draws, within three binomial standard deviations."""
    p = PROFILES["daa24"]
    check = GroundCheck.of(np.zeros((p.n_rx, 1, 1), np.complex64), p,
                           cc.clutter_cue().validated(p), None)
    check.__dict__["noise"] = 1.0
    rng = np.random.default_rng(12)
    n = 200_000
    y = _noise(rng, (n, p.n_rx))
    over = int((np.sum(np.abs(y) ** 2, axis=1) > check.echo_min).sum())
    q = 1 - clutter.FIT_QUANTILE
    assert abs(over - n * q) <= 3 * math.sqrt(n * q * (1 - q))


def test_a_sweep_is_clear_exactly_when_no_folds_ridge_lies_in_it():
    """:meth:`GroundCheck.sweep_clear` against a naive loop over folds and over ranges
    crossed: the swept rates, widened by half the ridge tolerance, hold no ``ridge(r) + k
    rate_span`` of either ridge for any ``r`` the cell migrates through (sampled finely: a
    clear verdict admits no sampled fold, a blocked one a fold within the samples' step)."""
    p = LONG
    check = GroundCheck.of(np.zeros((p.n_rx, 1, 1), np.complex64), p,
                           Cue(0.0, -0.1, platform_velocity=tuple(V),
                               height_agl_m=H).validated(p), None)
    rng = np.random.default_rng(21)
    folds = np.arange(-40, 41) * p.rate_span

    def hit(v, half, ridges) -> bool:
        return any(v - half <= rho + f <= v + half for rho in ridges for f in folds)

    clear = 0
    for _ in range(300):
        r, v, a = rng.uniform(150.0, 550.0), rng.uniform(-60.0, 30.0), rng.uniform(-3.0, 3.0)
        half = 0.5 * abs(a) * p.dwell_time + 0.5 * check.ridge_tolerance_mps
        reach = 0.5 * abs(v) * p.dwell_time
        ranges = np.maximum(np.linspace(r - reach, r + reach, 401), H)
        ridges = np.concatenate(ground_rate_span(ranges, H, V, DOWN))
        step = float(np.max(np.abs(np.diff(ground_rate_span(ranges, H, V, DOWN)[0]))))
        got = check.sweep_clear(r, v, a)
        clear += got
        assert not hit(v, half, ridges) if got else hit(v, half + step + 1e-9, ridges)
    assert 30 < clear < 270  # both verdicts are exercised


def test_an_accelerating_target_closing_faster_than_the_ground_is_found():
    """A 16 dB point at 460 m, 29 deg off the platform's track, closing at 40 m/s (beyond
    the fastest ground, 25 m/s) and accelerating at 0.5 m/s^2, at a cue 10 deg down where
    the ground lies 12.6 deg down: the ground's aliases of several folds are hypotheses, one
    at its azimuth three folds away, and
    two rows hardly tell the depressions apart, so the residuals alone call it ground. Its
    sweep (0.5 m/s) crosses no fold's ridge (:meth:`GroundCheck.sweep_clear`), so it is
    judged as a point of its own fold and kept; judged only when it sweeps under
    ``SWEEP_MAX_MPS`` it is blind (enc-1-0004's VTOL at signal level, issue 15). A cell
    whose sweep crosses a ridge alias is not freed so."""
    p = LONG
    rng = np.random.default_rng(6)
    t_ref = Geometry.of(p).t_ref
    r0, acc = 460.0, 0.5
    lo = float(ground_rate_span(r0, H, V, DOWN)[0])
    # the azimuth where the ground's rate is half a fold from the ridge's, and a rate three
    # folds beyond that ground's: its alias three folds away lies at the target's azimuth,
    # while every fold's ridge is half a fold from it
    az = math.acos(1.0 - 0.5 * p.rate_span / abs(lo))
    v0 = lo * math.cos(az) - 3 * p.rate_span
    cue = Cue(az, math.radians(-10.0), platform_velocity=tuple(V), height_agl_m=H)
    amp = amplitude_for_snr(16.0 - coherent_gain_db(p), phase_rad=2 * math.pi * rng.random())
    point = Target(lambda t: r0 + v0 * (np.asarray(t) - t_ref)
                   + 0.5 * acc * (np.asarray(t) - t_ref) ** 2, cue.validated(p).u, amp)
    check = GroundCheck.of(CubeSynthesizer(p).synthesize([point], seed=6), p,
                           cue.validated(p), None)
    assert check.sweep_clear(r0, v0, acc) and acc * p.dwell_time > clutter.SWEEP_MAX_MPS
    y, _ = channel_amplitudes(check.cube, p, r0, v0, acc, None)
    k, *_ = check.hypotheses(r0, v0)
    assert 0 not in k and len(k) > 0  # only the ground's aliases
    r_t = target_residual(y, check.a_cue)
    assert check.ground_residual(y, r0, v0) <= r_t + check.margin * check.noise  # a tie
    assert not check._verdicts(y[None], r0, v0, acc, check.margin)[0]
    blind = replace(check)
    object.__setattr__(blind, "sweep_clear", lambda *_: False)
    assert blind._verdicts(y[None], r0, v0, acc, check.margin)[0]
    # a sweep through the closing ridge's alias two folds away is not clear
    assert not check.sweep_clear(r0, lo - 2 * p.rate_span + 0.2, acc)
