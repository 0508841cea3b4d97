import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from fusion import RadarResult, RadarScheduler, Tracker, TrackerSettings, track_state
from fusion.models import OwnshipState, hx_bearing, hx_range_rate
from fusion.tracker import fluctuating_pd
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
    # a sidelobe fix (DoA elsewhere) does not join the cued track: it starts its own
    far_doa = SimpleNamespace(az=0.6, el=0.0, cov=np.eye(2) * 1e-4)
    assert tr.process_radar(RadarResult(track.track_id, 0.9, OWN, fix(states(x, 0.9)),
                                        far_doa))
    assert not track.filter.has_range and len(tr.live()) == 2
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
    with pytest.raises(ValueError, match="range_lost_max_misses"):
        TrackerSettings(range_lost_misses=4, range_lost_max_misses=3)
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


# ---- radar fixes: gates, association, several per dwell (issue 15) ----------------------
def _fix_of(x, dr=0.0, dv=0.0, std=0.3):
    r, v = hx_range_rate(x, OWN)
    return SimpleNamespace(detected=True, range=r + dr, range_rate=v + dv, range_std=std,
                           range_rate_std=0.05)


def _doa_at(x, daz=0.0, sigma=0.01, d_el=0.0):
    az, el = hx_bearing(x, OWN)
    return SimpleNamespace(az=az + daz, el=el + d_el, cov=np.eye(2) * sigma**2)


MISS = SimpleNamespace(detected=False, range=math.nan, range_rate=math.nan, range_std=math.inf,
                       range_rate_std=math.inf)


def _two_banks(x_first, x_second, frames=12, settings=None, axis=0):
    """Two bearing-only tracks after ``frames`` camera frames: ``(tracker, the one nearer
    zero in az (``axis`` 0) or el (1), the other, the last frame's time)``."""
    tr = Tracker(settings or TrackerSettings())
    for k in range(frames):
        t = k / 15
        tr.process_camera(t, [det(states(x_first, t), t), det(states(x_second, t), t)], OWN)
    t = (frames - 1) / 15
    first, second = sorted(tr.live(),
                           key=lambda track: abs(hx_bearing(track.filter.x, OWN)[axis]))
    return tr, first, second, t


FAR = np.array([1600.0, 0.0, -10.0, -35.0, 0.0, 0.0])  # az 0
NEAR = np.array([430.0, 30.0, 2.0, 0.0, 0.0, 0.0])  # a hovering drone 4 deg right


def test_a_fix_from_another_target_in_the_beam_goes_to_that_target():
    """The 4-deg pair of issue 15: the acquisition cued at the far intruder returns the
    drone's range with a DoA 3 deg off the cue. It joins the drone's track (bank or ranged),
    never the far one; a later dwell with both detections gives each its own."""
    tr, far, near, t = _two_banks(FAR, NEAR)
    assert not far.filter.has_range and not near.filter.has_range
    x_near = states(NEAR, t)
    doa = _doa_at(x_near, daz=math.radians(-1.0))  # 3 deg from the far one's bearing
    assert tr.process_radar(RadarResult(far.track_id, t, OWN, _fix_of(x_near), doa))
    assert not far.filter.has_range and near.filter.has_range
    assert abs(np.linalg.norm(near.filter.x[:3]) - np.linalg.norm(x_near[:3])) < 2.0
    assert far.radar_misses == 1 and len(tr.live()) == 2
    # now ranged, the drone's track takes it again by range and rate as well
    t2 = t + 1.0
    x_near, x_far = states(NEAR, t2), states(FAR, t2)
    assert tr.process_radar(RadarResult(far.track_id, t2, OWN, _fix_of(x_near),
                                        _doa_at(x_near, daz=math.radians(-1.0))))
    assert not far.filter.has_range
    # a dwell reporting both: strongest (the drone) first, then the far one
    t3 = t + 2.0
    x_near, x_far = states(NEAR, t3), states(FAR, t3)
    res = RadarResult.of_dwell(far.track_id, t3, OWN, [(_fix_of(x_near), _doa_at(x_near)),
                                                       (_fix_of(x_far), _doa_at(x_far))], MISS)
    assert [f.range for f, _ in res.detections] == [_fix_of(x_near).range,
                                                    _fix_of(x_far).range]
    assert tr.process_radar(res)
    assert far.filter.has_range and far.radar_misses == 0
    assert abs(np.linalg.norm(far.filter.x[:3]) - np.linalg.norm(x_far[:3])) < 2.0
    assert abs(np.linalg.norm(near.filter.x[:3]) - np.linalg.norm(x_near[:3])) < 2.0
    assert len(tr.live()) == 2


