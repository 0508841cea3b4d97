"""Run a scenario through the sensors and the tracker in simulated time.

Events, in the order they would be seen by a real system: camera frames delivered
``latency_s`` after exposure; radar dwells back to back (the scheduler picks the next cue
from what the tracker knew when the dwell started), each fix delivered a dwell plus
``radar_processing_s`` after the dwell began, stamped with its ``t_ref``; track outputs at
``output_rate_hz``. The tracker therefore sees late radar fixes exactly as it will live.
Events are made as the run goes (each frame, tick and dwell queues its successor), so the
queue holds a handful of events however long the run; in real time a frame or tick that
processing left more than ``max_lag_s`` behind is dropped and counted, not queued.
``mode`` is ``fused``, ``camera`` (no radar) or ``radar`` (no camera: the radar scans a
raster of beam positions and starts tracks from range + DoA fixes).

Every tracker input goes through :func:`fusion.apply_input` as a value
(:class:`fusion.CameraFrame`, :class:`fusion.RadarResult`, :class:`fusion.Tick`), and
``on_input`` sees each one first: that is what the application records and replays.
By default a dwell is processed inline and its fix delivered ``radar_processing_s`` after
the dwell ends (deterministic, for ``--fast`` and tests). Given a ``radar_worker`` (a
:class:`RadarProcess`), as the application has in real time, dwells are processed in
another process while camera frames and outputs go on in this one (the radar's Python
would otherwise hold the GIL and starve the main loop); a fix is delivered when its
computation is done (never before its dwell has ended) and the next dwell starts then:
the real processing time is the latency.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import multiprocessing
import signal
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field

import numpy as np

from fusion import pairing
from fusion.inputs import CameraFrame, Tick, apply_input
from fusion.messages import TrackState
from fusion.scheduler import RadarScheduler, SchedulerSettings
from fusion.tracker import RadarResult, Tracker, TrackerSettings
from radar import PROFILES, Cue, RadarProfile, RangeSettings
from sim.encounters import KINDS, EncounterSettings
from sim.scenario import Ownship, Scenario
from sim.sensors import (
    OwnshipSnapshot,
    RadarObservation,
    ScenarioSensors,
    detection_probability,
)
from vision import CameraModel, DetectorSettings

log = logging.getLogger(__name__)

_RANK = {"camera": 0, "output": 1}


@dataclass(frozen=True)
class RunSettings:
    """How to run a scenario (module docstring)."""

    mode: str = "fused"
    output_rate_hz: float = 2.0
    radar_processing_s: float = 0.3
    radar_model: str = "signal"
    camera: CameraModel = field(default_factory=CameraModel)
    detector: DetectorSettings = field(default_factory=DetectorSettings)
    tracker: TrackerSettings = field(default_factory=TrackerSettings)
    scheduler: SchedulerSettings = field(default_factory=SchedulerSettings)
    raster_az_deg: tuple[float, ...] = (-40.0, -20.0, 0.0, 20.0, 40.0)
    simulate_camera: bool = True  # False: detections only arrive by inject_camera
    keep_history: bool = True  # False (the application): RunLog keeps counts, not lists
    max_lag_s: float = math.inf  # camera frames and output ticks later than this: dropped
    track_id_prefix: str = "T"

    def __post_init__(self) -> None:
        if self.mode not in ("fused", "camera", "radar"):
            raise ValueError(f"mode must be fused, camera or radar, got {self.mode!r}")
        if not self.output_rate_hz > 0 or self.radar_processing_s < 0:
            raise ValueError("output_rate_hz must be > 0 and radar_processing_s >= 0")
        if not self.max_lag_s > 0:
            raise ValueError("max_lag_s must be > 0")


def make_tracker(sensors: ScenarioSensors, settings: RunSettings) -> Tracker:
    """The tracker of a run: its settings and the sensor models it consults (the camera's
    image bounds, both sensors' coverage, the radar's miss probability by range and its
    detection probability by SNR, the camera's detectability by range, the size-echo
    model's prior from the link budget, the camera's focal length and the encounter
    model's spans).
    Replay builds it the same way."""
    return Tracker(settings.tracker, in_image=sensors.in_image, in_coverage=sensors.in_coverage,
                   radar_available=settings.mode != "camera",
                   miss_likelihood=sensors.miss_likelihood,
                   detection_probability=detection_probability,
                   range_prior=sensors.detectability,
                   size_echo=pairing.SizeEchoPrior(
                       sensors.snr_1m2_at_km_db(), sensors.camera.focal_px,
                       tuple((w, *KINDS[k].span_m)
                             for k, w in EncounterSettings().kind_weights.items())),
                   id_prefix=settings.track_id_prefix)


@dataclass
class RunLog:
    """What a run produced. Counts always; with ``keep_history`` (evaluations, tests) also
    every track output, the truth, the ownship and the dwells, for metrics: the
    application, which runs for hours, keeps the counts only."""

    keep_history: bool = True
    states: list[TrackState] = field(default_factory=list)
    truth: list[tuple[float, dict]] = field(default_factory=list)  # (t, {id: NED position})
    ownship: list[tuple[float, np.ndarray]] = field(default_factory=list)  # truth, NED
    dwells: list[tuple[float, str, Cue, RadarObservation]] = field(default_factory=list)
    camera_frames: int = 0
    radar_errors: int = 0
    n_dwells: int = 0
    n_fixes: int = 0
    last_compute_s: float | None = None
    camera_frames_late: int = 0  # dropped: processing fell more than max_lag_s behind
    output_ticks_late: int = 0

    def dwell(self, t0: float, tid, cue: Cue, obs: RadarObservation) -> None:
        self.n_dwells += 1
        self.n_fixes += bool(obs.fix.detected)
        self.last_compute_s = obs.compute_s
        if self.keep_history:
            self.dwells.append((t0, tid, cue, obs))

    def output(self, t: float, states, truth: Callable[[], dict], own) -> None:
        if self.keep_history:
            self.states.extend(states)
            self.truth.append((t, truth()))
            self.ownship.append((t, own.position_ned_m))


class ScenarioRun:
    """The event loop over one scenario; ``step_until(t)`` advances it (the application
    drives it in real time, tests and ``--fast`` drive it as fast as it computes).
    Callbacks: ``on_state(t, states, own)`` at each output instant (the tracker's states
    and the ownship state it reported them for), ``on_event(kind, t, payload)`` per sensor
    output, ``on_input(event)`` per tracker input."""

    def __init__(self, scenario: Scenario, settings: RunSettings | None = None,
                 profile: RadarProfile | None = None, on_state: Callable | None = None,
                 on_event: Callable | None = None, on_input: Callable | None = None,
                 radar_worker: RadarProcess | None = None) -> None:
        self.scenario = scenario
        self.settings = st = settings or RunSettings()
        self.sensors = ScenarioSensors(scenario, profile or PROFILES[scenario.radar_profile],
                                       camera=st.camera, detector=st.detector,
                                       radar_model=st.radar_model)
        self.profile = self.sensors.profile  # installed: the scenario's [radar] mounting
        self.tracker = make_tracker(self.sensors, st)
        self.scheduler = RadarScheduler(self.profile, st.scheduler, ground_down_m=(
            None if scenario.world is None else scenario.world.ground_down_m(scenario.origin)))
        self.log = RunLog(st.keep_history)
        self.on_state = on_state
        self.on_event = on_event
        self.on_input = on_input
        self.radar_worker = radar_worker
        self.t = 0.0
        self._queue: list = []  # at most one camera frame, one tick, one dwell, two fixes
        self._seq = itertools.count()
        self._raster = itertools.cycle(st.raster_az_deg)
        self._in_flight = None  # (t0, track id, cue, future) with a radar executor
        # as vision.frame_times counts them, without the array: a run may last weeks
        self._n_frames = int(math.floor(scenario.duration_s * st.camera.frame_rate_hz + 1e-9))
        self._n_ticks = int(math.floor(scenario.duration_s * st.output_rate_hz)) + 1
        if st.mode != "radar" and st.simulate_camera:
            self._push_frame(0)
        if st.mode != "camera":
            self._push(0.0, "dwell", 0.0)
        self._push(0.0, "output", 0)

    def _frame_t(self, k: int) -> float:
        return k / self.settings.camera.frame_rate_hz

    def _push_frame(self, k: int) -> None:
        """Frame ``k``'s delivery; each frame queues the next (events are made as the run
        goes: nothing is queued up front)."""
        if k < self._n_frames:
            self._push(self._frame_t(k) + self.settings.camera.latency_s, "camera", k)

    def _push(self, t, kind, payload) -> None:
        # ties: camera frames, then output ticks, then the radar, each in push order
        heapq.heappush(self._queue, (t, _RANK.get(kind, 2), next(self._seq), kind, payload))

    def step_until(self, t_end: float) -> None:
        """Process every event due up to ``t_end`` (scenario seconds). A camera frame or an
        output tick more than ``max_lag_s`` late (processing slower than real time) is
        dropped and counted, so that a slow stretch never builds a backlog."""
        self._collect_radar(t_end)
        lag = self.settings.max_lag_s
        while self._queue and self._queue[0][0] <= t_end:
            t, _, _, kind, payload = heapq.heappop(self._queue)
            self.t = t
            if t < t_end - lag and kind in ("camera", "output"):
                self._drop_late(kind, payload, t_end)
                continue
            getattr(self, f"_on_{kind}")(t, payload)
        self.t = max(self.t, t_end)

    def _drop_late(self, kind: str, k: int, t_end: float) -> None:
        """Skip to the first frame / tick not yet late; count what was skipped."""
        st = self.settings
        if kind == "camera":
            k_next = max(k + 1, math.ceil((t_end - st.max_lag_s - st.camera.latency_s)
                                          * st.camera.frame_rate_hz))
            self.log.camera_frames_late += k_next - k
            self._push_frame(k_next)
        else:
            k_next = max(k + 1, math.ceil((t_end - st.max_lag_s) * st.output_rate_hz))
            self.log.output_ticks_late += k_next - k
            if k_next < self._n_ticks:
                self._push(k_next / st.output_rate_hz, "output", k_next)

    def next_event_t(self) -> float:
        """Time of the next queued event (inf if none; a dwell in flight is not one)."""
        return self._queue[0][0] if self._queue else math.inf

    def run(self) -> RunLog:
        self.step_until(self.scenario.duration_s)
        return self.log

    def inject_camera(self, t_exposure: float, detections) -> None:
        """Detections of one frame from outside (an external detector), fused now."""
        self._feed(CameraFrame(t_exposure, tuple(detections),
                               self.sensors.ownship(t_exposure, "camera"), "external"))

    def _feed(self, event):
        if self.on_input:
            self.on_input(event)
        return apply_input(self.tracker, event)

    # ---- events -----------------------------------------------------------------------
    def _on_camera(self, t: float, k: int) -> None:
        self._push_frame(k + 1)
        t_exposure = self._frame_t(k)
        dets = self.sensors.camera_frame(t_exposure)
        self.log.camera_frames += 1
        self._feed(CameraFrame(t_exposure, tuple(dets),
                               self.sensors.ownship(t_exposure, "camera")))
        if self.on_event:
            self.on_event("camera", t_exposure, dets)

    def _on_dwell(self, t: float, t0: float) -> None:
        st = self.settings
        t_end = t0 + self.profile.dwell_time
        if t_end > self.scenario.duration_s:
            return
        if st.mode == "radar":
            tid, cue = None, self.scheduler.with_platform(
                Cue(math.radians(next(self._raster)), 0.0, accel_max=0.0),
                self.sensors.ownship(t0 + self.sensors.t_ref, "radar"))
        else:
            pick = self.scheduler.next(self.tracker.live(), t0, self._radar_ownship)
            if pick is None:
                self._push(t0 + 0.2, "dwell", t0 + 0.2)  # nothing to look at yet
                return
            tid, cue = pick[0].track_id, pick[1]
        seed = self.scenario.seed * 100_003 + int(t0 * 1e3)
        if self.radar_worker is not None:
            snap = None if isinstance(self.scenario.ownship, Ownship) else OwnshipSnapshot.of(
                self.sensors.ownship(t0 + self.sensors.t_ref))
            try:
                future = self.radar_worker.submit(t0, cue, seed, snap)
            except Exception:  # a dead worker is restarted on the next submit
                log.exception("radar worker refused the dwell at t=%.2f s", t0)
                self.log.radar_errors += 1
                self._push(t_end, "dwell", t_end)
                return
            self._in_flight = (t0, tid, cue, future)
            return
        obs = self.sensors.radar_dwell(t0, cue, seed=seed)
        self.log.dwell(t0, tid, cue, obs)
        self._push(t_end + st.radar_processing_s, "radar", (tid, obs, cue.range_window))
        self._push(t_end, "dwell", t_end)

    def _collect_radar(self, now: float) -> None:
        """A dwell computed on the executor: deliver it (not before the dwell has ended)
        and start the next one; a failed computation is logged and the radar goes on."""
        if self._in_flight is None or not self._in_flight[3].done():
            return
        t0, tid, cue, future = self._in_flight
        self._in_flight = None
        t_ready = max(now, t0 + self.profile.dwell_time)
        try:
            obs = future.result()
        except Exception:  # one bad dwell must not stop the radar
            log.exception("radar dwell at t=%.2f s failed", t0)
            self.log.radar_errors += 1
        else:
            self.log.dwell(t0, tid, cue, obs)
            self._push(t_ready, "radar", (tid, obs, cue.range_window))
        self._push(t_ready, "dwell", t_ready)

    def _radar_ownship(self, t: float):
        return self.sensors.ownship(t, "radar")

    def _on_radar(self, t: float, payload) -> None:
        tid, obs, window = payload
        own = self.sensors.ownship(obs.t_ref_s, "radar")
        self._feed(RadarResult(tid, obs.t_ref_s, own, obs.fix, obs.doa, obs.others, window))
        if self.on_event:
            self.on_event("radar", obs.t_ref_s, (tid, obs))

    def _on_output(self, t: float, k: int) -> None:
        if k + 1 < self._n_ticks:
            self._push((k + 1) / self.settings.output_rate_hz, "output", k + 1)
        own = self.sensors.ownship(t)
        states: list[TrackState] = self._feed(Tick(t, own))
        self.log.output(t, states, lambda: {i.id: i.position(t)
                                            for i in self.scenario.intruders},
                        self.sensors.truth_ownship(t))
        if self.on_state:
            self.on_state(t, states, own)


# ---- radar in a worker process --------------------------------------------------------------
_WORKER: ScenarioSensors | None = None


def _init_worker(scenario: Scenario, profile: RadarProfile, settings: RunSettings,
                 threads: int) -> None:
    global _WORKER
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when to stop
    _WORKER = ScenarioSensors(scenario, profile, camera=settings.camera,
                              detector=settings.detector, radar_model=settings.radar_model,
                              range_settings=RangeSettings(workers=threads))


def _worker_dwell(t0: float, cue: Cue, seed: int, ownship) -> RadarObservation:
    return _WORKER.radar_dwell(t0, cue, seed, ownship)


class RadarProcess:
    """Radar dwells of a scenario synthesised and processed in one worker process
    (started with ``spawn``: the parent runs network threads, which ``fork`` would copy
    mid-flight). ``ownship`` of a dwell is None for the scenario's scripted ownship, else an
    :class:`OwnshipSnapshot`. A worker that dies is restarted on the next dwell."""

    def __init__(self, scenario: Scenario, profile: RadarProfile | None = None,
                 settings: RunSettings | None = None, threads: int = 1) -> None:
        if not isinstance(scenario.ownship, Ownship):
            raise ValueError("RadarProcess needs the scenario with its scripted ownship")
        self._args = (scenario, profile or PROFILES[scenario.radar_profile],
                      settings or RunSettings(), threads)
        self._pool = self._start()

    def _start(self) -> ProcessPoolExecutor:
        pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_init_worker, initargs=self._args)
        self._warm = pool.submit(int)  # start the process and its imports now
        return pool

    def wait_ready(self, timeout_s: float) -> bool:
        """Block until the worker has started (imports done), at most ``timeout_s``."""
        try:
            self._warm.result(timeout=timeout_s)
            return True
        except Exception:
            return False

    def submit(self, t0: float, cue: Cue, seed: int, ownship=None) -> Future:
        try:
            return self._pool.submit(_worker_dwell, t0, cue, seed, ownship)
        except BrokenProcessPool:
            log.warning("radar worker died: restarting it")
            self._pool = self._start()
            return self._pool.submit(_worker_dwell, t0, cue, seed, ownship)

    def close(self) -> None:
        """Stop now: a dwell in progress is abandoned."""
        for proc in list(getattr(self._pool, "_processes", {}).values()):
            proc.terminate()
        self._pool.shutdown(wait=True, cancel_futures=True)


def run_scenario(scenario: Scenario, settings: RunSettings | None = None,
                 profile: RadarProfile | None = None) -> RunLog:
    """Run a whole scenario as fast as it computes."""
    return ScenarioRun(scenario, settings, profile).run()
