"""``daa run``: the long-running application beside the flight controller.

One main thread owns the tracker and everything that touches it, in time order:

* sources: the scenario's simulated camera and radar (:class:`sim.runner.ScenarioRun`),
  camera detections of an external detector on zenoh (``camera_source = "external"``),
  and the ownship, scripted or from the autopilot (``--ownship mavlink``: the scenario's
  intruders are placed around the live vehicle, :mod:`daa.ownship`);
* the radar's cube synthesis and signal processing run in a worker process in real time
  (its real compute time is the fix latency, which the tracker absorbs by re-filtering)
  and inline with ``--fast``, where the run is deterministic;
* outputs at each output instant: track messages, the queryable table and the truth on
  zenoh, ``ADSB_VEHICLE`` / ``OBSTACLE_DISTANCE_3D`` on MAVLink; raw sensor outputs as
  they happen; ``HEARTBEAT`` and status once a second; the recorder sees every tracker
  input and every output.

Nothing a peer sends can stop it: a malformed message is counted in the status
``errors`` and logged, a dropout of the ownship is extrapolated and reported, zenoh
reconnects peers by itself, a failed radar dwell is skipped. It exits 0 at the end of the
duration, on SIGINT or SIGTERM, after flushing the recording and the last publications.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import logging
import math
import queue
import signal
import sys
import threading
import time

from daa import __version__
from daa.clock import Every, FastClock, WallClock
from daa.config import AppConfig
from daa.console import redraw, status_line, track_table
from daa.messages import (
    STATUS_SCHEMA,
    camera_message,
    parse_camera_message,
    radar_message,
    track_message,
    truth_message,
)
from daa.record import Recorder, settings_dict
from sim.runner import RadarProcess, RunSettings, ScenarioRun
from sim.scenario import Scenario, builtin_scenario, load_scenario, scenario_table

log = logging.getLogger("daa")

OWNSHIP_STALE_S = 2.0


class _JsonFormatter(logging.Formatter):
    """Structured log lines: one JSON object each."""

    def format(self, record: logging.LogRecord) -> str:
        out = {"t_wall": round(record.created, 3), "level": record.levelname.lower(),
               "logger": record.name, "msg": record.getMessage()}
        if record.exc_info:
            out["exc"] = self.formatException(record.exc_info)
        return json.dumps(out)


class _Ring(logging.Handler):
    """The last few log lines, for the status screen."""

    def __init__(self, n: int = 6) -> None:
        super().__init__(logging.INFO)
        self.lines: collections.deque = collections.deque(maxlen=n)
        self.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s",
                                            "%H:%M:%S"))

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(self.format(record))


def setup_logging(cfg: AppConfig, view: bool) -> _Ring:
    root = logging.getLogger()
    for h in list(root.handlers):
        root.removeHandler(h)
    root.setLevel(getattr(logging, cfg.log.level.upper()))
    err = logging.StreamHandler(sys.stderr)
    err.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    err.setLevel(logging.WARNING if view else root.level)
    root.addHandler(err)
    if cfg.log.file:
        try:
            fh = logging.FileHandler(cfg.log.file, encoding="utf-8")
        except OSError as exc:
            raise OSError(f"cannot write log file {cfg.log.file}: {exc.strerror}") from None
        fh.setFormatter(_JsonFormatter())
        root.addHandler(fh)
    ring = _Ring()
    root.addHandler(ring)
    return ring


class Application:
    """The running system (module docstring). ``execute()`` returns the exit code."""

    def __init__(self, cfg: AppConfig, view: bool | None = None) -> None:
        self.cfg = cfg
        rc = cfg.run
        sc = load_scenario(rc.scenario) if rc.scenario else builtin_scenario("demo")
        self.duration_s = rc.duration_s or sc.duration_s
        self.scenario = dataclasses.replace(sc, duration_s=self.duration_s)
        self.vehicle = rc.vehicle
        self.view = (sys.stdout.isatty() if rc.status_view == "auto"
                     else rc.status_view == "on") if view is None else view
        self.ring = setup_logging(cfg, self.view)
        self.stop = threading.Event()
        self.clock = FastClock() if rc.fast else WallClock()
        self.errors: collections.Counter = collections.Counter()
        self._warned: collections.Counter = collections.Counter()
        self.run: ScenarioRun | None = None
        self.origin = self.scenario.origin
        self.live_ownship = None
        self.external_detections = 0
        self._inbox: queue.Queue = queue.Queue(maxsize=1000)
        self._latest: list[dict] = []
        self._track_every = Every(rc.track_rate_hz)
        self._adsb_every = Every(cfg.mavlink.adsb_rate_hz)
        self._log_every = Every(0.1)
        self._ownship_stale = False
        self._next_stream_request = 0.0
        self.t_wall0 = time.time()
        self.run_settings = RunSettings(
            mode=rc.mode, output_rate_hz=max(rc.track_rate_hz, cfg.mavlink.adsb_rate_hz),
            radar_model=rc.radar_model, tracker=cfg.tracker,
            simulate_camera=rc.camera_source == "sim")
        self.recorder = self.bus = self.link = self.radar = None
        try:
            self.recorder = Recorder(rc.record) if rc.record else None
            if cfg.zenoh.enabled:
                from daa.zenoh_bus import ZenohBus

                self.bus = ZenohBus(cfg.zenoh, self.vehicle, on_camera=(
                    self._on_camera_payload if rc.camera_source == "external" else None))
            if cfg.mavlink.enabled:
                from daa.mavlink_link import MavlinkLink

                self.link = MavlinkLink(cfg.mavlink, self.vehicle)
        except BaseException:
            self.close()
            raise
        if not rc.fast and rc.mode != "camera":
            self.radar = RadarProcess(self.scenario, settings=self.run_settings, threads=2)

    # ---- lifecycle ----------------------------------------------------------------------
    def _start_run(self, scenario: Scenario) -> None:
        self.run = ScenarioRun(scenario, self.run_settings, on_state=self._on_state,
                               on_event=self._on_event,
                               on_input=self.recorder.input if self.recorder else None,
                               radar_worker=self.radar)
        self.origin = scenario.origin
        if self.recorder:
            header_sc = dataclasses.replace(self.scenario, origin=scenario.origin)
            self.recorder.header(self.vehicle, scenario_table(header_sc), {
                "mode": self.run_settings.mode, "radar_model": self.run_settings.radar_model,
                "track_rate_hz": self.cfg.run.track_rate_hz,
                "output_rate_hz": self.run_settings.output_rate_hz,
                "tracker": settings_dict(self.run_settings.tracker),
                "camera": settings_dict(self.run_settings.camera),
                "detector": settings_dict(self.run_settings.detector),
                "conflict": settings_dict(self.cfg.conflict),
                "ownship_source": self.cfg.run.ownship_source})
        self.clock.restart()
        log.info("run started: scenario '%s', %g s, %d intruders, origin %.6f %.6f %.1f m",
                 scenario.name, self.duration_s, len(scenario.intruders),
                 scenario.origin.lat_deg, scenario.origin.lon_deg, scenario.origin.alt_m)

    def _handle_signal(self, signum, _frame) -> None:
        log.info("signal %d: stopping", signum)
        self.stop.set()

    def execute(self) -> int:
        old = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                old[sig] = signal.signal(sig, self._handle_signal)
        try:
            self._banner()
            if self.radar is not None and not self.radar.wait_ready(30.0):
                log.warning("radar worker slow to start: running without waiting for it")
            if self.cfg.run.ownship_source == "scenario":
                self._start_run(self.scenario)
            else:
                log.info("waiting for GLOBAL_POSITION_INT from the autopilot on %s",
                         self.cfg.mavlink.url)
            if self.clock.fast and self.bus and (self.cfg.zenoh.connect or self.cfg.zenoh.listen):
                if not self.bus.wait_for_subscribers(2.0):
                    log.info("no zenoh subscriber yet: publishing anyway")
            self._loop()
        finally:
            self.close()
            for sig, handler in old.items():
                signal.signal(sig, handler)
        return 0

    def _loop(self) -> None:
        next_hb = next_status = 0.0
        next_view = time.monotonic()
        while not self.stop.is_set():
            started = self.run is not None
            self._poll_mavlink()
            if self.run is not None and not started:  # the autopilot's first position
                next_hb = next_status = 0.0
            now = self.clock.now()
            self._drain_inbox(now)
            done = False
            if self.run is not None:
                self.run.step_until(min(now, self.duration_s))
                done = now >= self.duration_s
                self._check_ownship(now)
            if now >= next_hb:
                self._heartbeat()
                next_hb = max(next_hb + 1.0, now + 0.5)
            if now >= next_status or done:
                self._status(now)
                next_status = max(next_status + 1.0, now + 0.5)
            if self.view and time.monotonic() >= next_view:
                self._redraw(now)
                next_view = time.monotonic() + 1.0
            if done:
                break
            t_next = min(next_hb, next_status, self.duration_s)
            if self.run is not None:
                t_next = min(t_next, self.run.next_event_t())
            if not self.clock.fast:
                t_next = min(t_next, now + 0.05)  # poll inputs and the radar worker
            self.clock.wait_until(t_next, self.stop)

    def close(self) -> None:
        """Flush and release everything (idempotent)."""
        if self.radar is not None:
            self.radar.close()
            self.radar = None
        if self.run is not None and self.bus is not None:
            self._status(self.clock.now())
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None
        if self.bus is not None:
            self.bus.close()
            self.bus = None
        if self.link is not None:
            self.link.close()
            self.link = None

    # ---- outputs --------------------------------------------------------------------------
    def _publish(self, suffix: str, message: dict) -> None:
        if self.bus is not None:
            self.bus.put(suffix, message)
        if self.recorder is not None:
            self.recorder.output(f"daa/{self.vehicle}/{suffix}", message)

    def _mavlink_out(self, sent: dict) -> None:
        if self.recorder is not None:
            self.recorder.output(f"mavlink/{sent['mavpackettype']}", sent)

    def _on_state(self, t: float, states) -> None:
        msgs = [track_message(s, self.vehicle, self.origin, self.cfg.conflict) for s in states]
        self._latest = [m for m in msgs if m["status"] != "deleted"]
        own = self.run.sensors.ownship(t)
        if self._track_every.due(t):
            for m in msgs:
                self._publish(f"tracks/{m['track_id']}", m)
            if self.bus is not None:
                self.bus.set_table(msgs)
            for intr in self.scenario.intruders:
                self._publish(f"sim/truth/{intr.id}", truth_message(
                    intr.id, t, intr.position(t), intr.velocity(t), own.position_ned_m,
                    own.ned_from_body, self.vehicle, self.origin))
        if self.link is not None and self._adsb_every.due(t):
            from daa.mavlink_link import reportable

            m = self.cfg.mavlink
            for s in states:
                if reportable(s, m):
                    self._mavlink_out(self.link.adsb(s, self.origin, t))
                    if 0 < s.range_m <= m.obstacle_range_m:
                        self._mavlink_out(self.link.obstacle(s, own.ned_from_body))

    def _on_event(self, kind: str, t: float, payload) -> None:
        if kind == "camera":
            self._publish("sensors/camera", camera_message(t, payload, self.vehicle))
        elif kind == "radar":
            tid, obs = payload
            self._publish("sensors/radar", radar_message(t, tid, obs.fix, obs.doa,
                                                         self.vehicle, obs.compute_s))

    def _heartbeat(self) -> None:
        if self.link is not None:
            self._mavlink_out(self.link.heartbeat())

    def status_message(self, now: float) -> dict:
        counts = collections.Counter(m["status"] for m in self._latest)
        log_ = self.run.log if self.run is not None else None
        dwells = log_.dwells if log_ else []
        errors = dict(self.errors)
        if self.link is not None:
            errors["mavlink"] = self.link.errors
        if self.bus is not None:
            errors["zenoh"] = self.bus.errors
        if log_ is not None:
            errors["radar_dwell"] = log_.radar_errors
        own_age = (self.live_ownship.age(now) if self.live_ownship is not None else 0.0)
        return {
            "schema": STATUS_SCHEMA, "vehicle": self.vehicle, "t": now, "t_wall": time.time(),
            "uptime_s": time.time() - self.t_wall0, "mode": "simulation",
            "scenario": self.scenario.name, "running": self.run is not None,
            "tracks": {k: counts.get(k, 0) for k in ("tentative", "confirmed", "coasting")},
            "radar": {"dwells": len(dwells),
                      "fixes": sum(1 for d in dwells if d[3].fix.detected),
                      "last_compute_s": dwells[-1][3].compute_s if dwells else None,
                      "profile": self.run.profile.name if self.run else None},
            "camera": {"frames": log_.camera_frames if log_ else 0,
                       "external_detections": self.external_detections},
            "ownship": {"source": self.cfg.run.ownship_source,
                        "age_s": own_age if math.isfinite(own_age) else None},
            "errors": errors,
        }

    def _status(self, now: float) -> None:
        msg = self.status_message(now)
        self._publish("status", msg)
        if not self.view and self.run is not None and self._log_every.due(now):
            log.info(status_line(msg))

    def _redraw(self, now: float) -> None:
        st = self.status_message(now)
        head = (f"daa {__version__}  vehicle {self.vehicle}  scenario {self.scenario.name}  "
                f"{'fast' if self.clock.fast else 'real time'}  "
                f"{now:6.1f} / {self.duration_s:g} s")
        if self.run is None:
            head += "  (waiting for the autopilot's position)"
        redraw("\n".join([head, status_line(st), "", track_table(self._latest), "",
                          *self.ring.lines]))

    def _banner(self) -> None:
        z = self.cfg.zenoh
        parts = [f"daa {__version__}: scenario '{self.scenario.name}' ({self.scenario.source}), "
                 f"{self.duration_s:g} s {'fast' if self.cfg.run.fast else 'real time'}"]
        if self.bus is not None:
            parts.append(f"zenoh {z.mode}" + (f" listen {','.join(z.listen)}" if z.listen else "")
                         + (f" connect {','.join(z.connect)}" if z.connect else ""))
        if self.link is not None:
            parts.append(f"MAVLink {self.cfg.mavlink.url}")
        if self.recorder is not None:
            parts.append(f"recording {self.recorder.path}")
        log.info("; ".join(parts))

    # ---- inputs ----------------------------------------------------------------------------
    def _warn(self, key: str, text: str) -> None:
        """Count an input problem; log the first and then every 100th."""
        self.errors[key] += 1
        if self._warned[key] % 100 == 0:
            log.warning("%s (%d so far)", text, self.errors[key])
        self._warned[key] += 1

    def _on_camera_payload(self, payload: bytes) -> None:
        """Zenoh thread: validate, queue for the main thread."""
        try:
            item = parse_camera_message(payload)
        except ValueError as exc:
            self._warn("camera_input_invalid", f"dropped camera message: {exc}")
            return
        try:
            self._inbox.put_nowait(item)
        except queue.Full:
            self._warn("camera_input_overflow", "camera input queue full: message dropped")

    def _drain_inbox(self, now: float) -> None:
        while True:
            try:
                t, dets = self._inbox.get_nowait()
            except queue.Empty:
                return
            if self.run is None:
                self._warn("camera_input_early", "camera message before the run started")
            elif t > now + 1.0:
                self._warn("camera_input_future", f"camera message from the future (t={t:.2f})")
            elif t < now - self.cfg.tracker.history_s:
                self._warn("camera_input_stale", f"camera message too old (t={t:.2f})")
            else:
                self.run.inject_camera(t, dets)
                self.external_detections += len(dets)

    def _poll_mavlink(self) -> None:
        if self.link is None:
            return
        for msg in self.link.poll():
            name = msg.get_type()
            if self.cfg.run.ownship_source != "mavlink":
                continue
            if name == "HEARTBEAT":
                self._request_streams(msg)
                continue
            if name not in ("GLOBAL_POSITION_INT", "ATTITUDE"):
                continue
            try:
                if name == "GLOBAL_POSITION_INT":
                    self._on_position(msg)
                elif self.live_ownship is not None:
                    self.live_ownship.add_attitude(self.clock.now(), msg.roll, msg.pitch,
                                                   msg.yaw, msg.time_boot_ms)
            except ValueError as exc:
                self._warn("ownship_invalid", f"ignored autopilot message: {exc}")

    def _request_streams(self, hb) -> None:
        """An autopilot's heartbeat while its position is missing or stale: ask for the
        ownship streams (at most every 5 s)."""
        from daa.mavlink_link import is_autopilot_heartbeat

        if not is_autopilot_heartbeat(hb, self.cfg.mavlink):
            return
        now = time.monotonic()
        fresh = self.live_ownship is not None and self.live_ownship.age(
            self.clock.now()) < OWNSHIP_STALE_S
        if fresh or now < self._next_stream_request:
            return
        self._next_stream_request = now + 5.0
        self.link.request_ownship_streams(hb.get_srcSystem(), hb.get_srcComponent())
        log.info("asked system %d for GLOBAL_POSITION_INT and ATTITUDE", hb.get_srcSystem())

    def _on_position(self, msg) -> None:
        from daa.ownship import LiveOwnship, origin_under

        if msg.lat == 0 and msg.lon == 0:
            raise ValueError("GLOBAL_POSITION_INT without a position fix (lat = lon = 0)")
        lat, lon, alt = msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3
        vel = (msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01)
        if self.live_ownship is None:
            origin = origin_under(lat, lon, alt, self.scenario.ownship.position_ned_m)
            self.live_ownship = LiveOwnship(origin)
            self._start_run(dataclasses.replace(self.scenario, origin=origin,
                                                ownship=self.live_ownship))
        self.live_ownship.add_position(self.clock.now(), lat, lon, alt, vel, msg.time_boot_ms)

    def _check_ownship(self, now: float) -> None:
        if self.live_ownship is None:
            return
        stale = self.live_ownship.age(now) > OWNSHIP_STALE_S
        if stale and not self._ownship_stale:
            self._warn("ownship_dropout", "no ownship position for "
                       f"{self.live_ownship.age(now):.1f} s: extrapolating")
        elif not stale and self._ownship_stale:
            log.info("ownship position back")
        self._ownship_stale = stale
