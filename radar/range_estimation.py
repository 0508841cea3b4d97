"""Camera-cued long-dwell range estimation (papers 000 and 001): ``estimate_range`` and
``estimate_ranges``.

The pipeline for one dwell, every stage on the raw cube:

1. **Cued beam** (000 sec. III-A, eq. 10): maximum-ratio combination toward the cue, with
   calibration gains when given (:mod:`radar.beamform`).
2. **Noise floor** from the data: the median power of the beam's range-Doppler cells
   (robust to targets, spurs and stationary clutter, :func:`radar.dwell.beam_noise_floor`).
   The search is planned first and bounded (:mod:`radar.plan`).
3. **Search** over the motion prior, chosen by the cue (``auto``):

   * nearly constant rate (``accel_max`` small by the Lagrange bound, 001 eq. 21): the
     keystone transform with Doppler folds (:mod:`radar.keystone`), fully coherent over the
     dwell, one gather and one FFT per fold; for wide rate windows a leading fraction of
     each chirp is used so the search fits its budget, and the full data is used after;
   * accelerating targets: coherent groups of chirps with L phase hypotheses each (000
     eqs. 3-8), the groups' rates following an acceleration hypothesis and their range
     bins following the trajectory (001 sec. VII-A), combined noncoherently
     (:mod:`radar.groups`).

   Each keeps its best cells shared among range blocks (:mod:`radar.selection`), so that
   the ground's strong short ranges do not take the whole list; with the ground's locus
   known, ranked by their contrast in range within bands of rate, where the ground's
   ridge and its aliases, strong all along range, stand at about 1.
4. **Ground clutter** (a cue with ``platform_velocity`` and ``height_agl_m``): the search
   keeps ``GROUND_RESERVE`` times more cells, and every one whose channel vector the
   ground's steering span at that cell explains (:class:`radar.clutter.GroundCheck`) leaves
   the list; a detection that still proves to be ground is subtracted and the search goes
   on (``RangeSettings.max_ground_cells``). Without them, the local level of step 6 alone.
5. **ML refinement** (001 sec. V) of the best candidates with the polynomial or PCA motion
   model on all the data (:mod:`radar.ml`), quantised by the coherence bound (eq. 17).
6. **Detection**: the refined statistic is a unit exponential on noise for a fixed
   hypothesis; its maximum over the search is fitted by a Gumbel law whose location is
   ``ln(cells)`` plus an offset (``NULL_FITS``, Monte Carlo), ``cells`` being the
   independent range x rate (x acceleration) cells of the cue's windows. A detection's
   statistic is taken over its local clutter-plus-noise level (reference cells about it,
   :func:`radar.threshold.local_level`), and the threshold is the level at which that
   ratio's law passes with the false-alarm probability *per dwell* ``pfa`` (default 1 %;
   :func:`radar.threshold.cfar_threshold`).
7. **Every target**: :func:`estimate_ranges` subtracts each detection's echo and looks
   again; :func:`estimate_range` is its strongest.
   ``range_std`` and ``range_rate_std`` are the Cramer-Rao bounds of a tone's frequency in
   fast and slow time at the measured SNR.

The paper's own detectors (slow-time FFT after range-bin shifting, DPT, noncoherent
integration, spectral entropy) are selectable methods for comparison (:mod:`radar.detectors`).

One file per stage: the beam, its noise floor and the known acceleration removed
(:mod:`radar.cued_beam`); stage-1 candidates (:mod:`radar.candidates`); screen and
refinement (:mod:`radar.screen`); the threshold and its null law (:mod:`radar.threshold`);
the ground check (:mod:`radar.clutter`); this module runs them. Shared with the other
estimators: :mod:`radar.dwell`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np

from radar import detectors
from radar.candidates import group_candidates, keystone_candidates
from radar.clutter import GroundCheck
from radar.cued_beam import cued_beam, dwell_beam, prepared_beam
from radar.dwell import Geometry, check_cube, tone_crlb
from radar.parallel import blas_single_threaded
from radar.plan import plan_dwell, searches
from radar.profile import RadarProfile
from radar.screen import TargetSearch
from radar.settings import RangeSettings
from radar.threshold import GUARD_CELLS, cfar_threshold, fold_alias, independent_cells
from radar.types import Calibration, Cue, RangeFix, ValidCue

#: how many times more stage-1 cells a dwell with the ground's locus keeps (:mod:`radar.clutter`)
GROUND_RESERVE = 4

#: the rate half-width (m/s) of one plot about a detection at its range (``_same_plot``):
#: 2.5 times the widest residue seen about a subtracted echo (0.4 m/s, enc-1-0060), a
#: sixth of daa24's Doppler fold
PLOT_RATE_MPS = 1.0

METHODS = ("auto", "keystone", "groups", "ml-pca", "fft", "dpt", "noncoherent", "entropy")

__all__ = ["METHODS", "RangeSettings", "estimate_range", "estimate_ranges"]


def estimate_range(cube: np.ndarray, profile: RadarProfile, cue: Cue, *,
                   calibration: Calibration | None = None, method: str = "auto",
                   settings: RangeSettings | None = None) -> RangeFix:
    """Range and range rate of the target in the cued direction (CONTRACT.md 3): the
    strongest of :func:`estimate_ranges`, or ``detected=False``.

    Never raises on a well-formed cube: no target is ``detected=False``. Raises ValueError
    for a malformed cube (dtype, rank, shape against the profile, non-finite values), a cue
    that is not finite or outside the field of view, bad windows, or an unknown method.
    """
    settings, vc = _checked(cube, profile, cue, method, settings)
    with blas_single_threaded():
        check = _ground_check(cube, profile, vc, calibration, settings)
        beam = _dwell_beam(cube, profile, vc, calibration, settings, check)
        fixes = [_estimate(cube, profile, v, calibration, method, s, 1, check, beam)[0]
                 for v, s in searches(profile, vc, method, settings)]
    if len(fixes) == 1:
        return fixes[0]
    return _best_of(fixes, vc.accel_span)


def estimate_ranges(cube: np.ndarray, profile: RadarProfile, cue: Cue, *,
                    calibration: Calibration | None = None, method: str = "auto",
                    settings: RangeSettings | None = None) -> list[RangeFix]:
    """Every target in the cued beam over the threshold, strongest first (an extension of
    CONTRACT.md 3; :func:`estimate_range` is its single-fix face).

    Target after target, the strongest remaining cell over its local clutter-plus-noise
    level is refined, tested, and its echo subtracted from the beam (its sidelobes go with
    it; its guard cells stay excluded), up to ``settings.max_targets``. Each is tested
    against the same threshold, set for the search's noise maximum, so the probability
    that the list holds any false target is still ``settings.pfa`` per dwell. A cue that
    leaves the acceleration to the profile's span merges the two searches' lists (one fix
    per target). The paper's detectors give at most one. Same errors as
    :func:`estimate_range`; an empty list when nothing is detected.
    """
    settings, vc = _checked(cube, profile, cue, method, settings)
    with blas_single_threaded():
        check = _ground_check(cube, profile, vc, calibration, settings)
        beam = _dwell_beam(cube, profile, vc, calibration, settings, check)
        lists = [[f for f in _estimate(cube, profile, v, calibration, method, s,
                                       settings.max_targets, check, beam) if f.detected]
                 for v, s in searches(profile, vc, method, settings)]
    if len(lists) == 1:
        return _without_residues(lists[0], profile)
    note = f" [constant velocity or |a| <= {vc.accel_span:g} m/s^2]"
    merged: list[RangeFix] = []
    for fix in sorted((f for fl in lists for f in fl), key=_margin, reverse=True):
        if not any(_same_target(fix, other, profile) for other in merged):
            merged.append(replace(fix, method=fix.method + note))
    return _without_residues(sorted(merged, key=lambda f: f.snr_db, reverse=True),
                                  profile)


def _without_residues(fixes: list[RangeFix], profile: RadarProfile) -> list[RangeFix]:
    """``fixes`` (strongest first) less every weaker one at a stronger one's range and a
    whole number of Doppler folds from its rate (:func:`_fold_residue`), or within
    ``PLOT_RATE_MPS`` of it (:func:`_same_plot`): what the subtraction of a strong echo
    leaves at its aliases (seen 15-35 dB over the noise behind a 35 dB target at 260-330 m)
    and about itself (enc-1-0060: a helicopter's 40 dB echo at 410-490 m left one to six
    fixes 20-29 dB under it, at its range within 0.1 m and 0-0.4 m/s from its rate, and one
    of them ranged a drone's track in the same beam at the helicopter's range). A second
    target there would have to match the first's range within the guard cells and its rate,
    modulo the span, within an alias' Doppler width (:func:`radar.threshold.fold_alias`),
    or within ``PLOT_RATE_MPS``: one plot, as a radar's plot extraction merges the
    detections of adjacent cells; its range and its DoA would be the stronger one's."""
    kept: list[RangeFix] = []
    for fix in fixes:
        if not any(_fold_residue(fix, other, profile) or _same_plot(fix, other, profile)
                   for other in kept):
            kept.append(fix)
    return kept


