"""``daa encounters``: generate an encounter set, run the campaign on it, report.

* ``daa encounters generate --count N --seed S --out DIR``: scenario files and a manifest
  (:mod:`sim.encounters`);
* ``daa encounters run DIR [--radar-model measurement] [--workers N | --scheduler ADDR]``:
  every encounter through ``daa run --fast``, resumable, then the report
  (:mod:`sim.encounter_campaign`);
* ``daa encounters report DIR``: the CSV, table, plots (and the calibration when both
  radar models have results) again from the results.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import traceback


def _positive(kind):
    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"must be positive and finite, got {text}")
        return v
    return parse


def add_parser(sub) -> None:
    """The ``encounters`` sub-command on ``daa``'s sub-parsers."""
    enc = sub.add_parser("encounters", help="Monte Carlo encounter campaign",
                         description=__doc__.split("\n\n")[0])
    esub = enc.add_subparsers(dest="action", required=True, parser_class=type(enc))

    gen = esub.add_parser("generate", help="write an encounter set (scenario files)")
    gen.add_argument("--count", type=_positive(int), default=100, help="encounters (100)")
    gen.add_argument("--seed", type=int, default=1, help="set seed (1)")
    gen.add_argument("--start", type=int, default=0, help="index of the first encounter (0)")
    gen.add_argument("--out", required=True, metavar="DIR", help="folder for the set")
    gen.add_argument("--t-cpa", type=_positive(float), nargs=2, metavar=("LO", "HI"),
                     help="first intruder's CPA time range, s (35 50)")
    gen.add_argument("--ideal", action="store_true",
                     help="the ideal world: no ground, steady targets, a perfect installation "
                          "(default: the real world of docs/encounters.md)")
    gen.add_argument("--max-intruders", type=_positive(int), metavar="N",
                     help="at most N intruders (1-6; default up to 6)")
    gen.set_defaults(func=_generate)

    run = esub.add_parser("run", help="run the campaign on a set (resumable)")
    run.add_argument("dir", metavar="DIR")
    run.add_argument("--radar-model", choices=("signal", "measurement"), default="signal",
                     help="signal-level radar (default) or the measurement model")
    run.add_argument("--workers", type=_positive(int), metavar="N",
                     help="local processes (default: one per core)")
    run.add_argument("--scheduler", metavar="ADDRESS",
                     help="an existing Dask scheduler, e.g. tcp://host:8786 "
                     "(pip install '.[dask]')")
    run.add_argument("--timeout", type=_positive(float), metavar="S",
                     help="per-encounter limit (default 30 s per simulated s with the signal "
                     "level, 5 with the measurement model, at least 120)")
    run.add_argument("--memory-cap", type=_positive(float), metavar="MB", default=4096.0,
                     help="stop an encounter above this resident memory (4096)")
    run.add_argument("--only", nargs="+", metavar="NAME", help="these encounters only")
    run.add_argument("--limit", type=_positive(int), metavar="K", help="the first K only")
    run.add_argument("--config", metavar="FILE",
                     help="a daa.toml every encounter's run reads (e.g. [tracker] settings)")
    run.set_defaults(func=_run)

    rep = esub.add_parser("report", help="table, CSV and plots from the results")
    rep.add_argument("dir", metavar="DIR")
    rep.add_argument("--radar-model", choices=("signal", "measurement"), default="signal")
    rep.set_defaults(func=_report)


def _generate(args) -> int:
    import dataclasses

    from sim.encounters import EncounterSettings, generate, write_set

    st = EncounterSettings(real_world=not args.ideal)
    if args.t_cpa:
        st = dataclasses.replace(st, t_cpa_s=tuple(args.t_cpa))
    if args.max_intruders:
        if args.max_intruders > 6:
            raise ValueError(f"--max-intruders must be 1-6, got {args.max_intruders}")
        st = dataclasses.replace(
            st, intruder_count_weights=st.intruder_count_weights[:args.max_intruders])
    if args.start < 0:
        raise ValueError(f"--start must be >= 0, got {args.start}")
    encs = generate(args.count, args.seed, st, start=args.start)
    path = write_set(args.out, encs, args.seed, st)
    print(f"{len(encs)} encounters in {args.out} (manifest {path})")
    return 0


def fork_launch(argv: list[str], log_path: str) -> int:
    """Run ``daa <argv>`` in a fork of this process, in its own session, output to
    ``log_path``; its pid. The application's modules are imported here first, once per
    worker, so each encounter's run skips them; it is the ``daa`` entry point all the
    same (:func:`daa.cli.main`), and a process of its own to measure and to stop (its
    resident memory leaves out the library pages it never touches: ~40 MB less than a
    new interpreter's). Used for measurement-level runs on a local pool, where the imports
    were half the cost; never in a threaded Dask worker."""
    import daa.app  # noqa: F401  (imported before the fork, shared by every child)
    from daa.cli import main

    pid = os.fork()
    if pid:
        return pid
    code = 70
    try:
        os.setsid()
        fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        code = main(argv)
    except BaseException:
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def _run(args) -> int:
    from sim.encounter_campaign import run_campaign

    if args.config is not None:
        from daa.config import load_config

        load_config(args.config)  # ValueError naming the problem: exit 2 with its message

    out = run_campaign(args.dir, args.radar_model, workers=args.workers,
                       scheduler=args.scheduler, timeout_s=args.timeout,
                       memory_cap_mb=args.memory_cap, only=args.only, limit=args.limit,
                       config=args.config, launcher=fork_launch if args.radar_model == "measurement"
                       and not args.scheduler else None)
    sys.stdout.write((out / "summary.md").read_text(encoding="utf-8"))
    print(f"\nresults, CSV and plots in {out}")
    return 0


def _report(args) -> int:
    from sim.encounter_campaign import report

    sys.stdout.write(report(args.dir, args.radar_model).read_text(encoding="utf-8"))
    return 0
