"""Stage 1 of the range search: the candidate cells that the screen and refinement see.

Three searches over the cue's motion prior (001 sec. IV-VII; the choice is
:func:`radar.range_estimation.estimate_range`'s):

* the keystone transform with Doppler folds for nearly constant rates (:mod:`radar.keystone`),
  fully coherent over the dwell;
* coherent groups of chirps whose rates and range bins follow an acceleration hypothesis,
  combined noncoherently, for accelerating targets (:mod:`radar.groups`);
* a direct grid of (range, rate, acceleration) points for narrow track-cued windows.

Each gives :class:`Candidates` (physical hypotheses at ``t_ref``) and the :class:`Cell`
about each that the screen must cover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft

from radar import groups, keystone
from radar.dwell import Geometry
from radar.motion import MotionBasis, polynomial_order
from radar.parallel import parallel_map
from radar.profile import RadarProfile
from radar.selection import FOLD_BANDS, range_contrast, spread_top
from radar.settings import CANDIDATE_CELLS, RangeSettings
from radar.types import ValidCue


def model_order(profile: RadarProfile, vc: ValidCue, settings: RangeSettings) -> int:
    """Polynomial order by the Lagrange bound (eqs. 21-22) against a phase-level tolerance.

    The ML search needs the model within a quarter wavelength of round-trip phase,
    ``delta_max = lambda / 16`` of range (pi/4 of phase), so ``M_p = 1`` only for
    ``accel_max <= lambda / (2 T_m^2)``-ish; otherwise 2, or 3 when the jerk bound asks.
    """
    bounds = {2: vc.accel_max, 3: settings.jerk_max_mps3 if vc.accel_max > 0 else 0.0}
    return polynomial_order(bounds, profile.dwell_time, profile.wavelength / 16, max_order=3)


@dataclass
class Candidates:
    """Stage-1 cells as physical hypotheses at ``t_ref``: range, rate, acceleration, value."""

    range_m: np.ndarray
    rate_mps: np.ndarray
    accel_mps2: np.ndarray
    value: np.ndarray

    def top(self, k: int, span: tuple[float, float] | None = None) -> Candidates:
        """The ``k`` best, shared among the range blocks of ``span`` when given
        (:func:`spread_top`)."""
        o = (np.argsort(self.value)[::-1][:k] if span is None
             else spread_top(self.range_m, self.value, k, span))
        return self.take(o)

    def take(self, index) -> Candidates:
        """The candidates at ``index`` (indices or a boolean mask)."""
        return Candidates(self.range_m[index], self.rate_mps[index], self.accel_mps2[index],
                          self.value[index])


@dataclass(frozen=True)
class Cell:
    """Half-widths of a stage-1 cell about its candidate: what the screen must cover.

    ``mode`` is the eq. 26 box of the first PCA coefficient when that basis is used.
    """

    range_m: float
    rate_mps: float
    accel_mps2: float = 0.0
    mode: float = 0.0


def keystone_folds(profile: RadarProfile, rate_window) -> tuple[float, float, range]:
    """Rates the keystone search covers (the window and two Doppler bins more) and its folds."""
    margin = 2 * profile.doppler_bin
    lo, hi = rate_window[0] - margin, rate_window[1] + margin
    return lo, hi, range(int(keystone.fold_index(lo, profile)),
                         int(keystone.fold_index(hi, profile)) + 1)


@dataclass(frozen=True)
class KeystoneSizes:
    """The sizes of one keystone search: its rates and folds, the fast-time samples of each
    chirp it uses (``n_cols``) and the cells it keeps (``n_keep``), known before it runs.

    A search wider than ``settings.search_cells`` uses a leading fraction of each chirp
    (never less than ``settings.min_fraction``, unless the dwell's budget asks for less:
    ``n_cols``); the list grows with the search's cells (``CANDIDATE_CELLS``).
    """

    profile: RadarProfile
    lo: float
    hi: float
    folds: range
    n_cols: int
    n_keep: int
    oversample: int

    @classmethod
    def of(cls, profile: RadarProfile, vc: ValidCue, settings: RangeSettings,
           n_cols: int | None = None) -> KeystoneSizes:
        n_c, n_s = profile.chirps_per_dwell, profile.samples_per_chirp
        lo, hi, folds = keystone_folds(profile, vc.rate_window)
        n_range_full = n_s * (vc.range_window[1] - vc.range_window[0]) / profile.max_range
        cells = len(folds) * n_c * max(n_range_full, 1.0)
        fraction = min(1.0, max(settings.min_fraction, settings.search_cells / cells))
        if n_cols is not None:
            fraction = min(fraction, n_cols / n_s)
        # the noise cells above a given level grow with the search: so does the list
        n_keep = int(np.clip(settings.candidates * cells * fraction / CANDIDATE_CELLS,
                             settings.fan_candidates, settings.candidates))
        if n_cols is None:
            n_cols = min(scipy.fft.next_fast_len(int(round(fraction * n_s))), n_s)
        return cls(profile, lo, hi, folds, int(n_cols), n_keep, settings.doppler_oversample)

    @property
    def cell(self) -> Cell:
        # a stage-1 range bin is n_samples / n_cols fine bins
        p = self.profile
        return Cell(p.range_bin * p.samples_per_chirp / self.n_cols / 2, p.doppler_bin / 2)

    @property
    def label(self) -> str:
        n_s = self.profile.samples_per_chirp
        return "keystone" + ("" if self.n_cols == n_s else f"[{self.n_cols}/{n_s}]")

    @property
    def n_candidates(self) -> int:
        return self.n_keep

    def cells(self) -> float:
        """Terms summed: the butterflies of every fold's range FFTs (``n log2 n`` per
        ``n``-point FFT, one per fine rate) and of the plan's slow-time FFTs."""
        n_c, q = self.profile.chirps_per_dwell, self.oversample
        m = self.n_cols
        return float(len(self.folds) * n_c * m * math.log2(max(m, 2))
                     + m * q * n_c * math.log2(q * n_c))

    def bytes(self, workers: int) -> float:
        """Peak working memory (bytes, an upper bound): the plan with its fold maps, and
        every fold's best cells."""
        return keystone.plan_bytes(self.profile, self.folds, self.n_cols, self.oversample,
                                   workers) + len(self.folds) * (
            self.n_keep * 32.0 + FOLD_BANDS * self.n_cols * 56.0)


