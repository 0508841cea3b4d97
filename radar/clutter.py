"""Ground-clutter rejection of the cued dwell's detections (issue 14 item 3, CONTRACT.md 3).

With the cue's ``platform_velocity`` ``v`` and ``height_agl_m`` ``h`` the stationary ground's
echo is predictable (:mod:`radar.ground`): at slant range ``r`` the ground lies at depression
``psi = asin(h / r)`` and its range rate at ground azimuth ``phi`` is

    rate(phi) = -sin(psi) v_d - cos(psi) |v_h| cos(phi - phi_v),

``v_d`` the vertical and ``v_h`` the horizontal part of ``v``, ``phi_v`` the azimuth of
``v_h``. A range-rate cell ``(r, v)`` on the ground's locus therefore holds ground from at
most two mirror azimuths ``phi_v +- acos(q)``, ``q = (-v - sin(psi) v_d) / (cos(psi)
|v_h|)`` (:meth:`GroundCheck.hypotheses`); at the ridge (``|q| = 1``) the two merge. A
planar array cannot tell front from back (``u`` and its mirror through the array plane steer
alike), so ground behind the radar would steer like ground (or a target) in front; but its
echo is ``front_to_back_db`` down both ways (40 dB for the default patch, ``RadarProfile
.element_gain``), so ground behind the radar is no hypothesis (as one, it took targets ahead
for the ground behind at a far fold).

**The test** (:class:`GroundCheck`, :func:`span_residual`): the detection's channel
vector ``y`` (the matched filter of each receiver alone at the fix's range, rate and
acceleration, :func:`radar.doa.channel_amplitudes`) is fitted by two hypotheses,

* *target*: one source near the cue, ``min_u ||y||^2 - |a(u)^H y|^2 / N`` over directions
  ``u`` within ``cue_cone_deg`` of the cue (the camera's bearing error);
* *ground*: sources anywhere in the span of the ground's steering vectors at the cell,
  ``||P_perp(A_g) y||^2``, ``A_g = [a(u(+phi)), a(u(-phi))]``, minimised over the cell's
  uncertainty: one range bin either side, one Doppler bin either side, and the Doppler folds
  the dwell does not resolve (next paragraph);

and the cell is ground when its own ground (fold 0) lies inside the cue's cone (the two
hypotheses are then the same directions: :meth:`GroundCheck.in_cone`), or unless one source
near the cue explains ``y`` better by a margin,
``R_g <= R_t + m sigma^2`` (``RangeSettings.ground_margin``, ``m = 6``; ``sigma^2`` the noise
variance of a channel's matched filter, from the range-Doppler median of channel 0, which
clutter does not raise). The two residuals are the GLRT's (Gaussian noise, unknown
amplitudes): the likelihood ratio of the hypotheses is ``exp((R_t - R_g) / sigma^2)``, and
the ground, certainly on its locus, must lose by ``e^m`` (a target may not be there; ground
a few degrees from the cue in elevation, which the two rows of daa24 hardly resolve, ties
otherwise and was reported on the ridge's folds). A target on the ground's Doppler but at
another elevation (a drone hovering below the flight path) survives because the ground's
depression at its range differs from its own: the ground fit then leaves the target's part
orthogonal to ``A_g``, ``R_g ~ (1 - a_t^H P(A_g) a_t / N) |b|^2 N``, while ``R_t`` is noise.
The array's elevation aperture (two rows at ``lambda / 2`` for daa24) sets how far apart the
depressions must be at a given SNR: that closed form against the noise's residual.

**Folds.** The slow-time phase aliases every ``rate_span``; a dwell tells folds apart only by
their range migration, ``k rate_span T`` after ``k`` folds, so a strong ground cell leaks into
its aliases at rates ``v + k rate_span`` and ranges ``r - k rate_span f0 T_c / beta`` (the
range-Doppler coupling of 000 eq. 1) with a loss that grows with ``k``: 64 chirps (the quick
test profile) migrate 0.4 m per fold, daa24's 1024 chirps 6.4 m (five range bins). Yet the
ground near the radar is 40-50 dB over the noise, and its aliases one to four folds away
were found over the threshold on daa24 (and up to 14 on the quick profile), so the ground of
every fold ``k`` whose cell lies on the locus is a hypothesis. (Admitting only the folds
whose beam statistic comes near the detection's failed: the detection's fitted acceleration
absorbs part of an alias's mismatch, and its source moved by the fold was found up to 23 dB
below it.) The price: a target is tested against the ground of each fold at its range, the
nearest of which lies within a fold's rate (44 deg of azimuth) of the ridge straight ahead,
at the ground's depression; it survives by the depression's difference from its own.

Where that difference is too small for two rows (a target whose rate lies a whole number
of folds from the ridge's, within the ridge band of the aliases: about 20 % of the rates of
a target nearer than the ground, its alias 1-6 deg from the cue), the cell is tested
against its own fold's ground alone when nothing but a point of its own fold can be there
(:meth:`GroundCheck.stands_out`): one source near the cue fits it within noise
(``FIT_QUANTILE``), its acceleration sweeps little rate over the dwell (``SWEEP_MAX_MPS``)
or sweeps clear of every fold's ridge (:meth:`GroundCheck.sweep_clear`),
and in its best beam of the cue's cone it is one Doppler bin wide (``DOPPLER_CONTRAST``
over its rates 2-4 bins away), stands ``locus_min`` over the cells along the ground's locus
through it (range bins either side, at the rate the ridge's rate moves to there: the
ground, and its aliases, are continuous along it) and ``FOLD_DOMINANCE`` over its own
aliases one to ``ALIAS_FOLDS`` folds away (an alias is about as strong as its source, a
point's own fold stands over its aliases). A target there is then found (near-target
seeds 0-17 at 22 dB: 17 found, 14 before) and the ground's aliases are not (clutter-only
seeds 0-17: no report; with the locus test alone, or the fold test without its two bins
of Doppler, ridge aliases were reported on seeds 4 and 7).

**Ridge.** The ground's Doppler spectrum at a range ends at the ridge ``|q| = 1``, where it
piles up (the azimuth extent of a Doppler bin diverges there); its Doppler sidelobes reach
cells just beyond it with the ridge's direction. A cell within ``ridge_tolerance_mps`` beyond
the ridge is tested against the ridge's direction, and a cell that near the ridge on either
side also against the ground across the band inside it, ``RIDGE_BAND_STEPS`` mirror pairs out
to the azimuth ``acos(1 - tol / (cos(psi) |v_h|))`` (16 deg at 25 m/s and 1 m/s): the
refined rate of a ridge cell can sit a few hundredths of a m/s beyond the ridge while its
ground lies a few degrees off it (ground-acceptance: a fix at 1131 m, 1 Doppler bin beyond
the ridge, whose channel vector pointed 3.5 deg off it, passed the check and ranged a
hovering drone's track there). The ridge's aliases in other folds, already weakened by
their migration's mismatch, by half as much (each fold's band beyond the ridge is
blind where the ridge lies in the beam: 1 m/s would blind 16 % of the rates there; without
the aliases' band the ground's aliases were reported).

The check runs twice in a dwell (:mod:`radar.range_estimation`): on every stage-1 candidate,
with the quick channel vectors of :func:`radar.doa.cell_channels` (:meth:`GroundCheck
.on_ground`), so that the ground's cells leave the list before the refinement spends time on
them, and on every detection with the exact ones (:meth:`GroundCheck.is_ground`). A stage-1
cell whose channel vector is noise gets no verdict there and stays (a coarse search's cell
can miss a point's full-dwell peak by many Doppler bins; the ground fills its locus).
Without ``platform_velocity`` and ``height_agl_m`` there is no check (the local CFAR alone,
CONTRACT.md 3). The platform is taken level: the cue carries no attitude, so the local
vertical in the radar frame is the mounting's (:func:`radar.ground.down_in_radar`).

Axis order: channel vectors ``(n_rx,)``; steering matrices ``(n_dirs, n_rx)``; directions
``(..., 3)`` radar frame.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.stats

from frames import az_el_from_direction, direction_from_az_el
from radar.doa import cell_channels, channel_amplitudes, range_spectra, steering
from radar.dwell import beam_noise_floor
from radar.ground import down_in_radar, ground_directions, ground_rate_span, horizontal_basis
from radar.profile import RadarProfile
from radar.selection import CONTRAST_GUARD, CONTRAST_REF
from radar.types import Calibration, ValidCue

#: azimuth steps (each way) of the ground across the ridge band a cell near the ridge is
#: tested against (module docstring, "Ridge")
RIDGE_BAND_STEPS = 4
#: the target hypothesis' residual quantile on noise below which a cell counts as one source
#: near the cue (:attr:`GroundCheck.fit_max`)
FIT_QUANTILE = 0.999
#: folds each way whose alias of a cell :meth:`GroundCheck.stands_out` compares it with, and
#: the power its own fold must hold over each (2 = 3 dB)
ALIAS_FOLDS, FOLD_DOMINANCE = 3, 2.0
#: the most rate (m/s) a cell's acceleration may sweep over the dwell for
#: :meth:`GroundCheck.stands_out` to judge it when the sweep crosses a ridge of some fold: a
#: faster sweep gathers the ridge's piled-up ground (a -1.2 m/s^2 cell 15 dB over the noise,
#: nothing at constant rate, stood out by sweeping through a ridge alias's patches). A
#: sweep that stays clear of every fold's ridge is judged whatever its width
#: (:meth:`GroundCheck.sweep_clear`)
SWEEP_MAX_MPS = 0.25
#: the power a cell must hold over the mean of the cells ``_DOPPLER_SIDES`` Doppler bins from
#: it at its range (10 dB): a point at constant rate is one bin wide, the ground's Doppler
#: spectrum and an alias' (its migration's mismatch cuts its time in a range bin) are
#: wider (ground-acceptance's near-target seeds: 15 dB for the target, 4-5 dB for ridge
#: aliases that passed the other tests)
DOPPLER_CONTRAST = 10.0
_DOPPLER_SIDES = np.array([-4.0, -3.0, -2.0, 2.0, 3.0, 4.0])
#: the most power a quick cell loses to its straddle (3.9 dB at half a bin in range and in
#: rate, radar.doa.cell_channels), by which the first look's Doppler test is eased
_STRADDLE = 2.5
#: range and Doppler offsets (bins) about each alias' cell: the source of an alias lies
#: within two bins of it (a ridge's peak 0.5 range and 1.5 Doppler bins off: clutter-only
#: seed 4)
_ALIAS_STEPS = np.arange(-2.0, 2.01, 0.5)
#: cue-cone directions per axis of the target hypothesis' grid (a square grid cut to the
#: disc; the cone is a fraction of a beamwidth, so the grid's straddle is negligible)
_CONE_GRID = 7


def target_residual(y: np.ndarray, a_cue: np.ndarray) -> float:
    """The one-source residual ``||y||^2 - max_u |a(u)^H y|^2 / N`` over the steering
    vectors ``a_cue`` (n, n_rx), each of squared norm ``N = n_rx``."""
    n = y.size
    return float(np.vdot(y, y).real - np.max(np.abs(a_cue.conj() @ y) ** 2) / n)


@dataclass(frozen=True)
class GroundCheck:
    """The ground-locus test of one dwell (module docstring), built by :meth:`of`:
    :meth:`on_ground` tests stage-1 cells, :meth:`is_ground` a detection. The channels'
    range spectra and the noise are computed once, when first needed (:attr:`spectra`,
    :attr:`noise`)."""

    cube: np.ndarray
    profile: RadarProfile
    calibration: Calibration | None
    height_m: float
    velocity: np.ndarray
    down: np.ndarray
    a_cue: np.ndarray  # (n_cone, n_rx) steering vectors of the cue's cone
    ridge_tolerance_mps: float
    u_cue: np.ndarray  # (3,) the cue's direction
    cone_rad: float
    basis: tuple[np.ndarray, np.ndarray]  # horizontal_basis(down)
    margin: float  # in units of noise: what a detection's target hypothesis must win by
    screen_margin: float  # the same for a stage-1 cell (:meth:`on_ground`)
    locus_min: float  # the locus contrast that frees a cell from the ground's aliases

    @classmethod
    def of(cls, cube: np.ndarray, profile: RadarProfile, vc: ValidCue,
           calibration: Calibration | None, *, cue_cone_deg: float = 3.0,
           ridge_tolerance_mps: float = 1.0, margin: float = 6.0,
           screen_margin: float = 4.0, locus_contrast: float = 20.0) -> GroundCheck | None:
        """The check for ``vc``, or None without platform motion and height."""
        if vc.platform_velocity is None or vc.height_agl_m is None:
            return None
        az0, el0 = (float(a) for a in az_el_from_direction(vc.u))
        g = np.linspace(-1.0, 1.0, _CONE_GRID)
        da, de = (m.ravel() for m in np.meshgrid(g, g))
        inside = da**2 + de**2 <= 1.0 + 1e-9
        cone = math.radians(cue_cone_deg)
        dirs = direction_from_az_el(az0 + cone * da[inside], el0 + cone * de[inside])
        down = down_in_radar(None, profile.mounting_matrix)
        return cls(cube, profile, calibration, float(vc.height_agl_m),
                   np.asarray(vc.platform_velocity, float), down, steering(profile, dirs),
                   ridge_tolerance_mps, np.asarray(vc.u, float), cone, horizontal_basis(down),
                   float(margin), float(screen_margin), float(locus_contrast))

    @functools.cached_property
    def noise(self) -> float:
        """The noise variance of one channel's matched filter: the per-sample noise (the
        range-Doppler median of channel 0, which clutter does not raise) times the cube's
        samples."""
        p = self.profile
        return beam_noise_floor(self.cube[0]) * p.chirps_per_dwell * p.samples_per_chirp

    @functools.cached_property
    def spectra(self) -> np.ndarray:
        """The channels' range spectra (:func:`radar.doa.range_spectra`), for every
        :meth:`on_ground` of the dwell."""
        return range_spectra(self.cube)

    @functools.cached_property
    def fit_max(self) -> float:
        """The target hypothesis' residual (:func:`target_residual`) that one source near
        the cue exceeds with probability ``1 - FIT_QUANTILE``: the residual is the noise's
        outside the source's steering vector, a gamma variable of ``n_rx - 1`` complex
        degrees of freedom times the noise variance (a little less where the cone's best
        direction fits some noise too)."""
        return float(scipy.stats.gamma.ppf(FIT_QUANTILE, self.profile.n_rx - 1)) * self.noise

    @functools.cached_property
    def echo_min(self) -> float:
        """The channel vector's power ``||y||^2`` that noise alone exceeds with probability
        ``1 - FIT_QUANTILE`` (a gamma variable of ``n_rx`` complex degrees of freedom times
        the noise variance): under it a cell holds no echo whose direction could be
        judged."""
        return float(scipy.stats.gamma.ppf(FIT_QUANTILE, self.profile.n_rx)) * self.noise

    def hypotheses(self, range_m: float, rate_mps: float, folds: bool = True) -> tuple:
        """The ground hypotheses of a cell (module docstring): ``(fold (H,), range (H,),
        rate (H,), directions (H, 2, 3), valid (H, 2))``, one per Doppler fold ``k`` (all of
        them, or fold 0 alone) and range and Doppler bin either side whose cell lies on the
        ground's locus (fold 0 within the ridge tolerance, its aliases within half of it:
        module docstring), each with its two mirror azimuths (one
        where they merge or one is behind the radar: ``valid``); a hovering platform's ring
        is twelve pairs 30 deg apart. Vectorised over the hypotheses."""
        p = self.profile
        coupling = p.f0 * p.chirp_time / p.bandwidth
        top = float(np.linalg.norm(self.velocity)) + self.ridge_tolerance_mps + p.doppler_bin
        k_max = int(math.ceil((top + abs(rate_mps)) / p.rate_span)) if folds else 0
        k, dr, dv = (a.ravel() for a in np.meshgrid(np.arange(-k_max, k_max + 1), [-1, 0, 1],
                                                     [-1, 0, 1], indexing="ij"))
        r = range_m - k * p.rate_span * coupling + dr * p.range_bin
        v = rate_mps + k * p.rate_span + dv * p.doppler_bin
        on = r >= self.height_m
        k, r, v = k[on], r[on], v[on]
        s = self.height_m / r
        c = np.sqrt(1.0 - s * s)
        e1, e2 = self.basis
        vd = float(self.velocity @ self.down)
        vh = self.velocity - vd * self.down
        speed_h = float(np.linalg.norm(vh))
        excess = -v - s * vd
        # the ridge tolerance: fold 0's, its aliases' half (module docstring)
        tol = np.where(k == 0, 1.0, 0.5) * self.ridge_tolerance_mps
        if speed_h < 1e-9:
            # hover: the whole ring closes at one rate; twelve pairs of azimuths 30 deg
            # apart, around it, are its hypotheses
            hit = np.abs(excess) <= tol
            a0 = np.arange(12) * (math.pi / 6)
            n = int(hit.sum())
            k, r, v = (np.repeat(x[hit], 12) for x in (k, r, v))
            phi = np.stack([np.tile(a0, n), np.tile(a0 + math.pi / 6, n)], axis=1)
            ok = np.ones(phi.shape, bool)
        else:
            phi_v = math.atan2(float(vh @ e2), float(vh @ e1))
            q = excess / (c * speed_h)
            band = tol / (c * speed_h)  # the ridge band's width in q
            hit = np.abs(q) <= 1.0 + band
            k, r, v, q, band = k[hit], r[hit], v[hit], q[hit], band[hit]
            d = np.arccos(np.clip(q, -1.0, 1.0))
            # near the ridge, the ground of the whole band inside it too (module docstring)
            near = np.abs(q) >= 1.0 - band
            spread = np.arccos(np.clip(1.0 - band[near], -1.0, 1.0))
            steps = np.arange(1, RIDGE_BAND_STEPS + 1) / RIDGE_BAND_STEPS
            base = np.where(q[near] > 0, 0.0, math.pi)
            extra = (base[:, None] + spread[:, None] * steps[None, :]).ravel()
            rep = np.repeat(np.nonzero(near)[0], RIDGE_BAND_STEPS)
            k, r, v = (np.concatenate([x, x[rep]]) for x in (k, r, v))
            d = np.concatenate([d, extra])
            phi = phi_v + np.stack([d, -d], axis=1)
            ok = np.stack([np.ones(d.size, bool), np.abs(np.sin(d)) > 1e-9], axis=1)
        u = ground_directions(r[:, None], self.height_m, phi, self.down)
        ok &= u[..., 0] > 0  # the ground in front (module docstring)
        keep = ok.any(axis=1)
        return k[keep], r[keep], v[keep], u[keep], ok[keep]

    def ground_residual(self, y: np.ndarray, range_m: float, rate_mps: float) -> float:
        """``R_g``: the least residual of ``y`` (n_rx,) outside the span of a hypothesis'
        steering vectors (:meth:`hypotheses`); ``inf`` where no ground lies."""
        *_, u, ok = self.hypotheses(range_m, rate_mps)
        return span_residual(y, steering(self.profile, u), ok)

    def in_cone(self, range_m: float, rate_mps: float) -> bool:
        """Whether the cell's own ground (fold 0) lies inside the target hypothesis' cone:
        there the two hypotheses are the same directions and no channel vector tells them
        apart, and the ground is certainly there while a target may not be, so the cell is
        ground (a target on the ground's locus in range, rate and direction at once is one
        the radar cannot see; the camera still does)."""
        *_, u, ok = self.hypotheses(range_m, rate_mps, folds=False)
        return self._cone_hit(u, ok)

    def _cone_hit(self, u: np.ndarray, ok: np.ndarray) -> bool:
        return bool(np.any((u @ self.u_cue >= math.cos(self.cone_rad)) & ok))

    def stands_out(self, range_m, rate_mps, accel_mps2) -> np.ndarray:
        """``(K,)``: whether each cell is a point of its own fold, not part of the ground's
        locus nor any fold's alias (module docstring, "Folds"), in its best beam of the
        cue's cone:

        * its power is ``DOPPLER_CONTRAST`` times the mean of the cells 2-4 Doppler bins
          either side at its range: a point in Doppler;
        * its power over the mean power of the cells along the ground's locus through it
          is at least ``locus_min``: ``CONTRAST_REF`` range bins each side beyond
          ``CONTRAST_GUARD`` (:mod:`radar.selection`), each at the rate the ridge's rate has
          moved by there, ``v + ridge(r') - ridge(r)`` (:func:`radar.ground
          .ground_rate_span`), which holds for every fold's alias of the ground alike;
        * its power is ``FOLD_DOMINANCE`` times that of the same cell ``k`` folds away
          (``k = +-1 .. +-ALIAS_FOLDS``: rate ``v + k rate_span``, range moved by the
          range-Doppler coupling), each the best within two range and Doppler bins: a
          cell that is another fold's alias is about as strong as that fold's (the
          ground's ridge one fold from its own was within 0.2-3 dB of it), a point's own
          fold stands 4-8 dB over its aliases.

        Each cell is taken at its peak within half a bin of range and rate (once a first
        look at it as given, eased by ``_STRADDLE``, has found it narrow in Doppler), its
        references (the ground's, stationary) at its acceleration and at rest; quick
        channel vectors (:func:`radar.doa.cell_channels`) for it and its references alike,
        every cell's at once, stage by stage."""
        p = self.profile
        r, v, acc = (np.array(z, float) for z in np.broadcast_arrays(
            *(np.atleast_1d(np.asarray(z, float)) for z in (range_m, rate_mps, accel_mps2))))
        out = np.zeros(r.size, bool)
        if r.size == 0:
            return out

        def channels(rr, vv, aa):
            """The cells ``(K, m)`` about each of ``K`` cells: ``(K, m, n_rx)``."""
            y = cell_channels(self.cube, p, rr.ravel(), vv.ravel(),
                              np.broadcast_to(aa, rr.shape).ravel(), self.calibration,
                              spectra=self.spectra)
            return y.reshape(rr.shape + (p.n_rx,))

        w = np.empty((r.size, p.n_rx), complex)  # each cell's best beam of the cone
        power = np.empty(r.size)

        def point(idx, y0):
            w[idx] = self.a_cue[np.argmax(np.abs(y0 @ self.a_cue.conj().T), axis=1)]
            power[idx] = np.abs(np.einsum("kr,kr->k", y0, w[idx].conj())) ** 2

        def beam_power(idx, rr, vv, ground: bool):
            pw = np.abs(np.einsum("kmr,kr->km", channels(rr, vv, acc[idx, None]),
                                  w[idx].conj())) ** 2
            moving = np.nonzero(acc[idx] != 0.0)[0]
            if ground and moving.size:  # the ground is stationary: measured at rest too
                pw[moving] = np.maximum(pw[moving], np.abs(np.einsum(
                    "kmr,kr->km", channels(rr[moving], vv[moving],
                                           np.zeros((moving.size, 1))),
                    w[idx[moving]].conj())) ** 2)
            return pw

        def narrow(idx, contrast):
            sides = beam_power(idx, np.repeat(r[idx, None], _DOPPLER_SIDES.size, axis=1),
                               v[idx, None] + _DOPPLER_SIDES * p.doppler_bin, ground=False)
            return idx[power[idx] >= contrast * sides.mean(axis=1)]

        # a first look at the cell as given, the Doppler test eased by the most a straddle
        # costs, then the survivors at their peak within half a bin each way
        idx = np.arange(r.size)
        point(idx, channels(r[:, None], v[:, None], acc[:, None])[:, 0])
        idx = narrow(idx, DOPPLER_CONTRAST / _STRADDLE)
        if idx.size:
            dr, dv = (m.ravel() for m in np.meshgrid([-0.5, 0.0, 0.5], [-0.5, 0.0, 0.5]))
            ys = channels(r[idx, None] + dr * p.range_bin, v[idx, None] + dv * p.doppler_bin,
                          acc[idx, None])
            best = np.argmax(np.einsum("kmr,kmr->km", ys.conj(), ys).real, axis=1)
            r[idx] += dr[best] * p.range_bin
            v[idx] += dv[best] * p.doppler_bin
            point(idx, ys[np.arange(idx.size), best])
            idx = narrow(idx, DOPPLER_CONTRAST)
        if idx.size:
            j = np.r_[-(CONTRAST_GUARD + CONTRAST_REF):-CONTRAST_GUARD,
                      CONTRAST_GUARD + 1:CONTRAST_GUARD + CONTRAST_REF + 1]

            def ridge(rr):
                return ground_rate_span(np.maximum(rr, self.height_m), self.height_m,
                                        self.velocity, self.down)[0]

            r_locus = r[idx, None] + j * p.range_bin
            v_locus = v[idx, None] + ridge(r_locus) - ridge(r[idx, None])
            locus = beam_power(idx, r_locus, v_locus, ground=True)
            idx = idx[power[idx] >= self.locus_min * locus.mean(axis=1)]
        if idx.size:
            k, dr, dv = (g.ravel() for g in np.meshgrid(
                np.r_[-ALIAS_FOLDS:0, 1:ALIAS_FOLDS + 1], _ALIAS_STEPS, _ALIAS_STEPS,
                indexing="ij"))
            coupling = p.f0 * p.chirp_time / p.bandwidth
            r_alias = r[idx, None] - k * p.rate_span * coupling + dr * p.range_bin
            v_alias = v[idx, None] + k * p.rate_span + dv * p.doppler_bin
            alias = beam_power(idx, r_alias, v_alias, ground=True)
            idx = idx[power[idx] >= FOLD_DOMINANCE * alias.max(axis=1)]
        out[idx] = True
        return out

    def sweep_clear(self, range_m: float, rate_mps: float, accel_mps2: float) -> bool:
        """Whether the rates a cell sweeps over the dwell, ``rate +- |accel| T / 2`` widened
        by the aliases' ridge tolerance (half of ``ridge_tolerance_mps``), stay clear of
        every fold's ridge, ``ridge + k rate_span`` for both ridges (closing and opening
        ground) at every range the cell crosses over the dwell, ``range +- |rate| T / 2``
        (the ridge's rate moves with range: :func:`radar.ground.ground_rate_span`). Such a
        sweep crosses only ground spread in Doppler, which the Doppler and locus tests of
        :meth:`stands_out` measure at the cell's own acceleration; a sweep through a ridge
        gathers the ridge's piled-up ground (``SWEEP_MAX_MPS``). Without it a target closing
        faster than any ground, tested against the ground's aliases of many folds (one of
        which lies near its own azimuth, where two elevation rows hardly tell the ground's
        depression from its elevation), was blind whenever it accelerated by more than
        0.25 m/s^2 (enc-1-0004's VTOL, 0.5 m/s^2 at 1.9 km, issue 15)."""
        p = self.profile
        half = 0.5 * abs(accel_mps2) * p.dwell_time + 0.5 * self.ridge_tolerance_mps
        reach = 0.5 * abs(rate_mps) * p.dwell_time
        ranges = np.maximum([range_m - reach, range_m + reach], self.height_m)
        lo, hi = ground_rate_span(ranges, self.height_m, self.velocity, self.down)
        for ridge in (lo, hi):  # each ridge's rates over the ranges crossed
            d_lo = rate_mps - half - float(ridge.max())
            d_hi = rate_mps + half - float(ridge.min())
            if math.floor(d_hi / p.rate_span) >= math.ceil(d_lo / p.rate_span):
                return False
        return True

    def _verdicts(self, y: np.ndarray, range_m, rate_mps, accel_mps2,
                  margin: float) -> np.ndarray:
        """``(K,)`` the test of the module docstring on channel vectors ``y`` (K, n_rx) of
        the cells; a cell that one source near the cue fits within noise (:attr:`fit_max`),
        whose acceleration sweeps at most ``SWEEP_MAX_MPS`` or stays clear of every fold's
        ridge (:meth:`sweep_clear`), and that stands out of the
        ground's locus and its aliases (:meth:`stands_out`) is tested against its own
        fold's ground alone ("Folds")."""
        r, v, a = np.broadcast_arrays(*(np.atleast_1d(np.asarray(z, float))
                                        for z in (range_m, rate_mps, accel_mps2)))
        ground = np.ones(r.size, bool)
        undecided = []
        for i in range(r.size):
            k, _, _, u, ok = self.hypotheses(float(r[i]), float(v[i]))
            own = k == 0
            if self._cone_hit(u[own], ok[own]):
                continue
            r_t = target_residual(y[i], self.a_cue) + margin * self.noise
            a_g = steering(self.profile, u)
            if span_residual(y[i], a_g, ok) > r_t:
                ground[i] = False
            elif (r_t - margin * self.noise <= self.fit_max
                  and span_residual(y[i], a_g[own], ok[own]) > r_t
                  and (abs(a[i]) * self.profile.dwell_time <= SWEEP_MAX_MPS
                       or self.sweep_clear(r[i], v[i], a[i]))):
                undecided.append(i)
        if undecided:
            ground[undecided] = ~self.stands_out(r[undecided], v[undecided], a[undecided])
        return ground

    def on_ground(self, range_m: np.ndarray, rate_mps: np.ndarray,
                  accel_mps2: np.ndarray) -> np.ndarray:
        """``(K,)`` True where a stage-1 cell is ground (the same test as :meth:`is_ground`,
        on the quick channel vectors of :func:`radar.doa.cell_channels`): the ground's cells
        leave the candidate list before the screen and refinement spend their time on them,
        and a target beyond them is screened.

        A cell whose channel vector is noise (under :attr:`echo_min`) gets no verdict and
        stays: a coarse search's cell (the grouped search's rate and acceleration steps are
        a fraction of a fold and of a m/s^2) can lie many Doppler bins from the peak of a
        point's full-dwell echo, the peak that the screen finds and :meth:`is_ground` then
        judges, while the ground, spread over the Doppler it covers, fills every cell of
        its locus. (Both hypotheses fit noise alike, so the margin called such a cell
        ground: ground-acceptance's head-on aircraft, 29 dB at its peak, 9 noise units at
        its grouped cell 1.6 Doppler bins and 0.9 m off, lost it and its alias one fold
        away, 19 dB, was fused.)"""
        y = cell_channels(self.cube, self.profile, range_m, rate_mps, accel_mps2,
                          self.calibration, spectra=self.spectra)
        r, v, a = np.broadcast_arrays(*(np.atleast_1d(np.asarray(z, float))
                                        for z in (range_m, rate_mps, accel_mps2)))
        echo = np.einsum("kr,kr->k", y.conj(), y).real > self.echo_min
        out = np.zeros(r.size, bool)
        out[echo] = self._verdicts(y[echo], r[echo], v[echo], a[echo], self.screen_margin)
        return out

    def is_ground(self, fix) -> bool:
        """True when the cell's own ground lies in the cue's cone (:meth:`in_cone`) or the
        ground explains ``fix``'s channel vector (the exact matched filter of each channel at
        its range, rate and acceleration) within the margin of one source near the cue."""
        y, _ = channel_amplitudes(self.cube, self.profile, fix.range, fix.range_rate,
                                  fix.accel, self.calibration)
        return bool(self._verdicts(y[None], fix.range, fix.range_rate, fix.accel,
                                   self.margin)[0])


def span_residual(y: np.ndarray, a: np.ndarray, valid: np.ndarray) -> float:
    """``min_h ||y - P(A_h) y||^2`` over hypotheses ``h``: ``a`` (H, 2, n_rx) steering
    vectors, ``valid`` (H, 2) which of each pair is one (a pair's invalid second vector is
    left out); ``inf`` for none. The projection residual of a pair from its Gram matrix,
    ``||y||^2 - b^H G^-1 b`` with ``b = A y^*``-style inner products; a near-singular pair
    (merging mirrors) falls back to its first vector."""
    if len(a) == 0:
        return math.inf
    # the valid vector first (a pair whose first is behind the radar keeps its second)
    swap = ~valid[:, 0]
    a = np.where(swap[:, None, None], a[:, ::-1], a)
    valid = np.where(swap[:, None], valid[:, ::-1], valid)
    a = np.where(valid[..., None], a, 0.0)
    yy = float(np.vdot(y, y).real)
    b = a.conj() @ y  # (H, 2): a_i^H y
    g11 = np.einsum("hi,hi->h", a[:, 0].conj(), a[:, 0]).real
    g22 = np.einsum("hi,hi->h", a[:, 1].conj(), a[:, 1]).real
    g12 = np.einsum("hi,hi->h", a[:, 0].conj(), a[:, 1])
    det = g11 * g22 - np.abs(g12) ** 2
    one = np.abs(b[:, 0]) ** 2 / g11
    with np.errstate(divide="ignore", invalid="ignore"):
        two = (g22 * np.abs(b[:, 0]) ** 2 + g11 * np.abs(b[:, 1]) ** 2
               - 2 * np.real(np.conj(b[:, 0]) * g12 * b[:, 1])) / det
    explained = np.where(det > 1e-6 * g11 * np.maximum(g22, 1e-30), two, one)
    return float(yy - np.max(explained))
