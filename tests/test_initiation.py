"""Initiation of faint camera targets (fusion.initiation, fusion.management.radar_borne, the
scheduler's acquisition rule): the M-of-N chain's false-initiation and detection
probabilities against their closed forms, and a scripted low-Pd drone that is now ranged
and confirmed by its deadline."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from tracker_fixtures import doa_of, fix_of

from fusion import RadarResult, RadarScheduler, Tracker, TrackerSettings
from fusion.initiation import ChainInitiator, chain_detection_probability, chain_false_probability
from fusion.models import OwnshipState, hx_bearing
from radar import PROFILES
from vision import CameraDetection

OWN = OwnshipState(0.0, np.zeros(3), np.zeros(3), np.eye(3))
COV = np.eye(2) * (3.6e-4) ** 2
#: the tracker with the M-of-N initiation of faint detections on (off by default)
FAINT = TrackerSettings(faint_initiation=True)
FPS = 15.0
GATE, WINDOW, RATE = 0.03, 2.0, 0.05


def _look(t, az, el, score=0.2):
    return CameraDetection(t, az, el, COV, score, 1.5, 0.0, 0.0)


def _chains_of_anchor(rng, lam_per_sr, hits, radius):
    """One trial: an anchor at bearing (0, 0), then the window's frames of Poisson clutter
    over a disc of ``radius`` around it; whether the anchor started a chain."""
    ini = ChainInitiator(GATE, WINDOW, hits, RATE)
    anchor = _look(0.0, 0.0, 0.0)
    ini.offer(0.0, [anchor], OWN)
    n_frames = int(round(WINDOW * FPS))
    mean = lam_per_sr * math.pi * radius**2
    for k in range(1, n_frames + 1):
        t = k / FPS
        n = rng.poisson(mean)
        r = radius * np.sqrt(rng.random(n))
        phi = 2 * math.pi * rng.random(n)
        looks = [_look(t, a, e) for a, e in zip(r * np.cos(phi), r * np.sin(phi), strict=True)]
        for chain in ini.offer(t, looks, OWN):
            if chain[0][1] is anchor:
                return True
    return False


def test_false_initiation_matches_its_closed_form():
    """Monte Carlo of pure clutter against the Poisson-binomial tail: the fraction of
    anchors that start a chain from clutter alone."""
    rng = np.random.default_rng(11)
    lam, hits, trials = 0.8, 3, 6000
    radius = GATE + RATE * WINDOW + 0.01  # every gate of the window inside the clutter disc
    p = chain_false_probability(lam, np.arange(1, int(WINDOW * FPS) + 1) / FPS, GATE, RATE,
                                hits)
    assert 0.02 < p < 0.2  # a regime where the Monte Carlo resolves it
    got = np.mean([_chains_of_anchor(rng, lam, hits, radius) for _ in range(trials)])
    sigma = math.sqrt(p * (1 - p) / trials)
    # younger clutter chains may take a detection the anchor needed: second order in p
    assert abs(got - p) < 4 * sigma + 0.1 * p


def test_the_closed_form_is_a_poisson_binomial_tail():
    """The recursion against brute-force enumeration of every outcome of a short window."""
    g = GATE + RATE * np.arange(1, 7) / FPS
    q = 1 - np.exp(-3.0 * math.pi * g**2)
    for hits in (2, 3, 4):
        brute = sum(np.prod([q[i] if b >> i & 1 else 1 - q[i] for i in range(6)])
                    for b in range(64) if bin(b).count("1") >= hits - 1)
        assert chain_false_probability(3.0, np.arange(1, 7) / FPS, GATE, RATE, hits) == (
            pytest.approx(brute, rel=1e-12))


def test_a_faint_target_initiates_with_the_binomial_probability():
    """A target detected in one frame of five, anchored at a detection, inside the gate at
    every look: the fraction of trials that start a chain against the binomial tail."""
    rng = np.random.default_rng(12)
    pd, hits, trials = 0.2, 4, 3000
    n_frames = int(round(WINDOW * FPS))
    started = 0
    for _ in range(trials):
        ini = ChainInitiator(GATE, WINDOW, hits, RATE)
        ini.offer(0.0, [_look(0.0, 0.3, 0.1)], OWN)
        for k in range(1, n_frames + 1):
            t = k / FPS
            looks = [_look(t, 0.3 + 1e-3 * t, 0.1)] if rng.random() < pd else []
            if ini.offer(t, looks, OWN):
                started += 1
                break
    p = chain_detection_probability(pd, n_frames, hits)
    assert abs(started / trials - p) < 4 * math.sqrt(p * (1 - p) / trials)


def test_a_chain_needs_its_hits_in_distinct_frames_and_inside_the_growing_gate():
    ini = ChainInitiator(GATE, WINDOW, 3, RATE)
    assert not ini.offer(0.0, [_look(0.0, 0.0, 0.0)], OWN)
    # two looks in one frame count once
    assert not ini.offer(0.1, [_look(0.1, 0.001, 0.0), _look(0.1, 0.002, 0.0)], OWN)
    # outside the gate at dt = 1 s (0.03 + 0.05 rad): no chain
    assert not ini.offer(1.0, [_look(1.0, 0.09, 0.0)], OWN)
    (chain,) = ini.offer(1.0 + 1 / FPS, [_look(1.0 + 1 / FPS, 0.07, 0.0)], OWN)
    assert [c[0] for c in chain] == [0.0, 0.1, 1.0 + 1 / FPS]
    with pytest.raises(ValueError, match="hits"):
        ChainInitiator(GATE, WINDOW, 1, RATE)
    with pytest.raises(ValueError, match="faint_init_hits"):
        TrackerSettings(faint_init_hits=11)


def _fix(x):
    return fix_of(x, OWN)


def _doa(x):
    return doa_of(x, OWN)


def _drone_run(seed, settings=None, t_end=12.0):
    """A 0.4 m drone at 900 m closing at 15 m/s, detected in 20 % of 15 Hz frames with
    scores 0.16-0.2 (below ``init_score``), plus the camera's clutter (0.2 per frame over
    the image, scores 0-0.6); the radar dwells 1.024 s at a time where the scheduler says
    and returns the drone's fix when the cue points within 1 deg of it. Returns the
    tracker, the drone's truth and the first time it was confirmed with a range."""
    rng = np.random.default_rng(seed)
    st = settings or FAINT
    tr = Tracker(st)
    sched = RadarScheduler(PROFILES["daa24"])
    x0 = np.array([900.0, 60.0, -30.0, -15.0, -1.0, 0.0])

    def truth(t):
        return np.r_[x0[:3] + x0[3:] * t, x0[3:]]

    t_dwell, first = 0.0, None
    for k in range(int(t_end * FPS)):
        t = k / FPS
        dets = []
        if rng.random() < 0.2:
            az, el = hx_bearing(truth(t), OWN)
            dets.append(_look(t, az + 3.6e-4 * rng.standard_normal(),
                              el + 3.6e-4 * rng.standard_normal(), 0.16 + 0.04 * rng.random()))
        for _ in range(rng.poisson(0.2)):
            dets.append(_look(t, rng.uniform(-0.78, 0.78), rng.uniform(-0.44, 0.44),
                              0.6 * rng.random()))
        tr.process_camera(t, dets, OWN)
        if t >= t_dwell:
            pick = sched.next(tr.live(), t, lambda _t: OWN)
            t_dwell = t + PROFILES["daa24"].dwell_time
            if pick is not None:
                track, cue = pick
                tc = t + sched.t_ref
                az, el = hx_bearing(truth(tc), OWN)
                on = math.hypot(cue.az - az, cue.el - el) < math.radians(1.0)
                miss = SimpleNamespace(detected=False)
                tr.process_radar(RadarResult(track.track_id, tc, OWN,
                                             _fix(truth(tc)) if on else miss,
                                             _doa(truth(tc)) if on else None))
        for track in tr.live():
            if (first is None and track.status == "confirmed" and track.filter.has_range
                    and np.linalg.norm(track.filter.x[:3] - truth(t)[:3]) < 50.0):
                first = t
    return tr, truth, first


