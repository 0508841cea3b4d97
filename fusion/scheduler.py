"""Which track the radar dwells on next, and the cue it gets (closing the papers' loop).

Papers 000/001 assume the camera hands the radar a bearing; they do not say which of
several intruders to look at, nor how a track's prediction should narrow the search. Here
the radar serves two queues, and neither starves the other:

* **Acquisition**: tracks without a range (new camera tracks that took at least
  ``acquisition_hits`` camera detections, however many frames missed them between: a
  faint drone detected in one frame of five must not wait for three hits among ten
  frames, docs/encounters.md; and ranged tracks whose range was dropped) inside the
  radar's field of view. They are served in order of when they became ready, each moved
  ahead by at most ``threat_lead_s`` for its threat (a nearly constant bearing, the line
  of sight rate below ``collision_los_rate_rps``, is a collision course), and one started
  from faint detections (``Track.started_by`` "chain", :mod:`fusion.initiation`) moved
  back by ``faint_lag_s``: the camera barely sees it, so it is small or far and its dwell
  less likely to bring a range than a clearly seen track's (busy-sky's 45 m pass
  waited behind a hovering drone's faint track and missed its deadline by 1.1 s). A
  failed acquisition is ready again ``acquisition_retry_s`` later (until then it is tried
  only when the radar has nothing else to do).
* **Tracking**: ranged tracks inside the field of view and the radar's range, each due
  ``revisit`` after its last dwell, ``revisit = revisit_max_s / threat / (1 + sigma /
  sigma_ref_m)`` clipped to ``[revisit_min_s, revisit_max_s]``, with threat ``1 +
  threat_tau_s / t_cpa`` for a closing intruder and ``sigma`` its position uncertainty;
  earliest due first.

While both queues hold a ready track, at least ``acquisition_share`` of the dwells go to
acquisition (a credit counter: with 0.5 they alternate); an idle queue leaves the radar to
the other, and with neither ready the radar refines whichever track is due soonest.

**The bound.** Let ``T`` be the dwell time, ``N`` the number of tracks waiting for
acquisition (the intruders in view without a range) and ``R`` the ranged ones. Because
``acquisition_retry_s > threat_lead_s``, a track tried after another became ready comes
back behind it (a faint one's lag included: ``acquisition_retry_s > threat_lead_s +
faint_lag_s``), so every other waiting track is served ahead of it at most once: a track
ready for acquisition gets its dwell within ``T (1 + ceil(N / acquisition_share))`` (the
dwell in progress, then at most ``N`` acquisitions among which the share's tracking dwells
fall). A due ranged track is revisited within ``T (1 + ceil(R / (1 -
acquisition_share)))``. With the defaults (``T`` 1.024 s of the daa24 preset, share 0.5)
five intruders in view wait at most 11.3 s for their first dwell in the worst case (all
appearing at once while ranged tracks are due), 6.1 s when nothing else is due.
``tests/test_scheduler.py`` checks both bounds on a busy sky. A track whose line of sight
turns faster than its bearings can tell (below, "A fast line of sight") is not ready until
they can, about a second of them at a close pass; its bound counts from then.

**The cue** is the prediction at the dwell's ``t_ref``: the bearing in the radar's mount
frame (the frame its profile's mounting is given in: the body frame of a body-fixed radar,
a stabilised one's level frame, :mod:`frames.mounting`; the ownship state handed to the
scheduler carries it, :attr:`fusion.models.OwnshipState.bearing_frame`), and windows of
``sigma_k`` sigma (the unscented transform of the track covariance) widened by the motion
over the dwell, ``|rate| T/2 + |accel| T^2/8`` for range and ``|accel| T/2`` for rate, plus
margins. The range acceleration predicted from the geometry and the track's own
acceleration, ``(|v_rel|^2 - rate^2) / range + u . a``, goes out as the centre of an
``accel_window``. What the radar is asked to search is capped (issue 15: a close pass's
cue must not ask for a search the radar cannot bound): the acceleration half-width at
``max_accel_halfwidth_mps2`` and the rate half-width at ``max_rate_halfwidth_mps``, and a
track whose geometric acceleration exceeds ``max_geometric_accel_mps2`` (within seconds of
a close pass) is not dwelt on (the radar's cost of such cues is measured in
docs/fusion.md). A beam-sharing target is handled twice: the cue puts nulls on the other
tracks' bearings (the radar ignores those within a beamwidth), and an acquisition whose
beam holds a ranged track within ``shared_beam_rad`` searches the range window beside it
(short of it or beyond it, ``exclusion_m`` clear of it), so a bright neighbour cannot win
every acquisition of a faint one. The side is where the track's range bank puts more of its
probability (:func:`range_mass`; the tracker re-weights a bank by the radar's chance of
having missed a target in a window searched in vain, so a side searched without result
loses weight, the classic rule of optimal search: look where the probability of detecting
is largest), but never one side more than ``max_same_side`` tries running, so both are
searched whatever the bank says. (It alternated in pairs, farther first: ground-acceptance
seed 17's head-on, missed once beyond a drone at 600 m by a Swerling fade, then had two
dwells spent short of the drone, where its bank held 3 % of its probability, and was
confirmed at 10.0 s.) The line of sight rate an acquisition cue carries is tested for
significance against its uncertainty first (:func:`cued_los_rate`). An acquisition cue asks for
no acceleration search (the cheap, sensitive search for a steady target) on odd tries and
for ``|accel| <= acquisition_accel_mps2`` on even ones: a target manoeuvring along the
line of sight (0.8 m/s^2 puts 16 rad of quadratic phase on a daa24 dwell) is missed by the
first and found by the second, at about twice its cost (docs/fusion.md).

**Manoeuvre tries.** The acceleration search over a whole acquisition window is the
radar's least sensitive: a grouped search's groups must be short enough that the window's
rates, less its centre, migrate under a range bin within a group, so +-75 m/s of window
leaves 8-chirp groups, 128 of them summed noncoherently (a 50 m/s window, 32-chirp groups).
And the ground, whose rates span +-(ownship speed) at every range, fills its candidate list.
enc-1-0004's VTOL (signal level: 2 km, -75 m/s past a 46 m/s ownship, 0.5 m/s^2, 18 dB
once found) stood at 1.5 times the noise in the whole window's search, the weakest of its
384 candidates, while the window's part below the ground's rates found it at once. So the
manoeuvre tries alternate between the part of the window beyond the fastest ground's rate
(``-(speed + GROUND_CLEARANCE_MPS)``: the fast closers, head-on encounters' threat) and the
rest (:func:`manoeuvre_rates`); the two cover the window every four tries.

**A fast line of sight.** The radar removes ``rho los_rate^2`` bin by bin, and a dwell
tolerates about ``lambda / T^2`` = 0.012 m/s^2 of acceleration error, so a close pass's
acquisition is only as good as its rate: the squared rate's uncertainty
(:func:`los_rate_square_std`, ``sigma_k`` of it as ``h``) leaves ``rho h`` of acceleration
unknown at range ``rho``. A mismatched strong echo is not missed but spreads into ghosts:
enc-1-0005 (signal level, a VTOL passing 174 m away at 58 m/s, ``rho w^2`` 16.5 m/s^2) was
cued 0.25 rad/s for a true 0.31 from 0.3 s of bearings, and the dwell reported the echo
25 m short at a rate 46 m/s off (a fold ghost, range std 0.1 m); the next, cued well but
searched to +-8 m/s^2, reported it 3 m off beside ghosts 50-70 m short. Where ``rho h``
at the bank's mean range exceeds ``acquisition_accel_mps2`` (the tries' own windows do not
cover it, and a coherent search, mismatched by a quarter of that at one sigma, twenty
times its tolerance, loses its gain), every try searches the range window out to the
farthest range a target turning the line of sight that fast can be at, ``|v_rel| /
sqrt(los_rate^2 - h)`` with ``|v_rel|`` the fastest intruder plus the ownship's speed
(``|rel x v_rel| <= rho |v_rel|``; the profile's range where ``los_rate^2 <= h``), with
the acceleration half-width ``rho h`` there, at most ``acquisition_max_accel_mps2``. A track
for which even ``los_rate_sigma_k`` sigma (the significance test's) of ``rho h`` exceeds
the cap waits out of the acquisition queue until its bearings tell its rate (an intruder
crossing 180 m away at 55 m/s: 12-16 camera frames, 0.8-1.1 s at 15 Hz,
``tests/test_scheduler.py``; with ``sigma_k`` sigma, 16-20). Derived here; the papers cue
with a known rate.

**The platform.** Every cue carries the platform's motion (CONTRACT.md 3): the ownship's
velocity rotated into the radar frame by its mount frame and the radar's configured mounting,
and its height above the ground, ``ground_down_m - d`` for the ownship's NED down ``d``
when the ground's level is known (``ground_down_m``: the scenario's ``[world]
ground_alt_m`` in the NED frame, :meth:`sim.scenario.World.ground_down_m`), else None.
Both come from the ownship state the navigation gives (live: ``GLOBAL_POSITION_INT``'s
AMSL altitude and NED velocity and ``ATTITUDE``, through :mod:`daa.ownship`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from frames import az_el_from_direction, direction_from_az_el
from fusion import ut
from fusion.models import ACC, POS, VEL, OwnshipState
from fusion.track import Track
from fusion.ut import repair
from radar import Cue, RadarProfile
from radar.dwell import Geometry

#: Smallest range (m) the kinematics divide by.
_MIN_RANGE_M = 1e-3
#: How far (m/s) beyond the fastest ground's range rate (the ownship's speed) a manoeuvre
#: try's ground-free part of the rate window begins: the ground check's ridge tolerance
#: (:class:`radar.clutter.GroundCheck`)
GROUND_CLEARANCE_MPS = 1.0


def _los_kinematics(xs: np.ndarray, own: OwnshipState):
    """For states ``xs`` (n, 9), NED: the relative positions and velocities (n, 3), the
    squared ranges (n,) and the line of sight's angular rate vectors ``w = rel x v_rel /
    |rel|^2`` (n, 3; rad/s)."""
    rel = xs[:, POS] - own.position_ned_m
    vrel = xs[:, VEL] - own.velocity_ned_mps
    rho2 = np.maximum(np.einsum("ni,ni->n", rel, rel), _MIN_RANGE_M)
    return rel, vrel, rho2, np.cross(rel, vrel) / rho2[:, None]


def _los_rate(x: np.ndarray, own: OwnshipState) -> float:
    """The line of sight's angular rate (rad/s) to state ``x``: ``|rel x v_rel| / |rel|^2``."""
    return float(np.linalg.norm(_los_kinematics(x[None, :], own)[3][0]))


