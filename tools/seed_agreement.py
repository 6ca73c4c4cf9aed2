"""Are the study's 95 % intervals calibrated? Two runs that differ only in ``seed``.

Runs the study of a scenario twice (``--quick`` by default), with the scenario's seed
and with another, and compares their ``gains.csv`` rows (theta_int, target azimuth,
method): the fraction of rows whose gains agree within their combined 95 % interval
(:func:`sim.stats.intervals_agree`; about 95 % when the intervals are calibrated) and
the median interval half-width. Exit 1 when the agreement is below ``--min-agree``
or the median half-width above ``--max-half-width``,
0 otherwise::

    PYTHONPATH=. python tools/seed_agreement.py scenarios/two_speaker.yaml --seeds 2017 7
"""

from __future__ import annotations

import sys

import numpy as np

from sim.cli import Parser, run_cli
from sim.scenario import load_scenario
from sim.stats import Interval, intervals_agree
from sim.study import run_study
from sim.study.tables import gains_table


def agreement(a, b) -> tuple[float, float, int]:
    """``(fraction of rows agreeing, median half-width over both runs, rows)`` of two
    :func:`sim.study.tables.gains_table` s of the same grid."""
    keys = ["theta_int_deg", "target_azimuth_deg", "method"]
    m = a.merge(b, on=keys, suffixes=("_a", "_b"), validate="one_to_one")
    ok = [intervals_agree(Interval(r.gain_db_a, r.ci95_low_db_a, r.ci95_high_db_a, 0),
                          Interval(r.gain_db_b, r.ci95_low_db_b, r.ci95_high_db_b, 0))
          for r in m.itertuples()]
    half = np.concatenate([(t.ci95_high_db - t.ci95_low_db).to_numpy() / 2 for t in (a, b)])
    return float(np.mean(ok)), float(np.median(half)), len(m)


def main(argv=None) -> int:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("scenario", help="a study scenario (YAML)")
    p.add_argument("--seeds", type=int, nargs=2, default=None, metavar=("A", "B"),
                   help="the two seeds (default: the scenario's and the scenario's + 1)")
    p.add_argument("--full", action="store_true", help="full-length speech, not --quick")
    p.add_argument("--min-agree", type=float, default=0.8)
    p.add_argument("--max-half-width", type=float, default=0.6, help="dB")
    args = p.parse_args(argv)
    scenario = load_scenario(args.scenario)
    seeds = args.seeds or (scenario.seed, scenario.seed + 1)
    tables = []
    for seed in seeds:
        run = run_study(scenario.model_copy(update={"seed": int(seed)}), quick=not args.full,
                        progress=False)
        tables.append(gains_table(run.scenes, run.plan.methods))
        reps = run.plan.repetitions
    frac, half, n = agreement(*tables)
    print(f"seeds {seeds[0]} and {seeds[1]}, {reps} repetitions each: {n} rows, "
          f"{100 * frac:.0f} % agree within their combined 95 % intervals "
          f"(criterion >= {100 * args.min_agree:.0f} %); median half-width {half:.3f} dB "
          f"(criterion <= {args.max_half_width:g} dB)")
    return 0 if frac >= args.min_agree and half <= args.max_half_width else 1


if __name__ == "__main__":
    sys.exit(run_cli(main, prog="seed_agreement"))
