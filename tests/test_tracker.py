import math
from types import SimpleNamespace

import numpy as np
import pytest

from fusion import RadarResult, RadarScheduler, Tracker, TrackerSettings, track_state
from fusion.models import OwnshipState, hx_bearing, hx_range_rate
from radar import PROFILES
from vision import CameraDetection

OWN = OwnshipState(0.0, np.zeros(3), np.zeros(3), np.eye(3))
COV = np.eye(2) * (3.6e-4) ** 2


def det(x, t, rng=None, truth=None):
    az, el = hx_bearing(x, OWN)
    if rng is not None:
        az, el = az + 3.6e-4 * rng.standard_normal(), el + 3.6e-4 * rng.standard_normal()
    return CameraDetection(t, az, el, COV, 0.9, 5.0, 0.0, 0.0, truth)


def fix(x, ok=True, dr=0.0):
    r, v = hx_range_rate(x, OWN)
    return SimpleNamespace(detected=ok, range=r + dr, range_rate=v, range_std=0.05,
                           range_rate_std=0.01)


def doa_of(x):
    az, el = hx_bearing(x, OWN)
    return SimpleNamespace(az=az, el=el, cov=np.eye(2) * 1e-4)


def states(x0, t):
    return np.r_[x0[:3] + x0[3:] * t, x0[3:]]


def test_two_point_initiation_ignores_isolated_clutter():
    tr = Tracker()
    rng = np.random.default_rng(0)
    for k in range(10):  # isolated detections scattered over the image
        d = CameraDetection(k / 15, rng.uniform(-0.7, 0.7), rng.uniform(-0.4, 0.4), COV, 0.9,
                            1.0, 0.0, 0.0)
        tr.process_camera(k / 15, [d], OWN)
    assert not tr.live()
    x = np.array([600.0, 40.0, -20.0, -10.0, 0.0, 0.0])
    tr.process_camera(1.0, [det(states(x, 1.0), 1.0)], OWN)
    tr.process_camera(1.0 + 1 / 15, [det(states(x, 1.0 + 1 / 15), 1.0 + 1 / 15)], OWN)
    assert len(tr.live()) == 1 and tr.live()[0].status == "tentative"


def test_confirmation_needs_camera_hits_and_a_range():
    tr = Tracker()
    x = np.array([600.0, 40.0, -20.0, -10.0, 0.0, 0.0])
    rng = np.random.default_rng(1)
    for k in range(12):
        t = k / 15
        tr.process_camera(t, [det(states(x, t), t, rng)], OWN)
    (track,) = tr.live()
    assert track.status == "tentative" and not track.filter.has_range
    # a dwell that saw nothing: negative information moves the bank away from near ranges
    near_weight = track.filter.state.weights[:3].sum()
    tr.miss_likelihood = lambda r: 0.05 if r < 1000 else 1.0
    tr.process_radar(RadarResult(track.track_id, 0.9, OWN, fix(states(x, 0.9), ok=False)))
    assert track.filter.state.weights[:3].sum() < near_weight
    # a sidelobe fix (DoA elsewhere) is rejected, the real one collapses the bank
    far_doa = SimpleNamespace(az=0.6, el=0.0, cov=np.eye(2) * 1e-4)
    assert not tr.process_radar(RadarResult(track.track_id, 0.9, OWN, fix(states(x, 0.9)),
                                            far_doa))
    assert tr.process_radar(RadarResult(track.track_id, 0.9, OWN, fix(states(x, 0.9)),
                                        doa_of(states(x, 0.9))))
    assert track.filter.has_range and track.status == "confirmed"
    s = track_state(track, 1.0, OWN)
    assert np.linalg.norm(s.position_ned_m - states(x, 1.0)[:3]) < 2.0
    assert set(s.sources) == {"camera", "radar", "doa"}


def test_gnn_keeps_identities_through_a_close_pass():
    tr = Tracker()
    rng = np.random.default_rng(2)
    a = np.array([800.0, -60.0, -20.0, 0.0, 6.0, 0.0])
    b = np.array([800.0, 60.0, -25.0, 0.0, -6.0, 0.0])  # bearings cross at t = 10 s
    owner = {}
    for k in range(300):
        t = k / 15
        dets = [det(states(a, t), t, rng, "a"), det(states(b, t), t, rng, "b")]
        tr.process_camera(t, dets, OWN)
        if k == 15:  # range both once the tracks exist
            for track in tr.live():
                near_a = abs(hx_bearing(track.filter.x, OWN)[0]
                             - hx_bearing(states(a, t), OWN)[0]) < 0.02
                x = a if near_a else b
                tr.process_radar(RadarResult(track.track_id, t, OWN, fix(states(x, t)),
                                             doa_of(states(x, t))))
        for track in tr.live():
            pos = track.filter.x[:3]
            name = "a" if np.linalg.norm(pos - states(a, track.filter.t)[:3]) < np.linalg.norm(
                pos - states(b, track.filter.t)[:3]) else "b"
            owner.setdefault(track.track_id, set()).add(name)
    assert len(tr.live()) == 2
    assert all(len(v) == 1 for v in owner.values())  # no identity swap


