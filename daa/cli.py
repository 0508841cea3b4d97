"""``daa`` command line (CONTRACT.md 7). User mistakes exit 2 with one line, never a traceback."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from daa import __version__


class UsageError(Exception):
    """A user mistake on the command line: printed as one line, exit code 2."""


def _run(args: argparse.Namespace) -> int:
    from radar import PROFILES
    from sim import link_budget
    from sim.scenario import builtin_scenario, load_scenario

    sc = load_scenario(args.scenario) if args.scenario else builtin_scenario("demo")
    duration = sc.duration_s if args.duration is None else args.duration
    if not duration > 0:
        raise UsageError(f"--duration must be positive, got {duration}")
    prof = PROFILES[sc.radar_profile]
    print(f"daa {__version__}: scenario '{sc.name}' ({sc.source}), {duration:g} s, "
          f"{len(sc.intruders)} intruders, radar '{prof.name}' "
          f"(max range {prof.max_range:.0f} m, dwell {prof.dwell_time:.3f} s)")
    need = 16.0 - link_budget.coherent_gain_db(prof)
    for intr in sc.intruders:
        t = np.linspace(0.0, duration, 601)
        rng = np.linalg.norm(intr.position(t) - sc.ownship.position(t), axis=-1)
        r16 = link_budget.range_for_snr(prof, intr.rcs_m2, need)
        print(f"  {intr.id:<12} range {rng[0]:7.0f} m -> min {rng.min():7.0f} m; "
              f"radar reaches 16 dB clairvoyant SNR inside {min(r16, prof.max_range):6.0f} m")
    print("no pipeline yet: the tracker and outputs land with the fusion and application issues")
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="daa", description="Onboard detect-and-avoid tracker")
    ap.add_argument("--version", action="version", version=f"daa {__version__}")
    sub = ap.add_subparsers(dest="command")
    run = sub.add_parser("run", help="run the application (default: the built-in demo)")
    run.add_argument("--scenario", metavar="FILE", help="scenario TOML (CONTRACT.md 4)")
    run.add_argument("--duration", type=float, metavar="S", help="seconds to run")
    run.add_argument("--fast", action="store_true", help="as fast as it computes")
    run.add_argument("--vehicle", default="ownship", metavar="ID", help="vehicle id for keys")
    run.add_argument("--zenoh-listen", action="append", default=[], metavar="ENDPOINT")
    run.add_argument("--zenoh-connect", action="append", default=[], metavar="ENDPOINT")
    run.add_argument("--mavlink", default="udpout:127.0.0.1:14550", metavar="URL")
    run.set_defaults(func=_run)
    from sim import curves

    cur = sub.add_parser("curves", help="reproduce the papers' range-estimation figures",
                         description=curves.__doc__.split("\n\n")[0])
    curves.build_parser(cur)
    cur.set_defaults(func=curves.run)
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    if args.command is None:
        args = ap.parse_args(["run", *(argv or [])])
    try:
        return args.func(args)
    except (UsageError, ValueError, OSError) as exc:
        print(f"daa: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 0


if __name__ == "__main__":
    sys.exit(main())
