"""The multi-target tracker: the pipeline of association, initiation, fusion and management.

Components (each behind a narrow interface, in its own module): gates
(:mod:`fusion.gating`), global-nearest-neighbour association (:mod:`fusion.association`),
two-point and M-of-N initiation from the camera (:mod:`fusion.initiation`), status, deletion and
merging (:mod:`fusion.management`), and the per-intruder filters (:mod:`fusion.track`).

Camera frames: each detection's cost for each live track is its bearing gate's
``d^2 + ln det S``; the assignment takes the cheapest one-to-one pairing. Detections no
track gated start tracks, as range-parameterised banks: by two-point initiation when they
score at least ``init_score``, by M-of-N initiation (a faint target's) when they score less.

Radar dwells (:class:`RadarResult`): every detection of the dwell (one today, several once
the radar reports all its detections over threshold) is offered to every live track, the
cued one included, through the same gates and assignment: a fix joins a track only if its
DoA, range and rate fit that track, so a fix from another target in the beam goes to that
target's track. With the size-echo prior (``size_echo``) a camera track's cost of a
detection adds how badly the detection's echo and span fit the track's image
(:func:`fusion.pairing.echo_cost`): of two echoes in a lone track's beam it takes the one
its image predicts, and the outlier rule weighs that fit with the DoA's likelihood (a
detection another track refused stands where the two make it the taker's,
:func:`fusion.association.rivals`). A detection with a
DoA that no track's DoA gate takes starts a track of its own (a target the camera has not
picked up); one whose DoA fits a track but whose range or rate does not is an outlier and is
dropped, even when a vaguer track elsewhere would take it, unless the camera sizes and echo
strengths of that track and another camera track in its beam say the two hold each other's
echoes (:mod:`fusion.pairing`: the fix is then exchanged, as two ranged tracks holding each
other's ranges are swapped). For the cued track a dwell that saw nothing is negative
information: a bank is re-weighted by the radar's probability of missing a target at each of
its ranges inside the window the dwell searched. A bank ranged by a dwell cued at another
track has an unproven range: two bearing-only tracks a few degrees apart both take such a
fix (their ranges unknown, the DoA's error as large as their separation), and the one its
DoA falls nearer may not be its origin. Until a dwell cued at the track itself brings it a
fix, that range does not confirm it, and the first of its own dwells that searched a window
holding that range and brings it nothing, or brings it only an echo whose DoA falls nearer
another track that fits it (the lender's echo seen again, its DoA no better than at the
loan, the wide beam holding both: enc-1-0035's two aircraft 5 deg apart in elevation,
daa24's DoA error 3.5 deg there) and whose DoA and look together do not make it the
track's own (:func:`fusion.association.rivals`), takes the range away again, the
dwell's detections then offered afresh (to the bank it is again; an acquisition that
searched every range and returned a brighter neighbour refutes nothing): a wrong range is
undone by the track's own next look instead of confirming the track where it is not and
making it take its neighbour's fixes from then on (busy-sky's head-on, docs/fusion.md). A
ranged track whose cued dwells bring it nothing has lost its range (it was wrong, or the
target manoeuvred out of the windows): it becomes a bank along its bearing again, keeps its
id, and the scheduler acquires it afresh. How many empty dwells that takes depends on how
surely each should have seen it: each miss adds ``-ln(1 - P_d)`` to the track's evidence
that its range is wrong (the log-likelihood ratio of a miss: certain if the range is wrong,
``1 - P_d`` if right), ``P_d`` that of a Swerling 1 target at the mean SNR of its fixes
carried to the predicted range by the radar equation (``detection_probability``,
:func:`fluctuating_pd`), and the range goes after at least ``range_lost_misses`` misses once
the evidence reaches that of as many at ``CONFIDENT_PD`` (three at 0.9 or more), or after
``range_lost_max_misses``: a 2 km aircraft at the edge of the radar's reach (P_d near 0.5)
lost its range to three unlucky misses and its velocity with it (the copter demo). (Dropping
sooner where detection was near certain, two misses at 0.99, doubled the encounters' track
breaks.)

Bearings (camera and DoA) are in the frame of the ownship state they come with, the
measuring sensor's mount frame (:attr:`fusion.models.OwnshipState.bearing_frame`). With
``estimate_boresight`` a :class:`fusion.boresight.BoresightEstimator` corrects every camera
bearing before association and learns from every DoA fused into a track against that
track's own camera looks.
"""

from __future__ import annotations

import copy
import itertools
import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from frames import rotation_from_rpy, rpy_from_rotation
from fusion import association, management, pairing
from fusion.boresight import BoresightEstimator, BoresightSettings
from fusion.gating import RadarMeasurement, range_rate_cov
from fusion.imm import DEFAULT_MODELS, IMM
from fusion.initiation import ChainInitiator, PairInitiator
from fusion.messages import TrackState, track_state
from fusion.models import (
    BEARING,
    POS,
    RANGE_RATE,
    OwnshipState,
    position_fix,
    with_acceleration,
)
from fusion.track import Measurement, RangeBank, Track, TrackFilter, predicted_measurement

#: the detection probability at which ``range_lost_misses`` empty dwells drop a range, and
#: the most any one miss is credited with (a miss where detection was certain is still
#: only so much evidence: the target may have turned out of the window)
CONFIDENT_PD, MAX_PD = 0.9, 0.99
#: fixes over which a track's mean SNR is averaged (an exponential moving mean)
SNR_MEMORY = 4
#: camera frames over which a track's apparent size is averaged (an exponential moving
#: mean in dB: a 70 m/s closing aircraft at 1 km grows 0.6 dB a second)
SIZE_MEMORY = 10
#: the mean over an exponential RCS ``x = e^u`` on a grid in ``u`` (density ``e^(u - e^u)``,
#: its mass outside [-16, 3] below 1e-7), trapezoid weights
_LOG_X = np.linspace(-16.0, 3.0, 384)
_LOG_W = np.exp(_LOG_X - np.exp(_LOG_X)) * (_LOG_X[1] - _LOG_X[0])
_LOG_W[[0, -1]] /= 2
_LOG_W /= _LOG_W.sum()


