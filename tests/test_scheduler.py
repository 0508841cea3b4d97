"""The radar scheduler: its bound on the acquisition wait, threat order, the caps on what
a cue asks, and acquisitions beside a beam-sharing neighbour (fusion.scheduler)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from tracker_fixtures import doa_of, fix_of

from fusion import RadarResult, RadarScheduler, SchedulerSettings, Tracker, TrackerSettings
from fusion.models import OwnshipState, hx_bearing
from fusion.scheduler import (
    GROUND_CLEARANCE_MPS,
    _los_rate,
    cued_los_rate,
    los_rate_square_std,
    manoeuvre_rates,
    range_kinematics,
    range_mass,
)
from radar import PROFILES
from vision import CameraDetection

OWN = OwnshipState(0.0, np.zeros(3), np.zeros(3), np.eye(3))
COV = np.eye(2) * (3.6e-4) ** 2
PROFILE = PROFILES["daa24"]


def _det(x, t):
    az, el = hx_bearing(x, OWN)
    return CameraDetection(t, az, el, COV, 0.9, 5.0, 0.0, 0.0)


def _fix(x):
    return fix_of(x, OWN)


def _doa(x):
    return doa_of(x, OWN)


def _at(x, t):
    return np.r_[x[:3] + x[3:6] * t, x[3:]]


def _tracker(states, ranged=(), frames=12):
    """A tracker holding a track per state (constant-velocity truth, 9-D rows at t = 0):
    camera frames at 15 Hz, then a fix for the states whose index is in ``ranged``.
    Returns the tracker and the track of each state (matched by bearing). The detections
    are unbiased and the ownship exact, so no pointing or navigation uncertainty is
    added."""
    tr = Tracker(TrackerSettings(attitude_sigma_rad=0.0, camera_mounting_sigma_rad=0.0,
                                radar_mounting_sigma_rad=0.0, ownship_position_sigma_m=0.0))
    for k in range(frames):
        tr.process_camera(k / 15, [_det(_at(x, k / 15), k / 15) for x in states], OWN)
    t = (frames - 1) / 15
    by_state = []
    for x in states:
        az = hx_bearing(_at(x, t), OWN)[0]
        by_state.append(min(tr.live(), key=lambda t: abs(hx_bearing(t.filter.x, OWN)[0] - az)))
    for i in ranged:
        x = _at(states[i], t)
        tr.process_radar(RadarResult(by_state[i].track_id, t, OWN, _fix(x), _doa(x)))
    return tr, by_state


def _state(rng, az_deg, el_deg=0.0, vel=(0.0, 0.0, 0.0)):
    u = np.array([math.cos(math.radians(el_deg)) * math.cos(math.radians(az_deg)),
                  math.cos(math.radians(el_deg)) * math.sin(math.radians(az_deg)),
                  -math.sin(math.radians(el_deg))])
    return np.r_[rng * u, vel, 0.0, 0.0, 0.0]


def test_every_intruder_in_view_gets_its_acquisition_within_the_bound():
    """Five bearing-only intruders appear at once beside five ranged ones whose windows
    keep them due (no fix ever arrives); every acquisition fails. Each unranged track still
    gets its first dwell within T (1 + ceil(N / share)) and every ranged one a dwell every
    revisit_max + T (1 + ceil(R / (1 - share))): the module docstring's bounds. Without the
    share (acquisitions first, as before), the ranged tracks starve."""
    states = [_state(600 + 150 * k, -30 + 6 * k, 2 * k - 5) for k in range(10)]
    tracker, tracks = _tracker(states, ranged=range(5, 10))
    unranged = [t for t in tracks[:5]]
    ranged = [t for t in tracks[5:]]
    assert all(not t.filter.has_range for t in unranged) and all(
        t.filter.has_range for t in ranged)
    for share in (0.5, 0.25):
        st = SchedulerSettings(acquisition_share=share)
        sch = RadarScheduler(PROFILE, st)
        t_d = PROFILE.dwell_time
        first, dwells = {}, {t.track_id: [] for t in ranged}
        t0 = 1.0
        for _ in range(60):
            pick = sch.next(tracker.live(), t0, lambda t: OWN)
            assert pick is not None
            tid = pick[0].track_id
            if pick[0] in unranged:
                first.setdefault(tid, t0)
            else:
                dwells[tid].append(t0)
            t0 += t_d
        n, r = len(unranged), len(ranged)
        assert len(first) == n
        assert max(first.values()) - 1.0 <= t_d * (1 + math.ceil(n / share)) + 1e-9
        bound = st.revisit_max_s + t_d * (1 + math.ceil(r / (1 - share)))
        for times in dwells.values():
            gaps = np.diff([1.0, *times])
            assert len(times) >= 3 and gaps.max() <= bound + 1e-9


def test_a_collision_course_is_acquired_first():
    """Two bearing-only tracks ready at once: the one on a constant bearing (line of sight
    rate 0) before one crossing at 0.05 rad/s."""
    crossing = _state(800, 20, vel=(0.0, 40.0, 0.0))
    collision = _state(800, -20, vel=(-30.0 * math.cos(math.radians(-20)),
                                      -30.0 * math.sin(math.radians(-20)), 0.0))
    tracker, (t_cross, t_coll) = _tracker([crossing, collision], frames=15)
    sch = RadarScheduler(PROFILE)
    pick = sch.next(tracker.live(), 1.0, lambda t: OWN)
    assert pick[0] is t_coll and pick[1].range_window is None
    assert sch.next(tracker.live(), 2.0, lambda t: OWN)[0] is t_cross


def test_cues_ask_only_what_the_radar_can_search():
    """A pass 66 m beside the path at 30 m/s: the acceleration window is centred on the
    geometric range acceleration ``(|v|^2 - rate^2) / r`` at the dwell's ``t_ref``; with the
    covariance inflated until the 4-sigma windows would be huge, the acceleration and rate
    half-widths stop at the caps. A pass whose geometric acceleration exceeds
    max_geometric_accel_mps2 (42 m at 50 m/s: 29 m/s^2) is not dwelt on."""
    st = SchedulerSettings()
    x = np.r_[100.0, 66.0, 0.0, -30.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    tracker, (track,) = _tracker([x], ranged=[0], frames=6)
    sch = RadarScheduler(PROFILE, st)
    tc = track.filter.t + sch.t_ref
    xt = _at(x, tc)
    rng = np.linalg.norm(xt[:3])
    rate = xt[:3] @ xt[3:6] / rng
    lo, hi = sch.cue_for(track, tc, OWN).accel_window
    assert (lo + hi) / 2 == pytest.approx((30.0**2 - rate**2) / rng, rel=0.05)
    assert (hi - lo) / 2 < st.max_accel_halfwidth_mps2
    track.filter.state.Ps = track.filter.state.Ps * 400.0  # 20 x the sigmas
    track.filter.state._combine()
    cue = sch.cue_for(track, tc, OWN)
    lo, hi = cue.accel_window
    assert (hi - lo) / 2 == pytest.approx(st.max_accel_halfwidth_mps2)
    assert (cue.rate_window[1] - cue.rate_window[0]) / 2 == pytest.approx(
        st.max_rate_halfwidth_mps)
    tracker = Tracker()
    track = tracker.start_from_fix(0.0, np.array([30.0, 30.0, 0.0]), np.eye(3))
    track.filter.state.xs[..., 3] = -50.0
    track.filter.state.Ps[..., 3:6, 3:6] = np.eye(3)
    track.filter.state._combine()
    assert sch.next(tracker.live(), 0.0, lambda t: OWN) is None
    track.filter.state.xs[..., 3] = -20.0  # 6 m/s^2: dwelt on
    track.filter.state._combine()
    assert sch.next(tracker.live(), 0.0, lambda t: OWN)[0] is track


def _beside_drone(miss_likelihood=None, drone_m=430.0):
    """A far intruder (1600 m) 4 deg from a ranged drone at ``drone_m``, and its
    acquisition cues: ``cues(n, after)`` takes the next ``n``, calling ``after(track, cue,
    t0)`` after each of them."""
    st = SchedulerSettings()
    far = _state(1600, 0.0, -0.4, vel=(-35.0, 0.0, 0.0))
    drone = _state(drone_m, 4.0, 0.3)
    tracker, (t_far, t_drone) = _tracker([far, drone], ranged=[1])
    tracker.miss_likelihood = miss_likelihood
    assert t_drone.filter.has_range and not t_far.filter.has_range
    sch = RadarScheduler(PROFILE, st)
    r_d = np.linalg.norm(drone[:3])
    sides = {"near": (0.0, r_d - st.exclusion_m), "far": (r_d + st.exclusion_m, PROFILE.max_range)}

    def cues(n, after=lambda *a: None):
        out, t0 = [], 1.0
        while len(out) < n:
            track, cue = sch.next(tracker.live(), t0, lambda t: OWN)
            if track is t_far:
                out.append(cue)
                after(track, cue, t0)
            t0 += st.acquisition_retry_s  # ready again
        return out

    def side(cue):
        (name,) = [k for k, w in sides.items() if cue.range_window == pytest.approx(w, abs=1.0)]
        return name

    return st, tracker, t_far, sides, cues, side


def test_an_acquisition_beside_a_ranged_neighbour_searches_beside_its_range():
    """The far intruder's acquisition beam searches beside the drone's range: beyond it,
    where its bank holds the more probability, but not more than ``max_same_side`` tries
    running (here no dwell re-weights the bank, so only that rule turns it); even tries
    search for a manoeuvre; the drone's bearing is inside the beam, so it is not a null."""
    st, tracker, t_far, sides, cues, side = _beside_drone()
    w, xs, _ = t_far.filter.components(t_far.filter.t)
    mass = {k: range_mass(w, xs, OWN, *win) for k, win in sides.items()}
    assert mass["far"] > mass["near"]
    got = cues(6)
    assert [side(c) for c in got] == ["far", "far", "near", "far", "far", "near"]
    assert [c.accel_max for c in got] == [0.0, st.acquisition_accel_mps2] * 3
    assert all(c.nulls == () for c in got)


