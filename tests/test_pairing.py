"""Two ranged tracks in one beam holding each other's ranges: the size-echo pairing test
(fusion.pairing) and the tracker's swap (fusion.tracker ``_repair_pairings``)."""

import math

import numpy as np
import pytest
from tracker_fixtures import doa_of, fix_of

from fusion import RadarResult, Tracker, TrackerSettings
from fusion.association import DwellCosts, drop_outliers
from fusion.models import OwnshipState, hx_bearing, hx_range_rate
from fusion.pairing import (
    MIN_RANGE_FRAC,
    PairingSettings,
    SizeEchoPrior,
    echo_cost,
    exchange_verdict,
    pairing_misfits,
    residual_db,
    should_swap,
)
from fusion.tracker import SIZE_MEMORY, SNR_MEMORY
from radar import PROFILES
from sim.encounters import KINDS, EncounterSettings
from vision import CameraDetection

OWN = OwnshipState(0.0, np.zeros(3), np.zeros(3), np.eye(3))
COV = np.eye(2) * (3.6e-4) ** 2
FOCAL_PX = 3000.0
#: SNR (linear) of a 1 m^2 target at 1 km: 20 dB for a 5 m^2 aircraft at 2 km
SNR_1M2_AT_KM = 320.0


def _kind_draws(n_total=200_000, seed=0):
    """RCS (dB) and span (20 log10 m) drawn as the encounter generator draws them."""
    rng = np.random.default_rng(seed)
    rcs, span = [], []
    for name, w in EncounterSettings().kind_weights.items():
        k, n = KINDS[name], int(w * n_total)
        rcs.append(10 * rng.uniform(*np.log10(k.rcs_m2), n))
        span.append(20 * np.log10(rng.uniform(*k.span_m, n)))
    return np.concatenate(rcs), np.concatenate(span)


def test_the_models_slope_and_spread_are_the_fit_over_the_encounter_kinds():
    """The defaults are the module docstring's least-squares fit (slope 0.73, offset
    -6.9 dB, spread 2.6 dB; 4.3 dB at slope 1) and ``sigma_db`` adds the measurements'
    errors it lists, each measured here: a Swerling 1 SNR's moving mean over
    ``SNR_MEMORY`` fixes, 1.6 dB, the camera's whole-pixel box (15 % log-normal,
    vision.detector) over ``SIZE_MEMORY`` frames, at most 1.2 dB at 1.2 px;
    ``echo_sigma_db`` adds to one fix's the SNR estimate's 1.5 dB and daa24's two-way
    element pattern loss at 30 deg."""
    rcs, span = _kind_draws()
    slope, offset = np.polyfit(span, rcs, 1)
    spread = float(np.std(rcs - (offset + slope * span)))
    st = PairingSettings()
    assert st.rcs_span_slope == pytest.approx(slope, abs=0.01)
    assert st.rcs_span_offset_db == pytest.approx(offset, abs=0.1)
    assert spread == pytest.approx(2.6, abs=0.1)
    assert float(np.std(rcs - span)) == pytest.approx(4.3, abs=0.1)
    rng = np.random.default_rng(1)
    m, means = 1.0, []
    for x in rng.exponential(size=40_000):
        m += (x - m) / SNR_MEMORY
        means.append(m)
    echo_db = float(np.std(10 * np.log10(means[100:])))
    assert echo_db == pytest.approx(1.6, abs=0.1)
    worst = 0.0
    for size in (1.2, 1.5, 2.0, 5.0, 20.0):
        box = np.maximum(1.0, np.rint(size * np.exp(0.15 * rng.standard_normal(20_000))))
        m, errs = 20 * math.log10(box[0]), []
        for d in 20 * np.log10(box):
            m += (d - m) / SIZE_MEMORY
            errs.append(m - 20 * math.log10(size))
        worst = max(worst, float(np.sqrt(np.mean(np.square(errs[100:])))))
    assert worst == pytest.approx(1.2, abs=0.1)
    assert st.sigma_db == pytest.approx(math.sqrt(spread**2 + echo_db**2 + 1.0 + worst**2),
                                        abs=0.15)
    one_fix_db = float(np.std(10 * np.log10(rng.exponential(size=200_000))))
    assert one_fix_db == pytest.approx(5.57, abs=0.05)  # pi / sqrt(6) nepers, in dB
    assert st.fix_sigma_db == pytest.approx(
        math.sqrt(spread**2 + one_fix_db**2 + 1.0 + worst**2), abs=0.15)
    pattern = PROFILES["daa24"].element_gain(np.array([math.cos(math.radians(30.0)),
                                                      math.sin(math.radians(30.0)), 0.0]))
    two_way_db = -10 * math.log10(float(pattern) ** 2)
    assert two_way_db == pytest.approx(2.5, abs=0.05)
    assert st.echo_sigma_db == pytest.approx(math.sqrt(st.fix_sigma_db**2 + 1.5**2
                                                       + two_way_db**2), abs=0.1)