def fluctuating_pd(pd_of_snr, mean_snr_db: float) -> float:
    """``E[pd_of_snr(mean + 10 log10 x)]`` over ``x ~ Exp(1)``: the detection probability of
    a Swerling 1 target (its RCS exponential from dwell to dwell) at a mean SNR, by the
    trapezoid rule in ``ln x``. A fix's SNR is one draw: a 2 km aircraft fixed at
    18-20 dB was missed in half its dwells, as a Swerling 1 target of that mean SNR is
    (``1 - exp(-10^((14.6 - 18) / 10))`` = 0.37 of them below the detection curve's middle)."""
    db = mean_snr_db + _LOG_X * (10 / math.log(10))
    return float(_LOG_W @ np.array([pd_of_snr(float(v)) for v in db]))


def _size_px(d) -> float:
    """A camera detection's apparent size (px); 0 where its source gives none."""
    return float(getattr(d, "size_px", 0.0) or 0.0)


def _echo_at_km_db(m: RadarMeasurement) -> float:
    """A fix's SNR carried to 1 km by the radar equation (dB; proportional to the RCS)."""
    return m.snr_db + 40.0 * math.log10(float(m.z_rr[0]) / 1000.0)


def _echo_db(tr: Track) -> float:
    """``10 log10`` of the track's mean echo at 1 km (``snr_at_km``); nan while unknown."""
    return 10.0 * math.log10(tr.snr_at_km) if tr.snr_at_km > 0 else math.nan


def _note_size(tr: Track, size_px: float) -> None:
    """Fold one frame's apparent size into ``tr.size_db`` (``SIZE_MEMORY``)."""
    if not (math.isfinite(size_px) and size_px > 0):
        return
    db = 20.0 * math.log10(size_px)
    tr.size_db = db if not math.isfinite(tr.size_db) else (
        tr.size_db + (db - tr.size_db) / SIZE_MEMORY)