def test_a_side_searched_in_vain_gives_way_to_the_likelier_one():
    """With the tracker weighing empty dwells (a 5 % chance of missing a target where the
    dwell searched), one empty dwell beyond a drone at 1000 m leaves the bank's components
    there less weight than those short of it (``range_mass``: the weights of the
    components whose range is in the window), and the next try searches short of it: the
    side follows the evidence, not a fixed alternation (which searched beyond it twice)."""
    st, tracker, t_far, sides, cues, side = _beside_drone(lambda r: 0.05, drone_m=1000.0)
    masses = []

    def nothing(track, cue, t0):
        w, xs, _ = track.filter.components(track.filter.t)
        masses.append({k: range_mass(w, xs, OWN, *win) for k, win in sides.items()})
        tracker.process_radar(RadarResult(track.track_id, t0 + 0.5, OWN,
                                          SimpleNamespace(detected=False),
                                          range_window=cue.range_window))

    got = cues(2, nothing)
    assert [side(c) for c in got] == ["far", "near"]
    assert masses[0]["far"] > masses[0]["near"] > masses[1]["far"]
    assert masses[1]["near"] > masses[1]["far"]
    w, xs, _ = t_far.filter.components(t_far.filter.t)
    rng = np.linalg.norm(xs[:, :3], axis=1)
    lo, hi = sides["near"]
    assert range_mass(w, xs, OWN, lo, hi) == pytest.approx(
        sum(wi for wi, r in zip(w / w.sum(), rng, strict=True) if lo <= r <= hi))


