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
  sharp enough to tell). A fix is an outlier, claimed by no track, when another track
  that took its DoA but refused its range or rate explains it better than its taker
  (:func:`drop_outliers`, :func:`rivals`): a vaguer track elsewhere (one coasting for
  seconds, whose gate spans a wide cone) must not take what the track it points at refused.
  "Better" is the likelihood of the DoA (its cost ``d^2 + ln det S``, so a vague track's
  wide cone counts against it) together with the detection's look where both tracks have
  one (its echo and span against each track's camera image, :mod:`fusion.pairing`). Two
  tracks in one beam, the DoA's error as large as their separation, are told apart by
  their looks, not by which bearing the DoA happens to fall nearer.
"""

from __future__ import annotations

from dataclasses import dataclass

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


@dataclass(frozen=True)
class DwellCosts:
    """A dwell's association costs, each ``(tracks, detections)``: ``cost`` the pair's (DoA
    and range / rate gates; inf outside either), ``doa_fits`` whether the DoA alone passes
    the track's gate, ``doa_cost`` its cost alone (``d^2 + ln det S``; inf outside the
    gate or without a DoA), ``angle`` the angle (rad) between the DoA and the track's
    predicted bearing (inf without a DoA)."""

    cost: np.ndarray
    doa_fits: np.ndarray
    doa_cost: np.ndarray
    angle: np.ndarray


def radar_costs(tracks, measurements: list[RadarMeasurement], own: OwnshipState, t: float,
                cued, doa_chi2: float, range_chi2: float, bank_chi2: float,
                cross_cov: np.ndarray | None = None, bank_range_frac: float = 0.0
                ) -> DwellCosts:
    """The costs of radar detection ``j`` for track ``i`` (:class:`DwellCosts`); ``cued`` is
    the track the dwell looked at (or None); ``cross_cov`` (rad^2) widens the DoA gate of a
    track the camera has seen and ``bank_range_frac`` floors a bank's range spread
    (:func:`fusion.gating.radar_gate`)."""
    shape = (len(tracks), len(measurements))
    cost, doa_cost, angle = np.full(shape, np.inf), np.full(shape, np.inf), np.full(shape, np.inf)
    doa_fits = np.zeros(shape, bool)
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
            if m.z_doa is not None:
                doa_fits[i, j], doa_cost[i, j] = g_doa.passed, g_doa.cost
            cost[i, j] = g_doa.cost + g_rr.cost
    return DwellCosts(cost, doa_fits, doa_cost, angle)


def _angle(a, b) -> float:
    return float(np.arccos(np.clip(direction_from_az_el(*a) @ direction_from_az_el(*b),
                                   -1.0, 1.0)))


def drop_outliers(pairs, dwell: DwellCosts,
                  appearance: np.ndarray | None = None) -> list[tuple[int, int]]:
    """The pairs ``(track, detection)`` that stand: a detection that another track, one
    that took its DoA but refused its range or rate, explains better than its taker is an
    outlier (:func:`rivals`)."""
    return [(i, j) for i, j in pairs
            if not rivals(i, j, dwell.doa_fits[:, j] & ~np.isfinite(dwell.cost[:, j]),
                          dwell.doa_cost, appearance).any()]


def rivals(i: int, j: int, fits: np.ndarray, doa_cost: np.ndarray,
           appearance: np.ndarray | None = None) -> np.ndarray:
    """Which tracks of ``fits`` (a mask over the tracks whose DoA gate passed) explain
    detection ``j`` better than track ``i``: a smaller DoA cost (``-2 ln`` of the DoA's
    likelihood, up to a constant) plus, where ``appearance`` (``-2 ln`` likelihood of each
    detection's look for each track, inf where it says nothing;
    :func:`fusion.pairing.echo_cost`) is finite for both, a smaller look. An unsized track
    is no less likely: its look counts for neither."""
    evidence = doa_cost[i, j] - np.where(fits, doa_cost[:, j], np.inf)
    if appearance is not None:
        both = np.isfinite(appearance[:, j]) & np.isfinite(appearance[i, j])
        other = np.where(both, appearance[:, j], 0.0)
        evidence = evidence + np.where(both, appearance[i, j] - other, 0.0)
    return fits & (evidence > 0.0)
