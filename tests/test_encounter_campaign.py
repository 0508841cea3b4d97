"""The campaign on a tiny measurement-level set: the CSV schema, resumability, failures
recorded instead of hanging, and the command line."""

import csv
import json

import pytest

import sim.encounter_campaign as ec
from daa.cli import main
from daa.encounters_cli import fork_launch
from sim.encounters import EncounterSettings, generate, read_set, write_set

RUN_ENCOUNTER = ec.run_encounter  # the real one: the fixture counts calls through a patch
TINY = EncounterSettings(t_cpa_s=(30.0, 30.0), after_cpa_s=2.0, intruder_count_weights=(1.0,),
                         geometry_weights={"head-on": 1.0},
                         kind_weights={"vtol": 1.0, "cruising-drone": 1.0})


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    d = tmp_path_factory.mktemp("set")
    write_set(d, generate(2, 4, TINY), 4, TINY)
    calls = []

    def counted(task):
        calls.append(task["name"])
        return RUN_ENCOUNTER(task)

    mp = pytest.MonkeyPatch()
    mp.setattr(ec, "run_encounter", counted)
    out = ec.run_campaign(d, "measurement", workers=1, launcher=fork_launch)
    yield d, out, calls, mp
    mp.undo()


def test_one_csv_row_per_encounter_and_the_report(campaign):
    d, out, calls, _ = campaign
    assert sorted(calls) == ["enc-4-0000", "enc-4-0001"]
    with open(out / "encounters.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == ec.ENCOUNTER_COLUMNS
    assert [r["name"] for r in rows] == ["enc-4-0000", "enc-4-0001"]
    for r in rows:
        assert r["status"] == "ok" and r["radar_model"] == "measurement"
        assert 0 < float(r["max_rss_mb"]) < 2048 and float(r["cpu_s"]) > 0
        assert float(r["sim_s"]) == pytest.approx(32.0)
        assert r["command"] == (f"daa run --scenario {d / r['name']}.toml --fast "
                                "--radar-model measurement")
    with open(out / "intruders.csv", newline="") as fh:
        xs = list(csv.DictReader(fh))
    assert tuple(xs[0]) == ec.INTRUDER_COLUMNS and len(xs) == 2
    # the evaluation found the planned closest approach in the recording's truth
    plan = {e["name"]: e["intruders"][0] for e in read_set(d)}
    for x in xs:
        assert float(x["t_cpa_s"]) == pytest.approx(plan[x["encounter"]]["t_cpa_s"], abs=1e-3)
        assert float(x["miss_m"]) == pytest.approx(plan[x["encounter"]]["miss_m"], abs=1e-3)
    res = json.loads((out / "enc-4-0000.json").read_text())
    assert res["schema"] == ec.RESULT_SCHEMA and res["dwells"]
    assert len(res["samples"]["errors_m"]) <= res["n_confirmed"]
    summary = (out / "summary.md").read_text()
    assert "| head-on | 2 |" in summary and "| all | 2 |" in summary
    assert (out / "campaign.png").stat().st_size > 10_000


def test_rerun_skips_finished_encounters(campaign):
    d, out, calls, mp = campaign
    n = len(calls)
    ec.run_campaign(d, "measurement", workers=1)
    assert len(calls) == n  # nothing to do
    kept = json.loads((out / "enc-4-0001.json").read_text())
    (out / "enc-4-0001.json").unlink()
    redone = []
    mp.setattr(ec, "run_encounter", lambda task: redone.append(task["name"]) or kept)
    ec.run_campaign(d, "measurement", workers=1)
    assert redone == ["enc-4-0001"]
    assert json.loads((out / "enc-4-0001.json").read_text()) == kept


def _task(d, **kw):
    e = read_set(d)[0]
    return {"name": e["name"], "file": e["file"], "geometry": e["geometry"],
            "tags": e["tags"], "intruders": e["intruders"], "toml": open(e["path"]).read(),
            "radar_model": "measurement", "timeout_s": 300.0, "memory_cap_mb": 4096.0} | kw


def test_a_new_interpreter_gives_the_forked_run_bit_for_bit(campaign):
    d, out, _, _ = campaign
    fresh = RUN_ENCOUNTER(_task(d))  # spawn: python -m daa.cli run ...
    forked = json.loads((out / "enc-4-0000.json").read_text())
    cost = ("wall_s", "cpu_s", "max_rss_mb", "cpu_per_sim_s")
    assert fresh["status"] == "ok"
    assert ({k: v for k, v in fresh.items() if k not in cost + ("dwells",)}
            == {k: v for k, v in forked.items() if k not in cost + ("dwells",)})
    def same(dwells):  # track ids carry each run's own tag (docs/interfaces.md)
        return [{k: (v.rsplit("-", 1)[-1] if k == "track_id" else v) for k, v in x.items()
                 if k != "compute_s"} for x in dwells]

    assert same(fresh["dwells"]) == same(forked["dwells"])


def test_a_run_past_its_limits_is_a_recorded_failure(campaign):
    d, _, _, _ = campaign
    task = _task(d, timeout_s=0.3)
    res = RUN_ENCOUNTER(task)
    assert res["status"] == "timeout" and res["wall_s"] < 10
    res = RUN_ENCOUNTER(task | {"timeout_s": 60.0, "memory_cap_mb": 5.0})
    assert res["status"] == "memory"
    assert ec.failures(res)[0].startswith("run memory")


def test_command_line_errors_are_one_line(tmp_path, capsys):
    assert main(["encounters", "run", str(tmp_path)]) == 2
    assert "no encounters.json" in capsys.readouterr().err
    assert main(["encounters", "generate", "--count", "0", "--out", str(tmp_path)]) == 2
    assert main(["encounters", "generate", "--count", "2", "--out", str(tmp_path),
                 "--t-cpa", "10", "20"]) == 2
    assert main(["encounters", "generate", "--count", "2", "--seed", "9",
                 "--out", str(tmp_path)]) == 0
    assert len(read_set(tmp_path)) == 2
    assert main(["encounters", "run", str(tmp_path), "--only", "nope"]) == 2
    assert "not in the set: nope" in capsys.readouterr().err


def test_calibration_tables_both_models(campaign, tmp_path):
    # the measurement results stand in for both models: the tables must agree with themselves
    d, out, _, _ = campaign
    sig = d / "results-signal"
    sig.mkdir(exist_ok=True)
    for p in out.glob("enc-*.json"):
        (sig / p.name).write_text(p.read_text().replace('"radar_model":"measurement"',
                                                        '"radar_model":"signal"'))
    text = ec.calibration(d).read_text()
    rows = [r.split("|")[1:-1] for r in text.splitlines() if r.startswith("| ") and "-" in
            r.split("|")[1] and r.split("|")[1].strip()[0].isdigit()]
    assert rows
    for r in rows:
        assert r[1] == r[3] and r[2] == r[4]  # dwells and P(det) of the two "models"
        assert r[8].strip() in ("0.00 / 0.00", "- / -")  # every fix on some intruder
    assert (d / "calibration.png").stat().st_size > 5_000
    for p in sig.iterdir():
        p.unlink()
    sig.rmdir()


def test_a_config_reaches_every_encounters_run(campaign, tmp_path, capsys):
    """``--config`` is passed to each run's ``daa run`` (its arguments, and a run that
    reads one finishes), and a bad one is one error before any run starts."""
    d, _, _, _ = campaign
    cfg = tmp_path / "daa.toml"
    cfg.write_text("[tracker]\nfaint_initiation = true\n", encoding="utf-8")
    argv = ec.app_argv(d / "enc-4-0000.toml", tmp_path / "r.jsonl", "measurement", str(cfg))
    assert argv[-2:] == ["--config", str(cfg)]
    assert "--config" not in ec.app_argv(d / "enc-4-0000.toml", tmp_path / "r.jsonl",
                                         "measurement")
    res = RUN_ENCOUNTER(_task(d) | {"config": str(cfg)})
    assert res["status"] == "ok"
    bad = tmp_path / "bad.toml"
    bad.write_text("[tracker]\nfaint_initiation = 3\n", encoding="utf-8")
    assert main(["encounters", "run", str(d), "--config", str(bad)]) == 2
    assert "faint_initiation" in capsys.readouterr().err
