"""The settings of :func:`radar.estimate_range`: one typed, validated object that every
stage of the estimator reads (below all of them)."""

from __future__ import annotations

import math
from dataclasses import dataclass

#: coherent stage-1 cells at which ``RangeSettings.candidates`` applies in full (the 001
#: Fig. 3 window, +-5.8 m/s, has 1.8e7; +-50 m/s 1.4e8; track-cued windows 1e5-1e6)
CANDIDATE_CELLS = 1e7


@dataclass(frozen=True)
class RangeSettings:
    """Tuning of :func:`estimate_range`; every field has a documented default.

    pfa : false-alarm probability per dwell (noise-only cube reported as detected).
    search_cells : stage-1 budget in range x rate cells; a wider search uses a leading
        fraction of each chirp (never less than ``min_fraction``).
    candidates : stage-1 cells screened on all the data in a search of ``CANDIDATE_CELLS``
        coherent cells or more, fewer in proportion for smaller searches (never fewer than
        ``fan_candidates``). Stage 1 loses up to 3.9 dB each to range and rate straddle; at
        the UAM demand's 17 dB (+-50 m/s, 1.4e8 cells) a straddling true cell ranked up to
        about 340th: 96 candidates missed 4 of 32 such dwells, 384 one (constant velocity
        at 16 dB, +-5.8 m/s: 3 and 1).
    fan_candidates : the best screened candidates whose first PCA mode is searched over its
        eq. 26 box.
    doppler_oversample : Q of the keystone's slow-time spectra.
    jerk_max_mps3 : bound on ``|rho'''|`` for the Lagrange model-order rule (eq. 21).
    coherence_min : C_min of the quantisation rule (eq. 17).
    pca_accel_noise : q (m^2/s^3) of the NCV model behind ``ml-pca`` (eqs. 25-27).
    pca_eps_b : probability that the PCA coefficients leave their eq. 26 box; the first
        mode is searched over that box, the others refined locally.
    grid_rows : largest direct ML grid (range x rate x acceleration points, each scanned
        in rate by an FFT) searched as is, for track-cued dwells; wider cues use the
        keystone or grouped searches.
    workers : threads for independent folds and groups (None: all cores; 1: serial).
    null_fits : per-search ``(offset, scale)`` of the noise-maximum law, overriding
        ``NULL_FITS`` (fit them for a new profile with ``sim.campaign.calibrate_null``).
    max_cells : the budget of a dwell's work, in cells: the terms its sums form (a butterfly
        of an FFT, an add of the grouped search, a multiply-add of the screen's DFT;
        :mod:`radar.plan`): 0.4-3 ns each on one core of the development machine. The
        benchmark's dwells need 1.6e8-1.7e9, a radarlog77 track dwell with an acceleration
        window about 8e9. A search over it is made coarser, or refused (``detected=False``,
        ``method`` ``"refused: ..."``).
    max_targets : the most targets :func:`radar.estimate_ranges` reports from one dwell.
    search_accel_span : a cue without ``accel_max`` (the profile's acceleration span,
        CONTRACT.md 3) runs a constant-velocity and an accelerating search, each at half
        ``pfa``; False runs the constant-velocity search alone (cheaper, blind to
        manoeuvres: a 1 m/s^2 target is lost at 24 GHz over a 1 s dwell).
    max_ground_cells : the most detections per search rejected as ground clutter
        (:mod:`radar.clutter`; a cue with ``platform_velocity`` and ``height_agl_m``): each is
        subtracted and the search goes on, so the ground neither ends the search nor hides a
        target behind it; past this many the search stops (its cost stays bounded).
    ground_cone_deg : the cue's direction uncertainty (deg) over which the clutter test's
        target hypothesis searches (the camera's bearing error, a fraction of a beamwidth).
    ground_ridge_mps : cells up to this far (m/s) beyond the ground's Doppler ridge are tested
        against the ridge's direction (its Doppler sidelobes).
    ground_margin : how much better (in channel noise variances) one source near the cue must
        explain a detection than the ground does for it to be reported: the log-likelihood
        ratio the target hypothesis must win by, since the ground is certainly on its locus
        and a target may not be. On the ground itself the difference is about a unit
        exponential (the GLRT of one direction's two parameters), so each ground detection
        passes with a probability below ``exp(-margin)``: 6 keeps a handful of them per
        dwell inside ``pfa``'s share (radar.clutter).
    ground_screen_margin : the same for a stage-1 cell (lower: its channel vector is a
        straddling cell's, a few dB weaker than the refined one's, and whatever passes is
        tested again, exactly, as a detection).
    ground_locus_contrast : a cell that one source near the cue fits as well as noise
        allows and that stands this many times (in power) over the cells along the ground's
        locus through it is tested against its own fold's ground alone: no alias of the
        ground, which is spread along the locus by its migration's mismatch, makes a point
        that strong (radar.clutter, "Folds"). 20 (13 dB) sits over the ground's own
        fluctuation among the cells a dwell tests.
    max_memory_mib : the budget of a dwell's working memory beyond its cube (MiB; an upper
        bound from the search's sizes, :mod:`radar.plan`); the benchmark's dwells need at
        most about 240.
    """

    pfa: float = 1e-2
    search_cells: float = 200e6
    min_fraction: float = 0.4
    candidates: int = 384
    fan_candidates: int = 96
    doppler_oversample: int = 4
    jerk_max_mps3: float = 0.0
    coherence_min: float = 0.5
    pca_accel_noise: float = 1e-4
    pca_eps_b: float = 0.01
    grid_rows: int = 3000
    workers: int | None = None
    null_fits: dict | None = None
    max_cells: float = 1e10
    max_targets: int = 8
    search_accel_span: bool = True
    max_memory_mib: float = 512.0
    max_ground_cells: int = 32
    ground_cone_deg: float = 3.0
    ground_ridge_mps: float = 1.0
    ground_margin: float = 6.0
    ground_screen_margin: float = 4.0
    ground_locus_contrast: float = 20.0

    def __post_init__(self) -> None:
        if not 0 < self.pfa < 1:
            raise ValueError(f"RangeSettings.pfa must be in (0, 1), got {self.pfa}")
        if not 0 < self.min_fraction <= 1:
            raise ValueError("RangeSettings.min_fraction must be in (0, 1]")
        for name in ("max_cells", "max_memory_mib"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"RangeSettings.{name} must be a positive finite number, "
                                 f"got {value!r}")
        if isinstance(self.max_ground_cells, bool) or not isinstance(
                self.max_ground_cells, int) or self.max_ground_cells < 0:
            raise ValueError("RangeSettings.max_ground_cells must be an integer >= 0, got "
                             f"{self.max_ground_cells!r}")
        for name in ("ground_cone_deg", "ground_ridge_mps", "ground_margin",
                     "ground_screen_margin", "ground_locus_contrast"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"RangeSettings.{name} must be a finite number >= 0, "
                                 f"got {value!r}")
        if min(self.candidates, self.fan_candidates, self.doppler_oversample,
               self.max_targets) < 1:
            raise ValueError("RangeSettings.candidates, fan_candidates, doppler_oversample "
                             "and max_targets must be >= 1")