def test_radar_result_keeps_the_single_fix_form():
    x = states(NEAR, 0.0)
    f, d = _fix_of(x), _doa_at(x)
    assert RadarResult("T1", 0.0, OWN, f, d).detections == [(f, d)]
    assert RadarResult("T1", 0.0, OWN, MISS).detections == []
    empty = RadarResult.of_dwell("T1", 0.0, OWN, [], MISS, range_window=(10.0, 20.0))
    assert empty.fix is MISS and empty.detections == [] and empty.range_window == (10.0, 20.0)


def _ranged_track(x0, t_end=1.0, dr=0.0):
    tr = Tracker()
    rng = np.random.default_rng(5)
    for k in range(int(t_end * 15) + 1):
        t = k / 15
        tr.process_camera(t, [det(states(x0, t), t, rng)], OWN)
    (track,) = tr.live()
    t = int(t_end * 15) / 15
    assert tr.process_radar(RadarResult(track.track_id, t, OWN, _fix_of(states(x0, t), dr),
                                        _doa_at(states(x0, t))))
    return tr, track, t


def test_a_fix_far_off_a_ranged_track_is_an_outlier_not_an_update():
    """The hovering drone 60 m beside the path: a fix 90 m off its 60 m track (DoA on the
    track) is rejected and starts nothing; a fix on the track is fused."""
    x0 = np.array([52.0, 30.0, 0.0, -1.0, 0.0, 0.0])  # 60 m, closing slowly
    tr, track, t = _ranged_track(x0)
    t2 = t + 0.5
    x = states(x0, t2)
    before = track.filter.x.copy()
    for dr in (90.0, 20.0):
        assert not tr.process_radar(RadarResult(track.track_id, t2, OWN, _fix_of(x, dr),
                                                _doa_at(x)))
    np.testing.assert_array_equal(track.filter.x, before)
    assert len(tr.live()) == 1 and track.radar_detections == 1
    assert tr.process_radar(RadarResult(track.track_id, t2, OWN, _fix_of(x, 0.2),
                                        _doa_at(x)))
    assert track.radar_detections == 2


def test_a_bank_gates_ranges_it_does_not_hold():
    """A bank spans only the ranges its components reach: with components at 300 and 700 m
    a fix at 3 km on its bearing is an outlier, one at 500 m collapses it."""
    st = TrackerSettings(init_ranges_m=(300.0, 700.0))
    tr = Tracker(st)
    x0 = np.array([500.0, 20.0, 0.0, 0.0, 0.0, 0.0])
    for k in range(8):
        tr.process_camera(k / 15, [det(states(x0, k / 15), k / 15)], OWN)
    (track,) = tr.live()
    t = 7 / 15
    x = states(x0, t)
    assert not tr.process_radar(RadarResult(track.track_id, t, OWN, _fix_of(x, 2500.0),
                                            _doa_at(x)))
    assert not track.filter.has_range and len(tr.live()) == 1
    assert tr.process_radar(RadarResult(track.track_id, t, OWN, _fix_of(x), _doa_at(x)))
    assert track.filter.has_range


def test_negative_information_stays_inside_the_searched_window():
    """A dwell that searched 0-500 m and saw nothing lowers the weights of the bank's
    components inside that window, never of those beyond it."""
    tr = Tracker(TrackerSettings(init_ranges_m=(300.0, 1500.0)),
                 miss_likelihood=lambda r: 0.1)
    x0 = np.array([900.0, 20.0, 0.0, 0.0, 0.0, 0.0])
    for k in range(8):
        tr.process_camera(k / 15, [det(states(x0, k / 15), k / 15)], OWN)
    (track,) = tr.live()
    w0 = track.filter.state.weights.copy()
    tr.process_radar(RadarResult(track.track_id, 0.5, OWN, MISS, range_window=(0.0, 500.0)))
    w1 = track.filter.state.weights
    ratio = (w1[0] / w1[1]) / (w0[0] / w0[1])
    assert ratio == pytest.approx(0.1)


