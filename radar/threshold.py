"""Detection: the threshold of a search for a stated false-alarm probability per dwell.

The refined statistic (:mod:`radar.ml`) is a unit exponential on noise for a fixed
hypothesis; its maximum over a search is fitted by a Gumbel law whose location is
``ln(cells)`` plus an offset (``NULL_FITS``, Monte Carlo on noise-only cubes with
``sim.campaign.calibrate_null``), ``cells`` being the independent range x rate
(x acceleration) cells of the cue's windows. The threshold is that law's ``1 - pfa``
quantile, ``pfa`` being the false-alarm probability *per dwell*.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, stats

from radar.dwell import Geometry
from radar.motion import MotionBasis
from radar.profile import RadarProfile
from radar.settings import RangeSettings
from radar.types import ValidCue

#: Gumbel fits of the refined statistic's maximum over noise-only dwells, per search:
#: location ``ln(cells) + offset`` and ``scale``. Fitted to 64 radarlog77 noise dwells each
#: with ``sim.campaign.calibrate_null`` (keystone + 384 screened candidates + PCA
#: refinement at +-5.8 and +-50 m/s: offsets 3.56 and 3.34, scales 1.41 and 1.45, pooled to
#: 3.45 and 1.43; groups at +-2.9 m/s, |a| <= 2.8: -0.71, 1.60). The refinement's local
#: maximisation (over the PCA coefficients too) makes a cell worth more than one
#: exponential; a grouped search visits fewer independent acceleration cells than the eq.
#: 17 count. tests/test_range_estimation.py re-checks the false-alarm rate.
NULL_FITS = {"keystone": (3.45, 1.43), "groups": (-0.7, 1.6), "grid": (1.6, 1.37)}


def threshold(cells: float, pfa: float, search: str, fits: dict | None = None) -> float:
    """``T`` with ``P(max > T) = pfa`` for the fitted Gumbel of ``search`` over ``cells``."""
    offset, scale = (fits or {}).get(search, NULL_FITS[search])
    return math.log(max(cells, 1.0)) + offset + scale * -math.log(-math.log1p(-pfa))


def independent_cells(profile: RadarProfile, vc: ValidCue, n_accel: float) -> float:
    """Independent range x rate (x acceleration) cells of the cue's windows."""
    n_range = (vc.range_window[1] - vc.range_window[0]) / profile.range_bin
    n_rate = (vc.rate_window[1] - vc.rate_window[0]) / profile.doppler_bin
    return max(n_range, 1.0) * max(n_rate, 1.0) * max(n_accel, 1.0)


def accel_cells(profile: RadarProfile, vc: ValidCue, settings: RangeSettings) -> float:
    """Acceleration cells of the prior at the coherence quantisation (eq. 17)."""
    if vc.accel_max == 0:
        return 1.0
    g = Geometry.of(profile)
    step = 2 * MotionBasis("poly", 2, g.t_ref, g.duration).quantisation(
        profile.f0, settings.coherence_min)[2]
    return 1.0 + 2 * vc.accel_max / 2 / step  # alpha_2 = a / 2


#: the local level's reference cells: ``REF_CELLS`` range bins each side beyond
#: ``GUARD_CELLS``, and as many Doppler bins each side; their ``REF_RANK`` quantile
#: (ordered statistic), robust to a second target or a sidelobe among them
GUARD_CELLS, REF_CELLS, REF_RANK = 2, 64, 0.75
#: levels below this rank candidates as noise does (three standard errors of the level of
#: 256 noise cells)
LEVEL_FLOOR = 1.25


