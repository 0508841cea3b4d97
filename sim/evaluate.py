"""Scenario-level figures of merit from a run log (the fusion issue's demands).

* confirmation latency per intruder: from the first output instant it is inside the
  camera's image (truth) to the first confirmed track assigned to it;
* track ids per intruder (continuity) over confirmed and coasting tracks;
* 3-D position error of radar-fused confirmed tracks at 200-2000 m: median and 95th
  percentile;
* the fraction of confirmed track messages inside their own 99 % covariance ellipsoid;
* confirmed tracks far from every intruder (``far_m`` plus 10 % of their range);
* GOSPA over confirmed tracks.

Tracks are assigned to intruders at each output instant by the Hungarian method on 3-D
distance (gate ``gate_m`` plus 10 % of range, so bearing-only tracks of distant intruders
still count).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

from fusion.metrics import associate, gospa, nees
from sim.runner import RunLog
from sim.scenario import Scenario


@dataclass
class Evaluation:
    confirm_latency_s: dict
    ids_per_intruder: dict
    radar_error_median_m: float
    radar_error_p95_m: float
    n_radar_fused: int
    inside_99: float
    n_confirmed_messages: int
    far_tracks: int
    gospa_mean: float

    def summary(self) -> str:
        lat = ", ".join(f"{k} {v:.1f} s" if v is not None else f"{k} never"
                        for k, v in self.confirm_latency_s.items())
        ids = ", ".join(f"{k} {v}" for k, v in self.ids_per_intruder.items())
        return (f"confirmation: {lat}\nids per intruder: {ids}\n"
                "radar-fused position error (200-2000 m): "
                f"median {self.radar_error_median_m:.2f} m,"
                f" p95 {self.radar_error_p95_m:.2f} m over {self.n_radar_fused} messages\n"
                f"inside own 99 % ellipsoid: {100 * self.inside_99:.1f} % of "
                f"{self.n_confirmed_messages} confirmed messages\n"
                f"confirmed tracks far from every intruder: {self.far_tracks}\n"
                f"mean GOSPA (c = 100 m): {self.gospa_mean:.1f} m")


def evaluate(scenario: Scenario, log: RunLog, *, in_image=None, gate_m: float = 100.0,
             far_m: float = 200.0) -> Evaluation:
    """Figures of merit of a run (module docstring); ``in_image(t, id) -> bool``."""
    by_t = defaultdict(list)
    for s in log.states:
        by_t[s.t].append(s)
    truth = dict(log.truth)
    own = dict(log.ownship)
    first_seen, first_conf = {}, {}
    ids = defaultdict(set)
    radar_err, nees_in, far, g = [], [], 0, []
    thr = chi2.ppf(0.99, 3)
    for t in sorted(truth):
        xt = truth[t]
        states = [s for s in by_t.get(t, []) if s.status in ("confirmed", "coasting")]
        if in_image is not None:
            for xid in xt:
                if xid not in first_seen and in_image(t, xid):
                    first_seen[xid] = t
        pos = {s.track_id: s.position_ned_m for s in states}
        rng_own = {xid: float(np.linalg.norm(p - own[t])) for xid, p in xt.items()}
        gate = gate_m + 0.1 * max(rng_own.values(), default=0.0)
        pairs = associate(pos, xt, gate)
        for s in states:
            xid = pairs.get(s.track_id)
            if xid is None:
                if min((np.linalg.norm(s.position_ned_m - p) for p in xt.values()),
                       default=math.inf) > far_m + 0.1 * s.range_m:
                    far += 1
                continue
            ids[xid].add(s.track_id)
            if s.status == "confirmed":
                first_conf.setdefault(xid, t)
            err = s.position_ned_m - xt[xid]
            nees_in.append(nees(err, s.cov_rel_ned_m2) <= thr)
            if "radar" in s.sources and s.has_range and 200.0 <= rng_own[xid] <= 2000.0:
                radar_err.append(float(np.linalg.norm(err)))
        if xt:
            g.append(gospa(np.array(list(xt.values())),
                           np.array([s.position_ned_m for s in states]).reshape(-1, 3),
                           c=100.0).distance)
    lat = {}
    for xid in (i.id for i in scenario.intruders):
        if xid in first_seen:
            lat[xid] = first_conf[xid] - first_seen[xid] if xid in first_conf else None
    return Evaluation(
        confirm_latency_s=lat, ids_per_intruder={k: len(v) for k, v in ids.items()},
        radar_error_median_m=float(np.median(radar_err)) if radar_err else math.nan,
        radar_error_p95_m=float(np.percentile(radar_err, 95)) if radar_err else math.nan,
        n_radar_fused=len(radar_err), inside_99=float(np.mean(nees_in)) if nees_in else math.nan,
        n_confirmed_messages=len(nees_in), far_tracks=far,
        gospa_mean=float(np.mean(g)) if g else math.nan)