def test_a_ranged_track_whose_dwells_keep_missing_is_acquired_afresh():
    """Three cued dwells in a row that bring nothing: the range is dropped (a bank along
    the bearing again, tentative, same id), and the scheduler acquires it."""
    x0 = np.array([600.0, 40.0, -20.0, -10.0, 0.0, 0.0])
    tr, track, t = _ranged_track(x0)
    assert track.status == "confirmed"
    for k in range(1, 4):
        tr.process_radar(RadarResult(track.track_id, t + k, OWN, MISS))
        tr.process_camera(t + k, [det(states(x0, t + k), t + k)], OWN)
    assert not track.filter.has_range and track.status == "tentative"
    assert tr.live() == [track]
    bearing = hx_bearing(track.filter.x, OWN)
    np.testing.assert_allclose(bearing, hx_bearing(states(x0, t + 3), OWN), atol=1e-3)
    pick = RadarScheduler(PROFILES["daa24"]).next(tr.live(), t + 3, lambda t: OWN)
    assert pick[0] is track and pick[1].range_window is None


@pytest.mark.parametrize("pd,drops_at", [(0.9, 3), (0.99, 3), (0.8, 5), (0.7, 6),
                                         (0.5, 6)])
def test_empty_dwells_drop_a_range_by_how_surely_they_should_have_seen_it(pd, drops_at):
    """Each miss adds ``-ln(1 - P_d)``; the range goes after at least three misses once the
    evidence is that of three at 0.9 (6.91), or at the sixth: P_d 0.9 and 0.99 three, 0.8
    five (4 x 1.61 < 6.91 < 5 x 1.61), 0.7 six (5 x 1.20 < 6.91), 0.5 the cap. The SNR asked
    is the fix's carried to the predicted range by ``-40 log10`` of the ratio."""
    x0 = np.array([600.0, 40.0, -20.0, 30.0, 0.0, 0.0])  # receding
    tr, track, t = _ranged_track(x0)
    asked = []

    def p_d(snr):
        asked.append(snr)
        return pd

    tr.detection_probability = p_d
    x = states(x0, t + 0.1)
    f = _fix_of(x)
    f.snr_db = 20.0
    assert tr.process_radar(RadarResult(track.track_id, t + 0.1, OWN, f, _doa_at(x)))
    r_fix = f.range
    for k in range(1, 8):
        tr.process_radar(RadarResult(track.track_id, t + 0.1 + k, OWN, MISS))
        if not track.filter.has_range:
            break
        tr.process_camera(t + 0.1 + k, [det(states(x0, t + 0.1 + k), t + 0.1 + k)], OWN)
    assert k == drops_at
    r_first = float(np.linalg.norm(states(x0, t + 1.1)[:3]))
    # the quadrature's last node is the mean SNR plus 3 nepers of RCS (13.03 dB)
    mean_first = max(asked[:384]) - 30 / math.log(10)
    assert mean_first == pytest.approx(20.0 - 40 * math.log10(r_first / r_fix), abs=0.05)


@pytest.mark.parametrize("mean_db", [10.0, 14.0, 20.0, 30.0])
def test_a_fluctuating_targets_detection_probability_is_the_swerling_1_closed_form(mean_db):
    """With the detection curve ``1 - exp(-10^((snr - 15) / 10))``, a Swerling 1 target
    (exponential RCS ``x``) of mean SNR ``S`` is detected with ``E[1 - exp(-c x)] =
    c / (1 + c)``, ``c = 10^((S - 15) / 10)``; a step at 15 dB gives ``exp(-1 / c)`` (within
    the grid's step)."""
    c = 10 ** ((mean_db - 15.0) / 10)
    got = fluctuating_pd(lambda snr: 1.0 - math.exp(-10 ** ((snr - 15.0) / 10)), mean_db)
    assert got == pytest.approx(c / (1 + c), abs=1e-6)
    step = fluctuating_pd(lambda snr: float(snr >= 15.0), mean_db)
    assert step == pytest.approx(math.exp(-1 / c), abs=1e-2)


