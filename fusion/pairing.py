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
``KINDS``, drones to light aircraft, uniform in their RCS and span intervals): ``b = 0.74``
(a small drone's motors and battery are more RCS per area than an airframe), the spread
2.5 dB, and ``sigma`` adds the measurements' own: a Swerling 1 echo's SNR averaged over
``SNR_MEMORY`` fixes (:mod:`fusion.tracker`), 1.6 dB, the SNR estimate's own error, about
1 dB, and the camera's box in whole pixels averaged over ``SIZE_MEMORY`` frames, 0.3 dB
at 2-20 px to 1.2 dB at 1.2 px: 3.4 dB, rounded up to 3.5 dB. (With ``b = 1``, RCS
proportional to area, the spread is 4.1 dB.) The offset ``a`` is unknown (flat prior) and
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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Two ranges nearer than this fraction of the farther one: swapping them changes nothing.
MIN_RANGE_FRAC = 0.1


@dataclass(frozen=True)
class PairingSettings:
    """The size-echo model and the tests that swap two tracks' ranges (module docstring)."""

    rcs_span_slope: float = 0.74
    sigma_db: float = 3.5
    min_odds: float = 20.0
    z_accept: float = 2.0
    fix_sigma_db: float = 6.4

    def __post_init__(self) -> None:
        for key in ("rcs_span_slope", "sigma_db", "min_odds", "z_accept", "fix_sigma_db"):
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