@dataclass(frozen=True)
class TrackerSettings:
    """Tuning of :class:`Tracker` (module docstrings of the components); units in the
    names, chi-square gates with their degrees of freedom and level."""

    init_ranges_m: tuple[float, ...] = (120.0, 300.0, 700.0, 1500.0, 2600.0, 4000.0)
    range_sigma_frac: float = 0.4
    velocity_sigma_mps: float = 35.0
    accel_sigma_mps2: float = 1.0  # acceleration prior of a new track
    # the IMM's models (fusion.imm.DEFAULT_MODELS): nearly constant velocity (q_low,
    # m^2/s^3), nearly constant acceleration (q_jerk, m^2/s^5), agile constant velocity
    # (q_high, m^2/s^3)
    q_low: float = DEFAULT_MODELS[0].q
    q_jerk: float = DEFAULT_MODELS[1].q
    q_high: float = DEFAULT_MODELS[2].q
    switch_rate: float = 0.05
    gate_chi2: float = 13.8  # camera bearing, 2 dof, 99.9 %
    doa_gate_chi2: float = 13.8  # radar DoA against a track's bearing, 2 dof, 99.9 %
    radar_gate_chi2: float = 13.8  # radar range and rate, 2 dof, 99.9 %
    bank_gate_chi2: float = 10.8  # radar range against a bank's components, 1 dof, 99.9 %
    #: in that gate each component's range spread is held at least this fraction of its
    #: range (fusion.gating: bearings from a straight-flying ownship do not observe range);
    #: 0: the component's own spread, however narrow the camera made it
    bank_gate_range_frac: float = 0.4
    merge_gate_chi2: float = 16.8  # two tracks' position and velocity, 6 dof, 99 %
    confirm_m: int = 4
    confirm_n: int = 10
    radar_confirm_hits: int = 2  # radar-only tracks: fixes to confirm
    radar_only_timeout_s: float = 12.0  # radar-only tracks: deleted after this without a fix
    #: consecutive empty cued dwells that drop a track's range when each was expected to
    #: detect it with ``CONFIDENT_PD``; fewer expected, more misses, up to
    #: ``range_lost_max_misses`` (module docstring)
    range_lost_misses: int = 3
    range_lost_max_misses: int = 6
    #: a bank ranged by a dwell cued at another track confirms only once its own dwell
    #: bears the range out, and loses it at its own first empty dwell (module docstring);
    #: False: any range confirms (the tracker before it, for comparisons)
    prove_borrowed_ranges: bool = True
    #: two ranged tracks whose bearings lie within ``pairing_beam_rad`` (their echoes
    #: inside each other's DoA gates) swap ranges when their camera sizes and echo
    #: strengths say each holds the other's (fusion.pairing, with its model's slope,
    #: spread and tests), and a ranged track and an unranged one in its beam exchange a
    #: fix the outlier rule refused the same way; False: never (the tracker before it,
    #: for comparisons)
    repair_pairings: bool = True
    pairing_beam_rad: float = 0.1
    pairing_rcs_span_slope: float = pairing.PairingSettings.rcs_span_slope
    pairing_sigma_db: float = pairing.PairingSettings.sigma_db
    pairing_min_odds: float = pairing.PairingSettings.min_odds
    pairing_z_accept: float = pairing.PairingSettings.z_accept
    pairing_fix_sigma_db: float = pairing.PairingSettings.fix_sigma_db
    pairing_rcs_span_offset_db: float = pairing.PairingSettings.rcs_span_offset_db
    pairing_echo_sigma_db: float = pairing.PairingSettings.echo_sigma_db
    pairing_echo_cost_cap: float = pairing.PairingSettings.echo_cost_cap
    #: a sized track's cost of each radar detection adds how badly the echo fits its image
    #: (fusion.pairing ``echo_cost``, with the Tracker's ``size_echo``); False: never
    #: (the tracker before it, for comparisons)
    size_echo_association: bool = True
    coast_after_s: float = 1.5
    delete_after_s: float = 5.0
    #: the longest a track predicted outside every sensor's coverage coasts through the
    #: gap without being deleted (fusion.management; a manoeuvre gap of issue 17)
    coverage_coast_s: float = 30.0
    tentative_timeout_s: float = 2.0
    max_position_sigma_m: float = 1500.0
    history_s: float = 6.0
    init_score: float = 0.3
    range_floor_m: float = 0.5
    rate_floor_mps: float = 0.1
    angle_floor_rad: float = 2e-4
    doa_floor_rad: float = 0.03  # DoA model errors (array calibration, mutual coupling): ~2 deg
    #: Pointing errors, 1-sigma per axis (docs/link_budget.md, "Error budget"; docs/fusion.md,
    #: "Error model"), split by how they behave over a run. The navigation attitude's error is
    #: white from sample to sample: it enters the covariance of every camera bearing and
    #: radar DoA. A mounting misalignment is a bias, constant over the run and common to all
    #: of one sensor's measurements: added to every measurement as white noise it would
    #: under-weight what the bearings' changes tell (the line of sight's rate, the parallax
    #: that ranges a bank) without making the filter any more right, since no number of
    #: updates averages it out (Bar-Shalom, Li & Kirubarajan 2001, 5.2: the filter's
    #: covariance is the error's only for white measurement errors). So it enters only where
    #: it shows: in gating a measurement of one sensor against a track whose bearing another
    #: sensor gave (the two misalignments' root sum square: a camera-held track's DoA gate, a
    #: radar-held track's camera gate), and across the line of sight of every reported
    #: position covariance, ``(range * sigma)^2``, with sigma the mounting of the sensor that
    #: holds the track's bearing (the camera once it has seen the track; with
    #: ``estimate_boresight`` the camera is brought onto the radar's axes, so the radar's).
    attitude_sigma_rad: float = math.radians(0.15)
    camera_mounting_sigma_rad: float = math.radians(0.3)
    radar_mounting_sigma_rad: float = math.radians(0.3)
    #: 1-sigma per NED axis of the navigation position's white error: it enters every
    #: measurement's covariance through the geometry (``sigma / range`` across a bearing,
    #: ``sigma`` along a range; :func:`fusion.ut.ownship_position_cov`), unless the ownship
    #: state gives its own (``OwnshipState.position_sigma_m``). Default: the error budget's
    #: 1 m (an uncorrected dual-frequency GNSS)
    ownship_position_sigma_m: float = 1.0
    pair_gate_rad: float = 0.03  # two-point initiation: second look within this of the first
    pair_window_s: float = 0.6
    #: M-of-N initiation of detections scoring below ``init_score`` (fusion.initiation): a
    #: track starts from ``faint_init_hits`` of them in distinct frames within
    #: ``faint_init_window_s``, each within ``pair_gate_rad + faint_init_bearing_rate_rps *
    #: dt`` of the first: a small drone near the radar's range, detected in 16-36 % of
    #: frames, scores below ``init_score`` in every one of them (docs/encounters.md). On, it
    #: ranges 95 of 97 required intruders of the encounter set in time, off 85
    #: (docs/encounters.md); off, a small drone seen that faintly is never tracked
    faint_initiation: bool = True
    faint_init_hits: int = 4
    faint_init_window_s: float = 2.0
    faint_init_bearing_rate_rps: float = 0.05
    #: a tentative track of faint detections is deleted after this without an update
    #: (``tentative_timeout_s`` for the others; fusion.management)
    faint_timeout_s: float = 4.0
    #: learn the camera's boresight against the radar's DoA in flight and correct every
    #: camera bearing with it (fusion.boresight; docs/link_budget.md, "Error budget")
    estimate_boresight: bool = False
    #: its prior, 1-sigma per axis: the camera's and the radar's mounting (0.3 deg each in
    #: the error budget), root sum square
    boresight_prior_sigma_rad: float = math.radians(0.42)

    def __post_init__(self) -> None:
        for key in ("attitude_sigma_rad", "camera_mounting_sigma_rad",
                    "radar_mounting_sigma_rad", "ownship_position_sigma_m"):
            if not (math.isfinite(getattr(self, key)) and getattr(self, key) >= 0):
                raise ValueError(f"TrackerSettings.{key} must be finite and >= 0")
        if not (math.isfinite(self.bank_gate_range_frac) and self.bank_gate_range_frac >= 0):
            raise ValueError("TrackerSettings.bank_gate_range_frac must be finite and >= 0")
        if not isinstance(self.prove_borrowed_ranges, bool):
            raise ValueError("TrackerSettings.prove_borrowed_ranges must be true or false")
        for key in ("repair_pairings", "size_echo_association"):
            if not isinstance(getattr(self, key), bool):
                raise ValueError(f"TrackerSettings.{key} must be true or false")
        if not (math.isfinite(self.pairing_beam_rad) and self.pairing_beam_rad > 0):
            raise ValueError("TrackerSettings.pairing_beam_rad must be positive")
        try:
            self.pairing  # noqa: B018 (validates the pairing's settings)
        except ValueError as e:
            raise ValueError(f"TrackerSettings: {e}".replace("PairingSettings.",
                                                            "pairing_")) from None
        if not isinstance(self.estimate_boresight, bool):
            raise ValueError("TrackerSettings.estimate_boresight must be true or false")
        if not (math.isfinite(self.boresight_prior_sigma_rad)
                and self.boresight_prior_sigma_rad > 0):
            raise ValueError("TrackerSettings.boresight_prior_sigma_rad must be positive")
        if self.range_lost_max_misses < self.range_lost_misses:
            raise ValueError("TrackerSettings needs range_lost_max_misses >= "
                             "range_lost_misses")
        if not 2 <= self.faint_init_hits <= self.confirm_n:
            raise ValueError("TrackerSettings needs 2 <= faint_init_hits <= confirm_n")
        if not (self.faint_init_window_s > 0 and self.faint_init_bearing_rate_rps >= 0):
            raise ValueError("TrackerSettings needs faint_init_window_s > 0 and "
                             "faint_init_bearing_rate_rps >= 0")
        if not 1 <= self.confirm_m <= self.confirm_n:
            raise ValueError("TrackerSettings needs 1 <= confirm_m <= confirm_n")
        if not self.init_ranges_m or min(self.init_ranges_m) <= 0:
            raise ValueError("TrackerSettings.init_ranges_m must be positive ranges")
        for key in ("q_low", "q_jerk", "q_high", "switch_rate", "accel_sigma_mps2"):
            if not getattr(self, key) >= 0:
                raise ValueError(f"TrackerSettings.{key} must be >= 0")
        for key in ("gate_chi2", "doa_gate_chi2", "radar_gate_chi2", "bank_gate_chi2",
                    "merge_gate_chi2",
                    "coast_after_s", "delete_after_s", "radar_only_timeout_s", "history_s",
                    "coverage_coast_s", "faint_timeout_s",
                    "velocity_sigma_mps", "radar_confirm_hits", "range_lost_misses",
                    "range_lost_max_misses"):
            if not getattr(self, key) > 0:
                raise ValueError(f"TrackerSettings.{key} must be positive")

    @property
    def pairing(self) -> pairing.PairingSettings:
        return pairing.PairingSettings(self.pairing_rcs_span_slope, self.pairing_sigma_db,
                                       self.pairing_min_odds, self.pairing_z_accept,
                                       self.pairing_fix_sigma_db,
                                       self.pairing_rcs_span_offset_db,
                                       self.pairing_echo_sigma_db, self.pairing_echo_cost_cap)

    @property
    def camera_floor(self) -> np.ndarray:
        """Added to every camera bearing's covariance: the angle floor and the attitude's
        white noise (not the mounting: a bias, above)."""
        return (self.angle_floor_rad**2 + self.attitude_sigma_rad**2) * np.eye(2)

    @property
    def doa_floor(self) -> np.ndarray:
        """Added to every radar DoA's covariance: the DoA floor and the attitude's white
        noise (not the mounting: a bias, above)."""
        return (self.doa_floor_rad**2 + self.attitude_sigma_rad**2) * np.eye(2)

    @property
    def cross_sensor_cov(self) -> np.ndarray:
        """Added to the gate (never to the update) of a bearing measured by one sensor
        against a track whose bearing the other gave: the two mountings' biases."""
        return (self.camera_mounting_sigma_rad**2 + self.radar_mounting_sigma_rad**2) * np.eye(2)

    def bearing_bias_sigma_rad(self, camera_held: bool) -> float:
        """The mounting bias (rad, 1-sigma per axis) of a track's bearing: the camera's
        for a track the camera has seen (the radar's when the camera is corrected onto
        the radar by ``estimate_boresight``), the radar's for a radar-only one."""
        if camera_held and not self.estimate_boresight:
            return self.camera_mounting_sigma_rad
        return self.radar_mounting_sigma_rad

    @property
    def imm_kwargs(self) -> dict:
        cv, ca, agile = DEFAULT_MODELS
        models = (replace(cv, q=self.q_low), replace(ca, q=self.q_jerk),
                  replace(agile, q=self.q_high))
        return {"models": models, "switch_rate": self.switch_rate}


