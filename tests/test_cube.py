import numpy as np
import pytest
from oracles import naive_target_cube

from radar import PROFILES, SPEED_OF_LIGHT, radarlog77
from sim.cube import CubeSynthesizer, GroundClutter, Spur, Target, amplitude_for_snr

C = SPEED_OF_LIGHT
SMALL = radarlog77().with_(rx_positions=PROFILES["radarlog77"].rx_positions[:4],
                           chirps_per_dwell=48, samples_per_chirp=640)


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def test_fixed_direction_matches_slow_formula_to_float32():
    u = unit([0.95, 0.2, -0.1])
    tg = Target.kinematic(300.0, -45.0, 3.0, 0.5, direction=u, amplitude=0.7 * np.exp(0.3j))
    fast = CubeSynthesizer(SMALL).synthesize([tg], noise=False)
    ref = naive_target_cube(SMALL, tg.range_m, lambda t: u, amplitude=tg.amplitude)
    assert fast.dtype == np.complex64 and fast.shape == SMALL.cube_shape
    assert np.max(np.abs(fast - ref)) < 1e-6


def test_full_size_moving_target_matches_slow_formula():
    p = PROFILES["radarlog77"]
    tg = Target.cartesian([120.0, 40.0, -25.0], [-40.0, 6.0, 3.0], [1.5, 0.0, -0.5])
    fast = CubeSynthesizer(p).synthesize([tg], noise=False)
    ref = naive_target_cube(p, tg.range_m, tg.direction)
    assert np.max(np.abs(fast - ref)) < 1e-6


def test_several_targets_any_trajectory_and_gains():
    rng = np.random.default_rng(11)
    gains = np.exp(1j * rng.uniform(-1, 1, SMALL.n_rx)) * rng.uniform(0.7, 1.3, SMALL.n_rx)

    def rho(t):  # a non-polynomial trajectory: a weave in range
        return 150.0 + 8.0 * t + 0.02 * np.sin(2 * np.pi * 1.5 * t)

    def turning(t):  # a slowly changing direction
        az = 0.2 + 0.05 * np.asarray(t)
        return np.stack([np.cos(az), np.sin(az), np.full_like(az, -0.05)], axis=-1) / np.sqrt(
            1 + 0.05**2)

    targets = [Target(rho, turning, 1.0), Target.kinematic(80.0, 3.0, direction=[1, 0, 0],
                                                           amplitude=0.5j)]
    fast = CubeSynthesizer(SMALL).synthesize(targets, gains=gains, noise=False)
    def direction(t):
        return t.direction if callable(t.direction) else (lambda _, d=t.direction: d)

    ref = sum(naive_target_cube(SMALL, t.range_m, direction(t), amplitude=t.amplitude,
                                gains=gains) for t in targets)
    assert np.max(np.abs(fast - ref)) < 2e-6


def test_beat_frequency_maps_to_range_and_doppler_phase_advances():
    p = SMALL
    r0, v = 100.0 + 0.3 * p.range_bin, 0.05  # slow: stays in one bin
    cube = CubeSynthesizer(p).synthesize([Target.kinematic(r0, v)], noise=False)
    spec = np.fft.fft(cube[0], axis=-1)
    peak = np.argmax(np.abs(spec[0]))
    # rho = f_b c T_c / (2 beta), bin spacing fs / N
    assert peak == round(r0 / p.range_bin)
    # receding target: slow-time phase advances by 4 pi f0 v T_h / c per chirp
    ph = np.unwrap(np.angle(spec[:, peak]))
    slope = np.polyfit(np.arange(p.chirps_per_dwell), ph, 1)[0]
    assert slope == pytest.approx(4 * np.pi * p.f0 * v * p.chirp_interval / C, rel=2e-3)


def test_spur_is_a_fixed_tone():
    p = SMALL
    fb = 37 * p.sample_rate / p.samples_per_chirp
    fd = 5 / p.dwell_time
    spur = Spur(fb, fd, amplitude=2.0 * np.exp(0.4j))
    syn = CubeSynthesizer(p)
    cube = syn.synthesize(spurs=[spur], noise=False)
    img = np.fft.fft2(cube[2])
    idx = np.unravel_index(np.argmax(np.abs(img)), img.shape)
    assert idx == (5, 37)
    assert abs(img[idx]) == pytest.approx(2.0 * p.chirps_per_dwell * p.samples_per_chirp, rel=1e-5)
    # same pixel and phase in every dwell
    np.testing.assert_array_equal(cube, syn.synthesize(spurs=[spur], noise=False))


def test_gains_multiply_each_channel():
    g = np.array([1.0, 0.5j, -0.8, 1.2 * np.exp(-0.7j)])
    tg = [Target.kinematic(60.0, 1.0, direction=unit([1, 0.1, 0.2]))]
    syn = CubeSynthesizer(SMALL)
    plain = syn.synthesize(tg, noise=False)
    with_g = syn.synthesize(tg, gains=g, noise=False)
    np.testing.assert_allclose(with_g, plain * g[:, None, None].astype(np.complex64),
                               rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="gains must be 4 finite"):
        syn.synthesize(tg, gains=np.ones(3))


def test_noise_statistics_and_determinism():
    syn = CubeSynthesizer(SMALL, noise_power=2.0)
    w = syn.synthesize(seed=5).astype(np.complex128).ravel()
    n = w.size
    assert np.mean(np.abs(w) ** 2) == pytest.approx(2.0, abs=4 * 2.0 / np.sqrt(n))
    assert abs(np.mean(w * w)) < 4 * 2.0 / np.sqrt(n)  # circular
    assert np.var(w.real) == pytest.approx(1.0, abs=0.03)
    a = syn.synthesize(seed=5)
    np.testing.assert_array_equal(a, CubeSynthesizer(SMALL, noise_power=2.0, workers=1)
                                  .synthesize(seed=5))
    assert not np.array_equal(a, syn.synthesize(seed=6))


def test_clutter_is_zero_doppler():
    syn = CubeSynthesizer(SMALL)
    cube = syn.synthesize(clutter=GroundClutter(20.0, 16), seed=3, noise=False)
    dop = np.fft.fft(cube, axis=1)
    e = np.sum(np.abs(dop) ** 2, axis=(0, 2))
    assert e[0] / e.sum() > 0.999
    np.testing.assert_array_equal(cube, syn.synthesize(clutter=GroundClutter(20.0, 16), seed=3,
                                                       noise=False))


def test_amplitude_for_snr_and_bad_targets():
    assert abs(amplitude_for_snr(-20.0, 4.0)) ** 2 == pytest.approx(0.04)
    with pytest.raises(ValueError, match="non-zero"):
        Target.kinematic(10.0, direction=[0, 0, 0])
    bad = Target(lambda t: np.full(np.shape(t), np.nan), [1, 0, 0])
    with pytest.raises(ValueError, match="finite ranges"):
        CubeSynthesizer(SMALL).synthesize([bad])