def test_the_misfits_are_those_of_the_physical_spans_and_rcs():
    """Equivalent formulation: spans ``L = s r / f`` and RCS ``snr_at_km / K`` with any
    focal length ``f`` and radar constant ``K``, residuals ``10 log RCS - b 20 log L``;
    their differences under each pairing are :func:`pairing_misfits`."""
    rng = np.random.default_rng(2)
    for _ in range(50):
        size_px, snr_at_km, r = rng.uniform(1, 30, 2), rng.uniform(1, 1e4, 2), rng.uniform(
            100, 3000, 2)
        f, k, b = rng.uniform(500, 5000), rng.uniform(10, 1000), rng.uniform(0.5, 1.0)

        def e(track, echo, size_px=size_px, snr_at_km=snr_at_km, r=r, f=f, k=k, b=b):
            span = size_px[track] * r[echo] / f
            return 10 * math.log10(snr_at_km[echo] / k) - b * 20 * math.log10(span)

        got = pairing_misfits(tuple(20 * np.log10(size_px)), tuple(10 * np.log10(snr_at_km)),
                              tuple(r), b)
        assert got == pytest.approx((e(0, 0) - e(1, 1), e(0, 1) - e(1, 0)), abs=1e-9)


def _kind_pairs(rng, n=6000):
    """Two intruders drawn from the encounter kinds at 200-2500 m (ranges at least
    ``MIN_RANGE_FRAC`` apart): whether one is a drone and the other not, their camera
    sizes (``20 log10`` px, with the 0.8 dB of a whole-pixel box averaged), their RCS
    (m^2) and ranges (m)."""
    names = list(KINDS)
    for _ in range(n):
        k1, k2 = rng.choice(names, 2)
        (rcs1, span1), (rcs2, span2) = [(10 ** rng.uniform(*np.log10(KINDS[k].rcs_m2)),
                                         rng.uniform(*KINDS[k].span_m)) for k in (k1, k2)]
        r1, r2 = rng.uniform(200, 2500, 2)
        if abs(r1 - r2) <= MIN_RANGE_FRAC * max(r1, r2):
            continue
        size = tuple(20 * math.log10(s * FOCAL_PX / r) + rng.normal(0, 0.8)
                     for s, r in ((span1, r1), (span2, r2)))
        yield ("drone" in k1) != ("drone" in k2), size, (rcs1, rcs2), (r1, r2)


def test_monte_carlo_wrong_pairings_of_a_drone_and_an_aircraft_are_repaired_and_right_ones_kept():
    """Pairs of intruders drawn from the encounter kinds at 200-2500 m, measured with the
    errors ``sigma_db`` allows for: a right pairing is swapped in under 0.5 % of draws (the
    model says 0.7 % at most, at the worst separation, fusion.pairing), a drone and an
    aircraft (VTOL, helicopter) holding each other's ranges are swapped back in over 85 %."""
    rng, st = np.random.default_rng(3), PairingSettings()
    counts = {"mixed": [0, 0, 0], "alike": [0, 0, 0]}
    for mixed, size, (rcs1, rcs2), (r1, r2) in _kind_pairs(rng):
        echo = tuple(10 * math.log10(x) + rng.normal(0, 1.9) for x in (rcs1, rcs2))
        c = counts["mixed" if mixed else "alike"]
        c[0] += 1
        c[1] += should_swap(size, echo, (r1, r2), st)
        c[2] += should_swap(size, echo[::-1], (r2, r1), st)
    for n, false_swaps, _ in counts.values():
        assert false_swaps / n < 0.005
    n, _, repaired = counts["mixed"]
    assert repaired / n > 0.85


