"""Gates: does a measurement fit a track, and what it costs to say so.

Every gate is a chi-square test on the innovation of one measurement model against the
track's prediction at the measurement's own time; the cost of a pair in an assignment is
the negative log likelihood ``d^2 + ln det S`` (up to a constant shared by all pairs), so
a vague track does not win over a sharp one.

Radar detections (:class:`RadarMeasurement`: a range / range-rate fix and, when run, its
DoA) are gated twice before they may be fused (issue 15: "a fix 90 m off a 60 m track is
an outlier, not an update"):

* the DoA against the track's bearing (``doa_gate_chi2``; the DoA covariance carries a
  floor for array errors, and against a track whose bearing the camera gave, the two
  sensors' mounting biases: ``cross_cov``), for any fix, so that a bright intruder
  elsewhere in the beam does not join the cued track;
* range and rate against the track's prediction (``range_gate_chi2``). A ranged track is
  one Gaussian. A bank (bearing-only track, :class:`fusion.track.RangeBank`) is a mixture
  along the line of sight: the fix's range must fall inside the gate of at least one of
  its components (``bank_gate_chi2``, range alone), so the bank's spread decides (a bank
  pruned by negative information rejects ranges it no longer holds), and its cost is the
  mixture's negative log likelihood of range and rate. Each component's range spread is
  held in the gate at no less than the fraction of its range it started with
  (``bank_range_frac``, the tracker's ``bank_gate_range_frac``): from an ownship flying straight,
  bearings leave a target's range unobservable (bearings-only motion analysis needs an
  ownship manoeuvre), so the narrower spread, and the components' drift along the line of
  sight, that camera updates give a component is its velocity prior speaking, not a
  measurement (busy-sky's hover drifted 2.5 times its range away, docs/fusion.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from fusion.models import ACC, BEARING, POS, RANGE_RATE, VEL, MeasurementModel, OwnshipState
from fusion.track import RangeBank, TrackFilter, predicted_measurement


@dataclass(frozen=True)
class RadarMeasurement:
    """One detection of a dwell as measurements: range / rate ``z_rr`` (m, m/s) with
    covariance ``r_rr``, and the DoA ``z_doa`` (body az, el) with ``r_doa`` or None."""

    z_rr: np.ndarray
    r_rr: np.ndarray
    z_doa: np.ndarray | None
    r_doa: np.ndarray | None
    dwell_s: float = 0.0
    snr_db: float = math.nan  # the fix's (``radar.RangeFix.snr_db``)

    @classmethod
    def of(cls, fix, doa, range_floor_m: float, rate_floor_mps: float,
           doa_floor: np.ndarray) -> RadarMeasurement:
        """From a :class:`radar.RangeFix` and its :class:`radar.DoaFix` (or None), with
        floors on the reported standard deviations and ``doa_floor`` (2 x 2, rad^2) added to the
        DoA covariance."""
        z = np.array([fix.range, fix.range_rate], dtype=float)
        r = np.diag([max(fix.range_std, range_floor_m) ** 2,
                     max(fix.range_rate_std, rate_floor_mps) ** 2])
        dwell_s = 2.0 * float(getattr(fix, "t_ref", 0.0))
        snr = float(getattr(fix, "snr_db", math.nan))
        if doa is None:
            return cls(z, r, None, None, dwell_s, snr)
        zd = np.array([doa.az, doa.el], dtype=float)
        rd = np.asarray(doa.cov, dtype=float) + doa_floor
        return cls(z, r, zd, rd, dwell_s, snr)


def range_jerk(x: np.ndarray, own: OwnshipState) -> float:
    """``d^3 rho / dt^3`` of state ``x`` seen from ``own`` (the ownship unaccelerated):
    ``(3 v . a - 3 rho' rho'') / rho`` with ``rho'' = (|v|^2 + r . a - rho'^2) / rho``."""
    r = x[POS] - own.position_ned_m
    v = x[VEL] - own.velocity_ned_mps
    a = x[ACC]
    rho = max(float(np.linalg.norm(r)), 1e-3)
    rate = float(r @ v) / rho
    accel = (float(v @ v) + float(r @ a) - rate**2) / rho
    return 3.0 * (float(v @ a) - rate * accel) / rho


def range_rate_cov(flt: TrackFilter, m: RadarMeasurement, own: OwnshipState,
                   t: float) -> np.ndarray:
    """The fix's range / rate covariance for this track: the reported one plus the error
    of the radar's dwell model. The estimator fits the range over a dwell of ``T`` with a
    polynomial up to the acceleration; a range jerk ``j`` it leaves out (a close pass:
    ``-3 rho' rho'' / rho``, 17 m/s^3 at 74 m abeam at 50 m/s) biases the fitted rate at the
    dwell's centre by ``j T^2 / 40``, the least-squares projection of ``j t^3 / 6`` on
    ``1, t, t^2`` over ``[-T/2, T/2]``; it enters as a rate variance."""
    if not m.dwell_s:
        return m.r_rr
    x, _ = flt.predicted(t)
    bias = range_jerk(x, own) * m.dwell_s**2 / 40.0
    return m.r_rr + np.diag([0.0, bias**2])


@dataclass(frozen=True)
class Gate:
    """Outcome of gating one measurement against one track: the chi-square distance (of
    the nearest component, for a bank) and the assignment cost (``inf`` outside)."""

    d2: float
    cost: float

    @property
    def passed(self) -> bool:
        return math.isfinite(self.cost)


PASS = Gate(0.0, 0.0)


@dataclass(frozen=True)
class Prediction:
    """A track's predicted measurement through ``model``: mean ``z`` and covariance
    ``s``, or for a bank's components ``(K, m)`` and ``(K, m, m)`` with their log weights
    ``log_w``."""

    model: MeasurementModel
    z: np.ndarray
    s: np.ndarray
    log_w: np.ndarray | None = None


def predict(flt: TrackFilter, model: MeasurementModel, own: OwnshipState, t: float,
            components: bool = False) -> Prediction:
    """The track's prediction at ``t`` through ``model``; ``components``: a bank by its
    components (for range), otherwise by its moments (bearings: every component agrees)."""
    if components and isinstance(flt.state, RangeBank):
        w, xs, ps = flt.components(t)
        z, s = predicted_measurement(xs, ps, model, own)
        return Prediction(model, z, s, np.log(np.maximum(w, 1e-300)))
    x, p = flt.predicted(t)
    z, s = predicted_measurement(x, p, model, own)
    return Prediction(model, z, s)


def gate(pred: Prediction, z, r, chi2: float, gated_dims: slice = slice(None)) -> Gate:
    """Chi-square gate of measurement ``z`` (covariance ``r``) on ``pred`` (module
    docstring: a bank passes if one component does, on ``gated_dims`` of the measurement
    with ``chi2`` for that many degrees of freedom; its cost is the mixture's on all)."""
    s = pred.s + np.asarray(r, dtype=float)
    y = pred.model.residual(np.broadcast_to(np.asarray(z, dtype=float), pred.z.shape), pred.z)
    d2 = np.einsum("...i,...i->...", y, np.linalg.solve(s, y[..., None])[..., 0])
    logdet = np.linalg.slogdet(s)[1]
    if pred.log_w is None:
        d2, logdet = float(d2), float(logdet)
        return Gate(d2, d2 + logdet if d2 <= chi2 else math.inf)
    yg, sg = y[:, gated_dims], s[:, gated_dims, gated_dims]
    near = float(np.min(np.einsum("ki,ki->k", yg, np.linalg.solve(sg, yg[..., None])[..., 0])))
    if not near <= chi2:
        return Gate(near, math.inf)
    terms = pred.log_w - 0.5 * (d2 + logdet)
    top = float(np.max(terms))
    return Gate(near, -2.0 * (top + math.log(float(np.sum(np.exp(terms - top))))))


def radar_gate(flt: TrackFilter, m: RadarMeasurement, own: OwnshipState, t: float,
               doa_chi2: float, range_chi2: float, bank_chi2: float,
               bearing: Prediction | None = None,
               cross_cov: np.ndarray | None = None,
               bank_range_frac: float = 0.0) -> tuple[Gate, Gate]:
    """Both gates of a radar detection (module docstring): ``(doa, range_rate)``; the DoA
    gate of a detection without DoA passes at no cost, and the range gate is only tried
    once the DoA's has passed. A bank is gated on range alone (``bank_chi2``, 1 dof): its
    components' range rates were never measured, only inferred through the bearings from
    a prior on the velocity. ``bearing``: the track's bearing prediction, if made;
    ``cross_cov`` (2 x 2, rad^2): added to the DoA's covariance in its gate only, the
    mounting biases between the DoA and a bearing another sensor gave. A bank component's
    predicted range spread is held at least ``bank_range_frac`` of its range (module
    docstring)."""
    if m.z_doa is None:
        doa = PASS
    else:
        r_doa = m.r_doa if cross_cov is None else m.r_doa + cross_cov
        doa = gate(bearing or predict(flt, BEARING, own, t), m.z_doa, r_doa, doa_chi2)
    if not doa.passed:
        return doa, Gate(math.inf, math.inf)
    pred = predict(flt, RANGE_RATE, own, t, components=True)
    r = range_rate_cov(flt, m, own, t)
    if pred.log_w is None:
        return doa, gate(pred, m.z_rr, r, range_chi2)
    s = pred.s.copy()
    s[:, 0, 0] = np.maximum(s[:, 0, 0], (bank_range_frac * pred.z[:, 0]) ** 2)
    return doa, gate(replace(pred, s=s), m.z_rr, r, bank_chi2, gated_dims=slice(0, 1))