def _same_plot(a: RangeFix, b: RangeFix, profile: RadarProfile) -> bool:
    """``a`` lies within the guard cells of ``b`` in range and within ``PLOT_RATE_MPS``
    of it in rate."""
    return (abs(a.range - b.range) < (GUARD_CELLS + 1) * profile.range_bin
            and abs(a.range_rate - b.range_rate) < PLOT_RATE_MPS)


def _fold_residue(a: RangeFix, b: RangeFix, profile: RadarProfile) -> bool:
    """``a`` lies a whole number ``k != 0`` of folds from ``b`` at its range
    (:func:`radar.threshold.fold_alias`)."""
    return bool(fold_alias((a.range, a.range_rate, a.accel), (b.range, b.range_rate, b.accel),
                           profile))


def _checked(cube, profile, cue, method, settings) -> tuple[RangeSettings, ValidCue]:
    if not isinstance(profile, RadarProfile):
        raise ValueError("profile must be a RadarProfile")
    check_cube(cube, profile)
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r} (known: {', '.join(METHODS)})")
    settings = settings or RangeSettings()
    return settings, cue.validated(profile)


def _same_target(a: RangeFix, b: RangeFix, profile: RadarProfile) -> bool:
    """Two searches' fixes of one target: within the guard cells in range, and in rate
    within them plus the rate change of the larger acceleration over half the dwell, or a
    Doppler fold apart where a fold migrates less than two range bins over the dwell (its
    range then differs by the fold's intra-chirp Doppler offset, 000 eq. 1)."""
    g = GUARD_CELLS + 1
    drift = max(abs(a.accel), abs(b.accel)) * profile.dwell_time / 2
    span, coupling = profile.rate_span, profile.f0 / profile.chirp_slope
    folds = int(2 * profile.range_bin // (span * profile.dwell_time))
    for k in range(-min(folds, 2), min(folds, 2) + 1):
        dv = a.range_rate - b.range_rate - k * span
        dr = a.range - b.range + k * span * coupling
        if abs(dr) < g * profile.range_bin and abs(dv) < g * profile.doppler_bin + drift:
            return True
    return False


def _margin(fix: RangeFix) -> float:
    """The refined statistic over its threshold (-inf for a refused or empty search)."""
    if not math.isfinite(fix.threshold_db):
        return -math.inf
    return (10 ** (fix.snr_db / 10) + 1) / 10 ** (fix.threshold_db / 10)


def _best_of(fixes: list[RangeFix], span: float) -> RangeFix:
    """The constant-velocity and span searches' fix with the larger margin over its own
    threshold; ``method`` says which ran and which was refused."""
    best = max(fixes, key=_margin)
    refused = any(f.method.startswith("refused: ") for f in fixes)
    note = (f" [constant velocity; the |a| <= {span:g} m/s^2 search refused: over the "
            "budget]" if refused else f" [constant velocity or |a| <= {span:g} m/s^2]")
    return replace(best, method=best.method + note)


def _ground_check(cube, profile: RadarProfile, vc: ValidCue, calibration: Calibration | None,
                  settings: RangeSettings) -> GroundCheck | None:
    """The dwell's ground check (None without the platform's motion), shared by its
    searches: they differ in the acceleration only."""
    return GroundCheck.of(cube, profile, vc, calibration, cue_cone_deg=settings.ground_cone_deg,
                          ridge_tolerance_mps=settings.ground_ridge_mps,
                          margin=settings.ground_margin,
                          screen_margin=settings.ground_screen_margin,
                          locus_contrast=settings.ground_locus_contrast)


def _dwell_beam(cube, profile: RadarProfile, vc: ValidCue, calibration: Calibration | None,
                settings: RangeSettings, check: GroundCheck | None):
    """The dwell's beam and noise floor (:func:`radar.cued_beam.dwell_beam`, clutter-adaptive
    with a ground check), formed when a search first asks and shared by the rest: the
    searches differ in the acceleration only."""
    clutter = None if check is None else (check.spectra, check.noise / profile.chirps_per_dwell)
    return functools.cache(lambda: dwell_beam(cube, profile, vc, calibration, settings.workers,
                                              clutter))


def _estimate(cube, profile: RadarProfile, vc: ValidCue, calibration: Calibration | None,
              method: str, settings: RangeSettings, max_targets: int,
              check: GroundCheck | None, beam) -> list[RangeFix]:
    """One search's fixes, target after target (:class:`radar.screen.TargetSearch`): every
    detection and then the first miss, or the one miss (a refused, empty or target-free
    search). With the dwell's ground ``check`` (the platform's motion in the cue), a
    detection the ground explains (:class:`radar.clutter.GroundCheck`) is subtracted and
    the search goes on, up to ``settings.max_ground_cells`` of them; ``method`` then says
    how many were rejected. ``beam()`` gives the dwell's beam (:func:`_dwell_beam`)."""
    g = Geometry.of(profile)

    def miss(label: str) -> list[RangeFix]:
        return [RangeFix(False, math.nan, math.nan, g.t_ref, -math.inf, math.inf, math.inf,
                         label)]

    plan = plan_dwell(profile, vc, settings, method)
    if plan.refused is not None:
        # the cube is still checked: a malformed one is an error, not a refusal
        cued_beam(cube, profile, vc, calibration, settings.workers)
        return miss(f"refused: {plan.refused}")
    x, noise = prepared_beam(beam(), profile, vc, g.t_ref)
    if not noise > 0:
        # no noise floor: an empty beam (an all-zero cube) holds no target; a noiseless one
        # is referred to a floor 120 dB below its mean power
        power = float(np.mean(x.real**2 + x.imag**2))
        if not power > 0:
            return miss(f"{plan.label} (empty beam)")
        noise = power * 1e-12
    if method in detectors.PAPER_METHODS:
        return [detectors.estimate(method, x, profile, vc, g.t_ref, noise, settings.pfa)]
    # with the ground's locus known, stage 1 keeps GROUND_RESERVE times more cells: the
    # ground's take most of them and leave the check (below) the rest
    reserve = 1 if check is None else GROUND_RESERVE
    if plan.search == "grid":
        cand = plan.stage1[0]
    elif plan.search == "keystone":
        cand = keystone_candidates(x, replace(plan.stage1, n_keep=plan.stage1.n_keep * reserve),
                                   vc, g, settings, contrast=check is not None)
    else:
        grid = replace(plan.stage1, keep=plan.stage1.keep * reserve,
                       n_best=plan.stage1.n_best * reserve)
        cand = group_candidates(x, grid, g, replace(settings,
                                                    candidates=settings.candidates * reserve),
                                vc.range_window, contrast=check is not None)
    label = plan.label + "".join(f" ({note})" for note in plan.coarsened)
    if vc.los_rate > 0 and not vc.accel_centre:
        label += "+los"
    if cand.value.size == 0:
        return miss(label)
    screened_out = 0
    if check is not None:
        # the cells' own accelerations: the search's, plus what the beam had removed
        ground = check.on_ground(cand.range_m, cand.rate_mps,
                                 cand.accel_mps2 + _removed_accel(vc, cand.range_m))
        screened_out = int(ground.sum())
        cand = cand.take(~ground)
        if cand.value.size == 0:
            return miss(label + f" [ground: {screened_out} candidates, 0 cells rejected]")
    if cand.value.size > plan.candidates:
        cand = cand.top(plan.candidates, vc.range_window)
    thr = cfar_threshold(independent_cells(profile, vc, plan.n_accel), settings.pfa,
                         plan.search, settings.null_fits)
    search = TargetSearch(x, profile, plan.basis, noise, settings, plan.cell, plan.fan_block)
    fixes: list[RangeFix] = []
    rejected = 0
    while len(fixes) < max_targets:
        got = search.next(cand)
        if got is None:
            break
        fix = _fix(*got, thr, plan.basis, vc, profile, g, label)
        if fix.detected and check is not None and check.is_ground(fix):
            # ground clutter: subtract it and look again (a target may be behind it)
            rejected += 1
            if rejected > settings.max_ground_cells:
                break
            search.remove(got[0])
            continue
        fixes.append(fix)
        if not fix.detected:
            break
        if len(fixes) < max_targets:
            search.remove(got[0])
    if check is not None:
        note = (f" [ground: {screened_out} candidates, "
                f"{min(rejected, settings.max_ground_cells)} cells rejected"
                + (", limit reached]" if rejected > settings.max_ground_cells else "]"))
        label += note
        fixes = [replace(f, method=f.method + note) for f in fixes]
    return fixes or miss(label)


def _removed_accel(vc: ValidCue, range_m):
    """The acceleration the dwell's beam had removed at ``range_m``
    (:func:`radar.cued_beam.prepared_beam`): the cue's ``accel_window`` centre, else the
    line of sight's ``rho los_rate^2``."""
    return vc.accel_centre if vc.accel_centre else range_m * vc.los_rate**2


def _fix(alpha: np.ndarray, stat: float, level: float, thr: float, basis, vc: ValidCue,
         profile: RadarProfile, g: Geometry, label: str) -> RangeFix:
    """The fix of a refined cell: detected when its statistic over its local level passes
    ``thr``; SNR over that level; range, rate and acceleration at ``t_ref``."""
    ratio = stat / level
    snr = max(ratio - 1.0, 1e-3)
    range_std, rate_std = tone_crlb(profile, snr)
    rng, rate, accel = (float(z) for z in basis.state(alpha))
    return RangeFix(
        detected=bool(ratio > thr), range=rng, range_rate=rate,
        t_ref=g.t_ref, snr_db=10 * math.log10(snr), range_std=range_std,
        range_rate_std=rate_std, method=label, accel=_removed_accel(vc, rng) + accel,
        threshold_db=10 * math.log10(thr))
