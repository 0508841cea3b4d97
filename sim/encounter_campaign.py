"""The encounter campaign: every encounter of a set through ``daa run --fast``, evaluated.

Each encounter runs as its own process, exactly the command a user would type::

    daa run --scenario FILE --fast --no-zenoh --no-mavlink --status off --record REC \\
        [--radar-model measurement]

so the code path is the application's, the resident memory and the CPU time are that
process's own (``wait4``), and a run that hangs or grows is stopped (``timeout_s``,
``memory_cap_mb``) and recorded as a failure instead of stopping the campaign. The
process is a new interpreter (:func:`spawn`) or, for measurement-level runs from the
command line on a local pool, a fork of a worker that has imported the application once
(:func:`daa.encounters_cli.fork_launch`): the same run without the 1.4 s of imports. The
recording's track messages (CONTRACT.md 5) and radar outputs are scored against the
scenario's exact truth by :func:`sim.evaluate.evaluate`: what is judged is what the
application published.

Encounters run on a local process pool (one process per core by default) or on an
existing Dask cluster (``scheduler``), through :func:`sim.campaign.run_tasks` with its
progress bar. Each finished encounter is written at once as ``<name>.json`` in the
results folder, so a campaign that is stopped resumes where it was: encounters with a
result are skipped. :func:`report` turns the results into ``encounters.csv`` (a row per
encounter), ``intruders.csv`` (a row per intruder), ``summary.md`` (the table per
encounter class against the demands, the cost, the worst encounters with the command
that re-runs each) and ``campaign.png``; with both radar models run on some encounters,
:func:`calibration` compares them dwell by dwell (``calibration.md``, ``calibration.png``).
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import sys
import tempfile
import time
import tomllib
from collections import defaultdict
from dataclasses import asdict
from pathlib import Path

import numpy as np

from radar import PROFILES
from sim import link_budget
from sim.campaign import run_tasks
from sim.encounters import GEOMETRIES, read_set
from sim.evaluate import CHECK_S, DEADLINE_S, evaluate
from sim.runner import RunLog
from sim.scenario import load_scenario, parse_scenario

RESULT_SCHEMA = "daa.encounter_result/1"
#: Demand thresholds of issue 15.
RANGED_FRACTION = 0.95
INSIDE_FRACTION = 0.90
ERROR_MEDIAN_M, ERROR_P95_M = 10.0, 30.0
MAX_IDS = 2
MEMORY_DEMAND_MB = 2048.0
#: Default per-encounter time limit: this many wall seconds per simulated second (and at
#: least MIN_TIMEOUT_S), by radar model.
TIMEOUT_PER_SIM_S = {"signal": 30.0, "measurement": 5.0}
MIN_TIMEOUT_S = 120.0
DEFAULT_MEMORY_CAP_MB = 4096.0


def results_dir(directory: str | Path, radar_model: str) -> Path:
    return Path(directory) / f"results-{radar_model}"


def rerun_command(path: str, radar_model: str) -> str:
    """The command that re-runs one encounter alone."""
    extra = " --radar-model measurement" if radar_model == "measurement" else ""
    return f"daa run --scenario {path} --fast{extra}"


# ---- one encounter ---------------------------------------------------------------------------
def _rss_mb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


def app_argv(scenario_path: Path, record: Path, radar_model: str,
             config: str | None = None) -> list[str]:
    """The ``daa`` arguments of one encounter's run (module docstring), with ``--config``
    when the campaign has one."""
    return ["run", "--scenario", str(scenario_path), "--fast", "--no-zenoh", "--no-mavlink",
            "--status", "off", "--log-level", "warning", "--record", str(record),
            "--radar-model", radar_model, *(["--config", str(config)] if config else [])]


def spawn(argv: list[str], log_path: str) -> int:
    """Start ``daa <argv>`` as a new interpreter in its own session, output to
    ``log_path``; its pid. BLAS on one thread: the pool's processes fill the cores."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    return os.posix_spawn(sys.executable, [sys.executable, "-m", "daa.cli", *argv], env,
                          file_actions=[(os.POSIX_SPAWN_OPEN, 1, log_path,
                                         os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644),
                                        (os.POSIX_SPAWN_DUP2, 1, 2)], setsid=True)


