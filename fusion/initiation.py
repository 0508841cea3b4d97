"""Track initiation from the camera: two-point for confident detections, M-of-N for faint ones.

**Two-point** (:class:`PairInitiator`): an unassociated detection whose score is at least
the tracker's ``init_score`` waits ``window_s`` for a second one within ``gate_rad`` (great
circle on the unit sphere, small angles); the pair starts a track (clutter and birds are
Poisson and mostly isolated).

**M-of-N for faint detections** (:class:`ChainInitiator`): a detector's score follows its
detection probability, so a small drone near the radar's range (1.2-1.8 px, detected in
16-36 % of frames, docs/encounters.md) scores below ``init_score`` in every frame and the
two-point rule never starts its track. Scores that low are as likely clutter, so one more
look is not enough evidence: a faint detection starts a track only with ``hits - 1`` further
faint detections, each in a later frame of the ``window_s`` after it (the anchor) and
within ``gate_rad + max_bearing_rate_rps * dt`` of it (``dt`` after the anchor: a target's
bearing moves at most that fast). This is the M-of-N logic of Blackman & Popoli (1999,
"Design and Analysis of Modern Tracking Systems", 6.2-6.3) with a window sized for a low
detection probability.

Its false-initiation probability per anchor in Poisson clutter of ``lam`` detections per
steradian per frame is the tail of a Poisson-binomial (:func:`chain_false_probability`):
frame ``k`` of the window holds a clutter detection inside the anchor's gate with
``p_k = 1 - exp(-lam * pi * g_k^2)``, and the anchor initiates when at least ``hits - 1`` of
the window's frames do. A target detected with probability ``pd`` in every frame, always
inside the gate, initiates within the window with the binomial tail of ``pd`` over the
window's frames (:func:`chain_detection_probability`). The initiators only pair and chain
detections; building the track is the tracker's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from frames import wrap_angle


def _separation_rad(a, b) -> float:
    """Two detections' angular separation (small angles: the gates are a few degrees)."""
    daz = float(wrap_angle(a.az_rad - b.az_rad))
    return math.hypot(daz * math.cos(a.el_rad), a.el_rad - b.el_rad)


@dataclass
class PairInitiator:
    """Pending single detections and their pairing (module docstring)."""

    gate_rad: float
    window_s: float
    _pending: list = field(default_factory=list)  # (t, detection, ownship)

    def offer(self, t: float, detections, own) -> list[tuple[tuple, tuple]]:
        """Detections of the frame at ``t`` no track took; returns the pairs
        ``((t1, d1, own1), (t2, d2, own2))`` that start tracks, oldest first."""
        self._pending = [p for p in self._pending if t - p[0] <= self.window_s]
        used, pairs = set(), []
        for d in detections:
            match = None
            for k, (tp, dp, _) in enumerate(self._pending):
                if k in used or tp >= t:
                    continue
                if _separation_rad(d, dp) <= self.gate_rad:
                    match = k
                    break
            if match is None:
                self._pending.append((t, d, own))
                continue
            used.add(match)
            pairs.append((self._pending[match], (t, d, own)))
        self._pending = [p for k, p in enumerate(self._pending) if k not in used]
        return pairs


@dataclass
class ChainInitiator:
    """Pending faint detections and their M-of-N chains (module docstring): ``hits``
    detections in distinct frames within ``window_s`` of the first, each within
    ``gate_rad + max_bearing_rate_rps * dt`` of it."""

    gate_rad: float
    window_s: float
    hits: int
    max_bearing_rate_rps: float
    _pending: list = field(default_factory=list)  # (t, detection, ownship), oldest first

    def __post_init__(self) -> None:
        if self.hits < 2:
            raise ValueError("ChainInitiator.hits must be at least 2 (an anchor and a look)")
        if not (self.gate_rad > 0 and self.window_s > 0 and self.max_bearing_rate_rps >= 0):
            raise ValueError("ChainInitiator needs gate_rad > 0, window_s > 0 and "
                             "max_bearing_rate_rps >= 0")

    def offer(self, t: float, detections, own) -> list[list[tuple]]:
        """Faint detections of the frame at ``t`` no track took; returns the chains
        ``[(t1, d1, own1), ...]`` (time order, the anchor first) that start tracks. Every
        detection of a chain leaves the pending list; a new detection joins the chain of
        the oldest anchor whose gate holds it."""
        self._pending = [p for p in self._pending if t - p[0] <= self.window_s]
        self._pending.extend((t, d, own) for d in detections)
        chains, used = [], set()
        for a, (ta, da, _) in enumerate(self._pending):
            if a in used or ta >= t:
                continue
            members, frames = [a], {ta}
            for k in range(a + 1, len(self._pending)):
                tk, dk, _ = self._pending[k]
                if k in used or tk in frames:
                    continue
                if _separation_rad(dk, da) <= self.gate_rad + self.max_bearing_rate_rps * (
                        tk - ta):
                    members.append(k)
                    frames.add(tk)
            # a chain grows by at most one frame per offer and starts at its hits-th frame
            if len(members) >= self.hits:
                chains.append([self._pending[k] for k in members])
                used.update(members)
        self._pending = [p for k, p in enumerate(self._pending) if k not in used]
        return chains


def chain_false_probability(lam_per_sr: float, frame_dt_s: np.ndarray, gate_rad: float,
                            max_bearing_rate_rps: float, hits: int) -> float:
    """P(an anchor initiates a chain from clutter alone): Poisson clutter of ``lam_per_sr``
    detections per steradian per frame, the window's frames at ``frame_dt_s`` after the
    anchor (module docstring)."""
    g = gate_rad + max_bearing_rate_rps * np.asarray(frame_dt_s, dtype=float)
    return _at_least(1.0 - np.exp(-lam_per_sr * math.pi * g**2), hits - 1)


def chain_detection_probability(pd: float, n_frames: int, hits: int) -> float:
    """P(a target detected with ``pd`` per frame, anchored at a detection, initiates
    within the ``n_frames`` frames after it)."""
    return _at_least(np.full(n_frames, float(pd)), hits - 1)


def _at_least(p: np.ndarray, k: int) -> float:
    """P(at least ``k`` of independent events with probabilities ``p``) (Poisson-binomial,
    by the recursion over events)."""
    dist = np.zeros(len(p) + 1)
    dist[0] = 1.0
    for pk in p:
        dist[1:] = dist[1:] * (1 - pk) + dist[:-1] * pk
        dist[0] *= 1 - pk
    return float(dist[k:].sum())