def test_settings_keep_the_bound_meaningful():
    with pytest.raises(ValueError, match="acquisition_share"):
        SchedulerSettings(acquisition_share=1.0)
    with pytest.raises(ValueError, match="threat_lead_s"):
        SchedulerSettings(acquisition_retry_s=1.0, threat_lead_s=1.5)


@pytest.mark.slow
@pytest.mark.parametrize("accel", [5.0, 10.0, 18.0])
def test_a_close_pass_cue_returns_the_right_range_or_nothing(accel):
    """Signal level: a tracked intruder passing 40 m beside at 50 m/s, at the range where
    its geometric acceleration v^2 d^2 / r^3 is ``accel``. The scheduler's (capped) cue on
    a synthesised daa24 cube gives the true range at t_ref (and its rate within the bias
    of the range jerk the radar's dwell model leaves out, fusion.gating.range_rate_cov),
    or no fix; at 5 and 10 m/s^2 it must find it."""
    import math

    from radar import estimate_range
    from sim import link_budget
    from sim.cube import CubeSynthesizer, Target

    v, d = 50.0, 40.0
    r = (v**2 * d**2 / accel) ** (1 / 3)
    x = math.sqrt(r**2 - d**2)
    sch = RadarScheduler(PROFILE)
    t_ref = sch.t_ref
    p0 = np.array([x + v * t_ref, d, 0.0])  # at t_ref the target is at (x, d)
    vel = np.array([-v, 0.0, 0.0])
    tracker = Tracker()
    track = tracker.start_from_fix(t_ref, np.array([x, d, 0.0]), np.eye(3) * 0.25)
    track.filter.state.xs[..., 3:6] = vel
    track.filter.state.Ps[..., 3:6, 3:6] = np.eye(3) * 0.04
    track.filter.state._combine()
    cue = sch.cue_for(track, t_ref, OWN)
    assert abs(sum(cue.accel_window) / 2 - accel) < 0.05 * accel
    amp = math.sqrt(float(link_budget.per_sample_snr(PROFILE, r, 1.0)))
    cube = CubeSynthesizer(PROFILE).synthesize([Target.cartesian(p0, vel, np.zeros(3),
                                                                 amplitude=amp)], seed=3)
    fix = estimate_range(cube, PROFILE, cue)
    rate = -v * x / r
    jerk = -3 * rate * accel / r
    if fix.detected:
        assert abs(fix.range - r) < 1.0
        assert abs(fix.range_rate - rate) < 0.1 + 2 * jerk * (2 * fix.t_ref) ** 2 / 40
    assert fix.detected or accel > 15.0


