"""The application's edges, piece by piece: messages, settings, command line, zenoh table /
input / listen (MAVLink and the live ownship: tests/test_mavlink_*.py)."""

from __future__ import annotations

import io
import json
import math
import os
import threading
import time

import jsonschema
import numpy as np
import pytest

os.environ.setdefault("MAVLINK20", "1")
from netutil import free_port  # noqa: E402

from daa import cli  # noqa: E402
from daa.config import ZenohConfig, load_config  # noqa: E402
from daa.messages import camera_message, encode, load_schema, parse_camera_message, track_message  # noqa: E402
from frames import GeodeticOrigin  # noqa: E402
from fusion.messages import TrackState  # noqa: E402
from vision import CameraDetection  # noqa: E402

ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)


def state(track_id="T0007", status="confirmed", pos=(800.0, -600.0, -150.0),
          vel=(-30.0, 40.0, -2.0), own=(0.0, 0.0, -100.0), pos_sigma=5.0, vel_sigma=0.5,
          has_range=True, t=12.0, last=11.6) -> TrackState:
    p, v, o = (np.array(a, dtype=float) for a in (pos, vel, own))
    cov = np.diag([pos_sigma**2] * 3 + [vel_sigma**2] * 3)
    rel = p - o
    return TrackState(track_id, t, status, p, v, cov, rel, v, float(np.linalg.norm(rel)),
                      0.1, 0.0, ("camera", "radar"), has_range, last)


# ---- messages -------------------------------------------------------------------------------
def test_track_message_carries_the_alerters_alert_only_when_alerted():
    """CONTRACT.md 5 / 8: ``alert`` and ``alert_level`` of a ranged confirmed track are
    the alerter's (an Alerter run directly on the same state is the oracle), with the
    alert's geometry; a bearing-only track gets level 0 and no geometry."""
    from fusion.alerting import PRESETS, AircraftState, Alerter, TrackAlerts
    from fusion.models import OwnshipState

    val = jsonschema.Draft202012Validator(load_schema("daa.track/1"))
    s = state(pos=(600.0, 30.0, -105.0), vel=(-30.0, 0.0, 0.0))
    own = OwnshipState(s.t, np.array([0.0, 0.0, -100.0]), np.zeros(3), np.eye(3))
    alerts = TrackAlerts("do365b-noncoop")
    assert [a.track_id for a in alerts.update(s.t, [s], own)] == [s.track_id]
    ranged = json.loads(encode(track_message(s, "v1", ORIGIN, alerts.current[s.track_id])))
    val.validate(ranged)
    lat, lon, alt = ORIGIN.to_geodetic(np.array([600.0, 30.0, -105.0]))
    assert [ranged["lat"], ranged["lon"], ranged["alt_m"]] == pytest.approx(
        [float(lat), float(lon), float(alt)])
    ref = Alerter(PRESETS["do365b-noncoop"]).update(
        s.t, AircraftState(own.position_ned_m, own.velocity_ned_mps),
        AircraftState(s.position_ned_m, s.velocity_ned_mps, s.cov_ned[:3, :3],
                      s.cov_ned[3:, 3:]), s.track_id)
    assert (ranged["alert"], ranged["alert_level"]) == (ref.name, ref.level) == ("warning", 3)
    assert ranged["hmd_m"] == ref.hmd_m and ranged["alert_t"] == s.t
    assert ranged["time_to_violation_s"] == ref.time_to_violation_s == 0.0
    bearing_only = json.loads(encode(track_message(state(has_range=False), "v1", ORIGIN)))
    val.validate(bearing_only)
    assert (bearing_only["alert"], bearing_only["alert_level"]) == ("none", 0)
    assert "hmd_m" not in bearing_only


def test_encode_is_strict_json():
    out = json.loads(encode({"a": np.float32(1.5), "b": math.nan, "c": np.arange(2)}))
    assert out == {"a": 1.5, "b": None, "c": [0, 1]}


def _camera_payload(**over) -> dict:
    det = {"az_rad": 0.1, "el_rad": -0.02, "cov_rad2": [[1e-6, 0.0], [0.0, 1e-6]],
           "score": 0.9, "size_px": 12.0}
    det.update(over)
    return {"schema": "daa.camera_detections/1", "vehicle": "v1", "t": 3.25,
            "detections": [det]}