def test_tracks_coast_then_delete():
    st = TrackerSettings(coast_after_s=0.5, delete_after_s=2.0)
    tr = Tracker(st, radar_available=False)
    x = np.array([400.0, 0.0, -10.0, -5.0, 0.0, 0.0])
    for k in range(10):
        tr.process_camera(k / 15, [det(states(x, k / 15), k / 15)], OWN)
    (track,) = tr.live()
    assert track.status == "confirmed"
    tr.maintain(1.4)
    assert track.status == "coasting"
    tr.maintain(3.0)
    assert track.status == "deleted" and not tr.live()


def test_scheduler_acquires_first_with_the_line_of_sight_rate():
    prof = PROFILES["daa24"]
    sch = RadarScheduler(prof)
    tr = Tracker()
    x = np.array([1500.0, 0.0, -50.0, 0.0, 30.0, 0.0])  # crossing at 30 m/s
    for k in range(20):
        tr.process_camera(k / 15, [det(states(x, k / 15), k / 15)], OWN)
    pick = sch.next(tr.live(), 1.4, lambda t: OWN)
    assert pick is not None
    track, cue = pick
    assert cue.range_window is None
    omega = 30.0 / 1500.0
    assert cue.los_rate == pytest.approx(omega, rel=0.2)
    # once ranged, the cue's windows bound the target over the whole dwell
    t_ref = 1.4 + sch.t_ref
    tr.process_radar(RadarResult(track.track_id, t_ref, OWN, fix(states(x, t_ref)),
                                 doa_of(states(x, t_ref))))
    _, cue = sch.next(tr.live(), 2.5, lambda t: OWN)
    t = 2.5 + np.linspace(0, prof.dwell_time, 20)
    rr = np.array([hx_range_rate(states(x, tt), OWN) for tt in t])
    assert cue.range_window[0] <= rr[:, 0].min() and rr[:, 0].max() <= cue.range_window[1]
    assert cue.rate_window[0] <= rr[:, 1].min() and rr[:, 1].max() <= cue.rate_window[1]
    acc = (30.0**2 - rr[:, 1] ** 2) / rr[:, 0]
    assert cue.accel_window[0] <= acc.min() and acc.max() <= cue.accel_window[1]


def test_settings_are_validated():
    with pytest.raises(ValueError, match="confirm_m"):
        TrackerSettings(confirm_m=11, confirm_n=10)
    with pytest.raises(ValueError, match="init_ranges_m"):
        TrackerSettings(init_ranges_m=())
    assert math.isfinite(TrackerSettings().gate_chi2)


def test_position_fix_covariance_matches_monte_carlo():
    """First-order covariance of a range + DoA position against Monte Carlo (small angles:
    the linearisation is the oracle's regime), and the mean against the closed form."""
    from frames import direction_from_az_el, rotation_from_rpy
    from fusion.models import position_fix

    own = OwnshipState(0.0, np.array([10.0, -5.0, -100.0]), np.zeros(3),
                       rotation_from_rpy(0.05, -0.1, 0.7))
    r, sr, az, el = 1500.0, 2.0, 0.3, -0.1
    cov = np.array([[4e-5, 1e-5], [1e-5, 9e-5]])
    p, c = position_fix(own, r, sr, az, el, cov)
    np.testing.assert_allclose(p, own.position_ned_m + own.ned_from_body @ (
        r * direction_from_az_el(az, el)))
    rng = np.random.default_rng(3)
    n = 200_000
    ae = rng.multivariate_normal([az, el], cov, n)
    rr = r + sr * rng.standard_normal(n)
    pts = own.position_ned_m + (own.ned_from_body @ (rr[:, None] * direction_from_az_el(
        ae[:, 0], ae[:, 1])).T).T
    mc = np.cov(pts.T)
    np.testing.assert_allclose(mc, c, rtol=0.03, atol=0.02 * np.max(np.abs(c)))


def test_radar_only_tracks_confirm_on_revisits_and_keep_one_id():
    """Uncued raster fixes every 5 s (range + DoA): one track, confirmed at the second
    fix, kept across the revisits, within a few metres of truth."""
    tr = Tracker()
    x0 = np.array([1200.0, 100.0, -50.0, -30.0, 5.0, 0.0])
    rng = np.random.default_rng(4)
    ids = set()
    for k in range(6):
        t = 5.0 * k
        x = states(x0, t)
        d = doa_of(x)
        d.az += 1e-2 * rng.standard_normal()
        d.el += 1e-2 * rng.standard_normal()
        assert tr.process_radar(RadarResult(None, t, OWN, fix(x), d))
        tr.maintain(t)
        (track,) = tr.live()
        ids.add(track.track_id)
        assert track.status == ("tentative" if k == 0 else "confirmed")
    assert len(ids) == 1
    assert np.linalg.norm(track.filter.x[:3] - states(x0, 25.0)[:3]) < 15.0
