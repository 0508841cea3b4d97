import math

import numpy as np
import pytest
from radar_fixtures import FULL77, SMALL77, target_cube

from radar import METHODS, Calibration, Cue, RangeSettings, estimate_range
from radar.candidates import Candidates
from radar.dwell import Geometry
from radar.motion import MotionBasis
from radar.screen import seed_parameters
from sim.cube import CubeSynthesizer

P = SMALL77


@pytest.fixture(scope="module")
def noise_cube():
    return CubeSynthesizer(P).synthesize(seed=11)


@pytest.mark.parametrize("make,match", [
    (lambda c: c.astype(np.complex128), "must be complex64"),
    (lambda c: c.real.copy(), "must be complex64"),
    (lambda c: c[0], "rank 3"),
    (lambda c: c[:, :-1], "does not match the profile"),
    (lambda c: c.tolist(), "numpy array"),
])
def test_malformed_cubes_raise(noise_cube, make, match):
    with pytest.raises(ValueError, match=match):
        estimate_range(make(noise_cube), P, Cue(0.0, 0.0))


def test_non_finite_values_and_bad_cues_raise(noise_cube):
    bad = noise_cube.copy()
    bad[3, 5, 7] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        estimate_range(bad, P, Cue(0.0, 0.0))
    bad[3, 5, 7] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        estimate_range(bad, P, Cue(0.0, 0.0))
    for cue, match in [
        (Cue(float("nan"), 0.0), "Cue.az must be finite"),
        (Cue(0.0, float("inf")), "Cue.el must be finite"),
        (Cue("left", 0.0), "Cue.az must be a number"),
        (Cue(math.radians(80), 0.0), "outside the radar's 120 deg field of view"),
        (Cue(0.0, 0.0, range_window=(50.0, 10.0)), "min < max"),
        (Cue(0.0, 0.0, range_window=(500.0, 600.0)), "outside the profile's span"),
        (Cue(0.0, 0.0, rate_window=(1.0, float("nan"))), "finite"),
        (Cue(0.0, 0.0, accel_max=-1.0), "accel_max must be finite and >= 0"),
        (Cue(0.0, 0.0, platform_velocity=(25.0, 0.0)), "platform_velocity must be 3 finite"),
        (Cue(0.0, 0.0, platform_velocity=(25.0, 0.0, math.nan)), "platform_velocity"),
        (Cue(0.0, 0.0, height_agl_m=-5.0), "height_agl_m must be a finite number >= 0"),
        (Cue(0.0, 0.0, height_agl_m=math.inf), "height_agl_m"),
    ]:
        with pytest.raises(ValueError, match=match):
            estimate_range(noise_cube, P, cue)
    with pytest.raises(ValueError, match="unknown method"):
        estimate_range(noise_cube, P, Cue(0.0, 0.0), method="magic")
    with pytest.raises(ValueError, match="calibration has 3 gains"):
        estimate_range(noise_cube, P, Cue(0.0, 0.0), calibration=Calibration(np.ones(3)))


def test_noise_only_is_a_well_formed_miss(noise_cube):
    fix = estimate_range(noise_cube, P, Cue(0.0, 0.0, rate_window=(-10.0, 10.0)))
    assert fix.detected is False
    assert fix.t_ref == pytest.approx(Geometry.of(P).t_ref)
    # accel_max None: the constant-velocity and the span's searches, at half pfa each
    assert fix.method.startswith(("keystone", "groups")) and "constant velocity or" in fix.method


@pytest.mark.parametrize("r0,v,a,window,accel", [
    (40.0, 12.3, 0.0, (-20.0, 20.0), None),
    (70.0, -35.0, 0.0, (-50.0, 50.0), None),
    (30.0, 2.0, 5.0, (-4.0, 4.0), 6.0),
])
def test_accurate_fix_of_a_strong_target(r0, v, a, window, accel):
    u = np.array([1.0, 0.12, -0.05])
    u /= np.linalg.norm(u)
    cube = target_cube(P, r0, v, a, snr_out_db=25.0, u=u, seed=5)
    cue = Cue(math.atan2(u[1], u[0]) + math.radians(0.4),
              math.atan2(-u[2], math.hypot(u[0], u[1])) - math.radians(0.3),
              rate_window=window, accel_max=accel)
    fix = estimate_range(cube, P, cue)
    assert fix.detected
    assert fix.range == pytest.approx(r0, abs=5 * fix.range_std + 0.005)
    assert fix.range_rate == pytest.approx(v, abs=5 * fix.range_rate_std + 1e-3)
    assert fix.snr_db == pytest.approx(25.0, abs=1.5)
    if accel:
        assert fix.accel == pytest.approx(a, abs=0.2)
        assert fix.method.startswith("groups")
    # the same cube gives the same fix, on any number of threads
    assert estimate_range(cube, P, cue) == fix
    assert estimate_range(cube, P, cue, settings=RangeSettings(workers=1)) == fix
    assert estimate_range(cube, P, cue, settings=RangeSettings(workers=3)) == fix