def test_tracks_seen_apart_by_the_camera_never_merge():
    """Two ranged tracks inseparable in position and velocity merge (a duplicate), unless
    both took a detection of one camera frame (two intruders)."""
    from fusion import management

    x0 = np.array([600.0, 40.0, -20.0, -10.0, 0.0, 0.0])
    _, a, t = _ranged_track(x0)
    _, b, _ = _ranged_track(x0, dr=0.3)
    b.camera_frames.clear()
    b.camera_frames.append(t + 10.0)
    assert management.same_object(a, b, t, TrackerSettings().merge_gate_chi2)
    b.camera_frames.append(a.camera_frames[-1])
    assert not management.same_object(a, b, t, TrackerSettings().merge_gate_chi2)


def test_crossing_intruders_keep_their_ids_with_radar_fixes():
    """Two ranged intruders crossing in bearing at 800 and 900 m; the dwell cued at one
    returns the other's fix at the crossing (same DoA): range and rate send it to its own
    track, ids never swap, nothing merges."""
    a0 = np.array([800.0, -60.0, -20.0, 0.0, 6.0, 0.0])
    b0 = np.array([900.0, 68.0, -22.0, 0.0, -6.8, 0.0])  # bearings cross at t = 10 s
    tr = Tracker()
    rng = np.random.default_rng(7)
    owner = {}
    for k in range(300):
        t = k / 15
        xa, xb = states(a0, t), states(b0, t)
        tr.process_camera(t, [det(xa, t, rng), det(xb, t, rng)], OWN)
        if k % 15 == 0 and k:
            for track in tr.live():
                near_a = abs(hx_bearing(track.filter.x, OWN)[0] - hx_bearing(xa, OWN)[0]) < abs(
                    hx_bearing(track.filter.x, OWN)[0] - hx_bearing(xb, OWN)[0])
                if track.filter.has_range and 8.0 <= t <= 12.0:
                    near_a = not near_a  # at the crossing the other's echo wins the beam
                x = xa if near_a else xb
                tr.process_radar(RadarResult(track.track_id, t, OWN, _fix_of(x), _doa_at(x)))
        for track in tr.live():
            if track.filter.has_range:
                da = np.linalg.norm(track.filter.x[:3] - states(a0, track.filter.t)[:3])
                db = np.linalg.norm(track.filter.x[:3] - states(b0, track.filter.t)[:3])
                owner.setdefault(track.track_id, set()).add("a" if da < db else "b")
    assert len(tr.live()) == 2 and all(t.filter.has_range for t in tr.live())
    assert sorted(map(frozenset, owner.values())) == [{"a"}, {"b"}]


def test_a_vague_track_does_not_take_a_fix_the_track_it_points_at_refused():
    """Radar-only CPA of the demo: the VTOL's track refuses a fix 5 m and 7 m/s off (its
    DoA fits, its range and rate do not); a track coasting for seconds, vague enough that
    its gate takes any fix in a wide cone, must not take it instead."""
    tr = Tracker()
    x = np.array([120.0, 30.0, -5.0, -55.0, 0.0, 0.0])
    sharp = tr.start_from_fix(0.0, x[:3], np.eye(3) * 0.25)
    sharp.filter.state.xs[..., 3:6] = x[3:]
    sharp.filter.state.Ps[..., 3:6, 3:6] = np.eye(3) * 0.01
    sharp.filter.state._combine()
    vague = tr.start_from_fix(0.0, np.array([100.0, 250.0, 0.0]), np.eye(3) * 250.0**2)
    vague.filter.state.xs[..., 3] = 40.0  # moving apart from the VTOL: never one object
    vague.filter.state.Ps[..., 3:6, 3:6] = np.eye(3) * 4.0
    vague.filter.state._combine()
    bad = _fix_of(x, dr=-5.0, dv=7.0)
    from fusion.gating import RadarMeasurement, radar_gate

    m = RadarMeasurement.of(bad, _doa_at(x, daz=0.05), 0.5, 0.1, 0.03**2 * np.eye(2))
    assert all(g.passed for g in radar_gate(vague.filter, m, OWN, 0.0, 13.8, 13.8, 10.8))
    assert not radar_gate(sharp.filter, m, OWN, 0.0, 13.8, 13.8, 10.8)[1].passed
    assert not tr.process_radar(RadarResult(None, 0.0, OWN, bad, _doa_at(x, daz=0.05)))
    assert sharp.radar_detections == vague.radar_detections == 1 and len(tr.live()) == 2
    assert tr.process_radar(RadarResult(None, 0.0, OWN, _fix_of(x), _doa_at(x, daz=0.05)))
    assert sharp.radar_detections == 2


