"""Fused vs camera-only vs radar-only tracking, and a Stone Soup baseline on the same fixes.

    python benchmarks/bench_fusion.py [--scenario FILE] [--duration 40] [--radar-model signal]

Rows, all on one scenario (default: the built-in demo) and one seed:

* ``fused``: the product: camera bearings cue the radar, the IMM bank fuses everything;
* ``camera``: camera only (bearing-only tracks; range is a prior, never measured);
* ``radar``: radar only, uncued raster dwells over the forward sector;
* ``ours on fixes``: our tracker fed only the radar fixes (range + DoA) of the fused run;
* ``stonesoup on fixes``: Stone Soup's Kalman predictor / updater, Mahalanobis GNN,
  single-point initiator and time deleter on exactly those fixes (as 3-D positions with
  their covariance), sorted in time (so it is spared the late arrival ours must handle).

Scores at every output instant (2 Hz) over confirmed / coasting tracks (Stone Soup: tracks
with two or more updates): coverage (fraction of intruder instants with an assigned track;
gate 100 m + 10 % of range), median and 95th percentile 3-D position error of assigned
tracks, the fraction inside their own 99 % ellipsoid, false track instants and mean GOSPA
(c = 100 m). The ratio column is the median error against the Stone Soup baseline
measured in the same run. Stone Soup is an optional dependency (``pip install stonesoup``);
without it those rows are skipped. Writes CSV (and PNG with matplotlib) when ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import datetime
import math
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from fusion import RadarResult, Tick, apply_input
from fusion.metrics import associate, gospa, nees
from fusion.models import position_fix
from sim.runner import RunSettings, ScenarioRun, make_tracker
from sim.scenario import builtin_scenario, load_scenario

THR99 = chi2.ppf(0.99, 3)


def score(outputs: dict, truth: dict, ownship: dict) -> dict:
    """``outputs[t] = [(position, cov)]``; module docstring."""
    err, inside, false, g, seen, covered = [], [], 0, [], 0, 0
    for t, xt in truth.items():
        est = outputs.get(t, [])
        pos = {k: p for k, (p, _) in enumerate(est)}
        rng = max((np.linalg.norm(p - ownship[t]) for p in xt.values()), default=0.0)
        pairs = associate(pos, xt, 100.0 + 0.1 * rng)
        seen += len(xt)
        covered += len(set(pairs.values()))
        false += len(est) - len(pairs)
        for k, xid in pairs.items():
            e = est[k][0] - xt[xid]
            err.append(float(np.linalg.norm(e)))
            inside.append(nees(e, est[k][1]) <= THR99)
        g.append(gospa(np.array(list(xt.values())), np.array([p for p, _ in est]).reshape(-1, 3),
                       c=100.0).distance)
    return {"coverage": covered / max(seen, 1),
            "median_m": float(np.median(err)) if err else math.nan,
            "p95_m": float(np.percentile(err, 95)) if err else math.nan,
            "inside99": float(np.mean(inside)) if inside else math.nan,
            "false_instants": false, "gospa_m": float(np.mean(g)) if g else math.nan}


def run_mode(scenario, mode: str, radar_model: str):
    inputs = []
    t0 = time.perf_counter()
    run = ScenarioRun(scenario, RunSettings(mode=mode, radar_model=radar_model),
                      on_input=inputs.append)
    log = run.run()
    outputs = defaultdict(list)
    for s in log.states:
        if s.status in ("confirmed", "coasting"):
            outputs[s.t].append((s.position_ned_m, s.cov_rel_ned_m2))
    return log, outputs, inputs, run, time.perf_counter() - t0


def ours_on_fixes(run: ScenarioRun, inputs: list) -> dict:
    """Our tracker in radar-only configuration, fed the fused run's radar fixes."""
    tracker = make_tracker(run.sensors, RunSettings(mode="radar"))
    outputs = defaultdict(list)
    for ev in inputs:
        if isinstance(ev, RadarResult):
            apply_input(tracker, RadarResult(None, ev.t_s, ev.own, ev.fix, ev.doa))
        elif isinstance(ev, Tick):
            for s in apply_input(tracker, ev):
                if s.status in ("confirmed", "coasting"):
                    outputs[s.t].append((s.position_ned_m, s.cov_rel_ned_m2))
    return outputs


