"""Cost of ``radar.estimate_range`` in units of one single-thread scipy FFT pass over the cube.

    python benchmarks/bench_range.py [--repeat 2]

The baseline (``scipy.fft.fft(cube, axis=-1, workers=1)`` on the same 8 x 1024 x 2560
cube) is measured in the same run. Rows: acquisition over +-50 m/s (default settings, one
thread and all cores, and the faster half-chirp search), the 001 Fig. 3 window (+-5.8 m/s),
an accelerating-target dwell, and track-cued dwells whose windows shrink the search.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.fft

from radar import PROFILES, Cue, RangeSettings, estimate_range
from radar.range_estimation import Geometry
from sim.cube import CubeSynthesizer, Target


def best_of(fn, repeat: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    p = PROFILES["radarlog77"]
    g = Geometry.of(p)
    amp = np.sqrt(10 ** ((18.0 - 10 * np.log10(p.n_rx * p.chirps_per_dwell *
                                               p.samples_per_chirp)) / 10))
    cube = CubeSynthesizer(p).synthesize(
        [Target(lambda t: 180.0 + 30.0 * (t - g.t_ref), [1.0, 0.0, 0.0], amp)], seed=3)
    t_fft, _ = best_of(lambda: scipy.fft.fft(cube, axis=-1, workers=1), args.repeat)
    print(f"cube {cube.shape}; baseline: one single-thread scipy FFT pass = {t_fft * 1e3:.0f} ms")
    one = RangeSettings(workers=1)
    rows = [
        ("acquisition +-50 m/s, 1 thread", Cue(0.0, 0.0, rate_window=(-50, 50)), one),
        ("acquisition +-50 m/s, all cores", Cue(0.0, 0.0, rate_window=(-50, 50)), None),
        ("acquisition +-50 m/s, half-chirp search, 1 thread",
         Cue(0.0, 0.0, rate_window=(-50, 50)), RangeSettings(workers=1, search_cells=1)),
        ("001 Fig. 3 window +-5.8 m/s, 1 thread", Cue(0.0, 0.0, rate_window=(-5.8, 5.8)), one),
        ("accelerating, +-2.9 m/s, |a| <= 2.8, 1 thread",
         Cue(0.0, 0.0, rate_window=(-2.9, 2.9), accel_max=2.8), one),
        ("track-cued: 170-190 m, 28-32 m/s, 1 thread",
         Cue(0.0, 0.0, range_window=(170, 190), rate_window=(28, 32)), one),
        ("track-cued: 178-182 m, 29.5-30.5 m/s, 1 thread",
         Cue(0.0, 0.0, range_window=(178, 182), rate_window=(29.5, 30.5)), one),
        ("track-cued with accel: 178-182 m, 29-31 m/s, |a| <= 0.5, 1 thread",
         Cue(0.0, 0.0, range_window=(178, 182), rate_window=(29, 31), accel_max=0.5), one),
    ]
    print(f"{'dwell':<66} {'ms':>7} {'x FFT':>6}  fix")
    for label, cue, settings in rows:
        t, fix = best_of(lambda c=cue, s=settings: estimate_range(cube, p, c, settings=s),
                         args.repeat)
        print(f"{label:<66} {t * 1e3:7.0f} {t / t_fft:6.2f}  "
              f"{fix.range:.3f} m {fix.range_rate:+.3f} m/s {fix.snr_db:.1f} dB {fix.method}")


if __name__ == "__main__":
    main()
