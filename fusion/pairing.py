"""Which echo is whose: two ranged tracks in one beam, their camera sizes against their echoes.

Two intruders a degree apart share the radar's beam and, within the DoA's error, its
direction: a dwell cued at one returns whichever echo it detects, and the first track to
be ranged may take its neighbour's range (ground-acceptance seed 15: the head-on's first
dwell saw only the drone hovering 1400 m nearer, 0.7 deg off; the drone's own track then
took the head-on's range; docs/fusion.md, "Two tracks in one beam"). Neither the DoA (its
error as large as the separation) nor the bearings (constant for both: a collision
course) tells the pairings apart; what does is size. A track's camera apparent size
``s`` (px) and range ``r`` give its span ``L = s r / f``; its fixes' echo strength gives
the RCS through the radar equation (``snr_at_km`` of :mod:`fusion.tracker`, the SNR carried
to 1 km). Paired wrongly, the far aircraft's large image takes the near drone's range, a
3 m object with a drone's echo, and the drone's small image takes the aircraft's range and
echo, a 1.6 m object with 5 m^2.

Model: ``10 log10 RCS = a + b 20 log10 L + e``, ``e ~ N(0, sigma^2)``. ``b`` and the spread
are the least-squares fit over the encounter model's intruder kinds (sim.encounters
``KINDS``, drones to light aircraft, log-uniform in their RCS and uniform in their span
intervals, as the generator draws them): ``b = 0.73``
(a small drone's motors and battery are more RCS per area than an airframe), the spread
2.6 dB, and ``sigma`` adds the measurements' own: a Swerling 1 echo's SNR averaged over
``SNR_MEMORY`` fixes (:mod:`fusion.tracker`), 1.6 dB, the SNR estimate's own error, about
1 dB, and the camera's box in whole pixels averaged over ``SIZE_MEMORY`` frames, 0.3 dB
at 2-20 px to 1.2 dB at 1.2 px: 3.4 dB, rounded up to 3.5 dB. (With ``b = 1``, RCS
proportional to area, the spread is 4.3 dB.) The offset ``a`` is unknown (flat prior) and
cancels: with residuals ``e_i`` of the two tracks under a pairing (the track's size with
the range and echo strength it holds), the pairing's log-likelihood is
``-(e_1 - e_2)^2 / (4 sigma^2)`` up to a constant. With the camera size measured in
pixels the focal length ``f`` cancels too.

A swap needs both: the swapped pairing more likely than the current one by ``min_odds``
(20: ``d_cur^2 - d_swap^2 > 2 ln(min_odds) s^2``, ``d`` the misfits, ``s = sigma sqrt 2``)
and plausible itself (``|d_swap| < z_accept s``). Of a right pairing, the first wrongly
holds when ``d_cur`` exceeds ``(2 ln(odds) s^2 + D^2) / 2D``, ``D`` the two pairings'
separation (``d_cur - d_swap = 2 [(echo_1 - b R_1) - (echo_2 - b R_2)]``, ``R = 20 log10
r``: the sizes cancel); its least is ``sqrt(2 ln odds) s``, so a right pairing is swapped
in at most 0.7 % of draws (``P(N > 2.45)``), far fewer where ``D`` is not that one. The
likelihood ratio alone would swap the pairing of two objects whose sizes say nothing of
their echoes (a scenario's default 2 m span for every intruder, RCS from 0.01 to 10 m^2):
there both pairings fit badly and neither is taken.

The same test decides a dwell's fix that the outlier rule refuses (its DoA fits a ranged
track, its range does not) when an unranged track shares that track's beam (ground-
acceptance seeds 15 and 19: the aircraft's track held the drone's range, and the drone's
own dwells brought the aircraft's echo, dropped as an outlier of the aircraft's track, so
neither track was ever put right). The two hypotheses again pair two echoes with two
images: the ranged track's own echo and range with it and the fix with the unranged one,
or the other way round (:func:`exchange_verdict`; where the first is the likelier by the
same odds, the fix goes to the other track). The fix's echo is one draw: a Swerling 1
SNR spreads 5.6 dB in dB (``10 log10`` of an exponential), not the 1.6 dB of a moving
mean, so that residual's sigma is ``fix_sigma_db``, 6.4 dB.

A lone track with two echoes in its beam has no second image to cancel ``a`` against
(ground-acceptance seed 19: the head-on's first dwell, 0.2 s into the run, before the
drone had a track, returned the aircraft's echo and the drone's 1450 m nearer; the DoA
cannot tell them apart, and the track took the drone's). There the model is used with its
offset known: ``a`` is the same fit's intercept over the kinds (``rcs_span_offset_db``,
-6.9 dB m^2 at a 1 m span), and the radar constant ``K`` (the SNR of 1 m^2 at 1 km, the
link budget's) and the focal length ``f`` (px) turn it into the echo a track's image
predicts at a detection's range: ``c = K + a - b 20 log10 f``
(:meth:`SizeEchoPrior.echo_offset_db`), ``e = echo_at_km - b (size + 20 log10 r) - c``,
sigma ``echo_sigma_db``, 7.0 dB: one fix's 6.4 dB, the SNR estimate's 1.5 dB against the
clairvoyant SNR (tests/test_range_estimation) and the element pattern's two-way loss,
which the model leaves out, 2.5 dB at 30 deg off daa24's boresight. (On ground-acceptance
seeds 19 and 23 the fixes' SNR at 400-2100 m came out 1.1-1.5 dB below the link budget;
inside 400 m it falls further below, 4 dB at 200-400 m and tens of dB at 30-200 m, the
drone far below the radar and off its beam: the model holds from ``min_range_m``, 400 m,
docs/fusion.md.)
The image's span ``L = s r / f`` at the detection's range is weighed too: ``-2 ln`` of the
spans' density in ``ln L`` (the kinds' intervals blurred by the camera size's error, with a
share for what they do not describe; :class:`SizeEchoPrior`), against the bank's own
log-uniform prior in range (its components' spreads grow with range, which alone favours
the nearer of two echoes by ``2 ln(r_2 / r_1)``). The association adds both terms, each
at most ``echo_cost_cap^2``, to each sized track's cost of each detection
(:func:`echo_cost`): amplitude-aided association in the manner of Lerro and Bar-Shalom
("Automated tracking with target amplitude information", ACC 1990), the camera's image
predicting the amplitude. With two tracks and two echoes the echo terms' sums over the two
pairings differ by the relative test's misfits (the terms in ``c`` cancel); with one track
they weigh its candidates by the absolute model. The outlier rule
(:func:`fusion.association.drop_outliers`) weighs the terms with the DoA's likelihood: a
detection another track refused stands where the two together make it the taker's
(ground-acceptance seed 22: the head-on's own dwell brought its echo 1170 m off the
drone's range but with a DoA nearer the drone's bearing, and it was dropped twice before a
refused fix was exchanged; seeds 21 and 25: DoAs that fell nearer the other track of one
beam by odds of 1-2 dropped echoes whose looks were their takers' by odds of 4-9). An
object the kinds do not describe (a
scenario's default 2 m span) is pulled toward the range where its image would be a kind's
span, by at most the caps against the bank's ``2 ln r``, where two echoes fit it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Two ranges nearer than this fraction of the farther one: swapping them changes nothing.
MIN_RANGE_FRAC = 0.1


@dataclass(frozen=True)
class PairingSettings:
    """The size-echo model and the tests that swap two tracks' ranges (module docstring)."""

    rcs_span_slope: float = 0.73
    sigma_db: float = 3.5
    min_odds: float = 20.0
    z_accept: float = 2.0
    fix_sigma_db: float = 6.4
    rcs_span_offset_db: float = -6.9
    echo_sigma_db: float = 7.0
    echo_cost_cap: float = 3.0

    def __post_init__(self) -> None:
        if not (isinstance(self.rcs_span_offset_db, (int, float))
                and math.isfinite(self.rcs_span_offset_db)):
            raise ValueError("PairingSettings.rcs_span_offset_db must be a finite number")
        for key in ("rcs_span_slope", "sigma_db", "min_odds", "z_accept", "fix_sigma_db",
                    "echo_sigma_db", "echo_cost_cap"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"PairingSettings.{key} must be a positive number")
        if self.min_odds <= 1:
            raise ValueError("PairingSettings.min_odds must be over 1")


