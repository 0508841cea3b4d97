"""The scenario's [world] and [errors] in the sensors (sim.sensors)."""

import math

import numpy as np
import pytest

from frames import az_el_from_direction, rotation_from_rpy
from radar import PROFILES, Cue
from sim.ground import GroundSettings, ring_power
from sim.scenario import parse_scenario
from sim.sensors import ScenarioSensors, misaligned
from vision import DetectorSettings

DOC = {
    "scenario": {"name": "e", "duration_s": 10.0, "seed": 4,
                 "origin": {"lat": 30.0, "lon": -97.0, "alt_m": 400.0}},
    "ownship": {"position_ned_m": [0.0, 0.0, -120.0], "velocity_ned_mps": [25.0, 0.0, 0.0]},
    "intruder": [{"id": "a", "position_ned_m": [800.0, 100.0, -150.0],
                  "velocity_ned_mps": [-30.0, 5.0, 0.0], "rcs_m2": 5.0, "span_m": 8.0}],
}


def scenario(**tables):
    doc = {k: (dict(v) if isinstance(v, dict) else v) for k, v in DOC.items()}
    doc.update(tables)
    return parse_scenario(doc)


EXACT = DetectorSettings(pd_max=1.0, pixel_sigma_px=0.0, false_alarm_rate=0.0)


def _bearing(sensors, t):
    (det,) = [d for d in sensors.camera_frame(t) if d.truth_id == "a"]
    return np.array([det.az_rad, det.el_rad])


def _true_bearing(sensors, t):
    return np.array([float(a) for a in az_el_from_direction(sensors.relative_body(t)["a"])])


def test_camera_misalignment_and_time_offset_bias_the_bearings():
    ideal = ScenarioSensors(scenario(), PROFILES["daa24"], detector=EXACT)
    for t in (0.0, 3.0, 6.0):  # without errors: only the pixel quantisation
        assert np.all(np.abs(_bearing(ideal, t) - _true_bearing(ideal, t)) < 3e-4)
    yaw = scenario(errors={"camera_misalignment_deg": [0.0, 0.0, 0.4]})
    s = ScenarioSensors(yaw, PROFILES["daa24"], detector=EXACT)
    # the camera looks 0.4 deg right of where it is believed to: everything seems 0.4 left
    err = _bearing(s, 2.0) - _true_bearing(s, 2.0)
    assert err[0] == pytest.approx(-math.radians(0.4), abs=3e-4) and abs(err[1]) < 3e-4
    late = ScenarioSensors(scenario(errors={"camera_time_offset_s": 0.5}), PROFILES["daa24"],
                           detector=EXACT)
    # a frame stamped t shows the sky of t - 0.5 s
    assert np.all(np.abs(_bearing(late, 4.0) - _true_bearing(late, 3.5)) < 3e-4)
    assert np.any(np.abs(_bearing(late, 4.0) - _true_bearing(late, 4.0)) > 2e-3)


def test_navigation_noise_reaches_the_tracker_not_the_sensors():
    sc = scenario(errors={"attitude_noise_deg": 0.2, "position_noise_m": 1.5})
    s = ScenarioSensors(sc, PROFILES["daa24"])
    times = np.arange(2000) * 0.01
    dp = np.array([s.ownship(t).position_ned_m - s.truth_ownship(t).position_ned_m
                   for t in times])
    assert np.std(dp, axis=0) == pytest.approx([1.5] * 3, rel=0.08)
    rot = [s.truth_ownship(t).ned_from_body.T @ s.ownship(t).ned_from_body for t in times]
    small = np.array([[r[2, 1], r[0, 2], r[1, 0]] for r in rot])  # roll, pitch, yaw (small)
    assert np.std(small, axis=0) == pytest.approx([math.radians(0.2)] * 3, rel=0.08)
    assert np.array_equal(s.ownship(3.0).position_ned_m, s.ownship(3.0).position_ned_m)
    assert np.abs(np.corrcoef(dp[1:, 0], dp[:-1, 0])[0, 1]) < 0.1  # white
    assert np.allclose(s.relative_body(1.0)["a"], ScenarioSensors(
        scenario(), PROFILES["daa24"]).relative_body(1.0)["a"])


def test_radar_misalignment_biases_the_measurement_level_doa():
    sc = scenario(errors={"radar_misalignment_deg": [0.0, 0.0, 0.5]})
    s = ScenarioSensors(sc, PROFILES["daa24"], radar_model="measurement")
    prof = misaligned(PROFILES["daa24"], [0.0, 0.0, 0.5])
    assert np.allclose(prof.mounting_matrix, rotation_from_rpy(0, 0, math.radians(0.5)))
    az, el = (float(a) for a in az_el_from_direction(s.relative_body(1.0 + s.t_ref)["a"]))
    errs = []
    for k in range(40):
        obs = s.radar_dwell(1.0, Cue(az, el), seed=k)
        if obs.doa is not None:
            errs.append(obs.doa.az - az)
    # the radar looks 0.5 deg right: the target seems 0.5 deg left, within the DoA noise
    assert len(errs) > 20 and np.mean(errs) == pytest.approx(-math.radians(0.5), abs=2e-3)


class _Capture:
    """Stands in for the cube synthesizer: keeps what a dwell would have synthesised."""

    noise_power, workers = 1.0, 1

    def synthesize(self, targets, fields=(), seed=None):
        self.targets, self.fields = targets, fields
        raise StopIteration