def _skew(a: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` matrices ``[a]x`` with ``[a]x b = a x b``."""
    z = np.zeros(a.shape[:-1])
    x, y, w = a[..., 0], a[..., 1], a[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1),
                     np.stack([-y, x, z], -1)], -2)


def manoeuvre_rates(rates: tuple[float, float], speed_mps: float,
                    beyond_ground: bool) -> tuple[float, float]:
    """A manoeuvre try's part of the acquisition rate window ``rates`` (m/s) from an ownship
    at ``speed_mps`` (module docstring, "Manoeuvre tries"): with ``beyond_ground`` the rates
    of a target closing faster than any ground, below ``-(speed + GROUND_CLEARANCE_MPS)``,
    else the rest; the whole window where either part would be empty."""
    lo, hi = rates
    edge = -(speed_mps + GROUND_CLEARANCE_MPS)
    if not lo < edge < hi:
        return rates
    return (lo, edge) if beyond_ground else (edge, hi)


def los_rate_moments(weights: np.ndarray, xs: np.ndarray, ps: np.ndarray,
                     own: OwnshipState) -> tuple[np.ndarray, np.ndarray]:
    """The mean ``w_bar`` (3,) and covariance ``S_w`` (3, 3) of the line of sight's angular
    rate vector ``w = rel x v_rel / |rel|^2`` (rad/s) over a track's mixture (``weights``
    (n,), states ``xs`` (n, 9), covariances ``ps`` (n, 9, 9), NED): each component's ``J P
    J^T`` (first-order propagation through ``w``'s Jacobian ``J``) plus the spread of the
    components' rates."""
    rel, vrel, rho2, w = _los_kinematics(xs, own)
    jac = np.zeros((len(xs), 3, xs.shape[-1]))
    jac[:, :, POS] = (-_skew(vrel) - 2 * w[:, :, None] * rel[:, None, :]) / rho2[:, None, None]
    jac[:, :, VEL] = _skew(rel) / rho2[:, None, None]
    pw = np.asarray(weights, dtype=float) / np.sum(weights)
    w_bar = pw @ w
    d = w - w_bar
    s_w = np.einsum("n,ni,nj->ij", pw, d, d) + np.einsum("n,nij,njk,nlk->il", pw, jac, ps, jac)
    return w_bar, s_w


def cued_los_rate(weights: np.ndarray, xs: np.ndarray, ps: np.ndarray, own: OwnshipState,
                  sigma_k: float) -> float:
    """The line of sight rate (rad/s) an acquisition cue carries, from a track's mixture
    (``weights`` (n,), states ``xs`` (n, 9), covariances ``ps`` (n, 9, 9), NED).

    The radar removes ``rho w^2`` range bin by range bin (:class:`radar.Cue`), so the cue
    needs the square of the angular rate vector ``w = rel x v_rel / |rel|^2``. Bearing
    noise always adds rate: for an estimate ``w_hat`` with covariance ``S_w``,
    ``E|w_hat|^2 = |w|^2 + tr S_w``. A track a few frames old cannot tell its rate from
    zero (ground-acceptance seed 17: 35 +- 23 mrad/s from 0.13 s of bearings, for a true
    0.7; the 1.4 m/s^2 the beam then removed at 1.2 km swept a ground ridge's alias into a
    target), and a daa24 dwell tolerates about ``lambda / T^2`` = 0.012 m/s^2 of
    acceleration error. So the rate is a test, then an estimate (derived here; the papers
    cue with a known rate):

    * a rate that is not significant, ``|w_bar|^2 <= sigma_k^2 tr S_w``, is cued as zero
      (for a true zero rate and an isotropic ``S_w``, ``|w_hat|^2 / (tr S_w / 2)`` is
      chi-square with 2 degrees of freedom: ``sigma_k`` 2 passes ``exp(-4)`` = 1.8 % of
      them). The intruders that matter most, on collision courses, hold their bearing.
    * a significant one by the unbiased ``sqrt(|w_bar|^2 - tr S_w)``.

    ``w_bar`` and ``S_w`` are :func:`los_rate_moments`."""
    return _cued_rate(*los_rate_moments(weights, xs, ps, own), sigma_k)


def _cued_rate(w_bar: np.ndarray, s_w: np.ndarray, sigma_k: float) -> float:
    power, trace = float(w_bar @ w_bar), float(np.trace(s_w))
    return math.sqrt(power - trace) if power > sigma_k**2 * trace else 0.0


def los_rate_square_std(weights: np.ndarray, xs: np.ndarray, ps: np.ndarray,
                        own: OwnshipState) -> float:
    """The standard deviation (rad^2/s^2) of the squared line of sight rate ``|w_hat|^2``
    that :func:`cued_los_rate` squares, over a track's mixture (its arguments): for a
    Gaussian ``w_hat`` of mean ``w_bar`` and covariance ``S_w`` (:func:`los_rate_moments`),
    ``Var |w_hat|^2 = 4 w_bar^T S_w w_bar + 2 tr S_w^2`` (the variance of a quadratic form
    of a Gaussian). A target at range ``rho`` has the geometric range acceleration ``rho
    |w|^2``, so this times ``rho`` is the acceleration the cued rate leaves unknown there."""
    return _square_std(*los_rate_moments(weights, xs, ps, own))


def _square_std(w_bar: np.ndarray, s_w: np.ndarray) -> float:
    return math.sqrt(max(4 * float(w_bar @ s_w @ w_bar) + 2 * float(np.sum(s_w * s_w.T)), 0.0))


def range_mass(weights: np.ndarray, xs: np.ndarray, own: OwnshipState, lo_m: float,
               hi_m: float) -> float:
    """The weight of a track's mixture components (``weights`` (n,), states ``xs`` (n, 9),
    NED) whose range lies in ``[lo_m, hi_m]``: a range bank's probability of the window,
    each component taken at its mean, as the tracker's negative information re-weights
    them (:meth:`fusion.track.RangeBank.reweight`)."""
    rng = np.linalg.norm(xs[:, POS] - own.position_ned_m, axis=1)
    pw = np.asarray(weights, dtype=float) / np.sum(weights)
    return float(pw[(rng >= lo_m) & (rng <= hi_m)].sum())


@dataclass(frozen=True)
class SchedulerSettings:
    """Tuning of :class:`RadarScheduler` (module docstring); units in the names."""

    sigma_k: float = 4.0
    range_margin_m: float = 2.0
    rate_margin_mps: float = 0.3
    accel_margin_mps2: float = 0.15
    acquisition_hits: int = 3
    faint_lag_s: float = 0.9
    acquisition_share: float = 0.5
    acquisition_retry_s: float = 2.0
    threat_lead_s: float = 1.0
    collision_los_rate_rps: float = 0.02
    los_rate_sigma_k: float = 2.0
    threat_tau_s: float = 20.0
    revisit_min_s: float = 1.0
    revisit_max_s: float = 4.0
    sigma_ref_m: float = 10.0
    max_accel_halfwidth_mps2: float = 8.0
    max_rate_halfwidth_mps: float = 25.0
    max_geometric_accel_mps2: float = 20.0
    acquisition_accel_mps2: float = 1.0
    #: the widest acceleration search an acquisition asks (m/s^2; module docstring, "A fast
    #: line of sight"): daa24's grouped search found enc-1-0005's VTOL 180 m away at 34 dB
    #: with +-4, at 17 dB and 3 m off with +-8 (it screens 48 of 384 candidates)
    acquisition_max_accel_mps2: float = 4.0
    shared_beam_rad: float = 0.2
    exclusion_m: float = 25.0
    max_same_side: int = 2
    max_nulls: int = 3
    #: the fastest intruder an acquisition dwell looks for (m/s): its rate window is the
    #: range rates such an intruder can have on the cued line of sight from the moving
    #: ownship, ``-u . v_own +- intruder_speed_max_mps`` (the encounter kinds fly up to
    #: 65 m/s, plus 10 for their speed changes: sim.encounters.KINDS). The profile's
    #: symmetric +-80 m/s missed a light aircraft closing at 84 m/s on a 43 m/s ownship
    #: until 494 m (enc-1-0035, issue 15)
    intruder_speed_max_mps: float = 75.0

    def __post_init__(self) -> None:
        if not 0 < self.acquisition_share < 1:
            raise ValueError("SchedulerSettings.acquisition_share must be in (0, 1): "
                             "neither queue may starve")
        if not (self.acquisition_retry_s > self.threat_lead_s + self.faint_lag_s
                and self.threat_lead_s >= 0 and self.faint_lag_s >= 0):
            raise ValueError("SchedulerSettings needs acquisition_retry_s > threat_lead_s + "
                             "faint_lag_s, both >= 0 (the bound on the acquisition wait "
                             "rests on it)")
        if not 0 < self.revisit_min_s <= self.revisit_max_s:
            raise ValueError("SchedulerSettings needs 0 < revisit_min_s <= revisit_max_s")
        for key in ("sigma_k", "max_accel_halfwidth_mps2", "max_rate_halfwidth_mps",
                    "max_geometric_accel_mps2", "sigma_ref_m", "intruder_speed_max_mps"):
            if not getattr(self, key) > 0:
                raise ValueError(f"SchedulerSettings.{key} must be positive")
        if not (isinstance(self.max_same_side, int) and self.max_same_side >= 1):
            raise ValueError("SchedulerSettings.max_same_side must be an integer >= 1 "
                             "(both sides of a shared beam get searched)")
        if not self.acquisition_max_accel_mps2 >= self.acquisition_accel_mps2 >= 0:
            raise ValueError("SchedulerSettings needs acquisition_max_accel_mps2 >= "
                             "acquisition_accel_mps2 >= 0")
        if not self.los_rate_sigma_k >= 0:
            raise ValueError("SchedulerSettings.los_rate_sigma_k must be >= 0")


def range_kinematics(x: np.ndarray, own: OwnshipState) -> np.ndarray:
    """``[range, range rate, range acceleration]`` of state ``x`` seen from ``own``
    (the ownship's own acceleration taken as zero)."""
    rel = x[POS] - own.position_ned_m
    vr = x[VEL] - own.velocity_ned_mps
    rng = max(float(np.linalg.norm(rel)), _MIN_RANGE_M)
    rate = float(rel @ vr) / rng
    accel = (float(vr @ vr) - rate**2) / rng + float(rel @ x[ACC]) / rng
    return np.array([rng, rate, accel])


def _mount_az_el(x: np.ndarray, own: OwnshipState) -> tuple[float, float]:
    az, el = az_el_from_direction(own.bearing_frame.T @ (x[POS] - own.position_ned_m))
    return float(az), float(el)


def _angle(a: tuple[float, float], b: tuple[float, float]) -> float:
    c = float(direction_from_az_el(*a) @ direction_from_az_el(*b))
    return math.acos(max(-1.0, min(1.0, c)))


@dataclass
class _View:
    """A track as the scheduler sees it at one dwell's ``t_ref``."""

    track: Track
    x: np.ndarray
    az_el: tuple[float, float]


class RadarScheduler:
    """Picks the next dwell's track and cue (module docstring); ``ground_down_m`` is the
    flat ground's NED down coordinate, None when unknown."""

    def __init__(self, profile: RadarProfile, settings: SchedulerSettings | None = None,
                 ground_down_m: float | None = None) -> None:
        self.profile = profile
        self.settings = settings or SchedulerSettings()
        self.t_ref = Geometry.of(profile).t_ref
        self.ground_down_m = None if ground_down_m is None else float(ground_down_m)
        self._ready: dict[str, float] = {}  # acquisition: when ready (first, or retry)
        self._tries: dict[str, int] = {}  # acquisition dwells since the track lost its range
        self._sides: dict[str, list] = {}  # beside a shared beam: the last sides searched
        self._last_dwell: dict[str, float] = {}  # tracking: start of its last dwell
        self._credit = 1.0  # acquisition credit (module docstring)

    def with_platform(self, cue: Cue, own: OwnshipState) -> Cue:
        """``cue`` with the platform's motion at ``own`` (module docstring)."""
        v_radar = self.profile.mounting_matrix.T @ (own.bearing_frame.T
                                                    @ np.asarray(own.velocity_ned_mps))
        height = None
        if self.ground_down_m is not None:
            h = self.ground_down_m - float(own.position_ned_m[2])
            height = h if h > 0 else None
        return replace(cue, platform_velocity=tuple(float(x) for x in v_radar),
                       height_agl_m=height)

    def in_field_of_view(self, az: float, el: float) -> bool:
        u_r = self.profile.mounting_matrix.T @ direction_from_az_el(az, el)
        return math.degrees(math.acos(max(-1.0, min(1.0, float(u_r[0]))))) < (
            self.profile.field_of_view_deg / 2 - 1.0)

    # ---- the queues ------------------------------------------------------------------
    def _acquisition_lead(self, v: _View, own: OwnshipState) -> float:
        omega = _los_rate(v.x, own)
        return self.settings.threat_lead_s / (1.0 + omega / self.settings.collision_los_rate_rps)

    def _revisit_s(self, v: _View, kin: np.ndarray) -> float:
        st = self.settings
        closing = kin[1] < 0
        t_cpa = kin[0] / max(-kin[1], _MIN_RANGE_M) if closing else math.inf
        threat = 1.0 + (st.threat_tau_s / max(t_cpa, 1.0) if closing else 0.0)
        sig = math.sqrt(max(float(np.trace(v.track.filter.P[POS, POS])), 0.0))
        return min(max(st.revisit_max_s / threat / (1.0 + sig / st.sigma_ref_m),
                       st.revisit_min_s), st.revisit_max_s)

    def _queues(self, tracks, t0: float, own: OwnshipState):
        """``(acquisition, tracking)``: lists of ``(ready or due time, key, view)`` of the
        tracks that may get a dwell from ``t0``; ``key`` orders each queue."""
        st = self.settings
        tc = t0 + self.t_ref
        acq, trk = [], []
        live = {tr.track_id for tr in tracks if tr.status != "deleted"}
        for book in (self._ready, self._tries, self._sides, self._last_dwell):
            for tid in [k for k in book if k not in live]:
                del book[tid]
        for tr in tracks:
            if tr.status == "deleted":
                continue
            x, _ = tr.filter.predicted(max(tc, tr.filter.t))
            v = _View(tr, x, _mount_az_el(x, own))
            if not self.in_field_of_view(*v.az_el):
                continue
            if not tr.filter.has_range:
                self._last_dwell.pop(tr.track_id, None)
                if len(tr.camera_frames) < st.acquisition_hits:
                    continue  # one camera hit is as likely clutter: wait for more looks
                if self._los_search(tr, tc, own)[1] * st.los_rate_sigma_k / st.sigma_k > (
                        st.acquisition_max_accel_mps2):
                    continue  # its bearings do not tell its rate well enough yet
                ready = self._ready.setdefault(tr.track_id, t0)
                lag = st.faint_lag_s if tr.started_by == "chain" else 0.0
                acq.append((ready, ready - self._acquisition_lead(v, own) + lag, v))
                continue
            self._ready.pop(tr.track_id, None)
            self._tries.pop(tr.track_id, None)
            self._sides.pop(tr.track_id, None)
            kin = range_kinematics(x, own)
            if kin[0] > self.profile.max_range or abs(kin[2]) > st.max_geometric_accel_mps2:
                continue
            last = self._last_dwell.get(tr.track_id, max(tr.last_radar_t, tr.created_t))
            due = last + self._revisit_s(v, kin)
            trk.append((due, due, v))
        return acq, trk

    def next(self, tracks, t0: float, own_at) -> tuple[Track, Cue] | None:
        """The track to dwell on from ``t0`` and its cue; ``own_at(t)`` gives the ownship."""
        st = self.settings
        tc = t0 + self.t_ref
        own = own_at(tc)
        acq, trk = self._queues(tracks, t0, own)
        waiting = [a for a in acq if a[0] <= t0]
        due = [d for d in trk if d[0] <= t0]
        if waiting and due:  # both ready: the acquisition share decides
            kind = "acq" if self._credit >= 1.0 else "trk"
            self._credit += (-1.0 if kind == "acq" else 0.0) + st.acquisition_share
            self._credit = min(self._credit, 1.0)
        elif waiting or due:
            kind = "acq" if waiting else "trk"
        elif acq or trk:  # nothing ready: the radar refines whatever is next
            first_acq = min(a[0] for a in acq) if acq else math.inf
            first_trk = min(d[0] for d in trk) if trk else math.inf
            kind = "acq" if first_acq <= first_trk else "trk"
            waiting, due = acq, trk
        else:
            return None
        if kind == "acq":
            v = min(waiting, key=lambda a: a[1])[2]
            tid = v.track.track_id
            self._tries[tid] = self._tries.get(tid, 0) + 1
            self._ready[tid] = t0 + st.acquisition_retry_s
            # every second try searches for a manoeuvre
            # (on every fourth, beyond the ground's rates: module docstring)
            n = self._tries[tid]
            cue = self.cue_for(v.track, tc, own, manoeuvre=n % 2 == 0,
                               beyond_ground=n % 4 == 2)
            cue = self._beside_shared_beam(cue, v, tracks, tc, own)
        else:
            v = min(due, key=lambda d: d[1])[2]
            self._last_dwell[v.track.track_id] = t0
            cue = self.cue_for(v.track, tc, own)
        return v.track, self._complete(cue, v, tracks, tc, own)

    # ---- the cue ---------------------------------------------------------------------
    def _others(self, v: _View, tracks, tc: float, own: OwnshipState):
        for tr in tracks:
            if tr is v.track or tr.status == "deleted":
                continue
            x, _ = tr.filter.predicted(max(tc, tr.filter.t))
            az_el = _mount_az_el(x, own)
            if self.in_field_of_view(*az_el):
                yield tr, x, az_el, _angle(az_el, v.az_el)

    def _complete(self, cue: Cue, v: _View, tracks, tc: float, own: OwnshipState) -> Cue:
        """What every cue carries besides its track's windows (the one place for it): the
        bearings of the other tracks in view as nulls, nearest the beam first, outside it,
        and the platform's motion."""
        others = sorted((o for o in self._others(v, tracks, tc, own)
                         if o[3] > self.settings.shared_beam_rad), key=lambda o: o[3])
        return self.with_platform(
            replace(cue, nulls=tuple(o[2] for o in others[:self.settings.max_nulls])), own)

    def _beside_shared_beam(self, cue: Cue, v: _View, tracks, tc: float,
                            own: OwnshipState) -> Cue:
        """An acquisition cue whose beam holds a ranged track searches beside its range
        (module docstring): on the side that the track's range bank gives more probability,
        never one side more than ``max_same_side`` tries running."""
        st = self.settings
        shared = [float(np.linalg.norm(x[POS] - own.position_ned_m))
                  for tr, x, _, ang in self._others(v, tracks, tc, own)
                  if tr.filter.has_range and ang <= st.shared_beam_rad]
        if not shared:
            return cue
        r_b = min(shared)
        lo, hi = cue.range_window or (0.0, self.profile.max_range)
        near, far = (lo, min(hi, r_b - st.exclusion_m)), (max(lo, r_b + st.exclusion_m), hi)
        sides = {k: w for k, w in (("near", near), ("far", far))
                 if w[1] - w[0] > 2 * st.exclusion_m}
        if not sides:
            return cue
        last = self._sides.setdefault(v.track.track_id, [])
        if len(sides) == 2 and len(last) == st.max_same_side and len(set(last)) == 1:
            side = "near" if last[-1] == "far" else "far"
        else:
            w, xs, _ = v.track.filter.components(max(tc, v.track.filter.t))
            side = max(sides, key=lambda k: range_mass(w, xs, own, *sides[k]))
        last.append(side)
        del last[:-st.max_same_side]
        return replace(cue, range_window=sides[side])

    def _los_search(self, tr: Track, tc: float, own: OwnshipState) -> tuple[float, float, float]:
        """An acquisition's line of sight search (module docstring, "A fast line of
        sight"): the cued rate (rad/s), the acceleration half-width (m/s^2) its uncertainty
        needs, 0 where the tries' own windows cover it, and the farthest range (m) an
        intruder turning the line of sight that fast can be at."""
        st = self.settings
        weights, xs, ps = tr.filter.components(max(tc, tr.filter.t))
        w_bar, s_w = los_rate_moments(weights, xs, ps, own)
        omega = _cued_rate(w_bar, s_w, st.los_rate_sigma_k)
        if omega == 0.0:
            return 0.0, 0.0, self.profile.max_range
        half = st.sigma_k * _square_std(w_bar, s_w)  # of |w|^2, rad^2/s^2
        rng = np.linalg.norm(xs[:, POS] - own.position_ned_m, axis=1)
        if float(np.asarray(weights) @ rng) / float(np.sum(weights)) * half <= (
                st.acquisition_accel_mps2):
            return omega, 0.0, self.profile.max_range  # covered at the bank's ranges
        hi, slowest2 = self.profile.max_range, omega**2 - half
        if slowest2 > 0:  # |rel x v_rel| <= rho |v_rel|: no farther than |v_rel| / |w|
            v_rel = st.intruder_speed_max_mps + float(np.linalg.norm(own.velocity_ned_mps))
            hi = min(hi, v_rel / math.sqrt(slowest2))
        return omega, hi * half, hi

    def cue_for(self, tr: Track, tc: float, own: OwnshipState, manoeuvre: bool = False,
                beyond_ground: bool = False) -> Cue:
        """The cue for a dwell whose ``t_ref`` is ``tc``: acquisition (bearing and line of
        sight rate; ``manoeuvre``: the try that searches accelerations, over the part of the
        rate window beyond the ground's rates with ``beyond_ground``, over the rest without:
        module docstring) for a track without range, windows for a ranged one."""
        st, p = self.settings, self.profile
        x, cov = tr.filter.predicted(max(tc, tr.filter.t))
        az, el = _mount_az_el(x, own)
        if not tr.filter.has_range:
            # the line of sight's angular rate comes from the bearings alone (the bank's
            # range hypotheses agree on it once it has settled), if it is significant:
            # pass it for the geometric acceleration
            rel = x[POS] - own.position_ned_m
            omega, need, hi = self._los_search(tr, tc, own)
            # a stationary object's range rate on this line of sight, +- the fastest intruder
            still = -float(rel @ own.velocity_ned_mps) / max(float(np.linalg.norm(rel)), 1e-6)
            v_max = st.intruder_speed_max_mps
            accel = max(min(need, st.acquisition_max_accel_mps2),
                        st.acquisition_accel_mps2 if manoeuvre else 0.0)
            rates = (still - v_max, still + v_max)
            if manoeuvre:
                rates = manoeuvre_rates(rates, float(np.linalg.norm(own.velocity_ned_mps)),
                                        beyond_ground)
            return Cue(az, el, rate_window=rates, los_rate=omega, accel_max=accel,
                       range_window=(0.0, hi) if hi < p.max_range else None)
        sig = ut.sigma_points(x, repair(cov))
        kin = np.array([range_kinematics(s, own) for s in sig])
        wm, wc, _ = ut.weights(len(x))
        mean = kin[0] + wm @ (kin - kin[0])
        d = kin - mean
        std = np.sqrt(np.maximum(np.diag((d * wc[:, None]).T @ d), 0.0))
        t_half = p.dwell_time / 2
        rng, rate, acc = mean
        w_acc = min(st.sigma_k * std[2] + st.accel_margin_mps2, st.max_accel_halfwidth_mps2)
        w_rate = min(st.sigma_k * std[1] + (abs(acc) + w_acc) * t_half + st.rate_margin_mps,
                     st.max_rate_halfwidth_mps)
        w_rng = st.sigma_k * std[0] + abs(rate) * t_half + abs(acc) * t_half**2 / 2 + (
            st.range_margin_m)
        lo = max(0.0, rng - w_rng)
        hi = min(p.max_range, rng + w_rng)
        if hi - lo < 2 * p.range_bin:
            lo, hi = max(0.0, rng - 2 * p.range_bin), min(p.max_range, rng + 2 * p.range_bin)
        return Cue(az, el, range_window=(lo, hi), rate_window=(rate - w_rate, rate + w_rate),
                   accel_window=(acc - w_acc, acc + w_acc))
