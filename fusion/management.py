"""Track management: status transitions, deletion, and which duplicates merge.

Status (CONTRACT.md 5): ``tentative`` until ``confirm_m`` of the last ``confirm_n`` frames
in which the track was inside the image held a detection, *and* the radar has ranged it: a
confirmed track asserts a position, and a bearing-only estimate can be a kilometre off in
range (an intruder beyond radar range stays ``tentative``, published with its bearing and
``has_range`` false, until the radar reaches it), and a range that came from a dwell cued at
another track confirms nothing until one of the track's own dwells bears it out
(``Track.range_unproven``, :mod:`fusion.tracker`). A faint target (a small drone near the
radar's range, detected in one frame of five or fewer, docs/encounters.md) may never hold
``confirm_m`` hits among ``confirm_n`` frames; the radar then bears it out instead: a track
the camera started that took ``confirm_m`` camera detections in all (its M-of-N initiation,
:mod:`fusion.initiation`) and ``radar_confirm_hits`` radar fixes, the last from a dwell cued
at it, confirms (:func:`radar_borne`): camera clutter does not return radar fixes at its
bearing, and a fix joins a track only through its DoA, range and rate gates. Without a radar
(camera-only operation) the camera hits alone confirm. ``confirmed`` tracks without updates
for ``coast_after_s`` are ``coasting``; tracks are ``deleted`` after ``delete_after_s``
without updates, when their position uncertainty grows beyond ``max_position_sigma_m``, or
(tentative) after ``tentative_timeout_s`` without an update (``faint_timeout_s`` for a track
of faint detections: at a detection probability of 0.05 per frame two seconds without one
come one time in five, four seconds one in twenty). A confirmed track whose range
the tracker has given up (after repeated misses of its cued dwells, :mod:`fusion.tracker`)
is a bank again and ``tentative`` until re-ranged.

Out of coverage: while a track's prediction lies outside every sensor's coverage because
the ownship pitched or rolled away (issue 17: a braking copter's sensors look at the sky;
inside it with the ownship level on its heading) no sensor could have updated it, so that
time does not count towards its deletion: the track
coasts through the gap and keeps its id (``Track.hidden_s``, kept by the tracker from
camera frame to camera frame). A gap longer than ``coverage_coast_s`` deletes it (an
intruder that left the field of view for good), as does its position uncertainty growing
past ``max_position_sigma_m``. Without a camera (radar-only operation,
uncued raster dwells that revisit a bearing every few seconds) tracks confirm after
``radar_confirm_hits`` fixes and are deleted after ``radar_only_timeout_s`` without one.

Merging: two tracks are one object when both are ranged and the difference of their
positions *and* velocities lies inside the 99 % ellipsoid of its covariance (the sum of
theirs; 6 dof). Two tracks that were each
assigned a detection of the same camera frame are two objects, however close: the camera
saw both, so they never merge (two intruders crossing, or a close pass, keep their ids).
"""

from __future__ import annotations

import math

import numpy as np

from fusion.models import POS
from fusion.track import Track


def next_status(tr: Track, t: float, st, *, radar_available: bool,
                camera_in_use: bool) -> str:
    """The status of ``tr`` at ``t`` under settings ``st`` (module docstring)."""
    p = tr.filter.P[POS, POS]
    pos_sigma = math.sqrt(max(float(np.max(np.linalg.eigvalsh(p))), 0.0))
    idle = t - tr.last_update_t
    if pos_sigma > st.max_position_sigma_m and tr.filter.has_range:
        return "deleted"
    if tr.hidden_s > st.coverage_coast_s:
        return "deleted"
    seen_idle = idle - tr.hidden_s  # the deletion clocks run only while it could be seen
    if not camera_in_use:
        if idle > st.radar_only_timeout_s:
            return "deleted"
        if tr.radar_detections >= st.radar_confirm_hits:
            return "coasting" if idle > st.coast_after_s else "confirmed"
        return "tentative"
    ranged = (tr.filter.has_range and not tr.range_unproven) or not radar_available
    if tr.status == "tentative" or not ranged:
        timeout = st.faint_timeout_s if tr.started_by == "chain" else st.tentative_timeout_s
        if seen_idle > timeout and tr.status == "tentative":
            return "deleted"
        if seen_idle > st.delete_after_s:
            return "deleted"
        return "confirmed" if ranged and (sum(tr.hits) >= st.confirm_m or radar_borne(tr, st)
                                          ) else "tentative"
    if seen_idle > st.delete_after_s:
        return "deleted"
    return "coasting" if idle > st.coast_after_s else "confirmed"


def radar_borne(tr: Track, st) -> bool:
    """A faint camera track the radar bears out (module docstring): started by the camera,
    ``confirm_m`` camera detections in all, and ``radar_confirm_hits`` radar fixes, the
    last from its own dwell. A track the radar started needs the camera's hits: a few
    stray camera detections in its gate prove nothing about a fix's origin."""
    return (tr.started_by != "radar" and len(tr.camera_frames) >= st.confirm_m
            and tr.radar_detections >= st.radar_confirm_hits and not tr.range_unproven)


def seen_apart(a: Track, b: Track) -> bool:
    """Both tracks took a detection of one camera frame: two objects."""
    return not set(a.camera_frames).isdisjoint(b.camera_frames)


def same_object(a: Track, b: Track, t: float, chi2: float) -> bool:
    """Ranged, inseparable in position and velocity at ``t`` (6 dof), never seen apart."""
    if not (a.filter.has_range and b.filter.has_range) or seen_apart(a, b):
        return False
    xa, pa = a.filter.predicted(t)
    xb, pb = b.filter.predicted(t)
    d = xa[:6] - xb[:6]
    return float(d @ np.linalg.solve(pa[:6, :6] + pb[:6, :6], d)) < chi2