def keystone_candidates(x, sizes: KeystoneSizes, vc: ValidCue, g: Geometry,
                        settings: RangeSettings, contrast: bool = False) -> Candidates:
    """The keystone search's best cells (:mod:`radar.keystone`) on ``sizes``, shared among
    the range blocks of the cue's window (:func:`spread_top`): each fold's best rate per
    range bin, ranked by value.

    With ``contrast`` (a dwell with the ground's locus, :mod:`radar.clutter`) every cell is
    scored by its value over its own fine rate's surroundings in range
    (:func:`range_contrast` on each row of the fold's map, before the reduction over
    rates: :meth:`radar.keystone.KeystonePlan.fold_map`'s ``score``), and each of the fold's
    ``FOLD_BANDS`` bands of rate keeps its best per range bin (``value`` is then that
    ratio): the ground's ridge and its aliases are strong along every range bin near the
    radar and took, by value, every cell of a target nearer than the ground, in its own
    fold (one rate per bin) and in its range block's share (1006 ground cells above a 16 dB
    target in one block). Scored after the reduction (each band's best rate over the
    band's best rates around it), a ridge alias 0.1-0.3 m/s from a target in its band
    filled the target's surroundings: its contrast was 2.3 (near-target seed 13), 78 in its
    own row. Without the ground's locus both stay off: on discrete stationary
    clutter (tests/test_ranges.py) bands and contrast each lost targets that value alone
    kept (a clutter point's aliases fill the bands' lists and raise a near target's
    reference mean)."""
    profile = sizes.profile
    n_c, n_s = x.shape
    lo, hi, folds, n_cols, n_keep = sizes.lo, sizes.hi, sizes.folds, sizes.n_cols, sizes.n_keep
    plan = keystone.KeystonePlan(x, profile, folds, n_cols=n_cols,
                                 oversample=settings.doppler_oversample, workers=settings.workers)
    beat_range = keystone.beat_bin_range(np.arange(n_cols), n_cols, profile)
    t_key = n_c // 2 * profile.chirp_interval  # the keystone's slow-time origin (tau = 0)
    rows = np.arange(n_c)
    n_bands = FOLD_BANDS if contrast else 1

    def one_fold(fold: int):
        rate = keystone.rate_of_row(fold, rows, profile, n_c)
        ok = np.nonzero((rate >= lo) & (rate <= hi))[0]
        if ok.size == 0:
            return np.empty(0), np.empty(0), np.empty(0)
        edges = np.clip(np.linspace(0, n_c, n_bands + 1).astype(int), ok[0], ok[-1] + 1)
        bands = [(b0, b1) for b0, b1 in zip(edges[:-1], edges[1:], strict=True) if b1 > b0]
        maps = [plan.fold_map(fold, b0, b1, n_cols, range_contrast if contrast else None)
                for b0, b1 in bands]
        out = []
        for i, ((b0, b1), fm) in enumerate(zip(bands, maps, strict=True)):
            v = keystone.rate_of_row(fold, fm.row, profile, n_c)
            rho_ref = (beat_range - keystone.doppler_range_shift(v, profile)
                       + v * (g.t_ref - t_key))
            inside = (rho_ref >= vc.range_window[0] - profile.range_bin) & (
                rho_ref <= vc.range_window[1] + profile.range_bin)
            val = fm.value
            peak = np.ones(n_cols, bool)
            peak[1:] &= val[1:] >= val[:-1]
            peak[:-1] &= val[:-1] >= val[1:]
            # a band's edge row whose neighbour band holds more at that range is the
            # neighbour's peak seen across the edge
            if i > 0:
                peak &= ~((fm.row == b0) & (maps[i - 1].value >= val))
            if i + 1 < len(maps):
                peak &= ~((fm.row == b1 - 1) & (maps[i + 1].value >= val))
            keep = np.nonzero(inside & peak)[0]
            score = val if contrast else val / (n_c * n_cols)
            out.append((rho_ref[keep], v[keep], score[keep]))
        rho_ref, v, score = (np.concatenate(a) for a in zip(*out, strict=True))
        best = spread_top(rho_ref, score, n_keep, vc.range_window)
        return rho_ref[best], v[best], score[best]

    ranges, rates, values = zip(*parallel_map(one_fold, folds, settings.workers), strict=True)
    cand = Candidates(np.concatenate(ranges), np.concatenate(rates),
                      np.zeros(sum(r.size for r in ranges)), np.concatenate(values))
    return cand.top(n_keep, vc.range_window)