def test_the_ownship_position_error_enters_every_measurement_through_the_geometry():
    """fusion.ut.ownship_position_cov against the closed forms for a target 1 km ahead:
    sigma^2 along the range, nothing on the rate of a target closing along the line of
    sight, (sigma / r)^2 on each bearing axis; and the tracker hands the setting to every
    measurement's ownship state unless the state gives its own."""
    from fusion.models import BEARING, RANGE_RATE
    from fusion.ut import ownship_position_cov

    x = np.array([1000.0, 0.0, 0.0, -30.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    s = ownship_position_cov(x, RANGE_RATE, OWN, 2.0)
    np.testing.assert_allclose(s, np.diag([4.0, 0.0]), atol=1e-9)
    s = ownship_position_cov(x, BEARING, OWN, 2.0)
    np.testing.assert_allclose(s, (2.0 / 1000.0) ** 2 * np.eye(2), rtol=1e-4, atol=1e-14)
    tr = Tracker(TrackerSettings(ownship_position_sigma_m=1.5))
    assert tr._navigated(OWN).position_sigma_m == 1.5
    own = OwnshipState(0.0, np.zeros(3), np.zeros(3), np.eye(3), position_sigma_m=0.2)
    assert tr._navigated(own).position_sigma_m == 0.2
    with pytest.raises(ValueError, match="ownship_position_sigma_m"):
        TrackerSettings(ownship_position_sigma_m=-1.0)


def test_the_mountings_widen_the_gate_between_sensors_not_the_updates():
    """A DoA 0.5 deg off a camera track's bearing (the two brackets' misalignment), with
    the DoA's own errors tiny: the DoA gate takes it with the mounting biases (0.3 deg
    each, root sum square 0.42) and refuses it without; the camera's own floor carries the
    attitude's white noise only."""
    x = np.array([800.0, 0.0, -10.0, -20.0, 0.0, 0.0])
    taken = {}
    for mount_deg in (0.3, 0.0):
        st = TrackerSettings(doa_floor_rad=1e-3, attitude_sigma_rad=0.0,
                             camera_mounting_sigma_rad=math.radians(mount_deg),
                             radar_mounting_sigma_rad=math.radians(mount_deg))
        np.testing.assert_allclose(st.camera_floor, st.angle_floor_rad**2 * np.eye(2))
        tr = Tracker(st)
        for k in range(12):
            tr.process_camera(k / 15, [det(states(x, k / 15), k / 15)], OWN)
        (track,) = tr.live()
        t = 11 / 15
        xt = states(x, t)
        tr.process_radar(RadarResult(track.track_id, t, OWN, _fix_of(xt),
                                     _doa_at(xt, daz=math.radians(0.5), sigma=1e-3)))
        taken[mount_deg] = track.filter.has_range
    assert taken == {0.3: True, 0.0: False}


def test_a_range_borrowed_from_another_tracks_dwell_is_proven_by_the_tracks_own():
    """Busy-sky's head-on (docs/fusion.md, "Error model"): two bearing-only tracks 2.4 deg
    apart; the dwell cued at A returns A's range with a DoA nearer B, so B takes it. That
    range confirms nothing; an acquisition of B's that searched every range refutes
    nothing, but B's own dwell cued at its borrowed range finds B at its true range, which
    that range refuses: the borrowed range is dropped, the detection offered again, and B
    is ranged where it is and confirmed. With ``prove_borrowed_ranges`` off the
    borrowed range confirms B at once and B keeps refusing its own fixes."""
    xa = np.array([1400.0, 0.0, 0.0, -50.0, 0.0, 0.0])  # az 0
    xb = np.array([2300.0, 2300.0 * math.tan(math.radians(2.4)), 0.0, -75.0, 0.0, 0.0])
    for prove in (True, False):
        tr, a, b, t = _two_banks(xa, xb, settings=TrackerSettings(prove_borrowed_ranges=prove))
        x_a = states(xa, t)
        # A's range, its DoA 1.8 deg off A and 0.6 deg off B
        tr.process_radar(RadarResult(a.track_id, t, OWN, _fix_of(x_a),
                                     _doa_at(x_a, daz=math.radians(1.8))))
        assert b.filter.has_range and not a.filter.has_range
        assert b.status == ("tentative" if prove else "confirmed")
        t2 = t + 1.0
        for k in range(1, 16):  # the camera goes on seeing both
            tc = t + k / 15
            tr.process_camera(tc, [det(states(xa, tc), tc), det(states(xb, tc), tc)], OWN)
        x_b = states(xb, t2)
        # an acquisition of B's (every range searched) that returns B: refutes nothing
        tr.process_radar(RadarResult(b.track_id, t2, OWN, _fix_of(x_b), _doa_at(x_b)))
        assert b.filter.has_range and b.range_unproven == prove
        # a dwell cued at B's (borrowed) range that returns B
        r_b = float(np.linalg.norm(b.filter.predicted(t2)[0][:3]))
        tr.process_radar(RadarResult(b.track_id, t2, OWN, _fix_of(x_b), _doa_at(x_b),
                                     range_window=(r_b - 50.0, r_b + 50.0)))
        rng_b = float(np.linalg.norm(b.filter.x[:3]))
        if prove:
            assert abs(rng_b - float(np.linalg.norm(x_b[:3]))) < 5.0
            assert b.status == "confirmed" and not b.range_unproven
        else:
            assert abs(rng_b - float(np.linalg.norm(x_b[:3]))) > 500.0


def test_a_borrowed_range_is_not_proven_by_the_lenders_echo():
    """enc-1-0035: two bearing-only tracks 5 deg apart in elevation; A's dwell returns A's
    range with a DoA nearer B, so B borrows it. B's own dwell, cued at that range, finds A
    again (the wide beam holds both), its DoA now nearer A: that is A's echo, not B's, so
    it proves nothing; B's range goes and the fix goes to A. (Before, B's range was
    "proven" by it, and B was confirmed at A's range.)"""
    xa = np.array([2300.0, 0.0, 0.0, -80.0, 0.0, 0.0])
    xb = np.array([2600.0, 0.0, -2600.0 * math.tan(math.radians(5.0)), -75.0, 0.0, 0.0])
    tr, a, b, t = _two_banks(xa, xb, axis=1)
    x_a = states(xa, t)
    # A's range, its DoA 3.5 deg off A toward B (1.5 deg off B)
    tr.process_radar(RadarResult(a.track_id, t, OWN, _fix_of(x_a),
                                 _doa_at(x_a, d_el=math.radians(3.5), sigma=math.radians(3.0))))
    assert b.filter.has_range and b.range_unproven and not a.filter.has_range
    t2 = t + 1.0
    for k in range(1, 16):
        tc = t + k / 15
        tr.process_camera(tc, [det(states(xa, tc), tc), det(states(xb, tc), tc)], OWN)
    x_a = states(xa, t2)
    r_b = float(np.linalg.norm(b.filter.predicted(t2)[0][:3]))
    # B's own dwell at its borrowed range returns A, the DoA 0.5 deg off A
    tr.process_radar(RadarResult(b.track_id, t2, OWN, _fix_of(x_a),
                                 _doa_at(x_a, d_el=math.radians(0.5), sigma=math.radians(3.0)),
                                 range_window=(r_b - 100.0, r_b + 100.0)))
    assert not b.filter.has_range and b.status == "tentative"
    assert a.filter.has_range
    assert abs(float(np.linalg.norm(a.filter.x[:3])) - float(np.linalg.norm(x_a[:3]))) < 20.0


def test_a_bank_holds_the_ranges_bearings_cannot_exclude():
    """The bank's range gate holds each component's spread at ``bank_gate_range_frac`` of
    its range (fusion.gating): a component at 1000 m narrowed to 50 m by camera updates
    refuses a fix at 700 m on its own spread (d^2 = 36 > 10.8) and takes it at 40 %
    (d^2 = (300 / 400)^2, up to the fix's own variance)."""
    from fusion.gating import RadarMeasurement, radar_gate
    from fusion.imm import IMM
    from fusion.models import with_acceleration
    from fusion.track import RangeBank, TrackFilter

    st = TrackerSettings()
    x = np.array([[1000.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    p = np.diag([50.0**2, 1.0, 1.0, 4.0, 4.0, 4.0])[None]
    bank = RangeBank(IMM(*with_acceleration(x, p, 0.5), **st.imm_kwargs), np.ones(1))
    flt = TrackFilter(bank, 0.0)
    z = np.array([700.0, 0.0])
    m = RadarMeasurement(z, np.diag([0.3**2, 0.05**2]), np.zeros(2), 1e-4 * np.eye(2))
    d2 = {}
    for frac in (0.0, 0.4):
        _, g = radar_gate(flt, m, OWN, 0.0, 13.8, 13.8, 10.8, bank_range_frac=frac)
        d2[frac] = (g.d2, g.passed)
    assert d2[0.0][0] == pytest.approx(36.0, rel=0.01) and not d2[0.0][1]
    assert d2[0.4][0] == pytest.approx((300.0 / 400.0) ** 2, rel=0.01) and d2[0.4][1]
    with pytest.raises(ValueError, match="bank_gate_range_frac"):
        TrackerSettings(bank_gate_range_frac=-0.1)


def _through_a_gap(gap_s: float, coverage: bool, pitched: bool = True, **settings):
    """A confirmed track, then ``gap_s`` of frames with its target outside both sensors'
    coverage (``pitched``: the ownship pitched 40 deg away, the target covered again with it
    level; else the target's direction left the coverage with the ownship level), then 1 s
    of frames seeing it again: the tracker and every track id it held."""
    from frames import rotation_from_rpy, rpy_from_rotation

    x0 = np.array([600.0, 40.0, -20.0, -10.0, 0.0, 0.0])
    gone = [False]  # the target's direction out of coverage whatever the attitude

    def in_coverage(own, u):
        level = abs(rpy_from_rotation(own.ned_from_body)[1]) < math.radians(10)
        seen = level and not gone[0]
        return seen, seen

    tr = Tracker(TrackerSettings(**settings), in_image=lambda az, el: not gap[0],
                 in_coverage=in_coverage if coverage else None)
    gap = [False]
    tilted = replace(OWN, ned_from_body=rotation_from_rpy(0.0, math.radians(40.0), 0.0))
    ids = set()
    t = 0.0
    for k in range(15):
        t = k / 15
        tr.process_camera(t, [det(states(x0, t), t)], OWN)
    (track,) = tr.live()
    tr.process_radar(RadarResult(track.track_id, t, OWN, _fix_of(states(x0, t)),
                                 _doa_at(states(x0, t))))
    assert track.status == "confirmed"
    gap[0], gone[0] = True, not pitched
    n_gap = int(round(gap_s * 15))
    for k in range(15, 15 + n_gap):
        tr.process_camera(k / 15, [], tilted if pitched else OWN)
        ids |= {x.track_id for x in tr.live()}
    gap[0] = gone[0] = False
    for k in range(15 + n_gap, 30 + n_gap):
        t = k / 15
        tr.process_camera(t, [det(states(x0, t), t)], OWN)
        ids |= {x.track_id for x in tr.live()}
    return tr, track, ids


def test_a_track_coasts_through_a_gap_in_coverage_and_keeps_its_id():
    """Issue 17 (the autopilot saw new ICAO addresses after braking): 8 s with the target
    outside every sensor's coverage, longer than ``delete_after_s`` (5 s), the ownship
    pitched away. With the sensors' coverage known the track coasts through the gap and
    takes the detections after it; without, it is deleted during the gap and a new id takes
    them. A gap longer than ``coverage_coast_s`` deletes it too, and so does a gap the
    ownship's attitude does not explain (out of coverage with the ownship level: the
    campaign's tracks whose predictions wandered out of the field of view were kept and
    reported far from every intruder)."""
    tr, track, ids = _through_a_gap(8.0, coverage=True)
    assert ids == {track.track_id} and track.status == "confirmed"
    assert track.hidden_s == 0.0  # reset by the update after the gap
    tr, track, ids = _through_a_gap(8.0, coverage=False)
    assert track.status == "deleted" and len(ids) == 2
    tr, track, ids = _through_a_gap(8.0, coverage=True, pitched=False)
    assert track.status == "deleted" and len(ids) == 2
    tr, track, ids = _through_a_gap(4.0, coverage=True, coverage_coast_s=3.0)
    assert track.status == "deleted" and len(ids) == 2
