"""Run a scenario through the sensors and the tracker in simulated time.

Events, in the order they would be seen by a real system: camera frames delivered
``latency_s`` after exposure; radar dwells back to back (the scheduler picks the next cue
from what the tracker knew when the dwell started), each fix delivered a dwell plus
``radar_processing_s`` after the dwell began, stamped with its ``t_ref``; track outputs at
``output_rate_hz``. The tracker therefore sees late radar fixes exactly as it will live.
``mode`` is ``fused``, ``camera`` (no radar) or ``radar`` (no camera: the radar scans a
raster of beam positions and starts tracks from range + DoA fixes).
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fusion.messages import TrackState, track_state
from fusion.scheduler import RadarScheduler, SchedulerSettings
from fusion.tracker import RadarResult, Tracker, TrackerSettings
from radar import PROFILES, Cue, RadarProfile
from sim.scenario import Scenario
from sim.sensors import RadarObservation, ScenarioSensors
from vision import CameraModel, DetectorSettings, frame_times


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

    def __post_init__(self) -> None:
        if self.mode not in ("fused", "camera", "radar"):
            raise ValueError(f"mode must be fused, camera or radar, got {self.mode!r}")
        if not self.output_rate_hz > 0 or self.radar_processing_s < 0:
            raise ValueError("output_rate_hz must be > 0 and radar_processing_s >= 0")


@dataclass
class RunLog:
    """Everything a run produced, for metrics: track outputs, truth, radar dwells."""

    states: list[TrackState] = field(default_factory=list)
    truth: list[tuple[float, dict]] = field(default_factory=list)  # (t, {id: NED position})
    ownship: list[tuple[float, np.ndarray]] = field(default_factory=list)
    dwells: list[tuple[float, str, Cue, RadarObservation]] = field(default_factory=list)
    camera_frames: int = 0


class ScenarioRun:
    """The event loop over one scenario; ``step_until(t)`` advances it (the application
    drives it in real time, tests and ``--fast`` drive it as fast as it computes)."""

    def __init__(self, scenario: Scenario, settings: RunSettings | None = None,
                 profile: RadarProfile | None = None, on_state: Callable | None = None,
                 on_event: Callable | None = None) -> None:
        self.scenario = scenario
        self.settings = st = settings or RunSettings()
        self.profile = profile or PROFILES[scenario.radar_profile]
        self.sensors = ScenarioSensors(scenario, self.profile, camera=st.camera,
                                       detector=st.detector, radar_model=st.radar_model)
        self.tracker = Tracker(st.tracker, in_image=self.sensors.in_image,
                               radar_available=st.mode != "camera",
                               miss_likelihood=self.sensors.miss_likelihood,
                               range_prior=self.sensors.detectability)
        self.scheduler = RadarScheduler(self.profile, st.scheduler)
        self.log = RunLog()
        self.on_state = on_state
        self.on_event = on_event
        self.t = 0.0
        self._queue: list = []
        self._seq = itertools.count()
        self._raster = itertools.cycle(st.raster_az_deg)
        if st.mode != "radar":
            for tf in frame_times(st.camera, 0.0, scenario.duration_s):
                self._push(tf + st.camera.latency_s, "camera", tf)
        if st.mode != "camera":
            self._push(0.0, "dwell", 0.0)
        n_out = int(math.floor(scenario.duration_s * st.output_rate_hz)) + 1
        for k in range(n_out):
            self._push(k / st.output_rate_hz, "output", k / st.output_rate_hz)

    def _push(self, t, kind, payload) -> None:
        heapq.heappush(self._queue, (t, next(self._seq), kind, payload))

    def step_until(self, t_end: float) -> None:
        """Process every event due up to ``t_end`` (scenario seconds)."""
        while self._queue and self._queue[0][0] <= t_end:
            t, _, kind, payload = heapq.heappop(self._queue)
            self.t = t
            getattr(self, f"_on_{kind}")(t, payload)
        self.t = max(self.t, t_end)

    def run(self) -> RunLog:
        self.step_until(self.scenario.duration_s)
        return self.log

    # ---- events -----------------------------------------------------------------------
    def _on_camera(self, t: float, t_exposure: float) -> None:
        dets = self.sensors.camera_frame(t_exposure)
        self.log.camera_frames += 1
        self.tracker.process_camera(t_exposure, dets, self.sensors.ownship(t_exposure))
        if self.on_event:
            self.on_event("camera", t_exposure, dets)

    def _on_dwell(self, t: float, t0: float) -> None:
        st = self.settings
        t_end = t0 + self.profile.dwell_time
        if t_end > self.scenario.duration_s:
            return
        if st.mode == "radar":
            tid, cue = None, Cue(math.radians(next(self._raster)), 0.0)
        else:
            pick = self.scheduler.next(self.tracker.live(), t0, self.sensors.ownship)
            if pick is None:
                self._push(t0 + 0.2, "dwell", t0 + 0.2)  # nothing to look at yet
                return
            tid, cue = pick[0].track_id, pick[1]
        obs = self.sensors.radar_dwell(t0, cue, seed=self.scenario.seed * 100_003 + int(t0 * 1e3))
        self.log.dwells.append((t0, tid, cue, obs))
        self._push(t_end + st.radar_processing_s, "radar", (tid, obs))
        self._push(t_end, "dwell", t_end)

    def _on_radar(self, t: float, payload) -> None:
        tid, obs = payload
        own = self.sensors.ownship(obs.t_ref_s)
        if tid is None:  # radar-only: a detected fix with a DoA starts or feeds a track
            if obs.fix.detected and obs.doa is not None:
                pos = own.position_ned_m + own.ned_from_body @ (obs.fix.range * obs.doa.u)
                near = [tr for tr in self.tracker.live() if tr.filter.has_range and np.linalg.norm(
                    tr.filter.predicted(max(obs.t_ref_s, tr.filter.t))[0][:3] - pos) < 60.0]
                tid = near[0].track_id if near else self.tracker.start_from_fix(
                    obs.t_ref_s, pos, own).track_id
            else:
                return
        self.tracker.process_radar(RadarResult(tid, obs.t_ref_s, own, obs.fix, obs.doa))
        if self.on_event:
            self.on_event("radar", obs.t_ref_s, obs)

    def _on_output(self, t: float, _payload) -> None:
        self.tracker.maintain(t)
        own = self.sensors.ownship(t)
        states = [track_state(tr, t, own) for tr in self.tracker.live()]
        self.log.states.extend(states)
        self.log.truth.append((t, {i.id: i.position(t) for i in self.scenario.intruders}))
        self.log.ownship.append((t, own.position_ned_m))
        if self.on_state:
            self.on_state(t, states)


def run_scenario(scenario: Scenario, settings: RunSettings | None = None,
                 profile: RadarProfile | None = None) -> RunLog:
    """Run a whole scenario as fast as it computes."""
    return ScenarioRun(scenario, settings, profile).run()