def test_monte_carlo_exchanges_of_one_fix_repair_wrong_pairings_and_keep_right_ones():
    """As above, but the second track unranged and its echo one fix (a Swerling 1 draw, the
    SNR estimate's 1 dB on top): a ranged track holding its own echo and range is made to
    trade them for another's fix in under 1 % of draws (the model: 0.7 % at the worst
    separation; 0.6 % measured on the alike kinds), and a
    drone and an aircraft holding each other's are put right by 80 % of single fixes
    (each later dwell that brings the fix tries again). The other verdict, the fix the
    unranged track's: for a drone and an aircraft rightly paired in over 80 % of fixes, and
    for a holder whose own echo the fix is in under 1 %."""
    rng, st = np.random.default_rng(4), PairingSettings()
    counts = {"mixed": [0, 0, 0, 0, 0], "alike": [0, 0, 0, 0, 0]}
    for mixed, size, (rcs1, rcs2), (r1, r2) in _kind_pairs(rng):
        mean = tuple(10 * math.log10(x) + rng.normal(0, 1.9) for x in (rcs1, rcs2))
        one = tuple(10 * math.log10(x * rng.exponential()) + rng.normal(0, 1.0)
                    for x in (rcs1, rcs2))
        c = counts["mixed" if mixed else "alike"]
        right = exchange_verdict(size, (mean[0], one[1]), (r1, r2), st)
        wrong = exchange_verdict(size, (mean[1], one[0]), (r2, r1), st)
        c[0] += 1
        c[1] += right == 1  # a right holder made to give its range away
        c[2] += wrong == 1  # a wrong holder put right
        c[3] += right == -1  # the fix given to its own track
        c[4] += wrong == -1  # the holder's own echo given to the other
    for n, false_exchanges, _, _, false_gifts in counts.values():
        assert false_exchanges / n < 0.01
        assert false_gifts / n < 0.01
    n, _, repaired, given, _ = counts["mixed"]
    assert repaired / n > 0.8
    assert given / n > 0.8


def test_sizes_that_say_nothing_of_the_echoes_swap_nothing():
    """Every intruder with the scenario's default 2 m span, RCS 0.01 and 10 m^2: the
    likelihood ratio favours swapping a right pairing, but the swapped one fits no better
    than 3 sigma either, and neither is taken."""
    st = PairingSettings()
    r = (600.0, 1800.0)
    size = tuple(20 * math.log10(2.0 * FOCAL_PX / x) for x in r)
    echo = (10 * math.log10(0.01), 10 * math.log10(10.0))
    current, swapped = pairing_misfits(size, echo, r, st.rcs_span_slope)
    assert abs(swapped) < abs(current)
    assert not should_swap(size, echo, r, st)
    assert not should_swap(size, echo, (1000.0, 1050.0), st)  # ranges alike: nothing to swap


def _kinds_prior(**kwargs) -> SizeEchoPrior:
    """The absolute model's prior for this file's radar constant and focal length and the
    encounter kinds' spans, as sim.runner ``make_tracker`` builds it."""
    spans = tuple((w, *KINDS[k].span_m) for k, w in EncounterSettings().kind_weights.items())
    return SizeEchoPrior(10 * math.log10(SNR_1M2_AT_KM), FOCAL_PX, spans, **kwargs)


def test_the_span_prior_is_the_kinds_spans_blurred_with_the_others_floor():
    """Monte Carlo oracle: spans drawn from the kinds' intervals (uniform in each, kinds by
    weight) and, for ``other_share`` of the draws, log-uniform from half the least to twice
    the largest, ``ln L`` blurred by ``span_blur_ln``: the histogram's density against its
    value at 10 m is ``exp(-span_cost / 2)`` within 5 %; the cost is 0 at the peak and
    capped."""
    prior = _kinds_prior()
    rng = np.random.default_rng(6)
    n = 2_000_000
    names = list(EncounterSettings().kind_weights)
    w = np.array([EncounterSettings().kind_weights[k] for k in names])
    pick = rng.choice(len(names), n, p=w / w.sum())
    lo = np.array([KINDS[k].span_m[0] for k in names])[pick]
    hi = np.array([KINDS[k].span_m[1] for k in names])[pick]
    ln_span = np.log(rng.uniform(lo, hi)) + rng.normal(0, prior.span_blur_ln, n)
    other = rng.random(n) < prior.other_share
    ln_span[other] = rng.uniform(math.log(0.15), math.log(24.0), int(other.sum()))
    hist, edges = np.histogram(ln_span, bins=400, range=(math.log(0.1), math.log(40.0)))
    centre = (edges[:-1] + edges[1:]) / 2

    def model(span_m):
        size_db = 20 * math.log10(span_m * FOCAL_PX / 1000.0)
        return math.exp(-prior.span_cost(size_db, 1000.0, cap=100.0) / 2)

    ref = hist[np.argmin(abs(centre - math.log(10.0)))]
    for span_m in (0.3, 0.5, 1.0, 1.6, 3.0, 5.0, 9.0, 12.0, 16.0):
        got = hist[np.argmin(abs(centre - math.log(span_m)))] / ref
        assert got == pytest.approx(model(span_m) / model(10.0), rel=0.05), span_m
    costs = [prior.span_cost(20 * math.log10(x * FOCAL_PX / 1000.0), 1000.0, 3.0)
             for x in np.exp(np.linspace(math.log(0.05), math.log(60.0), 400))]
    assert min(costs) == pytest.approx(0.0, abs=0.01) and max(costs) == 9.0