def test_crlb_matches_the_spread_of_estimates():
    errs, stds, rate_errs, rate_stds = [], [], [], []
    for seed in range(24):
        cube = target_cube(P, 55.0, 7.0, snr_out_db=22.0, seed=100 + seed)
        fix = estimate_range(cube, P, Cue(0.0, 0.0, rate_window=(0.0, 14.0)))
        assert fix.detected
        errs.append(fix.range - 55.0)
        stds.append(fix.range_std)
        rate_errs.append(fix.range_rate - 7.0)
        rate_stds.append(fix.range_rate_std)
    ratio = np.std(errs) / np.mean(stds)
    rate_ratio = np.std(rate_errs) / np.mean(rate_stds)
    assert 0.6 < ratio < 1.7 and 0.6 < rate_ratio < 1.7
    assert abs(np.mean(errs)) < 3 * np.mean(stds) / np.sqrt(len(errs)) + 2e-3


def test_calibration_removes_gain_errors():
    rng = np.random.default_rng(9)
    gains = np.exp(1j * rng.uniform(-1, 1, P.n_rx)) * rng.uniform(0.8, 1.2, P.n_rx)
    gains /= np.sqrt(np.mean(np.abs(gains) ** 2))
    u = np.array([1.0, 0.3, 0.2])
    u /= np.linalg.norm(u)
    cue = Cue(math.atan2(u[1], u[0]), math.atan2(-u[2], math.hypot(u[0], u[1])),
              rate_window=(-5.0, 5.0))
    clean = estimate_range(target_cube(P, 60.0, 1.0, u=u, snr_out_db=22.0, seed=1), P, cue)
    cube = target_cube(P, 60.0, 1.0, u=u, snr_out_db=22.0, seed=1, gains=gains)
    raw = estimate_range(cube, P, cue)
    fixed = estimate_range(cube, P, cue, calibration=Calibration(gains))
    # SNR over the local level of 256 reference cells: about 0.35 dB of its own spread
    assert fixed.snr_db == pytest.approx(clean.snr_db, abs=0.7)
    assert raw.snr_db < fixed.snr_db - 0.5


@pytest.mark.parametrize("method", [m for m in METHODS if m != "auto"])
def test_every_method_runs_and_the_paper_detectors_find_a_strong_target(method):
    cube = target_cube(P, 42.0, 3.0, snr_out_db=28.0, seed=4)
    fix = estimate_range(cube, P, Cue(0.0, 0.0, rate_window=(-6.0, 6.0)), method=method)
    assert isinstance(fix.range, float) and fix.method
    if method != "dpt":
        assert fix.detected and fix.range == pytest.approx(42.0, abs=0.3)


# ---- the demands on the full radarlog77 set-up (slow) ----------------------------
def _campaign(case, snr_db, n, seed0):
    from frames import az_el_from_direction

    g = Geometry.of(FULL77)
    good = 0
    for i in range(n):
        rng = np.random.default_rng(seed0 + i)
        u = np.array([1, rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2)])
        u /= np.linalg.norm(u)
        az, el = az_el_from_direction(u)
        r0 = rng.uniform(30, 350)
        a, accel = 0.0, None
        if case == "cv":
            v, window = rng.uniform(-5.8, 5.8), (-5.8, 5.8)
        elif case == "uam":
            v, window = rng.choice([-1, 1]) * rng.uniform(15, 45), (-50.0, 50.0)
        else:
            v, a, window, accel = rng.uniform(-2.9, 2.9), rng.uniform(-2.8, 2.8), (-2.9, 2.9), 2.8
        cube = target_cube(FULL77, r0, v, a, snr_out_db=snr_db, u=u, seed=seed0 + i,
                           phase=rng.uniform(0, 2 * np.pi))
        d = np.deg2rad(0.35)
        cue = Cue(float(az) + d * rng.uniform(-1, 1), float(el) + d * rng.uniform(-1, 1),
                  rate_window=window, accel_max=accel)
        fix = estimate_range(cube, FULL77, cue)
        good += fix.detected and abs(fix.range - r0) < 1.0
        assert abs(fix.t_ref - g.t_ref) < 1e-12
    return good


