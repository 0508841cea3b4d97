"""Stage 2 of the range search (001 sec. V): every stage-1 candidate screened on all the
data, the best re-scored with the accurate matched filter, the winner refined to its local
maximum (:mod:`radar.ml`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from radar.candidates import Candidates, Cell
from radar.ml import _TAPS, ChirpModel, ChirpSpectra, MatchedFilter
from radar.motion import MotionBasis
from radar.parallel import blocks, parallel_map
from radar.profile import SPEED_OF_LIGHT, RadarProfile
from radar.settings import RangeSettings
from radar.threshold import GUARD_CELLS, LEVEL_FLOOR, fold_alias, local_level, reference_offsets


@dataclass(frozen=True)
class ScreenSizes:
    """The grids of :func:`screen` for one basis and cell (its docstring), known before it
    runs so that its cost is too (:meth:`cells`, :meth:`bytes`).

    ``n_r`` range offsets each side (half a range bin apart), ``n_a`` acceleration offsets
    each side (0: no fan), ``dec`` chirps per block sum, ``m`` the rate bins of the DFT (on
    a ``pad``-point grid of blocks); ``f2_span`` the spread of basis function 2 over the
    chirps, which maps the cell's acceleration onto it.
    """

    n_c: int
    n_r: int
    n_a: int
    step2: float
    dec: int
    pad: int
    half: int
    f2_span: float
    order: int

    @classmethod
    def of(cls, profile: RadarProfile, basis: MotionBasis, steps: np.ndarray, cell: Cell,
           f_design: np.ndarray, bin_hz: float) -> ScreenSizes:
        n_c = profile.chirps_per_dwell
        fan = basis.order >= 2  # perturb along basis function 2 (quadratic or first PCA mode)
        # range offsets of one spectral bin (half a range bin): the same interpolation weights
        # at neighbouring bins; the offset's phase is a constant over the chirps (2e-4 cycles)
        dr = bin_hz * SPEED_OF_LIGHT / (2 * profile.chirp_slope)
        n_r = int(math.ceil(cell.range_m / dr - 1e-9))
        # the fan spans the acceleration half-width, mapped onto basis function 2's scale
        t_half = profile.dwell_time / 2
        f2_span = float(np.ptp(f_design[:, 2])) or 1.0 if fan else 1.0
        # an acceleration error da bends the range by da t_half^2 / 2 across the dwell; along
        # f_2 the same bend is d_alpha2 * ptp(f_2)
        width2 = max(cell.accel_mps2 * t_half**2 / 2 / f2_span, cell.mode) if fan else 0.0
        n_a = int(math.ceil(width2 / steps[2])) if fan else 0
        # residual Doppler of the cell, in cycles per chirp; block-sum by D within a quarter
        # cycle
        nu_max = (cell.rate_mps + cell.accel_mps2 * t_half + 2 * profile.doppler_bin) / (
            profile.rate_span)
        dec = 1 << max(0, min(int(math.log2(max(0.25 / nu_max, 1.0))),
                              int(math.log2(n_c // 64))))
        # the rate cell at a quarter-bin spacing: a DFT at those few frequencies (a matrix
        # product), what a 4x zero-padded FFT would give at its bins m
        pad = 4 * n_c // dec
        half = int(math.ceil((cell.rate_mps / profile.rate_span + 1 / n_c) * pad * dec))
        return cls(n_c, n_r, n_a, float(steps[2]) if fan else 0.0, dec, pad, half, f2_span,
                   basis.order)

    @property
    def offsets(self) -> int:
        return 2 * self.n_r + 1

    @property
    def n_b(self) -> int:
        return self.n_c // self.dec

    @property
    def m(self) -> int:
        return 2 * self.half + 1

    def cells(self, k: int, k_fan: int) -> float:
        """Terms summed for ``k`` candidates, ``k_fan`` of them fanned: the per-chirp products
        (6-tap interpolation), the DFT of every candidate, and the fan's dechirp and DFT."""
        o, n_a2 = self.offsets, 2 * self.n_a + 1
        fan = k_fan * o * n_a2 * self.n_b * (1 + self.m) if self.n_a else 0.0
        return float(k * o * self.n_c * 6 + k * o * self.n_b * self.m + fan)

    def bytes(self, k: int, fan_block: int, workers: int, n_samples: int) -> float:
        """Peak working memory (bytes, an upper bound): the chirp spectra, the block sums and
        their DFT for all ``k`` candidates, the per-chirp work of ``workers`` blocks, and the
        fan of ``fan_block`` candidates at a time."""
        o = self.offsets
        spectra = 8.0 * self.n_c * (2 * n_samples + 32)
        sums = k * o * (8.0 * self.n_b + 16.0 * self.m + 8.0 * (self.order + 1) * 2)
        per_chirp = _SCREEN_BLOCK * self.n_c * (8.0 * (6 + 2 * self.n_r) + 56.0 + 24.0 * o)
        dft = 8.0 * self.n_b * self.m
        # the accurate statistic at a block of a detection's reference cells: the
        # per-chirp model (float64), the interpolation windows, weights and products
        reference = _REFERENCE_BLOCK * self.n_c * (_TAPS * 24.0 + 112.0)
        return spectra + max(sums + workers * per_chirp + self.fan_bytes(fan_block) + dft,
                             sums + reference)

    def fan_bytes(self, fan_block: int) -> float:
        """The fan's arrays for ``fan_block`` candidates: the block's sums, dechirped, their
        DFT and its power."""
        o, n_a2 = self.offsets, 2 * self.n_a + 1
        return fan_block * o * (8.0 * self.n_b * (n_a2 + 1) + 24.0 * n_a2 * self.m) if (
            self.n_a) else 0.0