def test_the_absolute_residual_is_the_physical_rcs_against_its_span():
    """Equivalent formulation: an object of RCS ``sigma`` and span ``L`` at range ``r``, its
    image ``L f / r`` px and its echo at 1 km ``K + 10 log10 sigma``, for any radar constant
    ``K`` and focal length ``f``: the residual less ``echo_offset_db`` is
    ``10 log10 sigma - a - b 20 log10 L``, and :func:`echo_cost` is its square over
    ``echo_sigma_db^2`` (capped) plus the span's cost."""
    rng, st = np.random.default_rng(7), PairingSettings()
    for _ in range(50):
        k_db, f = rng.uniform(10, 40), rng.uniform(500, 5000)
        rcs, span, r = 10 ** rng.uniform(-2, 1.3), rng.uniform(0.2, 15), rng.uniform(100, 3000)
        prior = SizeEchoPrior(k_db, f, ((1.0, 0.3, 12.0),), min_range_m=0.0)
        size_db, echo = 20 * math.log10(span * f / r), k_db + 10 * math.log10(rcs)
        e = (10 * math.log10(rcs) - st.rcs_span_offset_db
             - st.rcs_span_slope * 20 * math.log10(span))
        assert residual_db(size_db, echo, r, st.rcs_span_slope) - prior.echo_offset_db(st) == (
            pytest.approx(e, abs=1e-9))
        assert echo_cost(size_db, echo, r, prior, st) == pytest.approx(
            min((e / st.echo_sigma_db) ** 2, st.echo_cost_cap**2)
            + prior.span_cost(size_db, r, st.echo_cost_cap), abs=1e-9)


def test_monte_carlo_a_lone_track_with_two_echoes_in_its_beam_takes_its_own():
    """A lone camera track and two echoes whose DoAs both fit it (ground-acceptance seed
    19's first dwell): its own and another intruder's, drawn from the encounter kinds at
    200-2500 m, each one Swerling 1 fix with the SNR estimate's 1 dB. A bank's cost of a
    range holds ``2 ln r`` (its components' spreads grow with range: a log-uniform prior),
    which alone takes its own echo in half the draws; with :func:`echo_cost` added it takes
    its own in over 93 % of drone-and-aircraft draws and over 75 % of alike ones (the span
    its image would have at the other's range is the less likely)."""
    rng, st, prior = np.random.default_rng(5), PairingSettings(), _kinds_prior(min_range_m=0.0)
    counts = {"mixed": [0, 0, 0], "alike": [0, 0, 0]}
    for mixed, size, rcs, r in _kind_pairs(rng):
        echo = [10 * math.log10(SNR_1M2_AT_KM * x * rng.exponential()) + rng.normal(0, 1.0)
                for x in rcs]
        bank = [2 * math.log(x) for x in r]
        with_term = [b + echo_cost(size[0], e, x, prior, st)
                     for b, e, x in zip(bank, echo, r, strict=True)]
        c = counts["mixed" if mixed else "alike"]
        c[0] += 1
        c[1] += with_term[0] < with_term[1]
        c[2] += bank[0] < bank[1]
    for n, _, bank_only in counts.values():
        assert bank_only / n == pytest.approx(0.5, abs=0.04)
    assert counts["mixed"][1] / counts["mixed"][0] > 0.93
    assert counts["alike"][1] / counts["alike"][0] > 0.75


@pytest.mark.parametrize("kwargs", [{"focal_px": 0.0}, {"snr_1m2_at_km_db": math.inf},
                                    {"spans_m": ()}, {"spans_m": ((1.0, 2.0, 1.0),)},
                                    {"span_blur_ln": 0.0}, {"other_share": 1.0}])
def test_a_bad_size_echo_prior_is_refused_by_name(kwargs):
    args = {"snr_1m2_at_km_db": 25.0, "focal_px": 1920.0, "spans_m": ((1.0, 0.3, 1.2),)}
    with pytest.raises(ValueError, match="SizeEchoPrior"):
        SizeEchoPrior(**(args | kwargs))


@pytest.mark.parametrize("kwargs", [{"min_odds": 1.0}, {"z_accept": -1.0}, {"sigma_db": 0.0},
                                    {"rcs_span_slope": math.nan},
                                    {"rcs_span_offset_db": math.inf}, {"echo_sigma_db": -1.0},
                                    {"echo_cost_cap": 0.0}])