def test_camera_message_round_trip():
    d = CameraDetection(3.25, 0.1, -0.02, np.eye(2) * 1e-6, 0.9, 12.0, math.nan, math.nan)
    msg = json.loads(encode(camera_message(3.25, [d], "v1")))
    jsonschema.validate(msg, load_schema("daa.camera_detections/1"))
    t, dets = parse_camera_message(json.dumps(msg))
    assert t == 3.25 and len(dets) == 1
    assert (dets[0].az_rad, dets[0].el_rad, dets[0].score) == (0.1, -0.02, 0.9)
    np.testing.assert_array_equal(dets[0].cov_rad2, np.eye(2) * 1e-6)


@pytest.mark.parametrize("payload, words", [
    (b"\xff\xfe", "not JSON"),
    (b"[1, 2]", "JSON object"),
    (json.dumps({**_camera_payload(), "schema": "x"}), "schema"),
    (json.dumps({**_camera_payload(), "t": "soon"}), "'t'"),
    (json.dumps({**_camera_payload(), "detections": {}}), "array"),
    (json.dumps(_camera_payload(az_rad=None)), "az_rad"),
    (json.dumps(_camera_payload(el_rad=2.0)), "el_rad"),
    (json.dumps(_camera_payload(cov_rad2=[[1, 0]])), "2 x 2"),
    (json.dumps(_camera_payload(cov_rad2=[[1e-6, 0], [0, -1e-6]])), "positive definite"),
    (json.dumps(_camera_payload(score=1.5)), "score"),
    (json.dumps(_camera_payload(score=True)), "score"),
])
def test_bad_camera_messages_raise_a_value_error_naming_the_problem(payload, words):
    with pytest.raises(ValueError, match=words):
        parse_camera_message(payload)


# ---- settings and command line -----------------------------------------------------------------
def test_config_file_and_flags_flags_win(tmp_path):
    f = tmp_path / "daa.toml"
    f.write_text('[run]\nvehicle = "uav7"\ntrack_rate_hz = 5\n'
                 '[mavlink]\nadsb_rate_hz = 1.0\n[zenoh]\nconnect = ["tcp/10.0.0.2:7447"]\n'
                 '[tracker]\nconfirm_m = 3\npairing_rcs_span_offset_db = -8.5\n',
                 encoding="utf-8")
    cfg = load_config(f, {"run": {"track_rate_hz": 4.0}})
    assert cfg.run.vehicle == "uav7" and cfg.run.track_rate_hz == 4.0
    assert cfg.mavlink.adsb_rate_hz == 1.0 and cfg.zenoh.connect == ("tcp/10.0.0.2:7447",)
    assert cfg.tracker.confirm_m == 3
    assert cfg.tracker.pairing_rcs_span_offset_db == -8.5  # signed: an offset in dB


@pytest.mark.parametrize("text, words", [
    ("[run]\nspeed = 3\n", "unknown key 'speed'"),
    ("[radar]\nx = 1\n", r"unknown section \[radar\]"),
    ('[run]\ntrack_rate_hz = "fast"\n', r"\[run\]\.track_rate_hz must be a number"),
    ("[run]\ntrack_rate_hz = 0\n", r"track_rate_hz \(--track-rate\) must be in \(0, 50\]"),
    ("[run]\nduration_s = inf\n", "must be a finite number"),
    ("[tracker]\nhistory_s = 1e12\n", r"\[tracker\].history_s must be in"),
    ("[tracker]\nq_low = -1.0\n", r"\[tracker\].*q_low must be"),
    ('[alerting]\npreset = "do365"\n', r"\[alerting\]\.preset \(--alert-preset\) must be one "
     "of auto, do365b-noncoop, do365b-phase1, f3442-suas, got 'do365'"),
    ("[alerting]\nbands_max_tracks = 0\n", r"bands_max_tracks must be in \[1, 64\]"),
    ("[conflict]\nwarning_m = 150.0\n", r"unknown section \[conflict\]"),
    ('[zenoh]\nmode = "router"\n', "mode must be one of"),
    ('[run]\nmode = "lidar"\n', "mode must be one of"),
    ('[run]\nvehicle = "a/b"\n', "vehicle id"),
    ("[mavlink]\nsystem_id = 300\n", "system_id"),
    ("[run\n", "not valid TOML"),
])
def test_bad_config_names_file_and_key(tmp_path, text, words):
    f = tmp_path / "bad.toml"
    f.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match=words) as err:
        load_config(f)
    assert str(f) in str(err.value)


