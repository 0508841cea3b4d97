"""``daa soak`` and its generated traffic."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np

from daa.soak import summarise
from sim.traffic import PassingIntruder, coming_and_going


def test_traffic_comes_and_goes_on_straight_passes():
    """Each intruder alternates straight passes (constant velocity, within reach) and
    pauses 30 km away; passes start 2.5 km from the ownship, inside +-35 deg of its nose,
    and come within 600 m."""
    sc = coming_and_going(6, 1800.0, seed=3)
    own = sc.ownship.position(0.0)
    for intr in sc.intruders:
        assert isinstance(intr, PassingIntruder) and len(intr.legs) >= 3
        for (t0, p0, v), (t1, _, _) in zip(intr.legs, intr.legs[1:], strict=False):
            t = np.linspace(t0, t1, 7, endpoint=False)
            np.testing.assert_allclose(intr.position(t), p0 + np.outer(t - t0, v), atol=1e-6)
            np.testing.assert_allclose(intr.velocity(t), np.tile(v, (7, 1)))
            if np.any(v):
                rel = p0 - own
                assert abs(np.linalg.norm(rel) - 2500.0) < 1e-6
                assert abs(np.degrees(np.arctan2(rel[1], rel[0]))) <= 35.0
                miss = np.linalg.norm(np.cross(rel, v)) / np.linalg.norm(v)
                assert 150.0 - 1.0 <= miss <= 600.0 + 1.0
            else:
                assert np.linalg.norm(p0 - own) == 30000.0


def _status(t, rss, tracks, table, state="running"):
    return {"t": t, "state": state, "process": {"rss_mb": rss, "cpu_s": t / 10},
            "tracks": {"confirmed": tracks}, "tables": {"tracks": table, "icao": 1}}


def test_summary_compares_the_end_with_half_time_and_finds_leaks():
    flat = [_status(t, 200.0 + (t < 100) * 0.1 * t, 3, 3) for t in range(0, 1001)]
    s = summarise(flat, 0.10)
    assert s["rss_half_mb"] == 200.0 and s["growth"] == 0.0 and s["ok"]
    assert s["cpu_s"] == 100.0 and s["leak_end"] == 0
    growing = [_status(t, 200.0 + 0.1 * t, 3, 3) for t in range(0, 1001)]
    assert summarise(growing, 0.10)["growth"] == (300.0 / 250.0 - 1.0)
    assert not summarise(growing, 0.10)["ok"]
    leaking = [_status(t, 200.0, 3, 3 + t // 100) for t in range(0, 1001)]
    assert summarise(leaking, 0.10)["leak_end"] == 10 and not summarise(leaking, 0.1)["ok"]


def test_short_soak_survives_its_faults_and_counts_them(tmp_path):
    out = tmp_path / "soak"
    res = subprocess.run(
        [sys.executable, "-m", "daa.cli", "soak", "--fast", "--duration", "120",
         "--intruders", "4", "--fault-every", "10", "--reconnect-every", "40",
         "--sample-every", "20", "--rss-tolerance", "1.0", "--out", str(out)],
        capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert "Traceback" not in res.stderr
    import ast
    import re

    line = next(x for x in res.stdout.splitlines() if x.startswith("faults survived"))
    injected, counted = (ast.literal_eval(d) for d in re.findall(r"\{[^}]*\}", line)[:2])
    assert injected["garbage"] >= 1 and len(set(injected.values())) == 1
    n = injected["garbage"]  # the last round may still be in flight at the stop (--fast),
    # its three rejected messages counted in part (29 of 30 seen on a loaded machine)
    assert 3 * n - 3 <= counted["garbage+wrong_schema+string_for_number"] <= 3 * n
    assert counted["oversized"] in (n, n - 1) and counted["future"] in (n, n - 1)
    assert re.search(r"[12] observer reconnects", line)  # at 40 and 80 s
    assert "final state stopped (duration)" in res.stdout and res.stdout.rstrip().endswith("PASS")
    rows = list(csv.DictReader((out / "soak.csv").open()))
    assert len(rows) >= 40 and float(rows[-1]["t_s"]) == 120.0  # some lost in reconnects
    assert (out / "soak.png").stat().st_size > 10_000
