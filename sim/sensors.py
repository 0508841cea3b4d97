"""Sensors driven by scenario truth: the camera and the signal-level radar.

The radar path is the real one: for a dwell starting at ``t0`` every intruder inside the
radar's field of view and unambiguous range becomes a raw-cube target with its relative
constant-acceleration motion over the dwell (rotated into the radar frame by the ownship
attitude at the dwell centre and the mounting), amplitude from the radar equation with the
element pattern in its direction and the intruder's RCS of that dwell (Swerling 1 and 3
draw it per dwell), a random phase; with a ``[world]`` ground the dwell also holds the
ground's echo seen from the moving ownship (:mod:`sim.ground`); the cube (noise included)
goes through ``radar.estimate_ranges`` with the scheduler's cue (every target in the beam,
strongest first) and ``radar.estimate_doa`` for each. A measurement-level model exists only
as the explicit option ``radar_model="measurement"``: detection probability and errors
fitted to the signal-level Monte Carlo of the keystone estimator (docs/range_estimation.md),
for quick studies, never the default; it has no ground clutter (detection in clutter needs
the signal).

The scenario's ``[camera]`` and ``[radar]`` install the sensors: their mountings (in
their mount frames) and their mounts, body-fixed or stabilised (:mod:`frames.mounting`:
a stabilised mount's frame is level and follows the heading, from the ownship's attitude
at each instant). The sensors look through their mount frames, and what they report is in
them: camera bearings, radar DoA, the cues the radar takes. The ownship state that goes with
a sensor's measurements carries that sensor's mount frame (:meth:`ScenarioSensors.ownship`
with ``frame``; :attr:`fusion.models.OwnshipState.bearing_frame`), so the tracker and the
scheduler turn bearings into NED through the frame they were measured in.

The scenario's ``[errors]`` enter both paths: the camera and the radar see the world
through their true mountings (the configured ones rotated by the misalignments) and their
true mount frames (a gimbal's residual pointing noise about its roll and pitch axes) while
the camera model and the radar's processing use the configured ones; camera frames are
exposed ``camera_time_offset_s`` before their stamps; the ownship state the tracker and the
scheduler are given (:meth:`ScenarioSensors.ownship`) carries the attitude and position
noise, and its mount frames are those the navigation's attitude gives; the sensors
themselves use the truth (:meth:`ScenarioSensors.truth_ownship`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from frames import az_el_from_direction, direction_from_az_el, rotation_from_rpy, rpy_from_rotation
from fusion.models import OwnshipState
from fusion.tracker import fluctuating_pd
from radar import Cue, RadarProfile, RangeFix, RangeSettings, estimate_doa, estimate_ranges
from radar.doa import DoaFix
from radar.dwell import Geometry, tone_crlb
from radar.ground import down_in_radar
from sim import link_budget
from sim.cube import CubeSynthesizer, Target
from sim.ground import GroundSettings, GroundView, cell_layout, ground_field
from sim.scenario import Ownship, Scenario
from vision import CameraModel, DetectorSettings, SyntheticDetector

#: Logistic fit of P(detected and within 1 m) against clairvoyant output SNR for the
#: keystone + ML estimator (fig3 of docs/range_estimation.md): midpoint and width (dB).
MEASUREMENT_MODEL_FIT = (14.6, 0.8)


def detection_probability(snr_db: float) -> float:
    """P(a dwell detects a target at clairvoyant output SNR ``snr_db`` within 1 m): the
    logistic ``MEASUREMENT_MODEL_FIT``, what the measurement-level radar draws by."""
    mid, width = MEASUREMENT_MODEL_FIT
    return 0.5 * (1.0 + math.tanh((snr_db - mid) / (2.0 * width)))  # the logistic, any SNR


@dataclass(frozen=True)
class RadarObservation:
    """One dwell's outcome: the strongest fix (``t_ref`` in scenario time), its DoA, the
    truth id of the strongest intruder in the beam (evaluation only), the compute time (s),
    and ``others``: the dwell's further detections as ``(RangeFix, DoaFix)`` pairs, strongest
    first (``radar.estimate_ranges``)."""

    t_ref_s: float
    fix: RangeFix
    doa: DoaFix | None
    truth_id: str | None
    compute_s: float
    others: tuple = ()


@dataclass(frozen=True)
class OwnshipSnapshot:
    """The ownship over one dwell: constant velocity from its state at ``t_s`` and a fixed
    attitude. A live ownship is frozen into one to go to a radar worker process."""

    t_s: float
    position_ned_m: np.ndarray
    velocity_ned_mps: np.ndarray
    ned_from_body: np.ndarray

    @classmethod
    def of(cls, own: OwnshipState) -> OwnshipSnapshot:
        return cls(own.t, own.position_ned_m, own.velocity_ned_mps, own.ned_from_body)

    def position(self, t) -> np.ndarray:
        return self.position_ned_m + self.velocity_ned_mps * (float(t) - self.t_s)

    def velocity(self, t) -> np.ndarray:
        return self.velocity_ned_mps

    def acceleration(self, t) -> np.ndarray:
        return np.zeros(3)

    def attitude(self, t) -> np.ndarray:
        return self.ned_from_body


#: The sensors a measurement's ownship state can be taken for (``ScenarioSensors.ownship``).
SENSOR_FRAMES = ("body", "camera", "radar")
#: Below this speed (m/s) the direction of flight is the heading, level.
FLIGHT_DIRECTION_MIN_SPEED_MPS = 1.0


def installed_camera(scenario: Scenario, camera: CameraModel | None = None) -> CameraModel:
    """``camera`` (default :class:`vision.CameraModel`) with the scenario's ``[camera]``
    mounting when it gives one."""
    cam = camera or CameraModel()
    rpy = scenario.camera.mounting_rpy_deg
    return cam if rpy is None else dataclasses.replace(
        cam, mounting_rpy_rad=tuple(math.radians(v) for v in rpy))


def installed_profile(scenario: Scenario, profile: RadarProfile) -> RadarProfile:
    """``profile`` with the scenario's ``[radar]`` mounting when it gives one."""
    rpy = scenario.radar.mounting_rpy_deg
    return profile if rpy is None else profile.with_(
        mounting_rpy_rad=tuple(math.radians(v) for v in rpy))