@pytest.mark.slow
@pytest.mark.parametrize("case,snr_db", [("cv", 16.0), ("uam", 17.0), ("ca", 19.0)])
def test_demand_seven_of_eight_within_the_loss_budget(case, snr_db):
    # ideal ~14 dB; budgets: cv 2 dB, uam 3 dB, ca 5 dB
    assert _campaign(case, snr_db, 32, {"cv": 1000, "uam": 2000, "ca": 3000}[case]) >= 28


@pytest.mark.slow
@pytest.mark.parametrize("window,accel", [((-5.8, 5.8), None), ((-50.0, 50.0), None),
                                          ((-2.9, 2.9), 2.8)])
def test_demand_false_alarms_on_noise(window, accel):
    syn = CubeSynthesizer(FULL77)
    alarms = sum(estimate_range(syn.synthesize(seed=700 + i), FULL77,
                                Cue(0.0, 0.0, rate_window=window, accel_max=accel)).detected
                 for i in range(8))
    assert alarms <= 1


def test_settings_validation():
    with pytest.raises(ValueError, match="pfa"):
        RangeSettings(pfa=0.0)


def test_seed_parameters_are_the_least_squares_fit_of_each_trajectory():
    """Oracle: one least-squares fit of the sampled trajectory per candidate."""
    p = SMALL77
    g = Geometry.of(p)
    basis = MotionBasis("pca-ncv", 4, g.t_ref, g.duration)
    t = np.arange(p.chirps_per_dwell) * p.chirp_interval
    f, _ = basis.values(t)
    rng = np.random.default_rng(5)
    cand = Candidates(rng.uniform(20, 300, 6), rng.uniform(-50, 50, 6), rng.uniform(-3, 3, 6),
                      np.ones(6))
    got = seed_parameters(basis, f, t, cand)
    s = t - basis.t_ref
    for i in range(6):
        traj = cand.range_m[i] + cand.rate_mps[i] * s + cand.accel_mps2[i] * s**2 / 2
        want, *_ = np.linalg.lstsq(f, traj, rcond=None)
        np.testing.assert_allclose(got[i], want, rtol=1e-9, atol=1e-9)
    poly = seed_parameters(MotionBasis("poly", 2, g.t_ref, g.duration), f, t, cand)
    np.testing.assert_array_equal(poly, np.stack([cand.range_m, cand.rate_mps,
                                                  cand.accel_mps2 / 2], axis=1))


@pytest.mark.parametrize("method", METHODS)
def test_an_all_zero_cube_is_a_well_formed_miss(method):
    """CONTRACT 3: a well-formed cube never raises; an empty one holds no target (it raised
    ZeroDivisionError: a zero noise floor)."""
    zero = np.zeros(P.cube_shape, np.complex64)
    for accel in (None, 3.0):
        fix = estimate_range(zero, P, Cue(0.0, 0.0, rate_window=(-5.0, 5.0), accel_max=accel),
                             method=method)
        assert fix.detected is False and "empty beam" in fix.method


def test_an_all_zero_cube_elsewhere():
    from radar import detect_targets, estimate_doa, range_doppler_image

    zero = np.zeros(P.cube_shape, np.complex64)
    img = range_doppler_image(zero, P)
    assert img.noise_floor > 0 and np.all(img.snr == 0) and detect_targets(img) == []
    miss = estimate_range(zero, P, Cue(0.0, 0.0))
    with pytest.raises(ValueError, match="no echo"):
        estimate_doa(zero, P, type("Cell", (), {"range": 40.0, "range_rate": 1.0})())
    assert not miss.detected