def test_an_acquisition_searches_the_rates_an_intruder_can_have_from_the_moving_ownship():
    """The acquisition cue's rate window is a stationary object's range rate on its line of
    sight, ``-u . v_own``, +- ``intruder_speed_max_mps``: a 43 m/s ownship meeting a 75 m/s
    aircraft head-on sees it close at 118 m/s, outside the profile's symmetric +-80."""
    st = SchedulerSettings()
    x = _state(2000, 30.0, -2.0)
    tracker, (track,) = _tracker([x])
    assert not track.filter.has_range
    own = OwnshipState(0.0, np.zeros(3), np.array([43.0, 0.0, 0.0]), np.eye(3))
    cue = RadarScheduler(PROFILE, st).cue_for(track, 1.0, own)
    u = x[:3] / np.linalg.norm(x[:3])
    still = -43.0 * u[0]  # the ownship flies north; u's north part
    lo, hi = cue.rate_window
    assert 0.5 * (lo + hi) == pytest.approx(still, abs=0.5)
    assert 0.5 * (hi - lo) == pytest.approx(st.intruder_speed_max_mps)
    assert lo < -(43.0 + 75.0) * u[0] < hi and lo < -PROFILE.max_rate_mps


def test_manoeuvre_tries_search_beyond_the_grounds_rates_and_the_rest_in_turn():
    """From a 46 m/s ownship, the acquisition tries of a track without range: odd ones the
    constant-rate search over the whole window; even ones the acceleration search, every
    fourth over the rates of a target closing faster than any ground (below ``-(46 +
    GROUND_CLEARANCE_MPS)``), the others over the rest, so the two cover the window. A
    window the ground's edge does not cut (a hovering ownship's window centred on 0 is cut
    at -1 m/s; one wholly beyond it is not) is searched whole."""
    st = SchedulerSettings()
    x = _state(2000, -40.0, 3.0)
    tracker, (track,) = _tracker([x])
    own = OwnshipState(0.0, np.zeros(3), np.array([46.0, 0.0, 0.0]), np.eye(3))
    sch = RadarScheduler(PROFILE, st)
    full = sch.cue_for(track, 1.0, own).rate_window
    edge = -(46.0 + GROUND_CLEARANCE_MPS)
    assert full[0] < edge < full[1]
    got, t0 = [], 1.0
    while len(got) < 8:
        nxt = sch.next(tracker.live(), t0, lambda t: own)
        if nxt is not None:
            got.append(nxt[1])
        t0 += st.acquisition_retry_s
    assert [c.accel_max for c in got] == [0.0, st.acquisition_accel_mps2] * 4
    windows = [tuple(c.rate_window) for c in got]
    beyond, rest = (full[0], edge), (edge, full[1])
    assert np.allclose(windows, [full, beyond, full, rest] * 2, atol=0.5)
    assert manoeuvre_rates((-75.0, 75.0), 0.0, True) == (-75.0, -GROUND_CLEARANCE_MPS)
    assert manoeuvre_rates((-75.0, 75.0), 0.0, False) == (-GROUND_CLEARANCE_MPS, 75.0)
    assert manoeuvre_rates((-120.0, -60.0), 40.0, True) == (-120.0, -60.0)
    assert manoeuvre_rates((-20.0, 30.0), 40.0, False) == (-20.0, 30.0)


