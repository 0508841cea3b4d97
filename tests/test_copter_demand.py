"""Issue 17's demand: flying at 20 m/s with the copter's real attitude (pitch -15 to -41 deg
and a braking pitch-up of 34 deg, sim/scenarios/copter.toml), the demo's intruders are
tracked and reported with the stabilised mount docs/sitl.md recommends, and lost with
body-fixed level sensors, which the status's coverage warning counts.

``daa run --fast`` with the measurement-level radar, MAVLink to a scripted autopilot's
endpoint (tests/autopilot_sim.py: what arrives is parsed with pymavlink's own parser), the
run recorded; the same on the signal-level radar is marked slow. At the same time, ``daa
run --ownship mavlink`` in real time with the live attitude of a scripted autopilot flying
north at 20 m/s nose down 41 deg, as ArduCopter did in SITL, with a braking pitch-up of
34 deg (ATTITUDE_QUATERNION): the live attitude goes the way a scripted one does (mount
frames from each instant's attitude) and the intruders placed around the vehicle are
reported.
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import time

import numpy as np
import pytest
from autopilot_sim import ScriptedAutopilot, Vehicle
from netutil import read_records, run_together

from daa.config import MavlinkConfig
from daa.coverage import UNSEEN_KEY
from daa.mavlink_link import reportable
from daa.ownship import origin_under
from frames import GeodeticOrigin, rpy_from_rotation
from fusion import TrackerSettings
from sim.runner import RunSettings, ScenarioRun, run_scenario
from sim.scenario import Installation, builtin_scenario, dumps_scenario, scenario_table

COPTER = builtin_scenario("copter")
LEVEL = dataclasses.replace(COPTER, camera=Installation(), radar=Installation(),
                            errors=dataclasses.replace(COPTER.errors,
                                                       gimbal_pointing_noise_deg=0.0))
INTRUDERS = [i.id for i in COPTER.intruders]
NEAR_M = 150.0  # a report is of an intruder within this of its truth (as the e2e tests)
HOME = GeodeticOrigin(-35.363261, 149.165230, 584.0)  # ArduPilot SITL's CMAC field
LIVE_S = 24.0
BRAKE = (7.0, 9.0)  # live flight seconds pitched up


def _attitude(tf: float) -> tuple[float, float]:
    return 0.0, math.radians(34.0 if BRAKE[0] <= tf < BRAKE[1] else -41.0)


def _fly(tmp, name: str, scenario, out: dict, *extra, vehicle: Vehicle | None = None) -> None:
    """``daa run`` on ``scenario``: ``--fast``, or with a ``vehicle`` its live ownship."""
    path = tmp / f"{name}.toml"
    path.write_text(dumps_scenario(scenario_table(scenario)), encoding="utf-8")
    ap = ScriptedAutopilot("udp")
    mode = ["--fast"] if vehicle is None else ["--ownship", "mavlink", "--duration", str(LIVE_S)]
    if vehicle is not None:
        ap.add(vehicle)
    try:
        out["proc"] = subprocess.run(
            [sys.executable, "-m", "daa.cli", "run", *mode, "--scenario", str(path),
             "--radar-model", "measurement", "--no-zenoh", "--status", "off",
             "--mavlink", f"udpout:127.0.0.1:{ap.port}", "--record", str(tmp / f"{name}.jsonl"),
             *extra], capture_output=True, text=True, timeout=240)
    finally:
        ap.close()
    out.update(ap=ap, record=tmp / f"{name}.jsonl", vehicle=vehicle)


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """The copter scenario stabilised (with the boresight estimator on: replay covers it),
    with body-fixed level sensors, and stabilised around the live vehicle, flown at once."""
    tmp = tmp_path_factory.mktemp("copter")
    cfg = tmp / "daa.toml"
    cfg.write_text("[tracker]\nestimate_boresight = true\n", encoding="utf-8")
    res = {"stabilised": {}, "level": {}, "live": {}}
    live = Vehicle(1, HOME, quaternion=True, attitude=_attitude)
    run_together((_fly, tmp, "stabilised", COPTER, res["stabilised"], "--config", str(cfg)),
                 (_fly, tmp, "level", LEVEL, res["level"]),
                 (lambda: _fly(tmp, "live", COPTER, res["live"], vehicle=live),))
    return res


def _reported(path) -> dict[str, set]:
    """Per intruder, the ICAO addresses of the recorded ADSB_VEHICLE whose nearest truth at
    that output instant it is, within NEAR_M horizontally and 15 m in altitude."""
    truth: dict[str, dict] = {}
    out = {x: set() for x in INTRUDERS}
    for rec in read_records(path):
        if rec["kind"] != "output":
            continue
        key, m = rec["key"], rec["message"]
        if "/sim/truth/" in key:
            if any(v["t"] != m["t"] for v in truth.values()):
                truth = {}
            truth[m["track_id"]] = m
        elif key == "mavlink/ADSB_VEHICLE" and truth:
            def horiz(v, m=m):
                dlat = math.radians(m["lat"] * 1e-7 - v["lat"])
                dlon = math.radians(m["lon"] * 1e-7 - v["lon"])
                return 6.371e6 * math.hypot(dlat, dlon * math.cos(math.radians(v["lat"])))

            xid, v = min(truth.items(), key=lambda kv: horiz(kv[1]))
            if horiz(v) <= NEAR_M and abs(m["altitude"] * 1e-3 - v["alt_m"]) <= 15.0:
                out[xid].add(m["ICAO_address"])
    return out


def _last_status(path) -> dict:
    return [r["message"] for r in read_records(path)
            if r["kind"] == "output" and r["key"].endswith("/status")][-1]


def _reported_in_process(scenario) -> dict[str, set]:
    """Per intruder, the ids of the tracks that would go out as ``ADSB_VEHICLE``
    (:func:`daa.mavlink_link.reportable`) within NEAR_M horizontally and 15 m in altitude
    of it: the same test as :func:`_reported` on a run without the MAVLink link."""
    log = run_scenario(scenario, RunSettings(
        radar_model="measurement", tracker=TrackerSettings(estimate_boresight=True)))
    cfg = MavlinkConfig()
    out = {x: set() for x in INTRUDERS}
    for s in log.states:
        if not reportable(s, cfg):
            continue
        d = {i.id: i.position(s.t) - s.position_ned_m for i in scenario.intruders}
        xid = min(d, key=lambda k: math.hypot(*d[k][:2]))
        if math.hypot(*d[xid][:2]) <= NEAR_M and abs(d[xid][2]) <= 15.0:
            out[xid].add(s.track_id)
    return out


def test_stabilised_mount_reports_every_intruder_in_nearly_every_draw():
    """Over twelve draws of the copter scenario (seeds 0-11: the radar's misses, the camera's
    noise and the attitude's), every intruder is reported under one track in at least 11:
    the 2 km light aircraft is at the edge of the radar's reach (P_d about 0.5 a dwell, a
    Swerling 1 target) and its speed sigma must come under the ADSB gate, so a single draw
    of it is a coin with a small chance of the wrong side (seed 7, the scenario's own, is
    that one: measured 11 of 12)."""
    good = sum(all(len(v) == 1 for v in _reported_in_process(
        dataclasses.replace(COPTER, seed=seed)).values()) for seed in range(12))
    assert good >= 11, good


def test_stabilised_mount_reports_the_intruders_of_the_demo(flights):
    """The intruders are reported to the autopilot as ADSB_VEHICLE (parsed by pymavlink on
    the autopilot's side), under one ICAO address each, the near two in this draw (every one
    in nearly every draw: the test above); the coverage never misses the direction of
    flight; the boresight estimate is in the status; the recording replays."""
    f = flights["stabilised"]
    assert f["proc"].returncode == 0, f["proc"].stderr[-3000:]
    icao = _reported(f["record"])
    assert all(len(icao[x]) <= 1 for x in INTRUDERS), icao
    assert icao["vtol-1"] and icao["drone-1"], icao
    assert len(set().union(*icao.values())) == sum(len(v) for v in icao.values())
    received = {m.ICAO_address for _, m in f["ap"].messages("ADSB_VEHICLE")}
    assert set().union(*icao.values()) <= received
    st = _last_status(f["record"])
    assert st["coverage"] == {"ahead": True, "camera": True, "radar": True, "episodes": 0,
                              "unseen_s": 0.0}
    assert UNSEEN_KEY not in st["errors"]
    assert st["boresight"]["enabled"] and st["boresight"]["pairs"] >= 5
    replay = subprocess.run([sys.executable, "-m", "daa.cli", "replay", str(f["record"])],
                            capture_output=True, text=True, timeout=120)
    assert replay.returncode == 0 and "identical" in replay.stdout, replay.stdout + replay.stderr


def test_body_fixed_level_sensors_lose_the_intruders_and_say_so(flights):
    """Nose down 30-41 deg the level camera looks at the ground: the light aircraft, ahead
    beyond the camera's image from the start, is never reported, and nothing is reported
    away from every intruder (the drone, seen faintly before the pitch-down, may be held by
    the radar alone near its truth); the status counts the episodes of the direction of
    flight outside the camera's image (one warning logged per episode) and their time."""
    f = flights["level"]
    assert f["proc"].returncode == 0, f["proc"].stderr[-3000:]
    icao = _reported(f["record"])
    assert not icao["aircraft-1"], icao
    received = {m.ICAO_address for _, m in f["ap"].messages("ADSB_VEHICLE")}
    assert received <= set().union(*icao.values()), (received, icao)
    st = _last_status(f["record"])
    cov = st["coverage"]
    assert cov["camera"] is False and cov["radar"] is True and cov["ahead"] is False
    assert cov["episodes"] >= 1 and st["errors"][UNSEEN_KEY] == cov["episodes"]
    assert cov["unseen_s"] >= 45.0  # pitch beyond -29.4 deg from 3.6 s on, all the run
    assert f["proc"].stderr.count("the direction of flight is outside") == cov["episodes"]