def residual_db(size_db: float, echo_at_km_db: float, range_m: float, slope: float) -> float:
    """``10 log10 RCS - b 20 log10 L`` up to the constants ``a`` and ``b 20 log10 f``: a track
    of camera size ``size_db`` (``20 log10`` px) paired with an echo of ``echo_at_km_db``
    (``10 log10`` of its SNR at 1 km, proportional to its RCS) at ``range_m``."""
    return echo_at_km_db - slope * (size_db + 20.0 * math.log10(range_m))


@dataclass(frozen=True)
class SizeEchoPrior:
    """What the absolute model needs from the sensors and the world (module docstring): the
    SNR (dB) of a 1 m^2 echo at 1 km (the radar's link budget), the camera's focal length
    (px), and the spans of what flies as ``(weight, lo_m, hi_m)`` intervals, each uniform in
    span, blurred by ``span_blur_ln`` (the camera size's error, in ``ln L``), with
    ``other_share`` of the mass log-uniform from half the least span to twice the largest
    (what the intervals do not describe: 2-5 m delivery drones, paramotors). Nearer than
    ``min_range_m`` the fixes' SNR falls below the link budget (module docstring) and the
    model says nothing."""

    snr_1m2_at_km_db: float
    focal_px: float
    spans_m: tuple[tuple[float, float, float], ...]
    span_blur_ln: float = 0.25
    other_share: float = 0.25
    min_range_m: float = 400.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.snr_1m2_at_km_db) and math.isfinite(self.focal_px)
                and self.focal_px > 0):
            raise ValueError("SizeEchoPrior needs a finite SNR and a positive focal length")
        if not self.spans_m or any(not (w >= 0 and 0 < lo < hi) for w, lo, hi in self.spans_m
                                   ) or not sum(w for w, _, _ in self.spans_m) > 0:
            raise ValueError("SizeEchoPrior.spans_m: (weight >= 0, 0 < lo_m < hi_m) "
                             "intervals, not all of weight 0")
        if not (math.isfinite(self.span_blur_ln) and self.span_blur_ln > 0):
            raise ValueError("SizeEchoPrior.span_blur_ln must be positive")
        if not 0 <= self.other_share < 1:
            raise ValueError("SizeEchoPrior.other_share must be in [0, 1)")
        if not (math.isfinite(self.min_range_m) and self.min_range_m >= 0):
            raise ValueError("SizeEchoPrior.min_range_m must be finite and >= 0")
        object.__setattr__(self, "_grid", _span_log_density(self.spans_m, self.span_blur_ln,
                                                            self.other_share))

    def echo_offset_db(self, st: PairingSettings) -> float:
        """``c = K + a - b 20 log10 f`` (module docstring)."""
        return (self.snr_1m2_at_km_db + st.rcs_span_offset_db
                - st.rcs_span_slope * 20.0 * math.log10(self.focal_px))

    def span_cost(self, size_db: float, range_m: float, cap: float) -> float:
        """``-2 ln`` of the spans' density (in ``ln L``) at the span ``L = s r / f`` of an
        image of ``size_db`` at ``range_m``, against its densest span, at most ``cap^2``."""
        x, log_p = self._grid
        ln_span = (size_db / 20.0) * math.log(10.0) + math.log(range_m / self.focal_px)
        return min(-2.0 * float(np.interp(ln_span, x, log_p, left=-np.inf, right=-np.inf)),
                   cap**2)