def _one(x, p):
    return np.ones(1), x[None], p[None]


def test_a_settled_states_cued_rate_is_its_line_of_sight_rate():
    """Closed form: 30 m/s across a 1000 m line of sight is 0.03 rad/s."""
    x = np.r_[1000.0, 0.0, 0.0, 0.0, 30.0, 0.0, 0.0, 0.0, 0.0]
    assert cued_los_rate(*_one(x, np.eye(9) * 1e-8), OWN, 2.0) == pytest.approx(0.03, rel=1e-6)


def test_the_cued_rate_removes_the_rate_the_uncertainty_adds():
    """``|w_bar|^2 - cued^2`` is ``tr S_w``: against a Monte Carlo of ``E|w(x)|^2 -
    |w(x_bar)|^2`` over the state's Gaussian, and (a mixture of two exact states) against
    the spread of their rates, a closed form."""
    x = np.r_[1000.0, 100.0, -50.0, 2.0, 30.0, -4.0, 0.0, 0.0, 0.0]
    p = np.diag([25.0, 25.0, 25.0, 4.0, 4.0, 4.0, 1.0, 1.0, 1.0])

    def w_of(s):
        return np.cross(s[..., :3], s[..., 3:6]) / np.sum(s[..., :3]**2, -1)[..., None]

    samples = np.random.default_rng(3).multivariate_normal(x, p, 200_000)
    mc = np.mean(np.sum(w_of(samples)**2, -1)) - np.sum(w_of(x)**2)
    trace = np.sum(w_of(x)**2) - cued_los_rate(*_one(x, p), OWN, 2.0)**2
    assert trace == pytest.approx(mc, rel=0.05)
    a, b = x.copy(), x.copy()
    a[3:6], b[3:6] = (0.0, 30.0, 0.0), (0.0, 10.0, 0.0)
    a[:3] = b[:3] = (1000.0, 0.0, 0.0)
    two = (np.array([0.5, 0.5]), np.stack([a, b]), np.stack([np.eye(9) * 1e-10] * 2))
    assert cued_los_rate(*two, OWN, 1.5) == pytest.approx(math.sqrt(0.02**2 - 0.01**2), rel=1e-5)
    assert cued_los_rate(*two, OWN, 2.5) == 0.0  # 0.02^2 <= 2.5^2 * 0.01^2: not significant


def test_a_young_tracks_rate_is_cued_only_when_its_bearings_show_it():
    """Monte Carlo over noisy bearings (0.36 mrad): a constant-bearing intruder's track four
    frames old is cued with no rate in all but about ``exp(-sigma_k^2)`` of the draws (the
    module's chi-square bound, 1.8 %), where the plug-in rate is never zero; a crossing one
    (0.03 rad/s), a second old, is cued its rate within 10 %."""
    st = SchedulerSettings()
    sched = RadarScheduler(PROFILE, st)
    rng = np.random.default_rng(11)

    def cue(x, frames, seed_rng):
        track = _young_track(x, frames, seed_rng)
        return track, sched.cue_for(track, frames / 15 + 0.5, OWN)

    x = _state(1500, 10.0, -3.0, vel=(-60.0 * math.cos(math.radians(10.0)),
                                      -60.0 * math.sin(math.radians(10.0)), 0.0))
    cued, plug = [], []
    for _ in range(200):
        track, c = cue(x, 4, rng)
        cued.append(c.los_rate)
        plug.append(_los_rate(track.filter.predicted(4 / 15 + 0.5)[0], OWN))
    assert np.mean(np.array(cued) > 0) <= 0.05
    assert min(plug) > 0
    crossing = _state(500, 0.0, 0.0, vel=(0.0, 15.0, 0.0))
    rates = [cue(crossing, 15, rng)[1].los_rate for _ in range(20)]
    assert np.median(rates) == pytest.approx(0.03 * (500 / math.hypot(500, 15 * 1.5))**2,
                                             rel=0.1)


