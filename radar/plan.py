"""What a dwell will search and what it will cost, inside a stated budget.

Before a dwell touches its cube, :func:`plan_dwell` chooses the search for the cue (the
keystone, the grouped acceleration search or the direct grid; 001 sec. IV-VII), the motion
basis of the refinement and every grid size of stage 1 and the screen, and from those
sizes its cost: **cells**, the terms its sums form (a butterfly of an FFT, an add of the
grouped search, a multiply-add of the screen's DFT; each search's ``cells()`` says which),
and **memory**, an upper bound on the working arrays beyond the cube (each search's
``bytes()``). A plan over ``RangeSettings.max_cells`` or ``max_memory_mib`` is made
coarser, one step at a time, in this order:

1. the screen's acceleration fan runs in blocks of candidates (memory only: the same
   result);
2. fewer candidates screened (halved, down to 16);
3. the grouped search keeps fewer coarse cells per acceleration (halved, down to 8) and
   uses shorter groups (halved, down to 4 chirps: less work, less sensitivity);
4. the keystone search uses a shorter leading part of each chirp (down to 64 samples);

and if it still does not fit, the dwell is refused: :func:`radar.estimate_range` returns
``detected=False`` with ``method`` ``"refused: ..."`` naming what was too large. The
direct grid is dropped for the stage-1 search when it does not fit. The paper's detectors
(comparison methods) are refused rather than coarsened.

:func:`dwell_budget` is the same plan for a :class:`radar.Cue`: what the scheduler can ask
before it sends a cue.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from radar import detectors, groups
from radar.candidates import (
    Cell,
    KeystoneSizes,
    grid_candidates,
    group_cell,
    model_order,
)
from radar.dwell import Geometry
from radar.ml import _OVERSAMPLE, ChirpModel
from radar.motion import MotionBasis, ncv_eigenvalue, pca_coefficient_bound, pca_components
from radar.parallel import n_workers
from radar.profile import RadarProfile
from radar.screen import ScreenSizes, fan_top, screen_steps
from radar.settings import RangeSettings
from radar.threshold import accel_cells
from radar.types import Cue, ValidCue

MIB = 2.0**20
#: the floors of the coarsening steps (module docstring)
MIN_CANDIDATES, MIN_KEEP, MIN_GROUP, MIN_COLUMNS = 16, 8, 4, 64


@dataclass(frozen=True)
class DwellPlan:
    """One dwell's search (module docstring). ``stage1`` holds the sizes of the search that
    runs (``KeystoneSizes``, ``groups.AccelGrid``, or the grid's ``(candidates, cell,
    label)``); ``candidates`` are screened, the fan ``fan_block`` at a time (None: all)."""

    search: str
    label: str = ""
    stage1: object = None
    basis: MotionBasis | None = None
    cell: Cell | None = None
    n_accel: float = 1.0
    candidates: int = 0
    fan_block: int | None = None
    cells: float = 0.0
    memory_bytes: float = 0.0
    coarsened: tuple[str, ...] = ()
    refused: str | None = None
    screen: ScreenSizes | None = field(default=None, repr=False)
    stage_cells: float = 0.0
    stage_bytes: float = 0.0
    screen_bytes: float = 0.0
    base_bytes: float = 0.0


@dataclass(frozen=True)
class DwellBudget:
    """What a cue will cost (:func:`dwell_budget`): the search, its ``cells`` and
    ``memory_mib`` against the settings' limits, what will be made coarser to fit, and why
    it will be refused (None: it will run)."""

    search: str
    cells: float
    memory_mib: float
    max_cells: float
    max_memory_mib: float
    coarsened: tuple[str, ...]
    refused: str | None

    @property
    def will_coarsen(self) -> bool:
        return bool(self.coarsened)

    @property
    def will_run(self) -> bool:
        return self.refused is None


def dwell_budget(profile: RadarProfile, cue: Cue, settings: RangeSettings | None = None,
                 method: str = "auto") -> DwellBudget:
    """What :func:`radar.estimate_range` will search for ``cue`` and what it will cost.

    Pure and cheap (no cube): the scheduler can size its cues with it. A cue that leaves
    the acceleration to the profile's span runs two searches (:func:`searches`): their
    cells add, the memory is the larger, and a refused one is named in ``coarsened``.
    Raises ValueError for a cue outside the profile (as ``estimate_range`` does).
    """
    settings = settings or RangeSettings()
    plans = [plan_dwell(profile, v, s, method)
             for v, s in searches(profile, cue.validated(profile), method, settings)]
    ran = [p for p in plans if p.refused is None]
    notes = tuple(n for p in ran for n in p.coarsened) + tuple(
        f"{p.search} search refused" for p in plans if p.refused is not None and ran)
    return DwellBudget(
        "+".join(p.search for p in (ran or plans)), sum(p.cells for p in ran),
        max((p.memory_bytes for p in ran), default=0.0) / MIB, settings.max_cells,
        settings.max_memory_mib, notes,
        None if ran else "; ".join(p.refused for p in plans))


def searches(profile: RadarProfile, vc: ValidCue, method: str,
             settings: RangeSettings) -> list[tuple[ValidCue, RangeSettings]]:
    """The searches a cue asks for: one, or, for a cue that leaves the acceleration to the
    profile's span (``vc.accel_span``) under ``method="auto"``, a nearly-constant-velocity
    search and one over the whole span, each at half the false-alarm probability (so the
    dwell's stays ``settings.pfa``). The keystone and ``ml-pca`` methods search constant
    velocity only; the others the span; ``settings.search_accel_span=False`` keeps
    constant velocity alone."""
    if vc.accel_span <= 0:
        return [(vc, settings)]
    cv = replace(vc, accel_span=0.0)
    full = replace(vc, accel_max=vc.accel_span, accel_span=0.0)
    if method in ("keystone", "ml-pca") or (method == "auto" and not settings.search_accel_span):
        return [(cv, settings)]
    if method != "auto":
        return [(full, settings)]
    half = replace(settings, pfa=settings.pfa / 2)
    first = plan_dwell(profile, cv, half, method)
    left = settings.max_cells - (first.cells if first.refused is None else 0.0)
    return [(cv, half), (full, replace(half, max_cells=max(left, 1.0)))]


def plan_dwell(profile: RadarProfile, vc: ValidCue, settings: RangeSettings,
               method: str = "auto") -> DwellPlan:
    """The search for a validated cue, coarsened to the budget or refused (module docstring)."""
    if method in detectors.PAPER_METHODS:
        return _paper_plan(profile, vc, settings, method)
    g = Geometry.of(profile)
    order = model_order(profile, vc, settings)
    grid = None if method in ("keystone", "groups") else grid_candidates(profile, vc, g,
                                                                         settings)
    if grid is not None:
        plan = _fit(_build(profile, vc, settings, method, "grid", order, grid, {}), profile,
                    vc, settings, method, order, grid)
        if plan.refused is None and not plan.coarsened:
            return plan
    search = method if method in ("keystone", "groups") else (
        "keystone" if order == 1 else "groups")
    return _fit(_build(profile, vc, settings, method, search, order, None, {}), profile, vc,
                settings, method, order, None)


def _build(profile: RadarProfile, vc: ValidCue, settings: RangeSettings, method: str,
           search: str, order: int, grid, knobs: dict) -> DwellPlan:
    """The plan of ``search`` with the coarsening ``knobs`` (``n_cols``, ``n``, ``keep``,
    ``candidates``, ``fan_block``), its cells and memory."""
    g = Geometry.of(profile)
    n_c, n_s = profile.chirps_per_dwell, profile.samples_per_chirp
    workers = n_workers(settings.workers)
    n_accel = accel_cells(profile, vc, settings)
    if search == "grid":
        cand, cell, label = grid
        order = max(order, 2 if vc.accel_max > 0 else 1)
        stage1, k, stage_cells, stage_bytes = grid, cand.value.size, 0.0, cand.value.size * 96.0
    elif search == "keystone":
        stage1 = KeystoneSizes.of(profile, vc, settings, knobs.get("n_cols"))
        cell, label, k = stage1.cell, stage1.label, stage1.n_candidates
        stage_cells, stage_bytes = stage1.cells(), stage1.bytes(workers)
    else:
        n_best = settings.candidates // 8
        stage1 = groups.AccelGrid.of(profile, vc.rate_window, vc.accel_max, vc.range_window,
                                     n_best, knobs.get("n"), knobs.get("keep"))
        cell = group_cell(stage1)
        label = f"groups[{stage1.groups}x{stage1.n}]"
        k = min(settings.candidates, n_best * stage1.accels.size, stage1.kept)
        stage_cells, stage_bytes = stage1.cells(), stage1.bytes(workers)
    if method == "ml-pca" or (method == "auto" and order == 1 and search != "grid"):
        # nearly constant velocity: the PCA basis of the NCV model (001 sec. VI-B, "the
        # better choice for practical implementations") absorbs the velocity wander that a
        # straight line cannot follow over a long dwell
        n_pca = max(1, pca_components(g.duration, profile.f0, settings.pca_accel_noise,
                                      settings.coherence_min))
        basis = MotionBasis("pca-ncv", 1 + n_pca, g.t_ref, g.duration)
        label = f"{label}+ml-pca{n_pca}"
        # the first mode is searched over its eq. 26 box (coefficient of a unit-RMS mode:
        # variance lambda_0 / T_m), which a large wander needs: the phase has lobes every
        # eq. 17 step, so a local refinement from zero stops at the wrong one
        mode = pca_coefficient_bound(
            ncv_eigenvalue(0, g.duration, settings.pca_accel_noise) / g.duration, n_pca,
            settings.pca_eps_b)
        cell = replace(cell, mode=mode)
        n_accel *= 1.0 + mode / basis.quantisation(profile.f0, settings.coherence_min)[2]
    else:
        basis = MotionBasis("poly", order, g.t_ref, g.duration)
        label = f"{label}+ml-poly{order}"
    k = min(k, knobs.get("candidates", k))
    top = fan_top(cell, settings)
    k_fan = k if top is None else min(top, k)
    f_design = ChirpModel.for_profile(profile, basis).design()[0]
    sizes = ScreenSizes.of(profile, basis, screen_steps(profile, basis, settings), cell,
                           f_design, profile.sample_rate / (_OVERSAMPLE * n_s))
    fan_block = knobs.get("fan_block")
    screen_bytes = sizes.bytes(k, fan_block or k_fan, workers, n_s)
    # the dwell's beam lives throughout (its searches share it, radar.cued_beam.dwell_beam);
    # a search that removes a known acceleration keeps its own beam beside it, and the
    # removal takes a few beams at once
    removes = bool(vc.accel_centre or vc.los_rate > 0)
    base = (16.0 if removes else 8.0) * n_c * n_s
    prepare = (48.0 if removes else 0.0) * n_c * n_s
    memory = base + max(prepare, stage_bytes, screen_bytes)
    return DwellPlan(search, label, stage1, basis, cell, n_accel, k, fan_block,
                     stage_cells + sizes.cells(k, k_fan), memory, (), None, sizes,
                     stage_cells, stage_bytes, screen_bytes, base)


def _fit(plan: DwellPlan, profile: RadarProfile, vc: ValidCue, settings: RangeSettings,
         method: str, order: int, grid) -> DwellPlan:
    """Coarsen ``plan`` step by step (module docstring) until it fits, or refuse it."""
    max_cells, max_bytes = settings.max_cells, settings.max_memory_mib * MIB
    knobs: dict = {}
    k0 = plan.candidates
    while plan.cells > max_cells or plan.memory_bytes > max_bytes:
        sizes, k, stage1 = plan.screen, plan.candidates, plan.stage1
        k_fan = k if fan_top(plan.cell, settings) is None else min(k, settings.fan_candidates)
        block = plan.fan_block or k_fan
        over_cells = plan.cells > max_cells
        screen_over = plan.base_bytes + plan.screen_bytes > max_bytes
        stage_over = plan.base_bytes + plan.stage_bytes > max_bytes
        is_groups = isinstance(stage1, groups.AccelGrid)
        if screen_over and sizes.n_a and block > 1:
            # the fan in blocks first: the same result in less memory
            rest = plan.base_bytes + plan.screen_bytes - sizes.fan_bytes(block)
            fit = int((max_bytes - rest) // sizes.fan_bytes(1))
            knobs["fan_block"] = max(1, min(block - 1, fit))
        elif plan.search == "grid":
            return replace(plan, refused="the grid is over the budget")
        elif k > MIN_CANDIDATES and (screen_over or (
                over_cells and plan.cells - plan.stage_cells > plan.stage_cells)):
            knobs["candidates"] = max(MIN_CANDIDATES, k // 2)
        elif is_groups and stage1.keep > MIN_KEEP and (
                stage_over or 27 * stage1.kept * stage1.groups > plan.stage_cells / 2):
            knobs["keep"] = max(MIN_KEEP, stage1.keep // 2)
        elif is_groups and stage1.n > MIN_GROUP and over_cells:
            knobs["n"] = max(MIN_GROUP, stage1.n // 2)
        elif isinstance(stage1, KeystoneSizes) and stage1.n_cols > MIN_COLUMNS:
            shrink = min(0.8, max_cells / plan.cells, max_bytes / plan.memory_bytes)
            knobs["n_cols"] = max(MIN_COLUMNS, int(stage1.n_cols * shrink))
        elif k > MIN_CANDIDATES:
            knobs["candidates"] = max(MIN_CANDIDATES, k // 2)
        else:
            return replace(plan, refused=(
                f"{plan.search} search needs {plan.cells:.2g} cells and "
                f"{plan.memory_bytes / MIB:.0f} MiB at its coarsest, over the budget of "
                f"{max_cells:.2g} cells and {settings.max_memory_mib:.0f} MiB: narrow the "
                "cue's rate, acceleration or range window"))
        plan = _build(profile, vc, settings, method, plan.search, order, grid, knobs)
    return replace(plan, coarsened=tuple(_notes(plan, knobs, k0, profile.samples_per_chirp)))


def _notes(plan: DwellPlan, knobs: dict, k0: int, n_s: int) -> list[str]:
    """What the coarsening changed, in words (the fan's blocks change no result)."""
    notes = []
    if "candidates" in knobs:
        notes.append(f"{plan.candidates} of {k0} candidates screened")
    if "n_cols" in knobs:
        notes.append(f"stage 1 on {plan.stage1.n_cols} of {n_s} samples per chirp")
    if "n" in knobs:
        notes.append(f"groups of {plan.stage1.n} chirps")
    if "keep" in knobs:
        notes.append(f"{plan.stage1.keep} coarse cells kept per acceleration")
    return notes


def _paper_plan(profile: RadarProfile, vc: ValidCue, settings: RangeSettings,
                method: str) -> DwellPlan:
    """The paper detectors' cost: a range-bin shift and slow-time FFT per hypothesis."""
    n_c, n_s = profile.chirps_per_dwell, profile.samples_per_chirp
    n_hyp = len(detectors.hypotheses(profile, vc.rate_window, vc.accel_max)[0])
    cells = float(n_hyp) * n_c * n_s * (1 + math.log2(max(n_c, 2)))
    memory = 8.0 * n_c * n_s * 8 + n_hyp * n_s * 8.0
    plan = DwellPlan(method, f"{method}+shift", cells=cells, memory_bytes=memory)
    if cells > settings.max_cells or memory > settings.max_memory_mib * MIB:
        return replace(plan, refused=(
            f"{method} needs {cells:.2g} cells and {memory / MIB:.0f} MiB ({n_hyp} "
            f"hypotheses), over the budget of {settings.max_cells:.2g} cells and "
            f"{settings.max_memory_mib:.0f} MiB"))
    return plan