def stonesoup_on_fixes(inputs: list, q_mps2: float = 3.0) -> dict | None:
    try:
        from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
        from stonesoup.deleter.time import UpdateTimeDeleter
        from stonesoup.hypothesiser.distance import DistanceHypothesiser
        from stonesoup.initiator.simple import SimpleMeasurementInitiator
        from stonesoup.measures import Mahalanobis
        from stonesoup.models.measurement.linear import LinearGaussian
        from stonesoup.models.transition.linear import (
            CombinedLinearGaussianTransitionModel,
            ConstantVelocity,
        )
        from stonesoup.predictor.kalman import KalmanPredictor
        from stonesoup.types.detection import Detection
        from stonesoup.types.state import GaussianState
        from stonesoup.types.update import Update
        from stonesoup.updater.kalman import KalmanUpdater
    except ImportError:
        return None
    epoch = datetime.datetime(2026, 1, 1)

    def stamp(t):
        return epoch + datetime.timedelta(seconds=float(t))

    transition = CombinedLinearGaussianTransitionModel([ConstantVelocity(q_mps2)] * 3)
    predictor = KalmanPredictor(transition)
    updater = KalmanUpdater(measurement_model=None)
    hyp = DistanceHypothesiser(predictor, updater, Mahalanobis(), missed_distance=5.0)
    assoc = GNNWith2DAssignment(hyp)
    prior = GaussianState(np.zeros(6), np.diag([0.0, 35.0**2] * 3))
    initiator = SimpleMeasurementInitiator(prior, measurement_model=None)
    deleter = UpdateTimeDeleter(datetime.timedelta(seconds=5.0))
    fixes = sorted((ev for ev in inputs if isinstance(ev, RadarResult) and ev.fix.detected
                    and ev.doa is not None), key=lambda ev: ev.t_s)
    ticks = [ev for ev in inputs if isinstance(ev, Tick)]
    tracks: set = set()
    outputs = defaultdict(list)
    k = 0
    for tick in ticks:
        while k < len(fixes) and fixes[k].t_s <= tick.t_s:
            f = fixes[k]
            p, c = position_fix(f.own, f.fix.range, max(f.fix.range_std, 0.5), f.doa.az,
                                f.doa.el, np.asarray(f.doa.cov) + 0.03**2 * np.eye(2))
            ts = stamp(fixes[k].t_s)
            model = LinearGaussian(ndim_state=6, mapping=(0, 2, 4), noise_covar=c)
            dets = {Detection(p.reshape(3, 1), timestamp=ts, measurement_model=model)}
            used = set()
            for track, h in assoc.associate(tracks, dets, ts).items():
                if h:
                    track.append(updater.update(h))
                    used.add(h.measurement)
            tracks |= initiator.initiate(dets - used, ts)
            k += 1
        tracks -= deleter.delete_tracks(tracks, timestamp=stamp(tick.t_s))
        for track in tracks:
            if sum(1 for s in track.states if isinstance(s, Update)) < 2:
                continue
            pred = predictor.predict(track.state, timestamp=stamp(tick.t_s))
            x = np.asarray(pred.state_vector, dtype=float).ravel()
            P = np.asarray(pred.covar, dtype=float)
            outputs[tick.t_s].append((x[[0, 2, 4]], P[np.ix_([0, 2, 4], [0, 2, 4])]))
    return outputs


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", help="scenario TOML (default: the built-in demo)")
    ap.add_argument("--duration", type=float, default=40.0, help="seconds of scenario")
    ap.add_argument("--radar-model", choices=("signal", "measurement"), default="signal")
    ap.add_argument("--out", help="folder for fusion.csv / fusion.png")
    args = ap.parse_args(argv)
    sc = load_scenario(args.scenario) if args.scenario else builtin_scenario("demo")
    sc = dataclasses.replace(sc, duration_s=min(args.duration, sc.duration_s))
    rows = []
    fused_inputs = fused_run = None
    truth = ownship = None
    for mode in ("fused", "camera", "radar"):
        log, outputs, inputs, run, wall = run_mode(sc, mode, args.radar_model)
        truth, ownship = dict(log.truth), dict(log.ownship)
        if mode == "fused":
            fused_inputs, fused_run = inputs, run
        rows.append({"tracker": mode, **score(outputs, truth, ownship), "wall_s": wall})
        print(f"  {mode:8s} done in {wall:.1f} s", flush=True)
    t0 = time.perf_counter()
    rows.append({"tracker": "ours on fixes",
                 **score(ours_on_fixes(fused_run, fused_inputs), truth, ownship),
                 "wall_s": time.perf_counter() - t0})
    t0 = time.perf_counter()
    ss = stonesoup_on_fixes(fused_inputs)
    if ss is not None:
        rows.append({"tracker": "stonesoup on fixes", **score(ss, truth, ownship),
                     "wall_s": time.perf_counter() - t0})
    base = rows[-1]["median_m"] if ss is not None else math.nan
    print(f"\nscenario '{sc.name}', {sc.duration_s:g} s, radar model {args.radar_model}")
    head = (f"{'tracker':20s} {'coverage':>8s} {'median m':>9s} {'p95 m':>8s} {'in 99%':>7s} "
            f"{'false':>6s} {'GOSPA m':>8s} {'vs SS':>6s} {'wall s':>7s}")
    print(head)
    for r in rows:
        ratio = r["median_m"] / base if base > 0 else math.nan
        print(f"{r['tracker']:20s} {r['coverage']:8.2f} {r['median_m']:9.2f} {r['p95_m']:8.2f} "
              f"{r['inside99']:7.2f} {r['false_instants']:6d} {r['gospa_m']:8.1f} "
              f"{ratio:6.2f} {r['wall_s']:7.1f}")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        with open(out / "fusion.csv", "w", newline="", encoding="utf-8") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        try:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
        except ImportError:
            return
        fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
        names = [r["tracker"] for r in rows]
        for ax, key, label in zip(axes, ("coverage", "median_m", "gospa_m"),
                                  ("coverage", "median position error (m)", "mean GOSPA (m)"),
                                  strict=True):
            ax.bar(range(len(rows)), [r[key] for r in rows], color="C0")
            ax.set_xticks(range(len(rows)), names, rotation=30, ha="right", fontsize=8)
            ax.set_title(label, fontsize=9)
            if key == "median_m":
                ax.set_yscale("log")
        fig.suptitle(f"fusion benchmark: scenario '{sc.name}', {sc.duration_s:g} s, "
                     f"{args.radar_model} radar", fontsize=10)
        fig.tight_layout()
        fig.savefig(out / "fusion.png", dpi=110)


if __name__ == "__main__":
    main()