def test_the_squared_rates_spread_is_the_gaussian_quadratic_forms():
    """``los_rate_square_std`` against a Monte Carlo of ``|w(x)|^2`` over the state's
    Gaussian (small enough for the first-order propagation), and for a mixture of two exact
    states (rates 0.03 and 0.01 rad/s about one axis, half each) the closed form of the
    Gaussian that matches its moments, mean 0.02 and variance 0.01^2: ``sqrt(4 * 0.02^2 *
    0.01^2 + 2 * 0.01^4)``, 6 % above the two points' own spread of ``|w|^2``, 0.0004."""
    x = np.r_[300.0, 40.0, -20.0, 2.0, 45.0, -4.0, 0.0, 0.0, 0.0]
    p = np.diag([4.0, 4.0, 4.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])

    def w_of(s):
        return np.cross(s[..., :3], s[..., 3:6]) / np.sum(s[..., :3]**2, -1)[..., None]

    samples = np.random.default_rng(5).multivariate_normal(x, p, 200_000)
    mc = np.std(np.sum(w_of(samples)**2, -1))
    assert los_rate_square_std(*_one(x, p), OWN) == pytest.approx(mc, rel=0.05)
    a, b = x.copy(), x.copy()
    a[:6], b[:6] = (1000.0, 0, 0, 0, 30.0, 0), (1000.0, 0, 0, 0, 10.0, 0)
    two = (np.array([0.5, 0.5]), np.stack([a, b]), np.stack([np.eye(9) * 1e-12] * 2))
    assert los_rate_square_std(*two, OWN) == pytest.approx(
        math.sqrt(4 * 0.02**2 * 0.01**2 + 2 * 0.01**4), rel=1e-3)


def _young_track(x, frames, rng):
    tr = Tracker(TrackerSettings(attitude_sigma_rad=0.0, camera_mounting_sigma_rad=0.0,
                                 radar_mounting_sigma_rad=0.0, ownship_position_sigma_m=0.0))
    for k in range(frames):
        az, el = hx_bearing(_at(x, k / 15), OWN) + rng.normal(0.0, 3.6e-4, 2)
        tr.process_camera(k / 15, [CameraDetection(k / 15, az, el, COV, 0.9, 5.0, 0.0, 0.0)],
                          OWN)
    (track,) = tr.live()
    return track


def test_a_fast_line_of_sight_waits_for_its_rate_then_is_searched_where_it_can_be():
    """Monte Carlo over noisy bearings: an intruder crossing 180 m away at 55 m/s (line of
    sight rate 0.3 rad/s, geometric acceleration ``rho w^2`` 15 m/s^2), its track 4-25
    frames old (enc-1-0005 at signal level: a cue of 0.25 rad/s for a true 0.31, searched
    without acceleration, brought a fix 25 m short). While its squared rate is too
    uncertain for the widest acquisition search, the track is not offered for acquisition
    (``next`` gives nothing); once it is, its cue's range window holds the truth (the
    bound ``|v_rel| / |w|``) and its acceleration window the truth's ``rho w^2``; 16 frames
    (1.1 s) are enough. A crossing at 1000 m (30 m/s) keeps the cheap search: no window,
    no acceleration."""
    st = SchedulerSettings()
    sched = RadarScheduler(PROFILE, st)
    rng = np.random.default_rng(17)
    x = _state(180.0, 20.0, vel=(-55.0 * math.sin(math.radians(20.0)),
                                 55.0 * math.cos(math.radians(20.0)), 0.0))
    searched = {}
    for frames in (4, 8, 12, 16, 20, 25):
        searched[frames] = 0
        for _ in range(10):
            t = frames / 15 + 0.5
            track = _young_track(x, frames, rng)
            pick = RadarScheduler(PROFILE, st).next([track], t - sched.t_ref, lambda _t: OWN)
            if pick is None:
                continue
            searched[frames] += 1
            cue = pick[1]
            r_true, accel_true = range_kinematics(_at(x, t), OWN)[[0, 2]]
            assert cue.los_rate > 0 and cue.range_window[0] == 0.0
            assert r_true <= cue.range_window[1]
            assert abs(r_true * cue.los_rate**2 - accel_true) <= cue.accel_max
            assert cue.accel_max <= st.acquisition_max_accel_mps2
    assert searched[4] == 0 and searched[16] >= 8 and searched[20] == searched[25] == 10
    far = _state(1000.0, 0.0, vel=(0.0, 30.0, 0.0))
    cue = sched.cue_for(_young_track(far, 15, rng), 1.5, OWN)
    assert cue.los_rate > 0 and cue.range_window is None and cue.accel_max == 0.0
