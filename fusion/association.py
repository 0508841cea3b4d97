"""Association: which measurement goes to which track, by global nearest neighbour.

Costs come from :mod:`fusion.gating` (``d^2 + ln det S``, infinite outside the gate);
:func:`assign` solves the rectangular assignment (``scipy.optimize.linear_sum_assignment``)
with forbidden pairs kept out. Camera detections and radar detections are associated the
same way, each against every live track:

* a camera frame's detections by their bearing (:func:`camera_costs`);
* a radar dwell's detections (one or several, strongest first) by DoA, range and rate
  (:func:`radar_costs`): a fix from another target in the beam then goes to that target's
  track instead of the cued one. A fix without a DoA is tied to no bearing: it may only go
  to the cued track, and only once that track is ranged (its range / rate gate is then
  sharp enough to tell). A fix is an outlier, claimed by no track, when the track whose
  predicted bearing lies nearest its DoA took its DoA but refused its range or rate
  (:func:`drop_outliers`): a vaguer track elsewhere (one coasting for seconds, whose gate
  spans a wide cone) must not take what the track it points at refused, unless the
  detection's echo and span fit the taker's camera image and not the refuser's by the
  size-echo model's odds (:mod:`fusion.pairing`: the DoA's error as large as two tracks'
  separation, the refuser's DoA may be the nearer by chance).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from frames import direction_from_az_el
from fusion.gating import RadarMeasurement, gate, predict, radar_gate
from fusion.models import BEARING, OwnshipState

#: Stand-in cost of a forbidden pair for the solver (far above any gated cost: gates are
#: chi-square values of tens plus log determinants of a few tens).
FORBIDDEN_COST = 1e6


def assign(cost: np.ndarray) -> list[tuple[int, int]]:
    """Rows and columns paired at finite cost, minimising the total (GNN)."""
    if cost.size == 0 or not np.isfinite(cost).any():
        return []
    rows, cols = linear_sum_assignment(np.where(np.isfinite(cost), cost, FORBIDDEN_COST))
    return [(int(i), int(j)) for i, j in zip(rows, cols, strict=True) if np.isfinite(cost[i, j])]


def camera_costs(tracks, zs: np.ndarray, rs: np.ndarray, own: OwnshipState, t: float,
                 chi2: float, cross_cov: np.ndarray | None = None) -> np.ndarray:
    """Cost of detection ``j`` (bearing ``zs[j]``, covariance ``rs[j]``) for track ``i``;
    ``cross_cov`` (rad^2) joins ``rs`` for a track the camera has not seen (its bearing is
    the radar's, with the other sensor's mounting bias)."""
    cost = np.full((len(tracks), len(zs)), np.inf)
    for i, tr in enumerate(tracks):
        pred = predict(tr.filter, BEARING, own, t)
        extra = 0.0 if cross_cov is None or "camera" in tr.sources else cross_cov
        for j in range(len(zs)):
            cost[i, j] = gate(pred, zs[j], rs[j] + extra, chi2).cost
    return cost


def radar_costs(tracks, measurements: list[RadarMeasurement], own: OwnshipState, t: float,
                cued, doa_chi2: float, range_chi2: float, bank_chi2: float,
                cross_cov: np.ndarray | None = None, bank_range_frac: float = 0.0
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For radar detection ``j`` and track ``i`` (all ``(tracks, detections)``): the cost,
    whether the DoA alone fits the track, and the angle (rad) between the DoA and the
    track's predicted bearing (inf without a DoA); ``cued`` is the track the dwell looked
    at (or None); ``cross_cov`` (rad^2) widens the DoA gate of a track the camera has seen
    and ``bank_range_frac`` floors a bank's range spread (:func:`fusion.gating.radar_gate`)."""
    cost = np.full((len(tracks), len(measurements)), np.inf)
    doa_fits = np.zeros(cost.shape, bool)
    angle = np.full(cost.shape, np.inf)
    for i, tr in enumerate(tracks):
        bearing = predict(tr.filter, BEARING, own, t)
        for j, m in enumerate(measurements):
            if m.z_doa is not None:
                angle[i, j] = _angle(m.z_doa, bearing.z)
            if m.z_doa is None and (tr is not cued or not tr.filter.has_range):
                continue
            g_doa, g_rr = radar_gate(tr.filter, m, own, t, doa_chi2, range_chi2, bank_chi2,
                                     bearing, cross_cov if "camera" in tr.sources else None,
                                     bank_range_frac)
            doa_fits[i, j] = m.z_doa is not None and g_doa.passed
            cost[i, j] = g_doa.cost + g_rr.cost
    return cost, doa_fits, angle


def _angle(a, b) -> float:
    return float(np.arccos(np.clip(direction_from_az_el(*a) @ direction_from_az_el(*b),
                                   -1.0, 1.0)))


def drop_outliers(pairs, cost: np.ndarray, doa_fits: np.ndarray, angle: np.ndarray,
                  appearance: np.ndarray | None = None,
                  appearance_margin: float = np.inf) -> list[tuple[int, int]]:
    """The pairs ``(track, detection)`` that stand: a detection whose DoA points nearer
    another track that took its DoA but refused its range or rate is an outlier, unless
    its look makes it the taker's over each such track (:func:`rivals`)."""
    return [(i, j) for i, j in pairs
            if not rivals(i, j, doa_fits[:, j] & ~np.isfinite(cost[:, j]), angle, appearance,
                          appearance_margin).any()]


def rivals(i: int, j: int, fits: np.ndarray, angle: np.ndarray,
           appearance: np.ndarray | None = None,
           appearance_margin: float = np.inf) -> np.ndarray:
    """Which tracks of ``fits`` (a mask over the tracks) have a predicted bearing nearer
    detection ``j``'s DoA than track ``i``'s, less those that ``appearance`` (a ``-2 ln``
    likelihood of each detection's look for each track, inf where it says nothing;
    :func:`fusion.pairing.echo_cost`) fits worse than ``i`` by more than
    ``appearance_margin`` (both looks finite: an unsized track is no less likely)."""
    out = fits & (angle[:, j] < angle[i, j])
    if appearance is not None and np.isfinite(appearance[i, j]):
        worse = appearance[:, j] - appearance[i, j]
        out &= ~(np.isfinite(worse) & (worse > appearance_margin))
    return out