def fold_alias(a, b, profile: RadarProfile) -> np.ndarray:
    """Whether cells ``a`` lie a whole number ``k != 0`` of Doppler folds from cells ``b``:
    each a ``(range_m, rate_mps, accel_mps2)`` triple of arrays (broadcast). In range within
    the guard cells plus the folds' range-Doppler coupling (000 eq. 1); in rate within the
    guard cells of the alias' Doppler width plus the larger acceleration's rate change over
    half the dwell (a fitted acceleration absorbs part of an alias's migration). The alias
    migrates ``|k| rate_span T`` against its hypothesis, so it dwells in a range bin for
    ``range_bin / (|k| rate_span)`` of the dwell, and its Doppler peak is that much wider
    than a bin, and can lie that much off the exact fold (daa24: 5.3 bins a fold; an alias
    of a 40 dB echo peaked 6.5 bins off)."""
    (ra, va, aa), (rb, vb, ab) = ((np.asarray(z, float) for z in c) for c in (a, b))
    g = GUARD_CELLS + 1
    drift = np.maximum(np.abs(aa), np.abs(ab)) * profile.dwell_time / 2
    span, coupling = profile.rate_span, profile.f0 / profile.chirp_slope
    dv = va - vb
    k = np.rint(dv / span)
    width = np.maximum(1.0, np.abs(k) * span * profile.dwell_time / profile.range_bin)
    return (k != 0) & (np.abs(dv - k * span) < g * width * profile.doppler_bin + drift) & (
        np.abs(ra - rb) < g * profile.range_bin + np.abs(k) * span * coupling)


def reference_offsets(profile: RadarProfile, order: int) -> np.ndarray:
    """Parameter offsets ``(4 REF_CELLS, order + 1)`` of the reference cells about a
    detection: range bins and Doppler bins beyond the guard, either side (the constant and
    the linear coefficient of both motion bases are range and rate)."""
    k = np.arange(GUARD_CELLS + 1, GUARD_CELLS + 1 + REF_CELLS, dtype=float)
    off = np.zeros((4 * REF_CELLS, order + 1))
    off[:2 * REF_CELLS, 0] = np.concatenate([-k, k]) * profile.range_bin
    off[2 * REF_CELLS:, 1] = np.concatenate([-k, k]) * profile.doppler_bin
    return off


def local_level(values: np.ndarray) -> float:
    """Clutter-plus-noise level about a cell from its reference cells' statistics, in units
    of the beam's noise floor: their ``REF_RANK`` order statistic over its mean for unit
    exponentials (1 on noise)."""
    n = values.size
    k = int(round(REF_RANK * n))
    return float(np.sort(values)[k - 1] / _os_mean(n, k))


def _os_mean(n: int, k: int) -> float:
    """Mean of the k-th smallest of n unit exponentials: ``sum_{i < k} 1 / (n - i)``."""
    return float(np.sum(1.0 / (n - np.arange(k))))


def cfar_threshold(cells: float, pfa: float, search: str, fits: dict | None = None,
                   n_ref: int = 4 * REF_CELLS) -> float:
    """``T`` with ``P(max / level > T) = pfa`` on noise: the search maximum's Gumbel law
    (:func:`threshold`) against the local level of ``n_ref`` reference cells
    (:func:`local_level`), whose law is that of an exponential order statistic,
    ``X_(k) = -ln(1 - B)``, ``B ~ Beta(k, n - k + 1)``. The price of a level measured
    around the cell instead of known: 0.2-0.3 dB at 256 reference cells."""
    offset, scale = (fits or {}).get(search, NULL_FITS[search])
    loc = math.log(max(cells, 1.0)) + offset
    k = int(round(REF_RANK * n_ref))
    u = (np.arange(_LEVEL_NODES) + 0.5) / _LEVEL_NODES
    level = -np.log1p(-stats.beta.ppf(u, k, n_ref - k + 1)) / _os_mean(n_ref, k)

    def excess(t: float) -> float:
        z = np.minimum((t * level - loc) / scale, 700.0)
        return float(np.mean(-np.expm1(-np.exp(-z)))) - pfa

    t0 = threshold(cells, pfa, search, fits)
    return float(optimize.brentq(excess, t0 * 0.5, t0 * 4.0, xtol=1e-6))


_LEVEL_NODES = 4000