@pytest.mark.parametrize("value", [np.inf, -np.inf, complex(0.0, np.inf), complex(np.nan, 0)])
def test_non_finite_values_raise_in_every_entry_point(noise_cube, value):
    from radar import calibrate, estimate_doa, range_doppler_image

    bad = noise_cube.copy()
    bad[2, 7, 9] = value
    cell = type("Cell", (), {"range": 40.0, "range_rate": 1.0})()
    for call in (lambda: estimate_range(bad, P, Cue(0.0, 0.0)),
                 lambda: estimate_range(bad, P, Cue(0.0, 0.0), method="fft"),
                 lambda: estimate_range(bad, P, Cue(0.0, 0.0, accel_max=3.0)),
                 lambda: estimate_range(bad, P, Cue(0.0, 0.0), settings=RangeSettings(
                     max_cells=1.0)),  # refused, still checked
                 lambda: range_doppler_image(bad, P),
                 lambda: estimate_doa(bad, P, cell)):
        with pytest.raises(ValueError, match="non-finite"):
            call()
    with pytest.raises(ValueError):
        calibrate(bad, P, [1.0, 0.0, 0.0], 40.0)


def test_accel_max_none_searches_the_profile_span():
    """CONTRACT 3: accel_max None is the profile's span (max_accel_mps2), not constant
    velocity: an accelerating target that the constant-velocity search loses is found, and a
    constant-velocity one still by the coherent search."""
    from radar_fixtures import MID24

    for accel, search in ((0.0, "keystone"), (6.0, "groups"), (-15.0, "groups")):
        cube = target_cube(MID24, 700.0, -35.0, accel, snr_out_db=22.0, seed=5)
        fix = estimate_range(cube, MID24, Cue(0.0, 0.0))
        assert fix.detected and fix.method.startswith(search), fix
        assert fix.range == pytest.approx(700.0, abs=0.5) and fix.accel == pytest.approx(
            accel, abs=0.3)
        cv = estimate_range(cube, MID24, Cue(0.0, 0.0, accel_max=0.0))
        assert cv.method == "keystone+ml-pca1" and (cv.detected == (accel == 0.0))
    # radarlog77's 1 s dwell at 77 GHz cannot afford its span inside the budget: the
    # accelerating search is refused, and said so
    from radar import dwell_budget

    assert dwell_budget(FULL77, Cue(0.0, 0.0)).coarsened == ("groups search refused",)


def test_residues_of_a_strong_echo_leave_the_list():
    """A weaker fix at a stronger one's range and a whole number of folds from its rate (the
    subtraction's residue at the aliases, their range moved by the coupling), or within
    ``PLOT_RATE_MPS`` of its rate (its residue about itself), leaves the list; a fix half a
    fold away, just past the plot's rate or range, or at another range, stays (closed-form
    cells)."""
    from radar import PROFILES
    from radar.range_estimation import PLOT_RATE_MPS, _without_residues
    from radar.types import RangeFix

    p = PROFILES["daa24"]
    span, coupling = p.rate_span, p.f0 / p.chirp_slope

    def fix(r, v, snr):
        return RangeFix(True, r, v, 0.5, snr, 0.1, 0.01, "t")

    strong = fix(333.0, -69.4, 35.0)
    ghosts = [fix(333.0 - k * span * coupling, -69.4 + k * span, 35.0 - 5 * abs(k))
              for k in (-2, -1, 1, 3)]
    # an alias peaks off the exact fold within its Doppler width (its migration's
    # mismatch: 1024 chirps, 6.4 m a fold, 5.3 Doppler bins; 3 guard widths)
    width = span * p.dwell_time / p.range_bin * p.doppler_bin
    ghosts.append(fix(333.0 - span * coupling, -69.4 + span + 2.5 * width, 28.0))
    ghosts += [fix(333.0, -69.4, 12.0), fix(333.1, -69.2, 15.0),
               fix(333.0 + 2.9 * p.range_bin, -69.4 - 0.95 * PLOT_RATE_MPS, 9.0)]
    others = [fix(333.0, -69.4 + 0.5 * span, 20.0), fix(360.0, -69.4 + span, 20.0),
              fix(333.0 - span * coupling, -69.4 + span + 3.5 * width, 20.0),
              fix(333.0, -69.4 + 1.05 * PLOT_RATE_MPS, 20.0),
              fix(333.0 + 3.1 * p.range_bin, -69.4, 20.0)]
    kept = _without_residues([strong, *ghosts, *others], p)
    assert kept == [strong, *others]
