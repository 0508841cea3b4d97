import dataclasses

import numpy as np
import pytest

from sim.evaluate import evaluate
from sim.runner import RunSettings, ScenarioRun
from sim.scenario import builtin_scenario, parse_scenario

SHORT = {
    "scenario": {"name": "short", "duration_s": 14.0, "seed": 3,
                 "origin": {"lat": 52.0, "lon": 5.3, "alt_m": 20.0}},
    "ownship": {"position_ned_m": [0.0, 0.0, -100.0], "velocity_ned_mps": [15.0, 0.0, 0.0]},
    "intruder": [
        {"id": "vtol", "position_ned_m": [1200.0, 60.0, -110.0],
         "velocity_ned_mps": [-30.0, 0.0, 0.0], "rcs_m2": 10.0, "span_m": 10.0},
        {"id": "drone", "position_ned_m": [350.0, -200.0, -90.0],
         "velocity_ned_mps": [0.0, 8.0, 0.0], "rcs_m2": 0.1, "span_m": 0.6},
    ],
}


def _in_image(run):
    def f(t, xid):
        rel = run.sensors.relative_body(t)[xid]
        return bool(run.sensors.camera.project(rel / np.linalg.norm(rel))[2])
    return f


def test_short_scenario_end_to_end_with_the_measurement_level_radar():
    sc = parse_scenario(SHORT)
    run = ScenarioRun(sc, RunSettings(radar_model="measurement"))
    log = run.run()
    ev = evaluate(sc, log, in_image=_in_image(run))
    assert ev.confirm_latency_s["vtol"] is not None and ev.confirm_latency_s["vtol"] <= 8.0
    assert ev.confirm_latency_s["drone"] is not None and ev.confirm_latency_s["drone"] <= 10.0
    assert all(n <= 2 for n in ev.ids_per_intruder.values())
    assert ev.radar_error_median_m <= 10.0 and ev.radar_error_p95_m <= 30.0
    assert ev.inside_99 >= 0.9 and ev.far_tracks == 0
    # late radar fixes: every fix was fused at its own t_ref, before the newest camera frame
    assert all(obs.t_ref_s < t0 + run.profile.dwell_time for t0, _, _, obs in log.dwells)


def test_camera_only_mode_never_ranges():
    sc = dataclasses.replace(parse_scenario(SHORT), duration_s=6.0)
    log = ScenarioRun(sc, RunSettings(mode="camera")).run()
    assert not log.dwells and all(not s.has_range for s in log.states)


@pytest.mark.slow
def test_demo_meets_the_fusion_demands_with_the_signal_level_radar():
    sc = builtin_scenario("demo")
    run = ScenarioRun(sc, RunSettings())
    log = run.run()
    ev = evaluate(sc, log, in_image=_in_image(run))
    print(ev.summary())
    assert ev.confirm_latency_s["vtol-1"] <= 8.0 and ev.confirm_latency_s["drone-1"] <= 10.0
    assert all(n <= 2 for n in ev.ids_per_intruder.values())
    assert ev.radar_error_median_m <= 10.0 and ev.radar_error_p95_m <= 30.0
    assert ev.inside_99 >= 0.9
