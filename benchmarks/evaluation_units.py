"""The study's evaluation stage: distinct renders only, and units balanced over workers.

Builds the inputs of a study run once (designs and RIRs through the cache), then times
the evaluation (:func:`sim.evaluate.scenes.evaluate`) on the same executor, the same
number of worker processes, alternately in two forms:

* ``per group``: one unit per (target group, channel), as the engine had it (21 units
  for the default grid), every render made in its unit -- the interferers at the
  reference microphone again in each target group;
* ``engine``: the engine's form, the reference microphone's renders made once per
  (source, position) for the run (:func:`sim.evaluate.scenes.mic_renders`, timed with
  it) and the groups split into units (:func:`sim.evaluate.scenes.plan_units`).

Both give the same scores (asserted, bit for bit). Prints each time and the ratio per
round. Run it alone on the machine::

    python benchmarks/evaluation_units.py [SCENARIO] [--rounds 3] [--workers 2] [--quick]
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.evaluate.executor import Executor  # noqa: E402
from sim.evaluate.pipeline import eval_inputs, per_scene_stage  # noqa: E402
from sim.evaluate.plan import dry_signals  # noqa: E402
from sim.evaluate.scenes import evaluate, firs_of, mic_renders, plan_units, scene_sources  # noqa: E402
from sim.study.engine import _setup, fixed_designs, study_rirs  # noqa: E402


def _inputs(scenario, quick, workers):
    setup = _setup(scenario, quick, None, workers, None, None)
    plan = setup.plan
    rirs = study_rirs(setup)
    dry = dry_signals(plan)
    per = per_scene_stage(setup.head, plan, rirs, dry, setup.memo)
    inputs = eval_inputs(setup.head, plan, rirs, dry, firs_of(fixed_designs(setup)), per)
    return plan, per, inputs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "two_speaker.yaml"))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="quick speech (default: full)")
    args = ap.parse_args(argv)
    plan, per, inputs = _inputs(args.scenario, args.quick, args.workers)
    bare = replace(inputs, mic_renders={})
    grouped = plan_units(plan.scenes, plan.methods, per.methods, workers=1)
    print(f"{len(plan.scenes)} scenes, {len(plan.methods) + 1} channels, "
          f"{inputs.n / plan.fs:.1f} s of speech, {args.workers} worker processes")
    ex = Executor(args.workers)
    for r in range(args.rounds):
        t0 = time.perf_counter()
        old = evaluate(bare, grouped, ex)
        t_old = time.perf_counter() - t0
        t0 = time.perf_counter()
        fresh = replace(inputs, mic_renders=mic_renders(inputs, scene_sources(plan.scenes)))
        units = plan_units(plan.scenes, plan.methods, per.methods, workers=args.workers)
        new = evaluate(fresh, units, ex)
        t_new = time.perf_counter() - t0
        assert old == new, "the two forms gave different scores"
        print(f"round {r + 1}: per group {t_old:6.2f} s ({len(grouped)} units), engine "
              f"{t_new:6.2f} s ({len(units)} units): ratio {t_old / t_new:.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