class _Bearing(NamedTuple):
    """A camera detection's bearing after the boresight correction."""

    az_rad: float
    el_rad: float
    cov_rad2: np.ndarray
    score: float
    size_px: float


@dataclass(frozen=True)
class RadarResult:
    """What one radar dwell returns to the tracker: the cued track (None: an uncued raster
    dwell), the time of the fixes (their ``t_ref`` in scenario / UNIX time), the ownship
    then, the strongest :class:`radar.RangeFix` (``detected`` False: the dwell saw
    nothing) with its :class:`radar.DoaFix` if run, ``others``: the dwell's further
    ``(RangeFix, DoaFix | None)`` detections, strongest first, and ``range_window``: the
    slant ranges (m) the dwell searched (its cue's; None: the profile's full span), outside
    which a dwell that saw nothing says nothing."""

    track_id: str | None
    t_s: float
    own: OwnshipState
    fix: object
    doa: object | None = None
    others: tuple = ()
    range_window: tuple[float, float] | None = None

    @classmethod
    def of_dwell(cls, track_id: str | None, t_s: float, own: OwnshipState, pairs, miss,
                 range_window: tuple[float, float] | None = None) -> RadarResult:
        """From every ``(RangeFix, DoaFix | None)`` of a dwell, strongest first (as
        ``radar.estimate_ranges`` reports them); ``miss`` is the undetected fix to carry
        when there are none."""
        pairs = tuple(pairs)
        if not pairs:
            return cls(track_id, t_s, own, miss, range_window=range_window)
        return cls(track_id, t_s, own, pairs[0][0], pairs[0][1], pairs[1:], range_window)

    @property
    def detections(self) -> list[tuple[object, object | None]]:
        """The detected ``(fix, doa)`` pairs, strongest first."""
        return [(f, d) for f, d in ((self.fix, self.doa), *self.others)
                if f is not None and f.detected]