@pytest.mark.parametrize("argv, words", [
    (["run", "--duration", "-3"], "(--duration) must be in (0, 2.592e+06]"),
    (["run", "--duration", "inf"], "argument --duration: must be a finite number, got 'inf'"),
    (["run", "--duration", "nan"], "must be a finite number, got 'nan'"),
    (["run", "--duration", "1e12"], "(--duration) must be in"),
    (["run", "--track-rate", "1e308"], "(--track-rate) must be in (0, 50]"),
    (["run", "--track-rate", "0"], "(--track-rate) must be in"),
    (["run", "--adsb-rate", "-2"], "(--adsb-rate) must be in"),
    (["run", "--obstacle-range", "nan"], "--obstacle-range: must be a finite number"),
    (["run", "--obstacle-range", "-5"], "(--obstacle-range) must be in [0"),
    (["run", "--mavlink-sysid", "256"], "(--mavlink-sysid) must be in [1, 255]"),
    (["run", "--mavlink-sysid", "0"], "(--mavlink-sysid) must be in [1, 255]"),
    (["run", "--track-rate", "fast"], "'fast' is not a number"),
    (["listen", "--duration", "inf"], "must be a finite number"),
    (["listen", "--duration", "0"], "--duration must be in"),
    (["run", "--mode", "sonar"], "invalid choice"),
    (["run", "--scenario", "/nonexistent/s.toml"], "s.toml"),
    (["run", "--config", "/nonexistent/c.toml"], "cannot read config"),
    (["run", "--fast", "--ownship", "mavlink"], "--fast cannot be combined"),
    (["run", "--bogus"], "unrecognized arguments"),
    (["run", "--alert-preset", "do-365"], "(--alert-preset) must be one of auto, do365b-noncoop"),
    (["replay", "/nonexistent/r.jsonl"], "r.jsonl"),
])
def test_cli_user_mistakes_exit_2_with_one_line(capsys, argv, words):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and words in err and "Traceback" not in err


# ---- zenoh ------------------------------------------------------------------------------------
def _zcfg(**kw) -> ZenohConfig:
    return ZenohConfig(mode="peer", **kw)


def _quiet(cfg_path):
    cfg_path.write_text('{ scouting: { multicast: { enabled: false } } }')
    return str(cfg_path)


def _status() -> dict:
    from daa.clock import FastClock
    from daa.health import Health

    return json.loads(encode(Health("v9", "demo", "scenario", "r1").status(
        1.0, state="running", run=None, tracks=[], external_detections=0,
        clock=FastClock())))


def test_zenoh_table_query_camera_input_and_listen_json(tmp_path):
    from daa.listen import listen
    from daa.zenoh_bus import ZenohBus

    port = free_port()
    quiet = _quiet(tmp_path / "z.json5")
    inputs: list[bytes] = []
    bus = ZenohBus(_zcfg(listen=(f"tcp/127.0.0.1:{port}",), config=quiet), "v9",
                   on_camera=inputs.append)
    out = io.StringIO()
    client = _zcfg(connect=(f"tcp/127.0.0.1:{port}",), config=quiet)
    try:
        table = [track_message(state(track_id=f"T{k:04d}"), "v9", ORIGIN) for k in (1, 2)]
        bus.set_table(table + [track_message(state(track_id="T0003", status="deleted"),
                                             "v9", ORIGIN)])
        th = threading.Thread(target=listen, args=(client, "v9"),
                              kwargs={"as_json": True, "duration_s": 2.5, "out": out})
        th.start()
        time.sleep(1.5)
        bus.put("tracks/T0004", track_message(state(track_id="T0004"), "v9", ORIGIN))
        bus.put("status", {"schema": "daa.status/1", "t": 1.0})  # incomplete: skipped
        bus.put("status", _status())
        th.join()

        from daa.zenoh_bus import open_session
        s = open_session(client)
        s.put("daa/v9/input/camera", json.dumps(_camera_payload()))
        s.put("daa/v9/input/camera", b"garbage")
        t_end = time.monotonic() + 3.0
        while len(inputs) < 2 and time.monotonic() < t_end:
            time.sleep(0.05)
        s.close()
    finally:
        bus.close(linger_s=0.0)
    lines = [json.loads(x) for x in out.getvalue().splitlines()]
    ids = [m.get("track_id") for m in lines]
    assert ids[:2] == ["T0001", "T0002"]  # the queried table, without the deleted track
    assert "T0004" in ids and "T0003" not in ids
    assert [m["t"] for m in lines if m.get("schema") == "daa.status/1"] == [1.0]
    assert len(inputs) == 2  # the bus hands every payload on; validation is the app's