def test_a_faint_drone_is_ranged_and_confirmed_by_its_deadline():
    """Every detection of the drone scores below ``init_score``, so the two-point rule
    alone never starts its track (the tracker before the M-of-N path); it holds 4 hits in
    10 frames too rarely to confirm on the camera's hits. Now it is acquired and the radar
    bears it out within seconds, and no clutter track is ever confirmed. Without it
    (``faint_initiation`` False) the drone is never confirmed."""
    for seed in range(3):
        tr, truth, first = _drone_run(seed, FAINT)
        assert first is not None and first < 5.0, (seed, first)
        assert _drone_run(seed, TrackerSettings(faint_initiation=False))[2] is None
        confirmed = [t for t in tr.live() if t.status in ("confirmed", "coasting")]
        assert confirmed and all(np.linalg.norm(t.filter.x[:3] - truth(12.0)[:3]) < 50.0
                                 for t in confirmed)


def _faint_track(seed=5, frames=45, looks_at=(0, 3, 7, 12, 20, 33)):
    """A tracker holding one M-of-N track of a drone at 800 m seen only in frames
    ``looks_at`` of ``frames`` (scores 0.2: below ``init_score``)."""
    rng = np.random.default_rng(seed)
    x0 = np.array([800.0, 40.0, -20.0, -10.0, 0.0, 0.0])

    def truth(t):
        return np.r_[x0[:3] + x0[3:] * t, x0[3:]]

    tr = Tracker(FAINT)
    for k in range(frames):
        t = k / FPS
        dets = []
        if k in looks_at:
            az, el = hx_bearing(truth(t), OWN)
            dets = [_look(t, az + 3.6e-4 * rng.standard_normal(),
                          el + 3.6e-4 * rng.standard_normal())]
        tr.process_camera(t, dets, OWN)
    return tr, truth, (frames - 1) / FPS


