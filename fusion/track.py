"""One intruder's filter: range-parameterised initiation, time order and late measurements.

Initiation from a bearing alone leaves range unobservable. The track starts as a
*range-parameterised bank* (Peach's RP-EKF idea, with IMM-UKF components): IMMs spaced
geometrically along the first bearing, each with a range spread proportional to its range
so neighbours overlap, the velocity unknown (zero mean, ``velocity_sigma_mps``). Every
measurement updates every component and re-weights it by its likelihood; the bank's
estimate is the moment-matched mixture. A radar range makes all but one component
implausible, and the bank then collapses into that single IMM.

Time is done by keeping the last ``history_s`` seconds of measurements with a snapshot of
the filter after each. A measurement older than the newest one (a radar fix, stamped with
its dwell's ``t_ref``, arrives a dwell plus processing later) rewinds to the snapshot
before it and re-applies the newer measurements in time order: every measurement is fused
at its own time.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from frames import direction_from_az_el
from fusion import ut
from fusion.imm import IMM, repair
from fusion.models import POS, VEL, MeasurementModel, OwnshipState, with_acceleration


def predicted_measurement(x, p, model: MeasurementModel, own: OwnshipState, z=None, r=None):
    """Unscented transform of ``N(x, p)`` through ``model``: predicted mean and covariance,
    or, given ``z`` and ``r``, the innovation and its covariance."""
    zm, s, _ = ut.measurement(np.asarray(x, dtype=float), repair(p), model, own)
    if z is None:
        return zm, s
    return model.residual(z, zm), s + r


@dataclass(frozen=True)
class Measurement:
    """A measurement for a track: time, value, covariance, model, ownship, source name."""

    t: float
    z: np.ndarray
    r: np.ndarray
    model: MeasurementModel
    own: OwnshipState
    source: str  # "camera", "radar" or "doa"


#: A bank component whose weight falls below this after an update is dropped.
PRUNE_WEIGHT = 1e-6
#: Floor of a component's prior weight and of a re-weighting likelihood: no hypothesis is
#: ever made impossible by a prior alone.
WEIGHT_FLOOR = 1e-6


class RangeBank:
    """Weighted IMMs along one bearing (module docstring), filtered as one batch."""

    def __init__(self, imm: IMM, weights: np.ndarray) -> None:
        self.imm = imm
        self.weights = np.asarray(weights, dtype=float) / np.sum(weights)
        self._moments()

    @classmethod
    def from_bearing(cls, az: float, el: float, cov: np.ndarray, own: OwnshipState,
                     ranges_m, range_sigma_frac: float, velocity_sigma_mps: float,
                     imm_kwargs: dict, prior=None, accel_sigma_mps2: float = 1.0) -> RangeBank:
        """Components along the bearing at ``ranges_m``; ``prior(range_m)`` weights them
        (e.g. how likely the camera is to see something that far), uniform if None. The
        velocity is unknown (zero mean, ``velocity_sigma_mps``), the acceleration zero mean
        with ``accel_sigma_mps2``. ``az``, ``el`` are in the frame of ``own``'s bearings."""
        u = own.bearing_frame @ direction_from_az_el(az, el)
        # two unit vectors across the line of sight, in NED
        t1 = np.cross(u, [0.0, 0.0, 1.0])
        if np.linalg.norm(t1) < 1e-6:
            t1 = np.cross(u, [1.0, 0.0, 0.0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(u, t1)
        ang_sigma = math.sqrt(max(float(np.max(np.linalg.eigvalsh(cov))), 1e-10))
        ranges = np.asarray(ranges_m, dtype=float)
        xs = np.zeros((len(ranges), 6))
        xs[:, POS] = own.position_ned_m + ranges[:, None] * u
        ps = np.zeros((len(ranges), 6, 6))
        sr = range_sigma_frac * ranges
        sc = np.maximum(3 * ang_sigma * ranges, 1.0)
        across = np.outer(t1, t1) + np.outer(t2, t2)
        ps[:, POS, POS] = sr[:, None, None]**2 * np.outer(u, u) + sc[:, None, None]**2 * across
        ps[:, VEL, VEL] = velocity_sigma_mps**2 * np.eye(3)
        w = np.ones(len(ranges)) if prior is None else np.array([max(prior(r), WEIGHT_FLOOR)
                                                                 for r in ranges])
        return cls(IMM(*with_acceleration(xs, ps, accel_sigma_mps2), **imm_kwargs), w)

    def copy(self) -> RangeBank:
        return RangeBank(self.imm.copy(), self.weights.copy())

    def _moments(self) -> None:
        self.x, self.P = IMM._moments(self.weights, self.imm.x, self.imm.P)

    def predicted(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The mixture's moments ``dt`` ahead, bank unchanged."""
        return IMM._moments(self.weights, *self.imm.predicted(dt))

    def predict(self, dt: float) -> None:
        self.imm.predict(dt)
        self._moments()

    def update(self, z, r, model: MeasurementModel, own: OwnshipState) -> float:
        logl = self.imm.update(z, r, model, own)
        top = float(np.max(logl))
        w = self.weights * np.exp(logl - top) if math.isfinite(top) else np.zeros_like(logl)
        total = float(w.sum())
        if total > 0:
            w = w / total
            keep = np.flatnonzero(w > PRUNE_WEIGHT)
            self.imm = self.imm.take(keep)
            self.weights = w[keep] / w[keep].sum()
        self._moments()
        return top + math.log(total) if total > 0 else -math.inf

    def collapse(self) -> IMM:
        return self.imm.take(int(np.argmax(self.weights)))

    def reweight(self, likelihood) -> None:
        """Multiply the component weights by ``likelihood(position)`` (negative
        information, e.g. a radar dwell that saw nothing), at each component's mean."""
        lik = np.array([likelihood(x[:3]) for x in self.imm.x])
        w = self.weights * np.maximum(lik, WEIGHT_FLOOR)
        self.weights = w / w.sum()
        self._moments()


@dataclass
class TrackFilter:
    """A bank or an IMM with its clock and measurement history (module docstring)."""

    state: RangeBank | IMM
    t: float
    history_s: float = 5.0
    _times: list = field(default_factory=list)
    _entries: list = field(default_factory=list)  # (Measurement, snapshot after it)

    @property
    def x(self) -> np.ndarray:
        return self.state.x

    @property
    def P(self) -> np.ndarray:
        return self.state.P

    @property
    def has_range(self) -> bool:
        return isinstance(self.state, IMM)

    def predicted(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """State and covariance predicted to ``t``, filter unchanged (every model by its
        own dynamics, moment-matched: no copies of the filters)."""
        dt = t - self.t
        if dt == 0:
            return self.state.x, self.state.P
        return self.state.predicted(dt)

    def components(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Weights ``(n,)``, states ``(n, 9)`` and covariances ``(n, 9, 9)`` predicted to
        ``t``: a bank's components, or a ranged track's one state; filter unchanged."""
        if isinstance(self.state, RangeBank):
            bank = self.state
            xs, ps = bank.imm.predicted(t - self.t) if t != self.t else (bank.imm.x, bank.imm.P)
            return bank.weights, xs, ps
        x, p = self.predicted(t)
        return np.ones(1), x[None], p[None]

    def _step(self, m: Measurement) -> float:
        self.state.predict(m.t - self.t)
        self.t = m.t
        ll = self.state.update(m.z, m.r, m.model, m.own)
        if m.source == "radar" and isinstance(self.state, RangeBank):
            self.state = self.state.collapse()
        return ll

    def add(self, m: Measurement) -> float:
        """Fuse ``m`` at its own time (re-filtering if it is older than the newest)."""
        if m.t >= self.t or not self._entries:
            ll = self._step(m)
            self._times.append(m.t)
            self._entries.append((m, self._snapshot()))
            self._trim()
            return ll
        i = bisect.bisect_right(self._times, m.t)
        if i == 0:  # older than the whole history: too late to fuse correctly
            return math.nan
        _, snap = self._entries[i - 1]
        self.state, self.t = snap[0].copy(), snap[1]
        later = [e[0] for e in self._entries[i:]]
        del self._times[i:], self._entries[i:]
        ll = math.nan
        for mm in [m, *later]:
            v = self._step(mm)
            if mm is m:
                ll = v
            self._times.append(mm.t)
            self._entries.append((mm, self._snapshot()))
        return ll

    def _snapshot(self):
        return (self.state.copy(), self.t)

    def _trim(self) -> None:
        cut = bisect.bisect_left(self._times, self.t - self.history_s)
        if cut > 1:
            del self._times[:cut - 1], self._entries[:cut - 1]

    def innovation(self, z, r, model, own, t):
        """Innovation of a measurement at time ``t`` against the prediction there."""
        x, p = self.predicted(t)
        return predicted_measurement(x, p, model, own, z, r)


@dataclass
class Track:
    """A track: id, status, filter and the bookkeeping of its management: camera hits
    of the last frames it was in the image, the times of the frames whose detection it
    took, cued radar dwells tried, fixes fused, consecutive cued dwells that brought it
    nothing, whether its range is unproven (``range_unproven``: it came from a dwell
    cued at another track and no dwell of its own has borne it out, :mod:`fusion.tracker`),
    the seconds since its last update that its prediction spent outside every sensor's
    coverage (``hidden_s``, from camera frame to camera frame; :mod:`fusion.management`),
    and the camera's uncorrected looks at it, ``(t, (az, el), cov, ned_from_mount)``, for
    the boresight estimator (:meth:`fusion.boresight.BoresightEstimator.offer`)."""

    track_id: str
    filter: TrackFilter
    created_t: float
    status: str = "tentative"
    hits: deque = field(default_factory=lambda: deque(maxlen=10))
    camera_frames: deque = field(default_factory=lambda: deque(maxlen=10))
    last_camera_t: float = -math.inf
    last_radar_t: float = -math.inf
    last_update_t: float = -math.inf
    radar_tries: int = 0
    radar_detections: int = 0
    radar_misses: int = 0
    #: ``-sum ln P(miss | range right)`` over those misses, and the fixes' mean SNR
    #: brought to 1 km by the radar equation (linear, ``SNR (r / 1 km)^4``, averaged over
    #: ``SNR_MEMORY`` fixes) that predicts it (:mod:`fusion.tracker`)
    miss_evidence: float = 0.0
    snr_at_km: float = math.nan
    #: the camera's apparent size of it, ``20 log10`` px, averaged over ``SIZE_MEMORY``
    #: frames (:mod:`fusion.tracker`; what :mod:`fusion.pairing` weighs against its echo)
    size_db: float = math.nan
    range_unproven: bool = False
    hidden_s: float = 0.0
    last_coverage_t: float | None = None
    sources: set = field(default_factory=set)
    confirmed_t: float | None = None
    camera_looks: deque = field(default_factory=lambda: deque(maxlen=128))
    #: what started it: "radar" (a fix), "pair" (two-point camera initiation) or "chain"
    #: (M-of-N initiation of faint detections, :mod:`fusion.initiation`)
    started_by: str = "radar"