def test_listen_table_view_counts_a_bad_message_and_shows_the_good_ones_after(tmp_path):
    """The table view of ``daa listen`` given a track with a string where a number belongs
    (it died with a TypeError): counted, skipped, and the next good track is shown."""
    from daa.listen import listen
    from daa.zenoh_bus import ZenohBus

    port = free_port()
    quiet = _quiet(tmp_path / "z.json5")
    bus = ZenohBus(_zcfg(listen=(f"tcp/127.0.0.1:{port}",), config=quiet), "v8")
    out = io.StringIO()
    client = _zcfg(connect=(f"tcp/127.0.0.1:{port}",), config=quiet)
    try:
        th = threading.Thread(target=listen, args=(client, "v8"),
                              kwargs={"duration_s": 3.0, "out": out})
        th.start()
        time.sleep(1.5)
        bad = track_message(state(track_id="T0008"), "v8", ORIGIN)
        bad["range_m"] = "far"
        bus.put("tracks/T0008", bad)
        bus.session.put("daa/v8/tracks/T0010", b"\x00garbage")
        bus.put("tracks/T0009", track_message(state(track_id="T0009"), "v8", ORIGIN))
        th.join()
    finally:
        bus.close(linger_s=0.0)
    last = out.getvalue().split("\x1b[H\x1b[2J")[-1]
    assert "(2 malformed)" in last and "T0009" in last and "T0008" not in last


def test_application_counts_bad_external_camera_messages_and_goes_on():
    from daa.app import Application

    cfg = load_config(None, {"run": {"camera_source": "external", "fast": True,
                                     "duration_s": 1.0, "status_view": "off",
                                     "radar_model": "measurement"},
                             "zenoh": {"enabled": False}, "mavlink": {"enabled": False}})
    app = Application(cfg, view=False)
    try:
        app.camera.on_payload(b"{not json")
        app.camera.on_payload(json.dumps(_camera_payload(score=7)).encode())
        app.camera.on_payload(json.dumps(_camera_payload()).encode())
        app.camera.on_payload(b"[" * 200_000)
        assert app.health.errors["camera_input_invalid"] == 2
        assert app.health.errors["camera_input_oversized"] == 1
        app.camera.drain(0.0, None)  # before the run has started: counted, dropped
        assert app.health.errors["camera_input_early"] == 1
        assert app.execute() == 0
        st = app.status_message(1.0)
        jsonschema.validate(json.loads(encode(st)), load_schema("daa.status/1"))
        assert st["errors"]["camera_input_invalid"] == 2
    finally:
        app.close()


def test_zenoh_config_file_mode_is_honoured_and_a_flag_overrides_it(tmp_path):
    from daa.zenoh_bus import zenoh_config

    f = tmp_path / "client.json5"
    f.write_text('{ mode: "client", scouting: { multicast: { enabled: false } } }')
    assert json.loads(zenoh_config(ZenohConfig(config=str(f))).get_json("mode")) == "client"
    flag = ZenohConfig(config=str(f), mode="peer")
    assert json.loads(zenoh_config(flag).get_json("mode")) == "peer"
    cfg = load_config(None, {"zenoh": {"config": str(f)}})
    assert cfg.zenoh.mode is None  # no default that would overwrite the file's


def test_zenoh_shared_memory_off_unless_the_file_sets_it(tmp_path):
    """zenoh's automatic shared-memory pools (16 MiB per local peer, never returned)
    are off by default; a config file that sets them is honoured."""
    from daa.zenoh_bus import zenoh_config

    def shm(cfg):
        return json.loads(zenoh_config(cfg).get_json("transport/shared_memory/enabled"))

    assert shm(ZenohConfig()) is False
    f = tmp_path / "shm.json5"
    f.write_text("{ transport: { shared_memory: { enabled: true } } }")
    assert shm(ZenohConfig(config=str(f))) is True
    with pytest.raises(ValueError, match="zenoh configuration"):
        zenoh_config(ZenohConfig(config=str(tmp_path / "missing.json5")))