def test_the_scheduler_acquires_a_track_by_its_detections_in_all():
    """Four looks over 2 s started the track; a window of 10 frames never held 3 of them,
    yet the scheduler gives it an acquisition dwell."""
    tr, _, t = _faint_track()
    (track,) = tr.live()
    assert sum(track.hits) < 3 and len(track.camera_frames) >= 3
    pick = RadarScheduler(PROFILES["daa24"]).next(tr.live(), t, lambda _t: OWN)
    assert pick is not None and pick[0] is track


def test_the_radar_bears_out_a_faint_camera_track():
    """Fewer than ``confirm_m`` hits in the last ``confirm_n`` frames: one fix of its own
    dwell ranges it (tentative), the second confirms it; a track the radar started, with
    the same camera detections, does not confirm on them."""
    tr, truth, t = _faint_track()
    (track,) = tr.live()
    assert sum(track.hits) < TrackerSettings().confirm_m
    tr.process_radar(RadarResult(track.track_id, t, OWN, _fix(truth(t)), _doa(truth(t))))
    assert track.filter.has_range and track.status == "tentative"
    t2 = t + 1.0
    tr.process_camera(t2, [], OWN)
    tr.process_radar(RadarResult(track.track_id, t2, OWN, _fix(truth(t2)), _doa(truth(t2))))
    assert track.status == "confirmed"
    track.started_by = "radar"  # as if a fix had started it
    track.status = "tentative"
    tr.maintain(t2)
    assert track.status == "tentative"


def test_a_track_of_faint_detections_is_acquired_after_a_clearly_seen_one():
    """Two tracks ready at once: the constant-bearing one leads by its threat; started from
    faint detections it goes after the crossing one (``faint_lag_s`` 0.9 s outweighs the
    0.48 s of threat lead between them)."""
    from fusion import SchedulerSettings

    steady = np.array([800.0, 60.0, -20.0, 0.0, 0.0, 0.0])
    crossing = np.array([800.0, -80.0, -20.0, 0.0, 20.0, 0.0])

    def at(x, t):
        return np.r_[x[:3] + x[3:] * t, x[3:]]

    def picks(faint_steady):
        tr = Tracker()
        for k in range(6):
            t = k / FPS
            tr.process_camera(t, [_look(t, *hx_bearing(at(x, t), OWN), 0.9)
                                  for x in (steady, crossing)], OWN)
        by_az = sorted(tr.live(), key=lambda trk: hx_bearing(trk.filter.x, OWN)[0])
        s_track = by_az[1]  # the steady one bears +4 deg, the crossing one -5 deg
        if faint_steady:
            s_track.started_by = "chain"
        pick = RadarScheduler(PROFILES["daa24"]).next(tr.live(), 5 / FPS, lambda _t: OWN)
        return pick[0] is s_track

    assert picks(faint_steady=False) and not picks(faint_steady=True)
    with pytest.raises(ValueError, match="faint_lag_s"):
        SchedulerSettings(acquisition_retry_s=1.5, threat_lead_s=1.0, faint_lag_s=0.9)