def test_bad_pairing_settings_are_refused_by_name(kwargs):
    with pytest.raises(ValueError, match="min_odds|z_accept|sigma_db|rcs_span_slope|"
                       "rcs_span_offset_db|echo_cost_cap"):
        PairingSettings(**kwargs)
    tracker_kwargs = {f"pairing_{k}": v for k, v in kwargs.items()}
    with pytest.raises(ValueError, match="pairing_"):
        TrackerSettings(**tracker_kwargs)
    with pytest.raises(ValueError, match="pairing_beam_rad"):
        TrackerSettings(pairing_beam_rad=-0.1)


# ---- the tracker's swap ----------------------------------------------------------------
AIRCRAFT = np.r_[1990.0, 0.0, 35.0, -60.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # 10 m, 5 m^2
DRONE = np.r_[600.0, 6.0, 15.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # 0.5 m, 0.1 m^2, 0.6 deg off


def _at(x, t):
    return np.r_[x[:3] + x[3:6] * t, x[3:]]


def _frame(tracker, t, sizes_m=(10.0, 0.5)):
    dets = []
    for x, span in zip((AIRCRAFT, DRONE), sizes_m, strict=True):
        xt = _at(x, t)
        az, el = hx_bearing(xt, OWN)
        size = span * FOCAL_PX / float(np.linalg.norm(xt[:3]))
        dets.append(CameraDetection(t, az, el, COV, 0.9, size, 0.0, 0.0))
    tracker.process_camera(t, dets, OWN)


def _echo(x, rcs_m2, t, doa_of_state):
    """The fix of ``x`` at ``t`` with its radar-equation SNR and the DoA of another
    state (the DoA's error as large as the separation)."""
    xt = _at(x, t)
    fix = fix_of(xt, OWN)
    fix.snr_db = 10 * math.log10(SNR_1M2_AT_KM * rcs_m2 / (fix.range / 1000.0) ** 4)
    return fix, doa_of(_at(doa_of_state, t), OWN)


def _camera_tracks(repair: bool):
    """A tracker (ideal installation) that has seen one second of camera frames of the
    aircraft and the drone; its tracks by name and the last frame's time."""
    st = TrackerSettings(attitude_sigma_rad=0.0, camera_mounting_sigma_rad=0.0,
                         radar_mounting_sigma_rad=0.0, ownship_position_sigma_m=0.0,
                         repair_pairings=repair)
    tracker = Tracker(st)
    for k in range(15):
        _frame(tracker, k / 15)
    t = 14 / 15
    by = {}
    for name, x in (("aircraft", AIRCRAFT), ("drone", DRONE)):
        az = hx_bearing(_at(x, t), OWN)[0]
        by[name] = min(tracker.live(), key=lambda tr: abs(hx_bearing(tr.filter.x, OWN)[0] - az))
    return tracker, by, t


def _two_tracks(repair: bool, wrong: bool):
    """Camera tracks of the aircraft and the drone, then one dwell cued at each: with
    ``wrong`` the aircraft's returns the drone's echo and the drone's the aircraft's, each
    with the DoA of the track it was cued at."""
    tracker, by, t = _camera_tracks(repair)
    assert by["aircraft"] is not by["drone"]
    echoes = {"aircraft": (AIRCRAFT, 5.0), "drone": (DRONE, 0.1)}
    for k, (name, other) in enumerate((("aircraft", "drone"), ("drone", "aircraft"))):
        tk = t + 0.5 * (k + 1)
        x, rcs = echoes[other if wrong else name]
        fix, doa = _echo(x, rcs, tk, echoes[name][0])
        tracker.process_radar(RadarResult(by[name].track_id, tk, OWN, fix, doa))
    return tracker, by, t + 1.0


def _range(tr, t):
    x, _ = tr.filter.predicted(max(t, tr.filter.t))
    return float(np.linalg.norm(x[:3]))


def test_two_tracks_holding_each_others_ranges_swap_them_and_keep_the_right_ones():
    """The aircraft's track ranged by the drone's echo and the drone's by the aircraft's
    (ground-acceptance seed 15's failure): without the repair they keep them; with it, the
    second fix swaps them, each then within a few metres of its own intruder's range and
    rate, and its own echoes join it from then on with no swap back."""
    tracker, by, t = _two_tracks(repair=False, wrong=True)
    r_air, r_drone = (float(np.linalg.norm(_at(x, t)[:3])) for x in (AIRCRAFT, DRONE))
    assert _range(by["aircraft"], t) == pytest.approx(r_drone, abs=20)
    assert _range(by["drone"], t) == pytest.approx(r_air, abs=20)

    tracker, by, t = _two_tracks(repair=True, wrong=True)
    for name, x in (("aircraft", AIRCRAFT), ("drone", DRONE)):
        xt = _at(x, t)
        pred, _ = by[name].filter.predicted(max(t, by[name].filter.t))
        r_true, v_true = hx_range_rate(xt, OWN)
        r_got, v_got = hx_range_rate(pred, OWN)
        assert r_got == pytest.approx(r_true, abs=5.0), name
        assert v_got == pytest.approx(v_true, abs=1.0), name
    for k in range(4):  # its own echoes from then on
        tk = t + 0.5 * k
        _frame(tracker, tk)
        for name, x, rcs in (("aircraft", AIRCRAFT, 5.0), ("drone", DRONE, 0.1)):
            before = by[name].radar_detections
            fix, doa = _echo(x, rcs, tk, x)
            assert tracker.process_radar(RadarResult(by[name].track_id, tk, OWN, fix, doa))
            assert by[name].radar_detections == before + 1
            assert _range(by[name], tk) == pytest.approx(float(np.linalg.norm(_at(x, tk)[:3])),
                                                         abs=5.0)


def test_a_right_pairing_is_never_swapped():
    tracker, by, t = _two_tracks(repair=True, wrong=False)
    for name, x in (("aircraft", AIRCRAFT), ("drone", DRONE)):
        assert _range(by[name], t) == pytest.approx(float(np.linalg.norm(_at(x, t)[:3])),
                                                    abs=5.0)


def _exchange_case(repair: bool, drone_ranged: bool = False):
    """Camera tracks of the aircraft and the drone; a dwell cued at the aircraft returns
    the drone's echo with the aircraft's DoA (its track takes the drone's range; with
    ``drone_ranged`` the drone's echo also at the drone's DoA, which the drone's track
    takes: both tracks on one echo), then
    one cued at the drone returns the aircraft's echo with the aircraft's DoA: the outlier
    rule refuses it to both (ground-acceptance seeds 19 and 15)."""
    tracker, by, t = _camera_tracks(repair)
    fix, doa = _echo(DRONE, 0.1, t + 0.5, AIRCRAFT)
    # with drone_ranged the dwell also sees the drone's echo at the drone's DoA
    others = (_echo(DRONE, 0.1, t + 0.5, DRONE),) if drone_ranged else ()
    tracker.process_radar(RadarResult(by["aircraft"].track_id, t + 0.5, OWN, fix, doa, others))
    assert by["aircraft"].filter.has_range
    assert by["drone"].filter.has_range == drone_ranged
    fix, doa = _echo(AIRCRAFT, 5.0, t + 1.0, AIRCRAFT)
    tracker.process_radar(RadarResult(by["drone"].track_id, t + 1.0, OWN, fix, doa))
    return by, t + 1.0


@pytest.mark.parametrize("drone_ranged", [False, True])
def test_a_refused_fix_is_exchanged_between_a_ranged_track_and_another_in_its_beam(drone_ranged):
    """Without the repair the aircraft's track keeps the drone's range (and the drone's
    stays unranged, or keeps the same range); with it, the aircraft's track takes its own
    echo and the drone's takes or keeps the range the aircraft's held, each within a few
    metres of its intruder."""
    by, t = _exchange_case(repair=False, drone_ranged=drone_ranged)
    assert _range(by["aircraft"], t) == pytest.approx(float(np.linalg.norm(_at(DRONE, t)[:3])),
                                                      abs=20)
    assert by["drone"].filter.has_range == drone_ranged
    by, t = _exchange_case(repair=True, drone_ranged=drone_ranged)
    assert by["aircraft"].filter.has_range and by["drone"].filter.has_range
    # the fix counts as the aircraft's own; a range keeps its proof: the aircraft's own
    # dwell bore out the range the drone takes, the drone's kept range was borrowed
    assert not by["aircraft"].range_unproven
    assert by["drone"].range_unproven == drone_ranged
    for name, x in (("aircraft", AIRCRAFT), ("drone", DRONE)):
        assert _range(by[name], t) == pytest.approx(float(np.linalg.norm(_at(x, t)[:3])),
                                                    abs=5.0), name


@pytest.mark.parametrize("repair", [False, True])
def test_a_refused_fix_goes_to_the_unranged_track_whose_image_fits_it(repair):
    """The drone's track ranged by its own echo; a dwell cued at the aircraft returns the
    aircraft's echo with the drone's DoA (ground-acceptance seed 22): the outlier rule
    refuses it to the drone's track and, without the repair, to the aircraft's as well;
    with it, the sizes and echoes say the fix is the aircraft's, whose track takes it."""
    tracker, by, t = _camera_tracks(repair)
    fix, doa = _echo(DRONE, 0.1, t + 0.5, DRONE)
    tracker.process_radar(RadarResult(by["drone"].track_id, t + 0.5, OWN, fix, doa))
    assert by["drone"].filter.has_range and not by["aircraft"].filter.has_range
    fix, doa = _echo(AIRCRAFT, 5.0, t + 1.0, DRONE)
    tracker.process_radar(RadarResult(by["aircraft"].track_id, t + 1.0, OWN, fix, doa))
    assert by["aircraft"].filter.has_range == repair
    if repair:
        assert not by["aircraft"].range_unproven
        for name, x in (("aircraft", AIRCRAFT), ("drone", DRONE)):
            assert _range(by[name], t + 1.0) == pytest.approx(
                float(np.linalg.norm(_at(x, t + 1.0)[:3])), abs=5.0), name


@pytest.mark.parametrize("weigh", [False, True])
def test_a_lone_track_takes_the_echo_its_image_predicts_of_two_in_its_beam(weigh):
    """Only the aircraft in the image; its first dwell returns the drone's echo with the
    aircraft's own DoA and the aircraft's echo with the drone's (ground-acceptance seed 19's
    first dwell): without the size-echo prior the bank takes the nearer, the drone's range;
    with it, the aircraft's own."""
    st = TrackerSettings(attitude_sigma_rad=0.0, camera_mounting_sigma_rad=0.0,
                         radar_mounting_sigma_rad=0.0, ownship_position_sigma_m=0.0)
    tracker = Tracker(st, size_echo=_kinds_prior() if weigh else None)
    for k in range(15):
        t = k / 15
        xt = _at(AIRCRAFT, t)
        az, el = hx_bearing(xt, OWN)
        size = 10.0 * FOCAL_PX / float(np.linalg.norm(xt[:3]))
        tracker.process_camera(t, [CameraDetection(t, az, el, COV, 0.9, size, 0.0, 0.0)], OWN)
    (tr,) = tracker.live()
    t = 1.5
    fix, doa = _echo(DRONE, 0.1, t, AIRCRAFT)
    other = _echo(AIRCRAFT, 5.0, t, DRONE)
    tracker.process_radar(RadarResult(tr.track_id, t, OWN, fix, doa, (other,)))
    want = AIRCRAFT if weigh else DRONE
    assert _range(tr, t) == pytest.approx(float(np.linalg.norm(_at(want, t)[:3])), abs=5.0)


def test_an_outlier_stands_only_where_its_doa_and_look_make_it_the_takers():
    """:func:`fusion.association.drop_outliers` on a hand-made dwell: detection 0 taken by
    track 0 (DoA cost 1.0), its DoA fitting track 1 better (DoA cost 0.0), which refused
    its range. Without looks, or with a look that says nothing of either track (inf), it is
    an outlier; it stands where the look favours track 0 by more than the DoA's 1.0 (the
    sum of the two ``-2 ln`` likelihoods). A track that took the DoA and the range (finite
    cost) is no refuser at all, and a refuser the taker's DoA fits better is no rival."""
    fits = np.array([[True], [True]])
    angle = np.array([[0.02], [0.01]])

    def dwell(cost, doa_cost):
        return DwellCosts(np.array(cost), fits, np.array(doa_cost), angle)

    refused = dwell([[3.0], [np.inf]], [[1.0], [0.0]])
    assert drop_outliers([(0, 0)], refused) == []
    for looks, kept in (([[np.inf], [9.0]], False), ([[4.0], [4.5]], False),
                        ([[4.0], [5.5]], True), ([[0.5], [np.inf]], False)):
        got = drop_outliers([(0, 0)], refused, np.array(looks))
        assert (got == [(0, 0)]) == kept, looks
    assert drop_outliers([(0, 0)], dwell([[3.0], [5.0]], [[1.0], [0.0]])) == [(0, 0)]
    assert drop_outliers([(0, 0)], dwell([[3.0], [np.inf]], [[0.0], [1.0]])) == [(0, 0)]


class _Flt:
    """A stand-in track filter: a constant-velocity state with covariance ``p`` (no bank)."""

    def __init__(self, x, p):
        self.x, self.p, self.state, self.has_range = np.asarray(x, float), p, None, True

    def predicted(self, t):
        return self.x, self.p


def test_a_vague_track_loses_the_doa_to_the_sharp_one_it_points_at():
    """The DoA cost is ``d^2 + ln det S``: a coasting track whose gate spans a wide cone
    explains a DoA worse than a sharp track near it, although its ``d^2`` is the smaller.
    Through :func:`fusion.association.radar_costs`: a sharp track (1 m, 0.01 rad at 100 m)
    and a vague one (30 m, 0.3 rad) on one bearing, a DoA 0.02 rad off both whose range is
    30 m off the sharp track's: the sharp one refuses the range, the vague one takes it,
    and the fix is dropped as the sharp one's outlier, as the closed form of the two
    Gaussian log-likelihoods says."""
    from types import SimpleNamespace

    from fusion.association import radar_costs
    from fusion.gating import RadarMeasurement

    x = [100.0, 0.0, 0.0, -5.0, 0.0, 0.0]
    tracks = [SimpleNamespace(filter=_Flt(x, np.diag([s**2] * 3 + [1.0] * 3)), sources=set())
              for s in (1.0, 30.0)]
    x_off = [130.0 * math.cos(0.02), 130.0 * math.sin(0.02), 0.0, -5.0, 0.0, 0.0]
    m = RadarMeasurement.of(fix_of(np.array(x_off), OWN), doa_of(np.array(x_off), OWN, 0.0,
                                                                 0.005),
                            0.5, 0.1, np.zeros((2, 2)))
    dwell = radar_costs(tracks, [m], OWN, 0.0, None, 13.8, 13.8, 10.8)
    assert dwell.doa_fits[:, 0].all()
    assert not np.isfinite(dwell.cost[0, 0]) and np.isfinite(dwell.cost[1, 0])
    # the closed form: bearing variances s^2 / r^2 plus the DoA's, per axis
    for k, sig in enumerate((1.0, 30.0)):
        var = (sig / 100.0) ** 2 + 0.005**2
        assert dwell.doa_cost[k, 0] == pytest.approx(0.02**2 / var + 2 * math.log(var),
                                                     rel=2e-2)
    assert dwell.doa_cost[1, 0] - dwell.doa_cost[0, 0] > 0
    assert drop_outliers([(1, 0)], dwell) == []


@pytest.mark.parametrize("weigh", [False, True])
def test_a_tracks_own_echo_with_its_neighbours_doa_stands_where_its_look_is_its_own(weigh):
    """The drone's track ranged by its own echo; a dwell cued at the aircraft returns the
    aircraft's echo with the drone's DoA (ground-acceptance seed 22, its head-on's own dwell
    at 6.9 s): the drone's track refuses its range and, without the size-echo prior (and
    no exchange), the aircraft's track may not take it; with the prior the echo's look is
    the aircraft's image's by far more than the odds, and it takes it at once."""
    tracker, by, t = _camera_tracks(repair=False)
    if weigh:
        tracker.size_echo = _kinds_prior()
    fix, doa = _echo(DRONE, 0.1, t + 0.5, DRONE)
    tracker.process_radar(RadarResult(by["drone"].track_id, t + 0.5, OWN, fix, doa))
    fix, doa = _echo(AIRCRAFT, 5.0, t + 1.0, DRONE)
    tracker.process_radar(RadarResult(by["aircraft"].track_id, t + 1.0, OWN, fix, doa))
    assert by["aircraft"].filter.has_range == weigh
    if weigh:
        assert _range(by["aircraft"], t + 1.0) == pytest.approx(
            float(np.linalg.norm(_at(AIRCRAFT, t + 1.0)[:3])), abs=5.0)


def test_the_size_echo_prior_says_nothing_nearer_than_its_minimum_range():
    """Nearer than ``min_range_m`` (the fixes' SNR below the link budget there, module
    docstring) a lone track's two echoes are weighed by the bank's cost alone: the
    lone-track case with the minimum range beyond both echoes (2500 m) goes to the nearer
    with or without the prior."""
    for weigh in (False, True):
        st = TrackerSettings(attitude_sigma_rad=0.0, camera_mounting_sigma_rad=0.0,
                             radar_mounting_sigma_rad=0.0, ownship_position_sigma_m=0.0)
        tracker = Tracker(st, size_echo=_kinds_prior(min_range_m=2500.0) if weigh else None)
        for k in range(15):
            xt = _at(AIRCRAFT, k / 15)
            az, el = hx_bearing(xt, OWN)
            size = 10.0 * FOCAL_PX / float(np.linalg.norm(xt[:3]))
            tracker.process_camera(k / 15, [CameraDetection(k / 15, az, el, COV, 0.9, size,
                                                            0.0, 0.0)], OWN)
        (tr,) = tracker.live()
        fix, doa = _echo(DRONE, 0.1, 1.5, AIRCRAFT)
        tracker.process_radar(RadarResult(tr.track_id, 1.5, OWN, fix, doa,
                                          (_echo(AIRCRAFT, 5.0, 1.5, DRONE),)))
        assert _range(tr, 1.5) == pytest.approx(float(np.linalg.norm(_at(DRONE, 1.5)[:3])),
                                                abs=5.0)