def test_truth_messages_are_the_true_geometry(flights):
    """The copter scenario has 1 m position and 0.15 deg attitude noise on the navigation;
    the simulation truth on zenoh and in the recording is the truth: relative position from
    the true ownship, az/el in the true body frame."""
    own = COPTER.ownship
    checked = 0
    for rec in read_records(flights["stabilised"]["record"]):
        if rec["kind"] == "output" and "/sim/truth/" in rec["key"]:
            m = rec["message"]
            t = m["t"]
            rel = COPTER.intruder(m["track_id"]).position(t) - own.position(t)
            np.testing.assert_allclose(m["rel_ned_m"], rel, atol=1e-6)
            u = own.attitude(t).T @ rel
            assert m["el_rad"] == pytest.approx(math.atan2(-u[2], math.hypot(u[0], u[1])),
                                                abs=1e-9)
            checked += 1
    assert checked >= 100


def test_live_pitched_copter_reports_the_intruders(flights):
    """The live attitude reached the sensors' frames (camera inputs recorded with the body
    pitched -41 and +34 deg, the mount level), the coverage held, and every intruder placed
    around the real vehicle's first position was reported near its truth."""
    f = flights["live"]
    assert f["proc"].returncode == 0, f["proc"].stderr[-3000:]
    recs = read_records(f["record"])
    pitches = []
    for r in recs:
        if r["kind"] == "input" and r["event"]["type"] == "camera":
            own = r["event"]["own"]
            pitches.append(math.degrees(rpy_from_rotation(np.array(own["R"]))[1]))
            m_roll, m_pitch, _ = rpy_from_rotation(np.array(own["M"]))
            assert abs(m_roll) < 1e-9 and abs(m_pitch) < 1e-9
    assert min(pitches) < -40.0 and max(pitches) > 33.0
    assert _last_status(f["record"])["coverage"]["episodes"] == 0
    start = next(r for r in recs if r["kind"] == "start")
    t0 = start["t_wall"] - (time.time() - time.monotonic())
    origin = origin_under(*(float(v) for v in HOME.to_geodetic(f["vehicle"].position(0.0))),
                          COPTER.ownship.position_ned_m)
    seen = set()
    for t_r, m in f["ap"].messages("ADSB_VEHICLE"):
        truth = np.array([i.position(t_r - t0) for i in COPTER.intruders])
        miss = np.linalg.norm(truth - origin.to_ned(m.lat * 1e-7, m.lon * 1e-7,
                                                    m.altitude * 1e-3), axis=1)
        assert miss.min() <= NEAR_M, (t_r - t0, miss)
        seen.add(INTRUDERS[int(np.argmin(miss))])
    assert seen == set(INTRUDERS), seen


@pytest.mark.slow
def test_stabilised_mount_on_the_signal_level_radar():
    """The same flight on raw cubes: every intruder confirmed, radar-ranged and reportable
    (the ADSB_VEHICLE rule), one track each. A report is of the intruder nearest it, within
    ``NEAR_M`` (at 26 s the VTOL's track, 2 m from it, is 143 m from the drone)."""
    from daa.config import MavlinkConfig

    run = ScenarioRun(COPTER, RunSettings(radar_model="signal"))
    log = run.run()
    truth = dict(log.truth)
    ids = {x: set() for x in INTRUDERS}
    for s in log.states:
        if reportable(s, MavlinkConfig()):
            miss = {xid: float(np.linalg.norm(s.position_ned_m - p))
                    for xid, p in truth[s.t].items()}
            xid = min(miss, key=miss.get)
            if miss[xid] <= NEAR_M:
                ids[xid].add(s.track_id)
    assert all(len(v) == 1 for v in ids.values()), ids