def grid_candidates(profile: RadarProfile, vc: ValidCue, g: Geometry,
                     settings: RangeSettings):
    """The direct ML search of 001 sec. V on a grid quantised by eq. 17, if small.

    Range at half-bin steps; rate at steps short enough that the migration error over half
    the dwell stays under a quarter bin (and within a fold), each point's rate scanned
    +-half a step by the screen's DFT; acceleration at the eq. 17 step of ``alpha_2``.
    Returns ``(candidates, cell, label)`` or None when the grid has more than
    ``settings.grid_rows`` points.
    """
    half_t = g.duration / 2
    dr = profile.range_bin / 2
    dv = min(profile.rate_span / 2, profile.range_bin / 2 / half_t)
    basis = MotionBasis("poly", 2, g.t_ref, g.duration)
    da = 2 * 2 * basis.quantisation(profile.f0, settings.coherence_min)[2]  # step of a
    (r0, r1), (v0, v1) = vc.range_window, vc.rate_window
    nr = int(math.ceil((r1 - r0) / dr)) + 1
    nv = int(math.ceil((v1 - v0) / dv)) + 1
    na = int(math.ceil(2 * vc.accel_max / da)) + 1 if vc.accel_max > 0 else 1
    if nr * nv * na > settings.grid_rows:
        return None
    rr = np.linspace(r0, r1, nr)
    vv = np.linspace(v0, v1, nv) if nv > 1 else np.array([0.5 * (v0 + v1)])
    aa = np.linspace(-vc.accel_max, vc.accel_max, na) if na > 1 else np.zeros(1)
    R, V, A = np.meshgrid(rr, vv, aa, indexing="ij")
    cand = Candidates(R.ravel(), V.ravel(), A.ravel(), np.zeros(R.size))
    cell = Cell(dr / 2, (v1 - v0) / (2 * max(nv - 1, 1)) + profile.doppler_bin,
                vc.accel_max / max(na - 1, 1) if na > 1 else 0.0)
    return cand, cell, f"ml-grid[{cand.value.size}]"


def group_cell(grid: groups.AccelGrid) -> Cell:
    """The grouped search's stage-1 cell: a diamond in (rate, acceleration), where a grid
    point can be off by a whole step along its diagonal, so the screen spans a full step
    each way."""
    p = grid.profile
    return Cell(p.range_bin / 2, p.rate_span / (2 * grid.n), groups.accel_step(p, grid.n))


def group_candidates(x, grid: groups.AccelGrid, g: Geometry, settings: RangeSettings,
                     range_window: tuple[float, float], contrast: bool = False) -> Candidates:
    """The grouped search's best cells (:func:`radar.groups.accel_search`) on ``grid``,
    shared among the range blocks of ``range_window`` (:func:`spread_top`)."""
    (rr, vv, aa, val), _, _ = groups.accel_search(x, grid, g.t_ref, settings.workers, contrast)
    return Candidates(rr, vv, aa, val).top(settings.candidates, range_window)