def _span_log_density(spans_m, blur: float, other: float) -> tuple[np.ndarray, np.ndarray]:
    """``ln`` of the mixture's density in ``ln L`` against its peak, on a grid: each
    interval uniform in ``L`` (density ``L / (hi - lo)`` in ``ln L``) convolved with a normal
    of ``blur``, and ``other`` of the mass uniform in ``ln L`` from half the least span to
    twice the largest."""
    lo = min(lo for _, lo, _ in spans_m)
    hi = max(hi for _, _, hi in spans_m)
    x = np.linspace(math.log(lo) - 8 * blur, math.log(hi) + 8 * blur, 2001)
    dx = x[1] - x[0]
    total = sum(w for w, _, _ in spans_m)
    raw = np.zeros_like(x)
    for w, a, b in spans_m:
        inside = (x >= math.log(a)) & (x <= math.log(b))
        raw += (w / total) * np.where(inside, np.exp(x) / (b - a), 0.0)
    k = np.arange(-int(6 * blur / dx), int(6 * blur / dx) + 1) * dx
    kernel = np.exp(-0.5 * (k / blur) ** 2)
    p = (1.0 - other) * np.convolve(raw, kernel / kernel.sum(), mode="same")
    wide = (x >= math.log(lo / 2)) & (x <= math.log(2 * hi))
    p[wide] += other / math.log(4 * hi / lo)
    with np.errstate(divide="ignore"):
        return x, np.log(p / p.max())