def _dwell_inputs(s, t0=1.0, seed=0):
    s._syn = _Capture()
    with pytest.raises(StopIteration):
        s.radar_dwell(t0, Cue(0.1, -0.04), seed=seed)
    return s._syn


def test_swerling_targets_fluctuate_from_dwell_to_dwell():
    sw1 = parse_scenario({**DOC, "intruder": [{**DOC["intruder"][0], "swerling": 1}]})
    s0, s1 = ScenarioSensors(scenario(), PROFILES["daa24"]), ScenarioSensors(sw1, PROFILES[
        "daa24"])
    amp0 = [abs(_dwell_inputs(s0, seed=k).targets[0].amplitude) ** 2 for k in range(300)]
    amp1 = [abs(_dwell_inputs(s1, seed=k).targets[0].amplitude) ** 2 for k in range(300)]
    assert np.ptp(amp0) == pytest.approx(0.0, abs=1e-12 * amp0[0])
    assert np.mean(amp1) == pytest.approx(amp0[0], rel=0.15)  # mean RCS kept
    assert np.std(amp1) / np.mean(amp1) == pytest.approx(1.0, rel=0.15)  # exponential


def test_a_world_ground_enters_every_signal_dwell():
    sc = scenario(world={"ground_alt_m": 300.0, "clutter_gamma_db": -20.0})
    s = ScenarioSensors(sc, PROFILES["daa24"], ground=GroundSettings(max_cells=2000))
    view = s.ground_view(1.0, sc.ownship)
    assert view.height_m == pytest.approx(400.0 - 300.0 + 120.0)  # origin 400, own 120 up
    assert np.allclose(view.down, [0, 0, 1]) and np.allclose(view.velocity_mps, [25, 0, 0])
    fields = _dwell_inputs(s).fields
    power = sum(float((np.abs(f.amplitudes) ** 2).reshape(f.size, -1).mean(axis=1).sum())
                for f in fields)
    want = float(ring_power(PROFILES["daa24"], view, [view.height_m],
                            [0.98 * PROFILES["daa24"].max_range], n_rho=4000)[0])
    assert power == pytest.approx(want, rel=0.15)  # one draw of ~1e4 cells
    assert not _dwell_inputs(ScenarioSensors(scenario(), PROFILES["daa24"])).fields


def test_a_signal_level_dwell_reports_every_target_in_the_beam():
    """Two intruders 1 deg apart in one beam, 200 m apart in range: the dwell's strongest fix
    and its ``others`` hold both, each within a range bin of the truth, each with its DoA.
    (Small RCS: the quick profile's 64 ms dwell migrates 0.4 m per Doppler fold, too little
    to pin the fold of a 40 dB echo, whose subtraction then leaves fold ghosts; the 1 s dwell
    of daa24 does not.)"""
    quick = PROFILES["daa24"].with_(samples_per_chirp=500, sample_rate=0.5e6,
                                    chirps_per_dwell=64, name="quick24")
    doc = dict(DOC, intruder=[
        {"id": "near", "position_ned_m": [300.0, 0.0, -120.0], "velocity_ned_mps": [0.0, 0.0, 0.0],
         "rcs_m2": 0.5, "span_m": 8.0},
        {"id": "far", "position_ned_m": [500.0, 8.7, -120.0], "velocity_ned_mps": [0.0, 0.0, 0.0],
         "rcs_m2": 0.5, "span_m": 8.0}])
    sc = parse_scenario(doc)
    s = ScenarioSensors(sc, quick)
    obs = s.radar_dwell(0.0, Cue(math.radians(0.5), 0.0, accel_max=0.0), seed=2)
    tc = obs.t_ref_s
    own = s.truth_ownship(tc).position_ned_m
    want = sorted(float(np.linalg.norm(i.position(tc) - own)) for i in sc.intruders)
    got = sorted(f.range for f, _ in ((obs.fix, obs.doa), *obs.others))
    assert len(got) == 2 and np.allclose(got, want, atol=quick.range_bin)
    assert all(d is not None for _, d in ((obs.fix, obs.doa), *obs.others))


def test_the_miss_likelihood_is_a_swerling_1_targets_measured_by_monte_carlo():
    """Monte Carlo oracle: a 1 m^2 Swerling 1 target (RCS exponential from dwell to dwell)
    at 600-2300 m, each dwell detected with the estimator's curve at its drawn SNR: the miss
    rate is :meth:`ScenarioSensors.miss_likelihood` within 1 % (floored at 0.05), and 1
    beyond the unambiguous range."""
    from sim import link_budget
    from sim.scenario import builtin_scenario
    from sim.sensors import detection_probability

    s = ScenarioSensors(builtin_scenario("demo"), PROFILES["daa24"],
                        radar_model="measurement")
    rng = np.random.default_rng(8)
    for r in (600.0, 1200.0, 1600.0, 2000.0, 2300.0):
        mean_db = float(link_budget.per_sample_snr_db(s.profile, r, 1.0)
                        + link_budget.coherent_gain_db(s.profile))
        snr = mean_db + 10 * np.log10(rng.exponential(size=40_000))
        missed = 1.0 - np.mean([detection_probability(float(x)) for x in snr])
        assert s.miss_likelihood(r) == pytest.approx(max(0.05, missed), abs=0.01), r
    assert s.miss_likelihood(1600.0) > 0.25  # the steady curve said 0.03
    assert s.miss_likelihood(s.profile.max_range + 1.0) == 1.0