def _run_app(argv: list[str], launcher, timeout_s: float, memory_cap_mb: float,
             log_path: Path) -> dict:
    """``launcher(argv, log_path) -> pid`` runs the application; this watches it: its
    resident memory every 0.1 s (stopped above ``memory_cap_mb``), its time (stopped after
    ``timeout_s``), and at the end its own CPU time and peak memory from ``wait4``."""
    t0 = time.monotonic()
    pid = launcher(argv, str(log_path))
    status, peak = "ok", 0.0
    while True:
        done, wstatus, usage = os.wait4(pid, os.WNOHANG)
        if done:
            code = os.waitstatus_to_exitcode(wstatus)
            break
        peak = max(peak, _rss_mb(pid))
        if status == "ok" and time.monotonic() - t0 > timeout_s:
            status = "timeout"
        elif status == "ok" and peak > memory_cap_mb:
            status = "memory"
        if status != "ok":
            os.killpg(pid, signal.SIGKILL)
        time.sleep(0.1)
    if status == "ok" and code != 0:
        status = "error"
    return {"status": status, "exit_code": code, "wall_s": time.monotonic() - t0,
            "cpu_s": usage.ru_utime + usage.ru_stime,
            "max_rss_mb": max(peak, usage.ru_maxrss / 1024.0)}