@dataclass
class Tracker:
    """Per-intruder filters and their management (module docstring)."""

    settings: TrackerSettings = field(default_factory=TrackerSettings)
    in_image: object | None = None  # callable(az, el) -> bool: inside the camera image
    #: callable(own, direction_ned) -> (camera, radar): whether a direction from the
    #: ownship is inside each sensor's coverage (sim.sensors.ScenarioSensors.in_coverage);
    #: None: every track counts as seeable (no coasting through coverage gaps)
    in_coverage: object | None = None
    radar_available: bool = True
    #: callable(range_m) -> P(radar misses a target there): the negative information of a
    #: dwell that saw nothing re-weights a range-parameterised bank
    miss_likelihood: object | None = None
    #: callable(snr_db) -> P(a cued dwell detects a target at that clairvoyant output SNR):
    #: what a ranged track's empty dwells are weighed by (module docstring); None: every
    #: dwell was expected to detect it with ``CONFIDENT_PD``
    detection_probability: object | None = None
    #: callable(range_m) -> prior weight of a new bank's component at that range
    range_prior: object | None = None
    #: the radar's link budget, the camera's focal length and the spans of what flies
    #: (:class:`fusion.pairing.SizeEchoPrior`), by which the association weighs a
    #: detection's echo and span against a track's image; None: it does not
    size_echo: pairing.SizeEchoPrior | None = None
    id_prefix: str = "T"  # track ids are the prefix and a four-digit (or longer) number
    tracks: dict = field(default_factory=dict)
    #: the camera's boresight against the radar (``settings.estimate_boresight``), or None
    boresight: BoresightEstimator | None = None
    _ids: itertools.count = field(default_factory=lambda: itertools.count(1))
    _initiator: PairInitiator | None = None
    _camera_in_use: bool = False

    def __post_init__(self) -> None:
        st = self.settings
        self._initiator = PairInitiator(st.pair_gate_rad, st.pair_window_s)
        self._faint_initiator = ChainInitiator(st.pair_gate_rad, st.faint_init_window_s,
                                               st.faint_init_hits,
                                               st.faint_init_bearing_rate_rps)
        if st.estimate_boresight and self.boresight is None:
            self.boresight = BoresightEstimator(BoresightSettings(
                prior_sigma_rad=st.boresight_prior_sigma_rad))

    # ---- camera ----------------------------------------------------------------------
    def process_camera(self, t: float, detections, own: OwnshipState) -> None:
        """Associate one frame's detections (bearings in the frame of ``own``'s,
        :attr:`fusion.models.OwnshipState.bearing_frame`) and update; with a boresight
        estimator each is corrected first."""
        st = self.settings
        own = self._navigated(own)
        self._camera_in_use = True
        live = self.live()
        raw = list(detections)
        dets = raw if self.boresight is None else [_Bearing(*self.boresight.correct(
            d.az_rad, d.el_rad, d.cov_rad2), d.score, _size_px(d)) for d in raw]
        floor = st.camera_floor
        zs = np.array([[d.az_rad, d.el_rad] for d in dets]).reshape(-1, 2)
        rs = np.array([np.asarray(d.cov_rad2) + floor for d in dets]).reshape(-1, 2, 2)
        cost = association.camera_costs(live, zs, rs, own, t, st.gate_chi2,
                                            st.cross_sensor_cov)
        taken = np.isfinite(cost).any(axis=0)  # inside some track's gate: not a new object
        assigned = set()
        for i, j in association.assign(cost):
            self._fuse_camera(live[i], Measurement(t, zs[j], rs[j], BEARING, own, "camera"),
                              _size_px(dets[j]))
            if self.boresight is not None:
                live[i].camera_looks.append((t, (raw[j].az_rad, raw[j].el_rad),
                                             raw[j].cov_rad2, own.bearing_frame))
            assigned.add(i)
        for i, tr in enumerate(live):
            if i not in assigned and self._predicted_in_image(tr, t, own):
                tr.hits.append(False)
            self._note_coverage(tr, t, own, updated=i in assigned)
        fresh = [d for j, d in enumerate(dets) if not taken[j]]
        starts = [("pair", start) for start in self._initiator.offer(
            t, [d for d in fresh if d.score >= st.init_score], own)]
        if st.faint_initiation:
            starts += [("chain", start) for start in self._faint_initiator.offer(
                t, [d for d in fresh if d.score < st.init_score], own)]
        for started_by, ((t1, d1, own1), *looks) in starts:
            tr = self._start_bank(t1, d1, own1)
            tr.started_by = started_by
            for tk, dk, ownk in looks:
                self._fuse_camera(tr, Measurement(tk, np.array([dk.az_rad, dk.el_rad]),
                                                  np.asarray(dk.cov_rad2) + floor, BEARING, ownk,
                                                  "camera"), _size_px(dk))
        self.maintain(t)

    def _navigated(self, own: OwnshipState) -> OwnshipState:
        """``own`` with the navigation's position error (``ownship_position_sigma_m``)
        unless it gives its own."""
        if own.position_sigma_m > 0:
            return own
        return replace(own, position_sigma_m=self.settings.ownship_position_sigma_m)

    def _fuse_camera(self, tr: Track, m: Measurement, size_px: float) -> None:
        _note_size(tr, size_px)
        tr.hidden_s = 0.0
        tr.filter.add(m)
        tr.hits.append(True)
        tr.camera_frames.append(m.t)
        tr.last_camera_t = tr.last_update_t = max(tr.last_update_t, m.t)
        tr.sources.add("camera")

    def _note_coverage(self, tr: Track, t: float, own: OwnshipState, updated: bool) -> None:
        """Add the time since the last frame to ``tr.hidden_s`` when its prediction lies
        outside every sensor's coverage (``in_coverage``; the radar's only when there is
        one; fusion.management) but inside it for the ownship level on its heading: the gap
        of a manoeuvre (a pitch or a roll), not of the track's own motion."""
        last, tr.last_coverage_t = tr.last_coverage_t, t
        if updated or self.in_coverage is None:
            return
        if last is None or t <= last:
            return
        x, _ = tr.filter.predicted(max(t, tr.filter.t))
        rel = x[:3] - own.position_ned_m
        if self._covered(own, rel):
            return
        # a manoeuvre's gap only: the direction would be covered with the ownship level on
        # its heading (an intruder that left the field of view by its own motion, or a
        # track whose prediction wandered out of it, is deleted as any other)
        _, _, yaw = rpy_from_rotation(own.ned_from_body)
        if self._covered(replace(own, ned_from_body=rotation_from_rpy(0.0, 0.0, yaw)), rel):
            tr.hidden_s += t - max(last, tr.last_update_t)

    def _covered(self, own: OwnshipState, rel: np.ndarray) -> bool:
        camera, radar = self.in_coverage(own, rel)
        return camera or (radar and self.radar_available)

    def _predicted_in_image(self, tr: Track, t: float, own: OwnshipState) -> bool:
        if self.in_image is None:
            return True
        x, _ = tr.filter.predicted(max(t, tr.filter.t))
        az, el = BEARING.hx(x, own)
        return bool(self.in_image(az, el))

    def _new_track(self, flt: TrackFilter, t: float) -> Track:
        st = self.settings
        tid = f"{self.id_prefix}{next(self._ids):04d}"
        tr = Track(tid, flt, created_t=t, hits=deque(maxlen=st.confirm_n),
                   camera_frames=deque(maxlen=st.confirm_n))
        self.tracks[tid] = tr
        return tr

    def _bank(self, az: float, el: float, cov, own: OwnshipState) -> RangeBank:
        st = self.settings
        return RangeBank.from_bearing(az, el, cov, own, st.init_ranges_m, st.range_sigma_frac,
                                      st.velocity_sigma_mps, st.imm_kwargs, self.range_prior,
                                      st.accel_sigma_mps2)

    def _start_bank(self, t: float, d, own: OwnshipState) -> Track:
        st = self.settings
        tr = self._new_track(TrackFilter(self._bank(d.az_rad, d.el_rad, d.cov_rad2, own), t,
                                         st.history_s), t)
        tr.hits.append(True)
        tr.camera_frames.append(t)
        tr.last_camera_t = tr.last_update_t = t
        tr.sources.add("camera")
        _note_size(tr, _size_px(d))
        return tr

    # ---- radar -------------------------------------------------------------------------
    def process_radar(self, res: RadarResult) -> bool:
        """Offer every detection of a dwell to every live track (module docstring); True
        if any joined a track or started one."""
        st = self.settings
        res = replace(res, own=self._navigated(res.own))
        cued = self.tracks.get(res.track_id) if res.track_id is not None else None
        if cued is not None and cued.status == "deleted":
            cued = None
        if cued is not None:
            cued.radar_tries += 1
        meas = [RadarMeasurement.of(f, d, st.range_floor_m, st.rate_floor_mps, st.doa_floor)
                for f, d in res.detections]
        live = self.live()
        pairs, dwell, looks = self._associate_radar(live, meas, res, cued)
        if (cued is not None and cued.range_unproven and self._searched_its_range(cued, res)
                and not self._own_echo(cued, live, pairs, dwell, looks)):
            self._drop_range(cued, res.t_s, res.own)  # its own look refuted it
            pairs, dwell, looks = self._associate_radar(live, meas, res, cued)
        for i, j in pairs:
            self._fuse_radar(live[i], meas[j], res, cued=live[i] is cued)
        exchanged, spared = self._exchange(live, meas, pairs, dwell, res) if (
            st.repair_pairings) else ([], set())
        pairs = pairs + exchanged
        taken = {j for _, j in pairs}
        started = 0
        for j, m in enumerate(meas):
            if j not in taken and m.z_doa is not None and not dwell.doa_fits[:, j].any():
                self._start_from_radar(res, m)
                started += 1
        if cued is not None and all(live[i] is not cued for i in {i for i, _ in pairs} | spared):
            self._missed(cued, res, seen_nothing=not meas)
        if st.repair_pairings:
            self._repair_pairings(res.t_s, res.own)
        self.maintain(res.t_s)
        return bool(pairs) or started > 0

    @staticmethod
    def _searched_its_range(tr: Track, res: RadarResult) -> bool:
        """The dwell searched a window that holds ``tr``'s range (a cue made for its range,
        not an acquisition that searched everywhere and reports the brightest)."""
        if res.range_window is None or not tr.filter.has_range:
            return False
        x, _ = tr.filter.predicted(max(res.t_s, tr.filter.t))
        lo, hi = res.range_window
        return lo <= float(np.linalg.norm(x[:3] - res.own.position_ned_m)) <= hi

    def _own_echo(self, tr: Track, live, pairs, dwell: association.DwellCosts,
                  looks: np.ndarray | None) -> bool:
        """A detection of the dwell joined ``tr`` and no other track whose DoA gate it
        passed explains it better, by its DoA and its look
        (:func:`fusion.association.rivals`; module docstring: what proves a borrowed
        range)."""
        for i, j in pairs:
            if live[i] is tr:
                return not association.rivals(i, j, dwell.doa_fits[:, j], dwell.doa_cost,
                                              looks).any()
        return False

    def _associate_radar(self, live, meas, res: RadarResult, cued):
        """The ``(track, detection)`` pairs of a dwell (assigned on its costs,
        :func:`association.radar_costs`, with the looks added), those costs, and the looks
        (:meth:`_echo_costs`; None without the size-echo prior)."""
        st = self.settings
        dwell = association.radar_costs(live, meas, res.own, res.t_s, cued, st.doa_gate_chi2,
                                        st.radar_gate_chi2, st.bank_gate_chi2,
                                        st.cross_sensor_cov, st.bank_gate_range_frac)
        looks, cost = None, dwell.cost
        if st.size_echo_association and self.size_echo is not None:
            looks = self._echo_costs(live, meas)
            cost = cost + np.where(np.isfinite(looks), looks, 0.0)
        return association.drop_outliers(association.assign(cost), dwell, looks), dwell, looks

    def _echo_costs(self, live, meas) -> np.ndarray:
        """How badly each detection's echo and span fit each sized track's image
        (:func:`fusion.pairing.echo_cost`); inf where that says nothing (a track without
        an image, a detection without an SNR or nearer than the model holds)."""
        looks = np.full((len(live), len(meas)), np.inf)
        for i, tr in enumerate(live):
            if not self._sized(tr):
                continue
            for j, m in enumerate(meas):
                if math.isfinite(m.snr_db):
                    looks[i, j] = pairing.echo_cost(tr.size_db, _echo_at_km_db(m),
                                                    float(m.z_rr[0]), self.size_echo,
                                                    self.settings.pairing)
        return looks

    def _fuse_radar(self, tr: Track, m: RadarMeasurement, res: RadarResult,
                    cued: bool) -> None:
        if cued:
            tr.range_unproven = False
        elif not tr.filter.has_range:
            tr.range_unproven = self.settings.prove_borrowed_ranges
        tr.hidden_s = 0.0
        r = range_rate_cov(tr.filter, m, res.own, res.t_s)
        tr.filter.add(Measurement(res.t_s, m.z_rr, r, RANGE_RATE, res.own, "radar"))
        tr.radar_detections += 1
        tr.radar_misses = 0
        tr.miss_evidence = 0.0
        if math.isfinite(m.snr_db):
            at_km = 10 ** (_echo_at_km_db(m) / 10)
            tr.snr_at_km = at_km if not math.isfinite(tr.snr_at_km) else (
                tr.snr_at_km + (at_km - tr.snr_at_km) / SNR_MEMORY)
        tr.last_radar_t = max(tr.last_radar_t, res.t_s)
        tr.last_update_t = max(tr.last_update_t, res.t_s)
        tr.sources.add("radar")
        if m.z_doa is not None:
            tr.filter.add(Measurement(res.t_s, m.z_doa, m.r_doa, BEARING, res.own, "doa"))
            tr.sources.add("doa")
            if self.boresight is not None:  # the DoA's own covariance, without the floor
                self.boresight.offer(res.t_s, tr.camera_looks, m.z_doa,
                                     m.r_doa - self.settings.doa_floor, res.own.bearing_frame)

    def _sized(self, tr: Track) -> bool:
        """The camera holds ``tr`` and has measured its size (the pairing test's image)."""
        return "camera" in tr.sources and math.isfinite(tr.size_db)

    @staticmethod
    def _range_of(tr: Track, t: float, own: OwnshipState) -> float:
        """The track's predicted range at ``t`` (m)."""
        x, _ = tr.filter.predicted(max(t, tr.filter.t))
        return float(np.linalg.norm(x[POS] - own.position_ned_m))

    def _in_one_beam(self, a: Track, b: Track, t: float, own: OwnshipState) -> bool:
        """The two tracks' predicted lines of sight lie within ``pairing_beam_rad``."""
        ra, rb = (tr.filter.predicted(max(t, tr.filter.t))[0][POS] - own.position_ned_m
                  for tr in (a, b))
        na, nb = float(np.linalg.norm(ra)), float(np.linalg.norm(rb))
        return min(na, nb) > 0 and float(np.arccos(np.clip(ra @ rb / (na * nb), -1.0, 1.0))
                                         ) <= self.settings.pairing_beam_rad

    def _hand_range(self, giver: Track, taker: Track, t: float, own: OwnshipState) -> None:
        """``taker`` (a bank) takes ``giver``'s predicted range and rate, with that
        prediction's covariance, as one fix."""
        x, p = giver.filter.predicted(max(t, giver.filter.t))
        z, s = predicted_measurement(x, p, RANGE_RATE, own)
        taker.filter.add(Measurement(max(t, taker.filter.t), z, s, RANGE_RATE, own, "radar"))

    def _repair_pairings(self, t: float, own: OwnshipState) -> None:
        """Two camera-held ranged tracks in one beam (``pairing_beam_rad``) that hold each
        other's ranges (:func:`fusion.pairing.should_swap` on their sizes, echo strengths
        and ranges) swap them: each becomes a bank along its own bearing and takes the
        other's predicted range and rate as one fix. After a swap the pairing fits, so the
        test does not swap it back."""
        held = [tr for tr in self.live() if tr.filter.has_range and self._sized(tr)
                and math.isfinite(_echo_db(tr))]
        for a, b in itertools.combinations(held, 2):
            if not self._in_one_beam(a, b, t, own):
                continue
            if pairing.should_swap((a.size_db, b.size_db),
                                   (_echo_db(a), _echo_db(b)),
                                   (self._range_of(a, t, own), self._range_of(b, t, own)),
                                   self.settings.pairing):
                old_a, old_b = copy.copy(a), copy.copy(b)
                for tr in (a, b):
                    self._drop_range(tr, t, own)
                self._hand_range(old_b, a, t, own)
                self._hand_range(old_a, b, t, own)
                a.snr_at_km, b.snr_at_km = old_b.snr_at_km, old_a.snr_at_km

    def _exchange(self, live, meas, pairs, dwell: association.DwellCosts,
                  res: RadarResult) -> tuple[list[tuple[int, int]], set]:
        """A detection of the dwell that no track took though its DoA fits an unpaired
        ranged track (the outlier rule refused it) and another unpaired camera track in
        that track's beam, unranged or holding the same range (two tracks on one echo),
        goes where :func:`fusion.pairing.exchange_verdict` says. Where the ranged track's
        image is the fix's and the other's its echo, the ranged track takes the fix (a
        bank along its bearing first) and the other keeps or takes its old range; where the
        fix is the unranged track's, it takes it if its gate does. The fix counts as its
        taker's own (the size-echo test ties it to its image, which is what a borrowed
        range lacks); a range keeps its proof, borrowed or borne out, whoever holds it.
        The ``(track, detection)`` pairs so fused, and the tracks whose ranges were given
        away (their dwells did not miss)."""
        t, own = res.t_s, res.own
        done: list[tuple[int, int]] = []
        spared: set[int] = set()
        busy = {i for i, _ in pairs}
        taken = {j for _, j in pairs}
        for j, m in enumerate(meas):
            if j in taken or m.z_doa is None or not math.isfinite(m.snr_db):
                continue
            fits = sorted((i for i in np.flatnonzero(dwell.doa_fits[:, j])
                           if i not in busy and self._sized(live[i])),
                          key=lambda i: dwell.angle[i, j])
            for ia, ib in itertools.permutations(fits, 2):
                a, b = live[ia], live[ib]
                if not (a.filter.has_range and math.isfinite(_echo_db(a))):
                    continue
                r_a = self._range_of(a, t, own)
                if b.filter.has_range and abs(self._range_of(b, t, own) - r_a) > (
                        pairing.MIN_RANGE_FRAC * r_a):
                    continue
                if not self._in_one_beam(a, b, t, own):
                    continue
                verdict = pairing.exchange_verdict(
                    (a.size_db, b.size_db), (_echo_db(a), _echo_at_km_db(m)),
                    (r_a, float(m.z_rr[0])), self.settings.pairing)
                if verdict == 1:
                    old_a = copy.copy(a)
                    self._drop_range(a, t, own)
                    self._fuse_radar(a, m, res, cued=True)
                    if not b.filter.has_range:
                        self._hand_range(old_a, b, t, own)
                        b.snr_at_km = old_a.snr_at_km
                        b.range_unproven = old_a.range_unproven
                        b.last_radar_t = max(b.last_radar_t, t)
                    spared.add(ib)
                    done.append((ia, j))
                elif verdict == -1 and not b.filter.has_range and np.isfinite(dwell.cost[ib, j]):
                    self._fuse_radar(b, m, res, cued=True)
                    done.append((ib, j))
                else:
                    continue
                busy |= {ia, ib}
                break
        return done, spared

    def _missed(self, tr: Track, res: RadarResult, seen_nothing: bool) -> None:
        """The cued track got nothing from its dwell."""
        tr.radar_misses += 1
        if not tr.filter.has_range:
            if seen_nothing and self.miss_likelihood is not None:
                lo, hi = res.range_window or (0.0, np.inf)

                def miss(p: np.ndarray) -> float:
                    rng = float(np.linalg.norm(p - res.own.position_ned_m))
                    return self.miss_likelihood(rng) if lo <= rng <= hi else 1.0

                tr.filter.state.reweight(miss)
            return
        tr.miss_evidence -= math.log1p(-min(self._expected_pd(tr, res), MAX_PD))
        st = self.settings
        enough = -st.range_lost_misses * math.log1p(-CONFIDENT_PD) * (1.0 - 1e-9)
        if tr.radar_misses >= st.range_lost_misses and (
                tr.miss_evidence >= enough or tr.radar_misses >= st.range_lost_max_misses):
            self._drop_range(tr, res.t_s, res.own)

    def _expected_pd(self, tr: Track, res: RadarResult) -> float:
        """The probability that the dwell of ``res`` would have detected ``tr`` were its
        range right: the mean SNR of its fixes carried to the predicted range by the radar
        equation, through ``detection_probability`` averaged over a Swerling 1 target's
        dwell-to-dwell fluctuation (:func:`fluctuating_pd`); ``CONFIDENT_PD`` without a
        ``detection_probability`` or a fix's SNR."""
        if self.detection_probability is None or not math.isfinite(tr.snr_at_km):
            return CONFIDENT_PD
        x, _ = tr.filter.predicted(max(res.t_s, tr.filter.t))
        rng = max(float(np.linalg.norm(x[POS] - res.own.position_ned_m)), 1.0)
        snr_db = 10 * math.log10(max(tr.snr_at_km, 1e-30) / (rng / 1000.0) ** 4)
        return fluctuating_pd(self.detection_probability, snr_db)

    def _drop_range(self, tr: Track, t: float, own: OwnshipState) -> None:
        """A bank along the track's bearing at ``t`` replaces its ranged filter."""
        x, p = tr.filter.predicted(max(t, tr.filter.t))
        z, s = predicted_measurement(x, p, BEARING, own)
        tr.filter = TrackFilter(self._bank(float(z[0]), float(z[1]), s, own),
                                max(t, tr.filter.t), self.settings.history_s)
        tr.radar_misses = 0
        tr.miss_evidence = 0.0
        tr.radar_tries = 0
        tr.range_unproven = False
        tr.snr_at_km = math.nan  # the echoes were of the range now given up

    def _start_from_radar(self, res: RadarResult, m: RadarMeasurement) -> None:
        pos, cov = position_fix(res.own, float(m.z_rr[0]), float(np.sqrt(m.r_rr[0, 0])),
                                float(m.z_doa[0]), float(m.z_doa[1]), m.r_doa)
        self.start_from_fix(res.t_s, pos, cov)

    def start_from_fix(self, t: float, position_ned_m: np.ndarray, cov_m2: np.ndarray) -> Track:
        """A track from a radar position fix (range and DoA) and its covariance; in
        radar-only operation it confirms on later fixes, with a camera it needs the
        camera's hits like any other."""
        st = self.settings
        x = np.zeros(6)
        x[:3] = position_ned_m
        p = np.zeros((6, 6))
        p[:3, :3] = cov_m2
        p[3:, 3:] = st.velocity_sigma_mps**2 * np.eye(3)
        imm = IMM(*with_acceleration(x, p, st.accel_sigma_mps2), **st.imm_kwargs)
        tr = self._new_track(TrackFilter(imm, t, st.history_s), t)
        tr.last_update_t = tr.last_radar_t = t
        tr.sources.add("radar")
        tr.radar_detections = 1
        return tr

    # ---- management ----------------------------------------------------------------------
    def maintain(self, t: float) -> None:
        """Status transitions, deletions and merges at time ``t``
        (:mod:`fusion.management`)."""
        for tr in self.live():
            status = management.next_status(tr, t, self.settings,
                                            radar_available=self.radar_available,
                                            camera_in_use=self._camera_in_use)
            if status == "confirmed" and tr.confirmed_t is None:
                tr.confirmed_t = t
            tr.status = status
        self._merge(t)

    def _merge(self, t: float) -> None:
        """Delete the younger of two tracks of one object (:func:`management.same_object`);
        the one kept has the most sources (ties: the older) and takes the other's."""
        live = sorted(self.live(), key=lambda tr: tr.created_t)
        for a, b in itertools.combinations(live, 2):
            if a.status == "deleted" or b.status == "deleted":
                continue
            if management.same_object(a, b, t, self.settings.merge_gate_chi2):
                keep, drop = (a, b) if len(a.sources) >= len(b.sources) else (b, a)
                drop.status = "deleted"
                keep.sources |= drop.sources

    def report(self, t: float, own: OwnshipState) -> list[TrackState]:
        """Maintain at ``t``, then the output states: every live track and, once, each
        track deleted since the last report (so subscribers can drop it). A deleted track
        is forgotten after that last report: the table holds live tracks only, however
        long the run."""
        self.maintain(t)
        out = [self._with_pointing_bias(track_state(tr, t, own)) for tr in self.tracks.values()]
        for s in out:
            if s.status == "deleted":
                del self.tracks[s.track_id]
        return out

    def _with_pointing_bias(self, state: TrackState) -> TrackState:
        """``state`` with its bearing's mounting bias across the line of sight in its
        covariance (``TrackerSettings``, pointing errors)."""
        sig = self.settings.bearing_bias_sigma_rad("camera" in state.sources)
        if sig == 0 or not state.has_range:
            return state
        u = state.rel_ned_m / max(state.range_m, 1e-6)
        cov = state.cov_ned.copy()
        cov[:3, :3] += (sig * state.range_m) ** 2 * (np.eye(3) - np.outer(u, u))
        return replace(state, cov_ned=cov)

    def live(self) -> list[Track]:
        return [tr for tr in self.tracks.values() if tr.status != "deleted"]