def screen(mf: MatchedFilter, cand: Candidates, basis: MotionBasis, sizes: ScreenSizes,
           profile: RadarProfile, fan_top: int | None = None, workers: int | None = 1,
           fan_block: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Each candidate at a few ranges and a fan of accelerations, rate scanned by a DFT.

    Near a hypothesis the matched filter is, to first order, a DTFT over chirps in the rate
    error and a chirp in the acceleration error (the beat frequency barely moves), so the
    per-chirp products ``y_c`` are computed once per range offset (half a range bin apart,
    covering the cell's range half-width). Their residual Doppler is
    inside the stage-1 cell, so ``y`` is summed over blocks of ``D`` chirps first (a boxcar
    whose loss at the cell edge is under 0.5 dB), dechirped for each acceleration offset
    (spaced by the eq. 17 tolerance, covering the cell's acceleration, or for the PCA basis
    the first mode's eq. 26 box if wider), and a DFT (a zero-padded FFT's bins) covers the
    cell's rate at a quarter-bin spacing. Every candidate is first screened on its own
    ``alpha_2`` (this alone removes stage 1's straddle losses); the fan then goes to all of
    them, or to the ``fan_top`` best of that first pass, ``fan_block`` candidates at a time
    (memory; None: all at once). The grids are ``sizes`` (:class:`ScreenSizes`). The
    per-chirp work runs on ``workers`` threads over blocks of candidates. Returns the best
    parameter vector of every candidate, (K, M+1), and its screen value (K,).
    """
    n_c = profile.chirps_per_dwell
    k = len(cand.value)
    fan = basis.order >= 2
    f_design = mf._design[0]
    n_r, n_a, dec, pad, o = sizes.n_r, sizes.n_a, sizes.dec, sizes.pad, sizes.offsets
    alpha = np.repeat(seed_parameters(basis, f_design, mf.model.t_mid, cand)[:, None],
                      o, axis=1)
    dr = mf.spectra.bin_hz * SPEED_OF_LIGHT / (2 * profile.chirp_slope)
    alpha[:, :, 0] += np.arange(-n_r, n_r + 1) * dr
    d2 = np.arange(-n_a, n_a + 1) * sizes.step2  # offsets of alpha_2
    f2 = f_design[:, 2] if fan else np.zeros(n_c)
    f2b = f2.reshape(-1, dec).mean(axis=1)
    m = np.arange(-sizes.half, sizes.half + 1)
    dft = np.exp(-2j * np.pi * np.outer(np.arange(n_c // dec), m) / pad).astype(np.complex64)
    # per-chirp products, block-summed, on threads over blocks of candidates; then one
    # matrix product for all of them
    y = np.empty((k, o, n_c // dec), np.complex64)  # (K, offsets, blocks)

    def block_sums(i: slice) -> None:
        phi, beat = mf.model.phase_and_beat(alpha[i, n_r], mf._design)  # (k', n_c)
        spec = mf.spectra.spectrum(beat.T, taps=6, shifts=n_r)  # (n_c, k', offsets)
        rot = np.exp(-2j * np.pi * phi).astype(np.complex64)
        y[i] = (rot[:, None, :] * spec.transpose(1, 2, 0)).reshape(
            len(rot), o, -1, dec).sum(axis=-1)

    parallel_map(block_sums, blocks(k, _SCREEN_BLOCK), workers)
    vals = (np.abs(y @ dft) ** 2).reshape(k, -1)
    best = np.argmax(vals, axis=1)
    value = vals[np.arange(k), best]
    off, mi = np.unravel_index(best, (o, m.size))
    ai = np.full(k, n_a)
    if n_a:
        sel = np.argsort(value)[::-1][:fan_top] if fan_top else np.arange(k)
        chirp = np.exp(-2j * np.pi * (2 * profile.f0 / SPEED_OF_LIGHT) * d2[:, None] * f2b
                       ).astype(np.complex64)
        for part in blocks(sel.size, fan_block or max(sel.size, 1)):
            rows = sel[part]
            z = y[rows][:, :, None, :] * chirp  # (k', offsets, n_a, n_b)
            fan_vals = (np.abs(z @ dft) ** 2).reshape(rows.size, -1)
            fan_best = np.argmax(fan_vals, axis=1)
            value[rows] = fan_vals[np.arange(rows.size), fan_best]
            off[rows], ai[rows], mi[rows] = np.unravel_index(fan_best, (o, d2.size, m.size))
    out = alpha[np.arange(k), off].copy()
    out[:, 1] += m[mi] / (pad * dec) * profile.rate_span
    if fan:
        out[:, 2] += d2[ai]
    return out, value


def seed_parameters(basis: MotionBasis, f_design: np.ndarray, t: np.ndarray,
                    cand: Candidates) -> np.ndarray:
    """Basis coefficients of each candidate's trajectory ``r + v s + a s^2 / 2``, (K, M+1).

    For the polynomial basis they are read off; for the PCA basis the trajectory is
    projected onto it by least squares over the chirp times.
    """
    k = len(cand.value)
    alpha = np.zeros((k, basis.order + 1))
    if basis.kind == "poly":
        alpha[:, 0], alpha[:, 1] = cand.range_m, cand.rate_mps
        if basis.order >= 2:
            alpha[:, 2] = cand.accel_mps2 / 2
        return alpha
    # the projection is linear in (r, v, a): project the three monomials once
    s = t - basis.t_ref
    proj, *_ = np.linalg.lstsq(f_design, np.stack([np.ones_like(s), s, s**2 / 2], axis=1),
                               rcond=None)
    return np.stack([cand.range_m, cand.rate_mps, cand.accel_mps2], axis=1) @ proj.T


#: candidates per task of the screen's per-chirp work
_SCREEN_BLOCK = 64
#: screened candidates re-scored with the accurate statistic and a quick local level
#: before the local refinement of the best over its level
_RANK = 64
#: ranked cells refined in turn while each climbs onto a found cell's guard cells
_CLIMBS = 4
#: every how many reference cells the quick level takes
_QUICK_STRIDE = 8
#: reference cells per call of the accurate statistic (memory)
_REFERENCE_BLOCK = 32


class TargetSearch:
    """Stage 2 on one beam, target after target (it holds the beam and its matched filter).

    :meth:`next` screens the candidates on the beam as it now is (the fan ``fan_block``
    candidates at a time), re-scores the best few with the accurate statistic, measures
    each one's clutter-plus-noise level from its reference cells
    (:func:`radar.threshold.local_level`), and climbs from the one furthest over its level
    to its local maximum. :meth:`remove` subtracts a found target's echo from the beam
    (:meth:`radar.ml.MatchedFilter.echo`), its sidelobes with it, so that the next search
    sees what is left; the cells about it stay excluded (its residual).
    """

    def __init__(self, x: np.ndarray, profile: RadarProfile, basis: MotionBasis, noise: float,
                 settings: RangeSettings, cell: Cell, fan_block: int | None = None) -> None:
        self.x, self.profile, self.basis, self.noise = x, profile, basis, noise
        self.settings, self.cell, self.fan_block = settings, cell, fan_block
        self.found: list[np.ndarray] = []
        self._offsets = reference_offsets(profile, basis.order)
        # every eighth reference cell: 32, for ranking candidates
        self._quick = self._offsets[::_QUICK_STRIDE]
        self._filter()

    def _filter(self) -> None:
        p = self.profile
        spectra = ChirpSpectra(self.x, p, workers=self.settings.workers)
        self.mf = MatchedFilter(spectra, ChirpModel.for_profile(p, self.basis), self.noise)
        steps = screen_steps(p, self.basis, self.settings)
        self.sizes = ScreenSizes.of(p, self.basis, steps, self.cell, self.mf._design[0],
                                    spectra.bin_hz)

    def level(self, alpha: np.ndarray, offsets: np.ndarray | None = None) -> float:
        """The local clutter-plus-noise level about ``alpha`` (1 on noise), from the
        reference cells at ``offsets`` (default all of them)."""
        cells = alpha[None] + (self._offsets if offsets is None else offsets)
        return local_level(np.concatenate([self.mf.statistic(cells[b])
                                           for b in blocks(len(cells), _REFERENCE_BLOCK)]))

    def _excluded(self, alpha: np.ndarray) -> np.ndarray:
        """Rows of ``alpha`` (K, M+1) inside a found target's guard cells."""
        out = np.zeros(len(alpha), bool)
        g = GUARD_CELLS + 1
        for f in self.found:
            out |= (np.abs(alpha[:, 0] - f[0]) < g * self.profile.range_bin) & (
                np.abs(alpha[:, 1] - f[1]) < g * self.profile.doppler_bin)
        return out

    def next(self, cand: Candidates) -> tuple[np.ndarray, float, float] | None:
        """``(alpha, statistic, level)`` of the best remaining target, or None."""
        screened, value = screen(self.mf, cand, self.basis, self.sizes, self.profile,
                                 fan_top(self.cell, self.settings), self.settings.workers,
                                 self.fan_block)
        keep = ~self._excluded(screened)
        if not keep.any():
            return None
        screened, value = screened[keep], value[keep]
        best = screened[np.argsort(value)[::-1][:_RANK]]
        # over clutter the cell furthest over its own level wins (a clutter patch's Doppler
        # and range sidelobes stand out from the noise, not from their neighbours; a quick
        # level from a few reference cells each); on noise the levels are 1 within their
        # spread and the statistic alone ranks (a fold's alias of a target is as strong as
        # the target within that spread)
        stat = self.mf.statistic(best)
        level = np.maximum([self.level(a, self._quick) for a in best], LEVEL_FLOOR)
        ratio = stat / level
        state = self.basis.state(best)
        alive = np.ones(len(best), bool)
        for _ in range(_CLIMBS):
            if not alive.any():
                break
            i = int(np.argmax(np.where(alive, ratio, -np.inf)))
            # the echo, not its alias: of the winner's Doppler folds among the ranked cells,
            # the one of the largest statistic (an alias loses by its migration's mismatch,
            # yet can stand further over its level than the echo, whose own range and
            # Doppler sidelobes fill its reference cells: ground-acceptance's aircraft at
            # 262 m, 41 dB over the noise and 20 over its level, lost to its alias a fold
            # away, 36 and 1.4)
            folds = np.flatnonzero(fold_alias(tuple(z[i] for z in state), state, self.profile)
                                   & alive)
            j = int(folds[np.argmax(stat[folds])]) if (
                folds.size and stat[folds].max() > stat[i]) else i
            alpha, value = self.mf.refine(best[j])
            if not self._excluded(alpha[None])[0]:
                return alpha, value, self.level(alpha)
            # it climbed onto a found cell: what that cell's subtraction left (its residue),
            # not a target; the next ranked cell is tried (seed 25 of ground-acceptance: a
            # residue of the fourth ground cell rejected ended the search, and the head-on's
            # echo at 1692 m, 16.7 dB and not on the ground, was never tried)
            alive[[i, j]] = False
        return None

    def remove(self, alpha: np.ndarray) -> None:
        """Subtract the target at ``alpha`` from the beam and exclude its cells."""
        self.x = self.x - self.mf.echo(alpha)
        self.found.append(np.asarray(alpha, float))
        self._filter()


def screen_steps(profile: RadarProfile, basis: MotionBasis, settings: RangeSettings):
    """The screen's parameter steps: eq. 17, the constant set by range (detection coherence)."""
    steps = basis.quantisation(profile.f0, settings.coherence_min)
    steps[0] = profile.range_bin / 4
    return steps


def fan_top(cell: Cell, settings: RangeSettings) -> int | None:
    """Candidates that get the fan: an acceleration cell needs it everywhere (None: all),
    the PCA wander box only on the likely."""
    return None if cell.accel_mps2 > 0 else settings.fan_candidates
