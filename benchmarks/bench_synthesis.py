"""Cube synthesis speed against one single-thread scipy FFT pass over the same cube.

    python benchmarks/bench_synthesis.py [--profile radarlog77] [--repeat 3]

Prints, per number of targets, the synthesis time, its ratio to the FFT pass measured in the
same run, and the real-time factor (dwell time / synthesis time; > 1 keeps up in real time).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.fft

from radar import PROFILES
from radar.parallel import default_workers
from sim.cube import CubeSynthesizer, Target


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="radarlog77", choices=sorted(PROFILES))
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    prof = PROFILES[args.profile]
    syn = CubeSynthesizer(prof)
    cube = syn.synthesize(seed=0)
    t_fft = best_of(lambda: scipy.fft.fft(cube, axis=-1, workers=1), args.repeat)
    print(f"profile {prof.name}: cube {prof.cube_shape}, dwell {prof.dwell_time:.3f} s, "
          f"threads {syn.workers or default_workers()}")
    print(f"baseline: one scipy FFT pass (1 thread) {t_fft * 1e3:.1f} ms")
    rng = np.random.default_rng(1)
    print(f"{'targets':>8} {'kind':>9} {'time ms':>9} {'x FFT':>7} {'real-time':>10}")
    for kind in ("fixed", "moving"):
        for n in (0, 1, 3, 5):
            if kind == "moving" and n == 0:
                continue
            targets = []
            for _ in range(n):
                if kind == "fixed":
                    targets.append(Target.kinematic(rng.uniform(20, 0.9 * prof.max_range),
                                                    rng.uniform(-40, 40),
                                                    direction=[1, 0.1, -0.05]))
                else:
                    pos = rng.uniform([50, -50, -30], [0.8 * prof.max_range, 50, 30])
                    targets.append(Target.cartesian(pos, rng.uniform(-40, 40, 3)))
            t = best_of(lambda tg=targets: syn.synthesize(tg, seed=2), args.repeat)
            print(f"{n:>8} {kind:>9} {t * 1e3:9.1f} {t / t_fft:7.2f} {prof.dwell_time / t:10.2f}")


if __name__ == "__main__":
    main()