def flight_direction(own: OwnshipState) -> np.ndarray:
    """The direction of flight (NED unit vector): along the velocity, or level along the
    heading below ``FLIGHT_DIRECTION_MIN_SPEED_MPS``."""
    v = np.asarray(own.velocity_ned_mps, dtype=float)
    speed = float(np.linalg.norm(v))
    if speed >= FLIGHT_DIRECTION_MIN_SPEED_MPS:
        return v / speed
    yaw = rpy_from_rotation(own.ned_from_body)[2]
    return np.array([math.cos(yaw), math.sin(yaw), 0.0])


def misaligned(profile: RadarProfile, rpy_deg) -> RadarProfile:
    """``profile`` with its mounting rotated by ``rpy_deg`` about the radar's own axes
    (``body_from_true = body_from_configured @ R(rpy)``, :class:`sim.scenario.SensorErrors`)."""
    if not np.any(np.asarray(rpy_deg, dtype=float)):
        return profile
    rot = profile.mounting_matrix @ rotation_from_rpy(*np.radians(rpy_deg))
    return profile.with_(mounting_rpy_rad=rpy_from_rotation(rot))


class ScenarioSensors:
    """Camera and radar observations of a scenario, seeded.

    ``camera`` and ``profile`` are installed as the scenario says (:func:`installed_camera`,
    :func:`installed_profile`: ``self.camera``, ``self.profile``); ``ground`` sets how
    finely the ``[world]`` ground is cut into cells (its default is
    :class:`sim.ground.GroundSettings`'s).
    """

    def __init__(self, scenario: Scenario, profile: RadarProfile, *,
                 camera: CameraModel | None = None,
                 detector: DetectorSettings | None = None, radar_model: str = "signal",
                 range_settings: RangeSettings | None = None, seed: int | None = None,
                 ground: GroundSettings | None = None) -> None:
        if radar_model not in ("signal", "measurement"):
            raise ValueError(f"radar_model must be 'signal' or 'measurement', got {radar_model!r}")
        self.scenario = scenario
        self.profile = profile = installed_profile(scenario, profile)
        self.camera = installed_camera(scenario, camera)
        self.mounts = {"camera": scenario.camera.mount, "radar": scenario.radar.mount}
        seed = scenario.seed if seed is None else seed
        self.detector = SyntheticDetector(self.camera, detector, seed=seed)
        self.radar_model = radar_model
        self.range_settings = range_settings or RangeSettings(workers=1)
        self._rng = np.random.default_rng(seed + 1)
        self._syn = CubeSynthesizer(profile)
        self.t_ref = Geometry.of(profile).t_ref
        er = scenario.errors
        #: the radar as mounted: the configured mounting rotated by the misalignment
        self.true_profile = misaligned(profile, er.radar_misalignment_deg)
        # mount-frame rotation from a true direction to the one the configured camera reports
        r_mc = self.camera.mount_from_camera
        m_c = rotation_from_rpy(*np.radians(er.camera_misalignment_deg))
        self._camera_skew = r_mc @ m_c.T @ r_mc.T
        self._nav_seed = seed
        self.ground = ground or GroundSettings()
        self._layouts: dict = {}

    # ---- ownship and geometry ---------------------------------------------------------
    def truth_ownship(self, t: float) -> OwnshipState:
        """The ownship as it is."""
        own = self.scenario.ownship
        return OwnshipState(t, own.position(t), own.velocity(t), own.attitude(t))

    def ownship(self, t: float, frame: str = "body") -> OwnshipState:
        """The ownship as the navigation reports it (what the tracker and the scheduler are
        given): the truth plus the ``[errors]`` attitude and position noise, white and the
        same for the same ``t``. A live ownship (not the scenario's scripted one) has its own
        errors and gets none added. ``frame`` ``"camera"`` or ``"radar"``: the state that
        goes with that sensor's measurements, carrying its mount frame (from this
        attitude) when the sensor is stabilised."""
        if frame not in SENSOR_FRAMES:
            raise ValueError(f"frame must be one of {', '.join(SENSOR_FRAMES)}, got {frame!r}")
        own = self.truth_ownship(t)
        er = self.scenario.errors
        if isinstance(self.scenario.ownship, Ownship) and (
                er.attitude_noise_deg != 0 or er.position_noise_m != 0):
            rng = _instant_rng(self._nav_seed, 7, t)
            pos = own.position_ned_m + er.position_noise_m * rng.standard_normal(3)
            att = own.ned_from_body @ rotation_from_rpy(
                *np.radians(er.attitude_noise_deg * rng.standard_normal(3)))
            own = OwnshipState(t, pos, own.velocity_ned_mps, att)
        if frame == "body" or not self.mounts[frame].stabilised:
            return own
        return dataclasses.replace(own, ned_from_mount=self.mounts[frame].ned_from_mount(
            own.ned_from_body))

    def true_mount_frame(self, sensor: str, t: float, ned_from_body) -> np.ndarray:
        """NED from ``sensor``'s mount frame as it really is at ``t`` for the true attitude
        ``ned_from_body``: a stabilised mount's frame with the gimbal's pointing noise
        (white, the same for the same ``t``)."""
        mount = self.mounts[sensor]
        frame = mount.ned_from_mount(ned_from_body)
        sigma = self.scenario.errors.gimbal_pointing_noise_deg
        if not mount.stabilised or sigma == 0:
            return frame
        rng = _instant_rng(self._nav_seed, 11 + SENSOR_FRAMES.index(sensor), t)
        roll, pitch = np.radians(sigma * rng.standard_normal(2))
        return frame @ rotation_from_rpy(roll, pitch, 0.0)

    def relative_body(self, t: float) -> dict[str, np.ndarray]:
        """Each intruder minus the ownship in the body frame, from the truth."""
        own = self.truth_ownship(t)
        return {i.id: own.ned_from_body.T @ (i.position(t) - own.position_ned_m)
                for i in self.scenario.intruders}

    def relative_mount(self, t: float, sensor: str) -> dict[str, np.ndarray]:
        """Each intruder minus the ownship in ``sensor``'s true mount frame, from the truth."""
        own = self.truth_ownship(t)
        frame = self.true_mount_frame(sensor, t, own.ned_from_body)
        return {i.id: frame.T @ (i.position(t) - own.position_ned_m)
                for i in self.scenario.intruders}

    def in_image(self, az: float, el: float) -> bool:
        """Whether a bearing in the camera's mount frame is inside its image."""
        return bool(self.camera.project(direction_from_az_el(az, el))[2])

    def in_radar_field(self, u_mount) -> bool:
        """Whether a direction in the radar's mount frame is inside its field of view."""
        u_r = self.profile.mounting_matrix.T @ np.asarray(u_mount, dtype=float)
        off = math.degrees(math.acos(max(-1.0, min(1.0, float(u_r[0]) / max(
            float(np.linalg.norm(u_r)), 1e-12)))))
        return off < self.profile.field_of_view_deg / 2

    def in_sensor_frame(self, sensor: str, own: OwnshipState, direction_ned) -> np.ndarray:
        """The NED direction ``direction_ned`` in ``sensor``'s own frame (boresight +x), for
        the attitude ``own.ned_from_body`` through its mount and configured mounting."""
        mount_from_sensor = (self.camera.mount_from_camera if sensor == "camera"
                             else self.profile.mounting_matrix)
        frame = self.mounts[sensor].ned_from_mount(own.ned_from_body)
        return mount_from_sensor.T @ (frame.T @ np.asarray(direction_ned, dtype=float))

    def in_coverage(self, own: OwnshipState, direction_ned) -> tuple[bool, bool]:
        """``(camera, radar)``: whether the NED direction ``direction_ned`` from the
        ownship is inside the camera's image and inside the radar's field of view, for the
        attitude ``own.ned_from_body`` through each sensor's mount (as configured)."""
        u = np.asarray(direction_ned, dtype=float)
        r_nb = own.ned_from_body
        u_c = self.mounts["camera"].ned_from_mount(r_nb).T @ u
        u_r = self.mounts["radar"].ned_from_mount(r_nb).T @ u
        return bool(self.camera.project(u_c)[2]), self.in_radar_field(u_r)

    def flight_coverage(self, own: OwnshipState) -> tuple[bool, bool]:
        """:meth:`in_coverage` of the direction of flight (:func:`flight_direction`)."""
        return self.in_coverage(own, flight_direction(own))

    def snr_1m2_at_km_db(self) -> float:
        """The clairvoyant output SNR (dB) of a 1 m^2 echo at 1 km on the radar's boresight:
        the link budget's constant, what a fix's SNR carried to 1 km is measured against."""
        return float(link_budget.per_sample_snr_db(self.profile, 1000.0, 1.0)
                     + link_budget.coherent_gain_db(self.profile))

    def miss_likelihood(self, range_m: float, rcs_m2: float = 1.0) -> float:
        """P(an acquisition dwell misses a ``rcs_m2`` Swerling 1 target at ``range_m``):
        the link budget's mean SNR through the estimator's detection curve
        (``MEASUREMENT_MODEL_FIT``) averaged over the RCS's dwell-to-dwell fluctuation
        (:func:`fusion.tracker.fluctuating_pd`), floored at 0.05 for the unknown RCS; 1
        beyond the unambiguous range. (With the steady curve a 1 m^2 target at 1600 m, 19 dB,
        was missed 3 % of the time, a Swerling 1 one is 32 %: four empty dwells took a
        bank's far ranges, and ground-acceptance seed 25's head-on, its echo faded and
        masked by the ground for 8 s, was then searched for on the near side only.)"""
        if range_m >= self.profile.max_range:
            return 1.0
        snr_db = float(link_budget.per_sample_snr_db(self.profile, max(range_m, 1.0), rcs_m2)
                       + link_budget.coherent_gain_db(self.profile))
        return max(0.05, 1.0 - fluctuating_pd(detection_probability, snr_db))

    def detectability(self, range_m: float, span_m: float = 2.0) -> float:
        """P(the camera detects a ``span_m`` object at ``range_m``): the prior of a new
        track's range hypotheses (objects the camera sees are more likely near than far)."""
        return float(self.detector.settings.p_detect(span_m * self.camera.focal_px
                                                     / max(range_m, 1.0)))

    # ---- camera -------------------------------------------------------------------------
    def camera_frame(self, t: float):
        """The detections of the frame stamped ``t``: exposed ``camera_time_offset_s``
        earlier, through the camera's true mounting."""
        spans = {i.id: i.span_m for i in self.scenario.intruders}
        rel = self.relative_mount(t - self.scenario.errors.camera_time_offset_s, "camera")
        return self.detector.frame(t, {k: self._camera_skew @ r for k, r in rel.items()}, spans)

    # ---- radar --------------------------------------------------------------------------
    def _radar_frame_motion(self, t0: float, intruder, own) -> tuple[np.ndarray, np.ndarray,
                                                                      np.ndarray]:
        tc = t0 + self.t_ref
        mount_from_ned = self.true_mount_frame("radar", tc, own.attitude(tc)).T
        radar_from_mount = self.true_profile.mounting_matrix.T
        rot = radar_from_mount @ mount_from_ned
        dp = intruder.position(t0) - own.position(t0)
        dv = intruder.velocity(t0) - own.velocity(t0)
        da = intruder.acceleration(t0) - own.acceleration(t0)
        return rot @ dp, rot @ dv, rot @ da

    def _visible_to_radar(self, p_radar: np.ndarray) -> bool:
        rng = float(np.linalg.norm(p_radar))
        off = math.degrees(math.acos(max(-1.0, min(1.0, p_radar[0] / max(rng, 1e-9)))))
        return 0 < rng < 0.98 * self.profile.max_range and off < self.profile.field_of_view_deg / 2

    def ground_view(self, t0: float, own) -> GroundView | None:
        """The ``[world]`` ground as the radar sees it at the middle of the dwell from
        ``t0`` (true attitude and mounting), None without one or below it."""
        world = self.scenario.world
        if world is None:
            return None
        tc = t0 + self.t_ref
        r_nm = self.true_mount_frame("radar", tc, own.attitude(tc))
        r_mr = self.true_profile.mounting_matrix
        height = world.ground_down_m(self.scenario.origin) - float(own.position(tc)[2])
        if height <= 0:
            return None
        velocity = r_mr.T @ (r_nm.T @ np.asarray(own.velocity(tc), dtype=float))
        return GroundView(height, down_in_radar(r_nm, r_mr), velocity, world.clutter_gamma_db)

    def _ground_fields(self, t0: float, own, rng: np.random.Generator) -> list:
        view = self.ground_view(t0, own)
        if view is None:
            return []
        # the cells follow the geometry; cached for the metre and the degree they change by
        key = (round(view.height_m), tuple(np.round(view.down, 2)),
               tuple(np.round(view.velocity_mps)))
        layout = self._layouts.get(key)
        if layout is None:
            if len(self._layouts) > 8:
                self._layouts.clear()
            layout = self._layouts[key] = cell_layout(self.true_profile, view, self.ground,
                                                      self._syn.noise_power)
        return ground_field(self.true_profile, view, rng, settings=self.ground,
                            noise_power=self._syn.noise_power, t_ref=self.t_ref,
                            layout=layout, workers=self._syn.workers)

    def radar_dwell(self, t0: float, cue: Cue, seed: int,
                    ownship: OwnshipSnapshot | None = None) -> RadarObservation:
        """Synthesize the dwell starting at ``t0`` and process it with ``cue``; ``ownship``
        replaces the scenario's ownship for this dwell (a live one, frozen)."""
        own = ownship or self.scenario.ownship
        targets, strongest, best_snr = [], None, -math.inf
        rng = np.random.default_rng(seed)
        for intr in self.scenario.intruders:
            p, v, a = self._radar_frame_motion(t0, intr, own)
            pc = p + v * self.t_ref + 0.5 * a * self.t_ref**2
            if not self._visible_to_radar(pc):
                continue
            rng_c = float(np.linalg.norm(pc))
            snr = float(link_budget.per_sample_snr(self.true_profile, rng_c,
                                                   intr.dwell_rcs(rng), pc / rng_c))
            amp = math.sqrt(snr) * np.exp(2j * math.pi * rng.random())
            targets.append(Target.cartesian(p, v, a, amplitude=amp))
            gain = abs(np.vdot(self.profile.steering_vector(pc / np.linalg.norm(pc)),
                               self.profile.steering_vector(_cue_direction(cue, self.profile))))
            if snr * gain**2 > best_snr:
                best_snr, strongest = snr * gain**2, intr.id
        if self.radar_model == "measurement":
            fix, doa = self._measurement_fix(t0, cue, own)
            return RadarObservation(t0 + self.t_ref, fix, doa, strongest, 0.0)
        cube = self._syn.synthesize(targets, fields=self._ground_fields(t0, own, rng),
                                    seed=seed)
        t_start = time.perf_counter()
        fixes = estimate_ranges(cube, self.profile, cue, settings=self.range_settings)
        pairs = [(f, estimate_doa(cube, self.profile, f)) for f in fixes]
        elapsed = time.perf_counter() - t_start
        if not pairs:
            miss = RangeFix(False, math.nan, math.nan, self.t_ref, -math.inf, math.inf,
                            math.inf, "no detection")
            return RadarObservation(t0 + self.t_ref, miss, None, strongest, elapsed)
        (fix, doa), *others = pairs
        return RadarObservation(t0 + self.t_ref, fix, doa, strongest, elapsed, tuple(others))

    def _measurement_fix(self, t0: float, cue: Cue, own) -> tuple[RangeFix, DoaFix | None]:
        """The explicit measurement-level option (module docstring): the intruder nearest
        the cue, detected with the fitted probability, range, rate and DoA with errors of
        their Cramer-Rao bounds."""
        from radar.doa import doa_crlb

        tc = t0 + self.t_ref
        u_cue = self.profile.mounting_matrix @ _cue_direction(cue, self.profile)
        # the radar sees through its true mounting and reports in its configured one
        seen = self.profile.mounting_matrix @ self.true_profile.mounting_matrix.T
        mount_from_ned = self.true_mount_frame("radar", tc, own.attitude(tc)).T
        best = None
        for intr in self.scenario.intruders:
            rel = seen @ (mount_from_ned @ (intr.position(tc) - own.position(tc)))
            rng = float(np.linalg.norm(rel))
            ang = math.acos(max(-1.0, min(1.0, float(rel @ u_cue) / max(rng, 1e-9))))
            if self._visible_to_radar(self.profile.mounting_matrix.T @ rel) and (
                    best is None or ang < best[0]):
                best = (ang, intr, rel, rng)
        miss = RangeFix(False, math.nan, math.nan, self.t_ref, -math.inf, math.inf, math.inf,
                        "measurement-model")
        if best is None or best[0] > math.radians(10):
            return miss, None
        _, intr, rel, rng = best
        vrel = seen @ (mount_from_ned @ (intr.velocity(tc) - own.velocity(tc)))
        rate = float(rel @ vrel) / rng
        snr_db = float(link_budget.per_sample_snr_db(
            self.profile, rng, intr.dwell_rcs(self._rng), self.profile.mounting_matrix.T @ rel
            / rng) + link_budget.coherent_gain_db(self.profile))
        if self._rng.random() > detection_probability(snr_db):
            return miss, None
        rs, vs = tone_crlb(self.profile, 10 ** (snr_db / 10))
        fix = RangeFix(True, rng + rs * self._rng.standard_normal(),
                       rate + vs * self._rng.standard_normal(), self.t_ref, snr_db, rs, vs,
                       "measurement-model")
        u_r = self.profile.mounting_matrix.T @ (rel / rng)
        _, cov = doa_crlb(self.profile, u_r, 10 ** (snr_db / 10) / self.profile.n_rx,
                          self.profile.mounting_matrix)
        az, el = az_el_from_direction(rel)
        e = np.linalg.cholesky(cov) @ self._rng.standard_normal(2)
        az_m, el_m = float(az) + e[0], float(el) + e[1]
        u_m = direction_from_az_el(az_m, el_m)
        return fix, DoaFix(u_m, az_m, el_m, cov, snr_db - 10 * math.log10(self.profile.n_rx),
                           "measurement-model")


def _instant_rng(seed: int, stream: int, t: float) -> np.random.Generator:
    """A generator of its own for the instant ``t`` (to the microsecond) of one noise
    stream: white noise that is the same whenever the same instant is asked for."""
    us = int(round(float(t) * 1e6))
    return np.random.default_rng([seed, stream, us] if us >= 0 else [seed, stream, 1, -us])


def _cue_direction(cue: Cue, profile: RadarProfile) -> np.ndarray:
    """The cue's direction in the radar frame (its az/el are in the radar's mount frame)."""
    return profile.mounting_matrix.T @ direction_from_az_el(cue.az, cue.el)