def echo_cost(size_db: float, echo_at_km_db: float, range_m: float, prior: SizeEchoPrior,
              st: PairingSettings) -> float:
    """How badly a detection (its echo at 1 km, its range) fits a track's image of
    ``size_db`` under the absolute model (module docstring): ``min(e^2 / sigma^2, cap^2)``
    for its echo and the spans' ``-2 ln`` density (:meth:`SizeEchoPrior.span_cost`) for its
    span, each at most ``echo_cost_cap^2``; inf (the model says nothing) nearer than the
    prior's ``min_range_m``."""
    if range_m < prior.min_range_m:
        return math.inf
    z = (residual_db(size_db, echo_at_km_db, range_m, st.rcs_span_slope)
         - prior.echo_offset_db(st)) / st.echo_sigma_db
    return min(z * z, st.echo_cost_cap**2) + prior.span_cost(size_db, range_m, st.echo_cost_cap)


def pairing_misfits(size_db: tuple[float, float], echo_at_km_db: tuple[float, float],
                    range_m: tuple[float, float], slope: float) -> tuple[float, float]:
    """``(e_1 - e_2)`` of the current pairing (track ``i`` with echo and range ``i``) and of
    the swapped one (track 1 with echo and range 2, track 2 with 1), in dB."""
    def e(track: int, echo: int) -> float:
        return residual_db(size_db[track], echo_at_km_db[echo], range_m[echo], slope)

    return e(0, 0) - e(1, 1), e(0, 1) - e(1, 0)


def should_swap(size_db: tuple[float, float], echo_at_km_db: tuple[float, float],
                range_m: tuple[float, float], st: PairingSettings) -> bool:
    """Whether the two tracks hold each other's ranges (module docstring: the swapped
    pairing ``min_odds`` times likelier and itself plausible)."""
    misfits = _misfits(size_db, echo_at_km_db, range_m, st)
    return misfits is not None and _likelier(*misfits, st, st.sigma_db * math.sqrt(2.0))


def exchange_verdict(size_db: tuple[float, float], echo_at_km_db: tuple[float, float],
                     range_m: tuple[float, float], st: PairingSettings) -> int:
    """A ranged track (index 0: its size, its fixes' echo, its range) and another in its
    beam (index 1: its size, one fix's echo and range): 1 if they hold each other's (the
    ranged one should take the fix, the other its range), -1 if the fix is the other's
    (that pairing ``min_odds`` times likelier and plausible in the same way), 0 if the
    sizes and echoes cannot tell (module docstring; the fix's residual has
    ``fix_sigma_db``)."""
    misfits = _misfits(size_db, echo_at_km_db, range_m, st)
    if misfits is None:
        return 0
    current, swapped = misfits
    scale = math.hypot(st.sigma_db, st.fix_sigma_db)
    if _likelier(current, swapped, st, scale):
        return 1
    if _likelier(swapped, current, st, scale):
        return -1
    return 0


def _misfits(size_db, echo_at_km_db, range_m, st: PairingSettings) -> tuple[float, float] | None:
    """:func:`pairing_misfits` with the model's slope; None for ranges too alike to swap."""
    if abs(range_m[0] - range_m[1]) <= MIN_RANGE_FRAC * max(range_m):
        return None
    return pairing_misfits(size_db, echo_at_km_db, range_m, st.rcs_span_slope)


def _likelier(worse: float, better: float, st: PairingSettings, scale: float) -> bool:
    """The pairing of misfit ``better`` ``min_odds`` times likelier than that of ``worse``
    and within ``z_accept`` of ``scale`` (the sigma of the difference of two residuals)."""
    return (worse**2 - better**2 > 2.0 * math.log(st.min_odds) * scale**2
            and abs(better) < st.z_accept * scale)