def read_recording(path: str | Path):
    """``(scenario, RunLog, radar outputs)`` of a ``daa.record/1`` recording of a simulated
    run: the header's scenario, the published track messages as states (positions from
    ``rel_ned_m`` and the scenario's ownship), the truth at every output instant (the tick
    inputs) and the ``sensors/radar`` messages (docs/interfaces.md)."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    if not lines:
        raise ValueError(f"{path}: empty recording")
    header = json.loads(lines[0])
    if header.get("schema") != "daa.record/1":
        raise ValueError(f"{path}: not a daa.record/1 recording")
    sc = parse_scenario(header["scenario"], f"<recording {path}>")
    vehicle = header["vehicle"]
    tracks, radar_key = f"daa/{vehicle}/tracks/", f"daa/{vehicle}/sensors/radar"
    log = RunLog()
    radar = []
    for line in lines[1:]:
        rec = json.loads(line)
        if rec["kind"] == "input" and rec["event"]["type"] == "tick":
            t = float(rec["event"]["t"])
            log.truth.append((t, {i.id: i.position(t) for i in sc.intruders}))
            log.ownship.append((t, sc.ownship.position(t)))
        elif rec["kind"] == "output" and rec["key"].startswith(tracks):
            log.states.append(_State.of(rec["message"], sc))
        elif rec["kind"] == "output" and rec["key"] == radar_key:
            m = rec["message"]
            radar.append(m)
            log.dwells.append((float(m["t"]), m["track_id"]))
    return sc, log, radar


class _State:
    """The fields of a published track message that :func:`sim.evaluate.evaluate` reads."""

    __slots__ = ("track_id", "t", "status", "position_ned_m", "cov_rel_ned_m2", "range_m",
                 "az_rad", "el_rad", "sources", "has_range")

    @classmethod
    def of(cls, m: dict, sc) -> _State:
        s = cls()
        s.track_id, s.t, s.status = m["track_id"], float(m["t"]), m["status"]
        s.position_ned_m = sc.ownship.position(s.t) + np.array(m["rel_ned_m"], dtype=float)
        s.cov_rel_ned_m2 = np.array(m["cov_rel_ned_m2"], dtype=float)
        s.range_m, s.az_rad, s.el_rad = float(m["range_m"]), float(m["az_rad"]), float(m["el_rad"])
        s.sources, s.has_range = tuple(m["sources"]), bool(m["has_range"])
        return s


def _finite(x):
    return None if x is None or not math.isfinite(x) else round(float(x), 4)


def score(sc, log: RunLog, radar: list, planned: list[dict]) -> dict:
    """The result fields of one evaluated run (what ``<name>.json`` holds besides the
    run's status and cost)."""
    ev = evaluate(sc, log)
    plan = {p["id"]: p for p in planned}
    intruders = []
    for x in ev.intruders.values():
        p = plan.get(x.id, {})
        row = asdict(x) | {"kind": p.get("kind"), "geometry": p.get("geometry"),
                           "closing_mps": p.get("closing_mps"),
                           "manoeuvres": p.get("manoeuvres")}
        row["warning_s"] = (None if x.t_first_ranged_s is None
                            else x.t_cpa_s - x.t_first_ranged_s)
        intruders.append({k: _finite(v) if isinstance(v, float) else v for k, v in row.items()})
    dwells = []
    rcs = {i.id: i.rcs_m2 for i in sc.intruders}
    profile = PROFILES[sc.radar_profile]
    profile_gain = link_budget.coherent_gain_db(profile)
    for m, (t, tid, xid, rng) in zip(radar, ev.dwell_targets, strict=True):
        snr = (float(link_budget.per_sample_snr_db(profile, rng, rcs[xid]) + profile_gain)
               if xid is not None else None)
        dwells.append({"t": t, "track_id": tid, "intruder": xid, "true_range_m": _finite(rng),
                       "predicted_snr_db": _finite(snr), "detected": bool(m["detected"]),
                       "range_m": _finite(m["range_m"]), "snr_db": _finite(m["snr_db"]),
                       "compute_s": _finite(m["compute_s"])})
    req = [x for x in ev.intruders.values() if x.required]
    return {
        "sim_s": ev.duration_s, "intruders": intruders,
        "n_required": len(req), "n_ranged_in_time": sum(x.ranged_in_time for x in req),
        "max_ids": max((x.ids for x in ev.intruders.values()), default=0),
        "breaks": sum(x.breaks for x in ev.intruders.values()),
        "n_confirmed": ev.n_confirmed_messages, "n_inside_99": ev.n_inside_99,
        "inside_99": _finite(ev.inside_99),
        "radar_err_median_m": _finite(ev.radar_error_median_m),
        "radar_err_p95_m": _finite(ev.radar_error_p95_m), "n_radar_fused": ev.n_radar_fused,
        "err_median_m": _finite(float(np.median(ev.errors_m))) if ev.errors_m.size else None,
        "err_p95_m": (_finite(float(np.percentile(ev.errors_m, 95))) if ev.errors_m.size
                      else None),
        "far_messages": ev.far_tracks, "false_track_s": ev.false_track_s,
        "radar_s_total": float(sum(ev.radar_s_per_track.values())),
        "radar_s_unaimed": ev.radar_s_unaimed, "tracks_cued": len(ev.radar_s_per_track),
        "samples": {"radar_errors_m": [round(float(e), 2) for e in ev.radar_errors_m],
                    "errors_m": [round(float(e), 2) for e in ev.errors_m]},
        "dwells": dwells,
    }


def run_encounter(task: dict) -> dict:
    """One encounter (``task``: ``name``, ``toml`` (the scenario file's text), ``file``,
    ``geometry``, ``tags``, ``intruders`` (planned), ``radar_model``, ``timeout_s``,
    ``memory_cap_mb``, optional ``launcher`` (default :func:`spawn`)): run, watched,
    evaluated; never raises (a failure is a result)."""
    out = {"schema": RESULT_SCHEMA, "name": task["name"], "file": task["file"],
           "geometry": task["geometry"], "tags": task["tags"],
           "n_intruders": len(task["intruders"]), "radar_model": task["radar_model"]}
    with tempfile.TemporaryDirectory(prefix="daa-encounter-") as tmp:
        tmp = Path(tmp)
        scen, rec, log_path = tmp / task["file"], tmp / "run.jsonl", tmp / "run.log"
        scen.write_text(task["toml"], encoding="utf-8")
        try:
            out |= _run_app(app_argv(scen, rec, task["radar_model"], task.get("config")),
                            task.get("launcher") or spawn, task["timeout_s"],
                            task["memory_cap_mb"], log_path)
        except OSError as exc:
            return out | {"status": "error", "error": f"could not start daa run: {exc}"}
        if out["status"] != "ok":
            tail = log_path.read_text(errors="replace").strip().splitlines()[-3:]
            return out | {"error": " | ".join(tail)[-500:] or out["status"]}
        try:
            sc, log, radar = read_recording(rec)
            out |= score(sc, log, radar, task["intruders"])
        except Exception as exc:  # a broken recording is this encounter's failure
            return out | {"status": "error", "error": f"evaluation failed: {exc!r}"[:500]}
    out["cpu_per_sim_s"] = out["cpu_s"] / out["sim_s"]
    return out


# ---- the campaign ---------------------------------------------------------------------------
def run_campaign(directory: str | Path, radar_model: str = "signal", *,
                 workers: int | None = None, scheduler: str | None = None,
                 timeout_s: float | None = None, memory_cap_mb: float = DEFAULT_MEMORY_CAP_MB,
                 only: list[str] | None = None, limit: int | None = None,
                 config: str | None = None, launcher=None) -> Path:
    """Run the set in ``directory`` (``daa encounters generate``) with ``radar_model``;
    encounters that already have a result are skipped. ``only`` names encounters,
    ``limit`` takes the first ones; ``config`` is a daa.toml every run reads (the command
    line checks its contents first: a bad one is one error, not a hundred failed runs);
    ``launcher(argv, log_path) -> pid`` starts each run
    (default :func:`spawn`; a picklable function). Returns the results folder
    (:func:`report` has run)."""
    if radar_model not in TIMEOUT_PER_SIM_S:
        raise ValueError(f"radar model must be signal or measurement, got {radar_model!r}")
    if timeout_s is not None and not timeout_s > 0:
        raise ValueError(f"timeout must be positive, got {timeout_s}")
    if not memory_cap_mb > 0:
        raise ValueError(f"memory cap must be positive, got {memory_cap_mb}")
    if config is not None:
        if not Path(config).is_file():
            raise ValueError(f"config file not found: {config}")
        config = str(Path(config).resolve())
    entries = read_set(directory)
    if only:
        unknown = sorted(set(only) - {e["name"] for e in entries})
        if unknown:
            raise ValueError(f"not in the set: {', '.join(unknown)}")
        entries = [e for e in entries if e["name"] in set(only)]
    if limit is not None:
        if limit < 1:
            raise ValueError(f"limit must be >= 1, got {limit}")
        entries = entries[:limit]
    out = results_dir(directory, radar_model)
    out.mkdir(parents=True, exist_ok=True)
    todo = [e for e in entries if not (out / f"{e['name']}.json").exists()]
    if len(todo) < len(entries):
        print(f"{len(entries) - len(todo)} of {len(entries)} encounters already done in {out}",
              file=sys.stderr)
    tasks = []
    for e in todo:
        text = Path(e["path"]).read_text(encoding="utf-8")
        duration = parse_scenario(tomllib.loads(text), e["path"]).duration_s
        tasks.append({"name": e["name"], "file": e["file"], "geometry": e["geometry"],
                      "tags": e["tags"], "intruders": e["intruders"], "toml": text,
                      "radar_model": radar_model, "memory_cap_mb": memory_cap_mb,
                      "config": config,
                      "launcher": launcher,
                      "timeout_s": timeout_s or max(MIN_TIMEOUT_S,
                                                    TIMEOUT_PER_SIM_S[radar_model] * duration)})

    def save(_i: int, res: dict) -> None:
        tmp = out / f".{res['name']}.json.tmp"
        tmp.write_text(json.dumps(res, separators=(",", ":")), encoding="utf-8")
        tmp.replace(out / f"{res['name']}.json")

    if tasks:
        t0 = time.monotonic()
        run_tasks(run_encounter, tasks, workers=workers, scheduler=scheduler,
                  label=f"encounters ({radar_model})", on_result=save)
        _append_cost(out, len(tasks), time.monotonic() - t0, workers, scheduler)
    report(directory, radar_model)
    return out


def _append_cost(out: Path, n: int, wall_s: float, workers, scheduler) -> None:
    with open(out / "sessions.jsonl", "a", encoding="utf-8") as fh:
        fh.write(json.dumps({"encounters": n, "wall_s": wall_s,
                             "workers": workers or os.cpu_count(), "scheduler": scheduler,
                             "cores": os.cpu_count(), "t_wall": time.time()}) + "\n")


def load_results(directory: str | Path, radar_model: str) -> list[dict]:
    out = results_dir(directory, radar_model)
    res = []
    for p in sorted(out.glob("*.json")):
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except json.JSONDecodeError:
            continue  # a result being written by a running campaign
        if d.get("schema") == RESULT_SCHEMA:
            res.append(d)
    return res


# ---- the report ---------------------------------------------------------------------------
ENCOUNTER_COLUMNS = (
    "name", "geometry", "tags", "n_intruders", "radar_model", "status", "error", "wall_s",
    "cpu_s", "sim_s", "cpu_per_sim_s", "max_rss_mb", "n_required", "n_ranged_in_time",
    "max_ids", "breaks", "n_confirmed", "inside_99", "radar_err_median_m", "radar_err_p95_m",
    "n_radar_fused", "err_median_m", "err_p95_m", "far_messages", "false_track_s",
    "radar_s_total", "radar_s_unaimed", "tracks_cued", "dwells", "fixes", "failures",
    "command")
INTRUDER_COLUMNS = (
    "encounter", "id", "kind", "geometry", "t_cpa_s", "miss_m", "closing_mps", "manoeuvres",
    "in_view_at_check", "range_at_check_m", "radar_range_m", "required", "t_first_ranged_s",
    "warning_s", "range_first_ranged_m", "ranged_in_time", "ids", "breaks", "radar_s")


def failures(r: dict) -> list[str]:
    """What this encounter fails of the demands, in words (empty: it meets them)."""
    if r["status"] != "ok":
        return [f"run {r['status']}: {r.get('error', '')}".strip()]
    out = []
    for x in r["intruders"]:
        if x["required"] and not x["ranged_in_time"]:
            when = ("never" if x["t_first_ranged_s"] is None
                    else f"at {x['t_first_ranged_s']:.1f} s")
            out.append(f"{x['id']} ({x['kind']}) not ranged by t_cpa - {DEADLINE_S:g} s = "
                       f"{x['t_cpa_s'] - DEADLINE_S:.1f} s ({when})")
        if x["ids"] > MAX_IDS:
            out.append(f"{x['id']}: {x['ids']} ids")
    if r["far_messages"]:
        out.append(f"{r['far_messages']} confirmed messages far from every intruder")
    if r["n_confirmed"] and r["inside_99"] is not None and r["inside_99"] < INSIDE_FRACTION:
        out.append(f"{100 * r['inside_99']:.0f} % inside the 99 % ellipsoid")
    if r["radar_err_p95_m"] is not None and r["radar_err_p95_m"] > ERROR_P95_M:
        out.append(f"radar-fused p95 error {r['radar_err_p95_m']:.0f} m")
    if r["max_rss_mb"] > MEMORY_DEMAND_MB:
        out.append(f"resident memory {r['max_rss_mb']:.0f} MB")
    return out


def _badness(r: dict) -> float:
    if r["status"] != "ok":
        return 1e6
    late = sum(1 for x in r["intruders"] if x["required"] and not x["ranged_in_time"])
    ids = sum(max(0, x["ids"] - MAX_IDS) for x in r["intruders"])
    inside = r["inside_99"] if r["inside_99"] is not None else 1.0
    p95 = r["radar_err_p95_m"] or 0.0
    return (100 * late + 20 * ids + min(r["far_messages"], 50) + 100 * max(0, INSIDE_FRACTION
            - inside) + max(0.0, p95 - ERROR_P95_M))


def _pct(values, q) -> float:
    v = np.asarray([x for x in values if x is not None], dtype=float)
    return float(np.percentile(v, q)) if v.size else math.nan


def class_table(results: list[dict]) -> list[dict]:
    """One row per encounter class (and ``all``): the demands' figures, pooled."""
    groups = defaultdict(list)
    for r in results:
        groups[r["geometry"]].append(r)
    rows = []
    for name in [g for g in GEOMETRIES if g in groups] + ["all"]:
        rs = results if name == "all" else groups[name]
        ok = [r for r in rs if r["status"] == "ok"]
        xs = [x for r in ok for x in r["intruders"]]
        req = [x for x in xs if x["required"]]
        with_req = [r for r in rs if r["status"] != "ok" or r.get("n_required", 0)]
        all_in_time = [r for r in with_req if r["status"] == "ok"
                       and r["n_ranged_in_time"] == r["n_required"]]
        rad = [e for r in ok for e in r["samples"]["radar_errors_m"]]
        err = [e for r in ok for e in r["samples"]["errors_m"]]
        n_conf = sum(r["n_confirmed"] for r in ok)
        sim_s = sum(r["sim_s"] for r in ok)
        cued = sum(r["tracks_cued"] for r in ok)
        rows.append({
            "class": name, "encounters": len(rs), "finished": len(ok),
            "required": len(req), "ranged_in_time": sum(x["ranged_in_time"] for x in req),
            "enc_with_required": len(with_req), "enc_all_in_time": len(all_in_time),
            "warning_median_s": _pct([x["warning_s"] for x in req], 50),
            "range_first_median_m": _pct([x["range_first_ranged_m"] for x in req], 50),
            "inside_99": (sum(r["n_inside_99"] for r in ok) / n_conf) if n_conf else math.nan,
            "radar_err_median_m": _pct(rad, 50), "radar_err_p95_m": _pct(rad, 95),
            "err_median_m": _pct(err, 50), "err_p95_m": _pct(err, 95),
            "max_ids": max((x["ids"] for x in xs), default=0),
            "intruders_over_ids": sum(x["ids"] > MAX_IDS for x in xs),
            "breaks_per_intruder": (sum(x["breaks"] for x in xs) / len(xs)) if xs else math.nan,
            "far_messages": sum(r["far_messages"] for r in ok),
            "false_track_s_per_h": (3600 * sum(r["false_track_s"] for r in ok) / sim_s
                                    if sim_s else math.nan),
            "radar_s_per_track": (sum(r["radar_s_total"] for r in ok) / cued) if cued
            else math.nan,
            "max_rss_mb": max((r["max_rss_mb"] for r in rs if "max_rss_mb" in r), default=0.0),
        })
    return rows


def _f(x, spec=".1f") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def _mark(ok: bool) -> str:
    return "" if ok else " **x**"


def summary_markdown(results: list[dict], radar_model: str, directory: Path) -> str:
    rows = class_table(results)
    head = ("| class | enc. | finished | ranged by t_cpa-20 (intruders) | encounters all in time "
            "| warning median s | range at first m | inside 99 % | radar err p50 / p95 m "
            "| err p50 / p95 m | max ids (> 2) | breaks / intr. | far msgs "
            "| false track-s / h | radar s / track | max RSS MB |")
    lines = [head, "|" + "---|" * 16]
    for r in rows:
        frac = r["enc_all_in_time"] / r["enc_with_required"] if r["enc_with_required"] else 1.0
        err_ok = r["radar_err_median_m"] <= ERROR_MEDIAN_M and r["radar_err_p95_m"] <= ERROR_P95_M
        cells = [
            r["class"], str(r["encounters"]),
            f"{r['finished']}{_mark(r['finished'] == r['encounters'])}",
            f"{r['ranged_in_time']} / {r['required']}",
            f"{r['enc_all_in_time']} / {r['enc_with_required']} ({100 * frac:.0f} %)"
            f"{_mark(frac >= RANGED_FRACTION)}",
            _f(r["warning_median_s"]), _f(r["range_first_median_m"], ".0f"),
            f"{_f(100 * r['inside_99'])} %{_mark(r['inside_99'] >= INSIDE_FRACTION)}",
            f"{_f(r['radar_err_median_m'])} / {_f(r['radar_err_p95_m'])}{_mark(err_ok)}",
            f"{_f(r['err_median_m'])} / {_f(r['err_p95_m'])}",
            f"{r['max_ids']} ({r['intruders_over_ids']}){_mark(r['max_ids'] <= MAX_IDS)}",
            _f(r["breaks_per_intruder"], ".2f"),
            f"{r['far_messages']}{_mark(r['far_messages'] == 0)}",
            _f(r["false_track_s_per_h"], ".0f"), _f(r["radar_s_per_track"]),
            f"{_f(r['max_rss_mb'], '.0f')}{_mark(r['max_rss_mb'] < MEMORY_DEMAND_MB)}"]
        lines.append("| " + " | ".join(cells) + " |")
    ok = [r for r in results if r["status"] == "ok"]
    cost = [f"cost per encounter ({radar_model} radar): median wall "
            f"{_f(_pct([r['wall_s'] for r in ok], 50))} s, CPU "
            f"{_f(_pct([r['cpu_s'] for r in ok], 50))} s, CPU per simulated second "
            f"{_f(_pct([r['cpu_per_sim_s'] for r in ok], 50), '.2f')} (p90 "
            f"{_f(_pct([r['cpu_per_sim_s'] for r in ok], 90), '.2f')}), median dwell compute "
            f"{_f(_pct([d['compute_s'] for r in ok for d in r['dwells']], 50), '.2f')} s"]
    worst = sorted(results, key=_badness, reverse=True)[:10]
    wl = ["| encounter | class | tags | fails | re-run |", "|---|---|---|---|---|"]
    for r in worst:
        if _badness(r) <= 0:
            break
        cmd = rerun_command(_rel(directory, r), radar_model)
        wl.append(f"| {r['name']} | {r['geometry']} | {', '.join(r['tags'])} | "
                  f"{'; '.join(failures(r))} | `{cmd}` |")
    return "\n".join([
        f"Encounter campaign, {radar_model} radar: {len(results)} encounters "
        f"({sum(r['n_intruders'] for r in results)} intruders).", "",
        f"**x**: misses the demand. Ranged: confirmed with a radar range by t_cpa - "
        f"{DEADLINE_S:g} s, of the intruders in the camera's view and in radar range at "
        f"t_cpa - {CHECK_S:g} s; errors pooled over the class's confirmed messages.", "",
        *lines, "", *cost, "", "Worst encounters:", "", *wl, ""])


def _rel(directory: Path, r: dict) -> str:
    return str(Path(directory) / r["file"])


def report(directory: str | Path, radar_model: str) -> Path:
    """Write ``encounters.csv``, ``intruders.csv``, ``summary.md`` and ``campaign.png``
    from the results of ``radar_model`` in ``directory``; the calibration too when both
    models have results. Returns the summary's path."""
    directory = Path(directory)
    out = results_dir(directory, radar_model)
    results = load_results(directory, radar_model)
    if not results:
        raise ValueError(f"{out}: no results (run 'daa encounters run {directory}' first)")
    with open(out / "encounters.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, ENCOUNTER_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in results:
            w.writerow(r | {"tags": ";".join(r["tags"]), "dwells": len(r.get("dwells", [])),
                            "fixes": sum(d["detected"] for d in r.get("dwells", [])),
                            "failures": "; ".join(failures(r)),
                            "command": rerun_command(_rel(directory, r), radar_model)})
    with open(out / "intruders.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, INTRUDER_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in results:
            for x in r.get("intruders", []):
                w.writerow(x | {"encounter": r["name"]})
    path = out / "summary.md"
    path.write_text(summary_markdown(results, radar_model, directory), encoding="utf-8")
    plot_campaign(results, out / "campaign.png", radar_model)
    other = {"signal": "measurement", "measurement": "signal"}[radar_model]
    if load_results(directory, other):
        calibration(directory)
    return path


def plot_campaign(results: list[dict], path: Path, radar_model: str) -> None:
    """Six panels per encounter class: warning time at the first confirmed ranged track,
    range then, radar-fused error percentiles, NEES consistency, ids and breaks per
    intruder, false confirmed track-seconds per hour."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in class_table(results) if r["class"] != "all"]
    names = [r["class"] for r in rows]
    ok = [r for r in results if r["status"] == "ok"]
    fig, ax = plt.subplots(2, 3, figsize=(12, 6.5))
    for name in names:
        w = [x["warning_s"] for r in ok if r["geometry"] == name for x in r["intruders"]
             if x["required"]]
        v = np.sort([-1.0 if x is None else x for x in w])
        if v.size:
            ax[0, 0].step(v, np.arange(1, v.size + 1) / v.size, where="post", label=name)
    ax[0, 0].axvline(DEADLINE_S, color="k", ls="--", lw=1)
    ax[0, 0].set(xlabel="t_cpa - first confirmed ranged (s); never: -1",
                 ylabel="fraction of required intruders", title="warning time (CDF)")
    ax[0, 0].legend(fontsize=7)
    data = [[x["range_first_ranged_m"] for r in ok if r["geometry"] == n for x in r["intruders"]
             if x["required"] and x["range_first_ranged_m"] is not None] or [np.nan]
            for n in names]
    ax[0, 1].boxplot(data, tick_labels=names)
    ax[0, 1].set(ylabel="m", title="range at the first confirmed ranged track")
    x = np.arange(len(names))
    ax[0, 2].bar(x - 0.2, [r["radar_err_median_m"] for r in rows], 0.4, label="median")
    ax[0, 2].bar(x + 0.2, [r["radar_err_p95_m"] for r in rows], 0.4, label="p95")
    ax[0, 2].axhline(ERROR_MEDIAN_M, color="C0", ls="--", lw=1)
    ax[0, 2].axhline(ERROR_P95_M, color="C1", ls="--", lw=1)
    ax[0, 2].set(xticks=x, xticklabels=names, ylabel="m", yscale="log",
                 title="radar-fused error, 200-2000 m")
    ax[0, 2].legend(fontsize=7)
    ax[1, 0].bar(x, [100 * r["inside_99"] for r in rows])
    ax[1, 0].axhline(100 * INSIDE_FRACTION, color="k", ls="--", lw=1)
    ax[1, 0].set(xticks=x, xticklabels=names, ylabel="%", ylim=(0, 100),
                 title="confirmed messages inside their 99 % ellipsoid")
    ids = [[xx["ids"] for r in ok if r["geometry"] == n for xx in r["intruders"]] or [0]
           for n in names]
    ax[1, 1].bar(x - 0.2, [np.mean(i) for i in ids], 0.4, label="ids (mean)")
    ax[1, 1].bar(x + 0.2, [max(i) for i in ids], 0.4, label="ids (max)")
    ax[1, 1].plot(x, [r["breaks_per_intruder"] for r in rows], "ko", label="breaks (mean)")
    ax[1, 1].axhline(MAX_IDS, color="k", ls="--", lw=1)
    ax[1, 1].set(xticks=x, xticklabels=names, title="ids and breaks per intruder")
    ax[1, 1].legend(fontsize=7)
    ax[1, 2].bar(x, [r["false_track_s_per_h"] for r in rows])
    ax[1, 2].set(xticks=x, xticklabels=names, ylabel="s / h",
                 title="false confirmed track-seconds per hour")
    for a in ax.flat:
        a.tick_params(axis="x", labelsize=7)
    fig.suptitle(f"{len(results)} encounters, {radar_model} radar")
    fig.tight_layout()
    fig.savefig(path, dpi=70)
    plt.close(fig)


# ---- calibration of the measurement model ----------------------------------------------------
def calibration(directory: str | Path) -> Path:
    """The measurement model against the signal level on the encounters both ran:
    per-dwell detection probability and range error against the dwell's predicted
    clairvoyant SNR, and the encounter figures side by side (``calibration.md``,
    ``calibration.png`` in ``directory``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim.sensors import MEASUREMENT_MODEL_FIT

    directory = Path(directory)
    by = {m: {r["name"]: r for r in load_results(directory, m) if r["status"] == "ok"}
          for m in ("signal", "measurement")}
    shared = sorted(set(by["signal"]) & set(by["measurement"]))
    if not shared:
        raise ValueError(f"{directory}: no encounter has results of both radar models")
    scenarios = {e["name"]: load_scenario(e["path"]) for e in read_set(directory)
                 if e["name"] in shared}
    edges = np.arange(0.0, 42.0, 3.0)
    table = ["| SNR dB | signal dwells | P(det) signal | measurement dwells | P(det) meas. "
             "| fit | median abs range err signal / meas. m | fixes > 10 m off the aimed "
             "intruder signal / meas. | fixes > 10 m off every intruder signal / meas. |",
             "|" + "---|" * 9]
    curves = {}
    mid, width = MEASUREMENT_MODEL_FIT
    for m in ("signal", "measurement"):
        rows = []
        for n in shared:
            sc = scenarios[n]
            for d in by[m][n]["dwells"]:
                if d["predicted_snr_db"] is None:
                    continue
                e_aim = e_any = np.nan
                if d["detected"]:
                    e_aim = abs(d["range_m"] - d["true_range_m"])
                    t = d["t"]
                    e_any = min(abs(d["range_m"] - float(np.linalg.norm(
                        i.position(t) - sc.ownship.position(t)))) for i in sc.intruders)
                rows.append((d["predicted_snr_db"], d["detected"], e_aim, e_any))
        a = np.array(rows, dtype=float).reshape(-1, 4)
        curves[m] = (a[:, 0], a[:, 1].astype(bool), a[:, 2], a[:, 3])
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        cells = []
        for m in ("signal", "measurement"):
            snr, det, err, err_any = curves[m]
            sel = (snr >= lo) & (snr < hi)
            e, e2 = err[sel & det], err_any[sel & det]
            cells.append((int(sel.sum()), float(det[sel].mean()) if sel.any() else math.nan,
                          float(np.median(e)) if e.size else math.nan,
                          float(np.mean(e > 10.0)) if e.size else math.nan,
                          float(np.mean(e2 > 10.0)) if e.size else math.nan))
        if not (cells[0][0] or cells[1][0]):
            continue
        c = 0.5 * (lo + hi)
        fit = 1 / (1 + math.exp(-(c - mid) / width))
        table.append(f"| {lo:.0f}-{hi:.0f} | {cells[0][0]} | {_f(cells[0][1], '.2f')} | "
                     f"{cells[1][0]} | {_f(cells[1][1], '.2f')} | {fit:.2f} | "
                     f"{_f(cells[0][2], '.2f')} / {_f(cells[1][2], '.2f')} | "
                     f"{_f(cells[0][3], '.2f')} / {_f(cells[1][3], '.2f')} | "
                     f"{_f(cells[0][4], '.2f')} / {_f(cells[1][4], '.2f')} |")
    side = ["| figure | signal | measurement |", "|---|---|---|"]
    rows = {m: class_table([by[m][n] for n in shared])[-1] for m in by}
    for key, label, spec in (("ranged_in_time", "required intruders ranged in time", "d"),
                             ("warning_median_s", "warning time median (s)", ".1f"),
                             ("inside_99", "inside 99 %", ".3f"),
                             ("radar_err_median_m", "radar-fused error median (m)", ".1f"),
                             ("radar_err_p95_m", "radar-fused error p95 (m)", ".1f"),
                             ("max_ids", "max ids per intruder", "d"),
                             ("far_messages", "far messages", "d"),
                             ("false_track_s_per_h", "false track-s / h", ".0f")):
        side.append(f"| {label} | {_f(rows['signal'][key], spec)} | "
                    f"{_f(rows['measurement'][key], spec)} |")
    cost = [f"| CPU per simulated second, median | "
            f"{_f(_pct([by['signal'][n]['cpu_per_sim_s'] for n in shared], 50), '.2f')} | "
            f"{_f(_pct([by['measurement'][n]['cpu_per_sim_s'] for n in shared], 50), '.2f')} |"]
    text = "\n".join([
        f"Measurement model against the signal level on {len(shared)} encounters "
        f"({', '.join(shared)}).", "",
        "Per dwell, by the predicted clairvoyant output SNR of the intruder the dwell aimed "
        f"at (link budget); fit: the model's logistic P(detect) (midpoint {mid} dB, "
        f"width {width} dB, `sim.sensors.MEASUREMENT_MODEL_FIT`). A fix off the aimed "
        "intruder but on another one is a target in the beam (or a wrong aim); off every "
        "intruder, a false or wrong range.", "", *table, "",
        "The same encounters' figures:", "", *side, *cost, ""])
    path = directory / "calibration.md"
    path.write_text(text, encoding="utf-8")
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    grid = np.linspace(edges[0], edges[-1], 200)
    ax[0].plot(grid, 1 / (1 + np.exp(-(grid - mid) / width)), "k--", lw=1, label="model fit")
    for m, (snr, det, err, _) in curves.items():
        c = 0.5 * (edges[:-1] + edges[1:])
        p = [det[(snr >= a) & (snr < b)].mean() if ((snr >= a) & (snr < b)).any() else np.nan
             for a, b in zip(edges[:-1], edges[1:], strict=True)]
        ax[0].plot(c, p, "o-", label=m)
        ax[1].semilogy(snr[det], np.maximum(err[det], 1e-3), ".", ms=3, label=m)
    ax[0].set(xlabel="predicted output SNR (dB)", ylabel="P(detected)", title="dwells")
    ax[1].set(xlabel="predicted output SNR (dB)", ylabel="|range error| (m)",
              title="fixes")
    for a in ax:
        a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(directory / "calibration.png", dpi=70)
    plt.close(fig)
    return path
