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

Both give the same scores (asserted, bit for bit). Prints per round the wall time and
the CPU time (this process and its finished workers: the work done, which a loaded
machine does not change much) of each form, and their ratios. ``--costs`` instead times a unit's parts on the run's own signals in this
process (one render through a FIR channel, the reference analysis, one score), the
relative costs :data:`sim.evaluate.scenes.RENDER_COST` ... are set from. Run it alone
on the machine::

    python benchmarks/evaluation_units.py [SCENARIO] [--rounds 3] [--workers 2] [--quick]
    python benchmarks/evaluation_units.py --quick --costs
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.evaluate.executor import Executor  # noqa: E402
from sim.evaluate.pipeline import eval_inputs, per_scene_stage  # noqa: E402
from sim.evaluate.plan import dry_signals  # noqa: E402
from sim.evaluate.scenes import (  # noqa: E402
    ANALYSIS_DTYPE,
    Channel,
    channel_response,
    evaluate,
    firs_of,
    mic_renders,
    plan_units,
    scene_sources,
)
from sim.evaluate.scorer import MetricScorer  # noqa: E402
from sim.evaluate.scoring import render  # noqa: E402
from sim.study.engine import fixed_designs, study_rirs, study_setup  # noqa: E402


def _inputs(scenario, quick, workers):
    setup = study_setup(scenario, quick, None, workers, None, None)
    plan = setup.plan
    rirs = study_rirs(setup)
    dry = dry_signals(plan)
    per = per_scene_stage(setup.head, plan, rirs, dry, setup.memo)
    inputs = eval_inputs(setup.head, plan, rirs, dry, firs_of(fixed_designs(setup)), per)
    return plan, per, inputs


def _cpu_s() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _best(fn, rounds: int) -> float:
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def costs(plan, inputs, rounds: int) -> None:
    """Times of a unit's parts, and relative to one render."""
    s = plan.scenes[0]
    key = next(k for k in inputs.firs)
    ch = Channel(key[1], key)
    dry = inputs.spectra[s.target]          # as the engine renders: spectra once
    y = render(dry, channel_response(inputs, ch, s.target_position), inputs.n)
    t_render = _best(lambda: render(dry, channel_response(inputs, ch, s.target_position),
                                    inputs.n), rounds)
    t_ref = _best(lambda: MetricScorer(y, plan.fs, plan.metrics, dtype=ANALYSIS_DTYPE), rounds)
    scorer = MetricScorer(y, plan.fs, plan.metrics, dtype=ANALYSIS_DTYPE)
    z = y + inputs.mic_renders[s.interferers[0]]
    t_score = _best(lambda: scorer.score(z), rounds)
    print(f"render {1e3 * t_render:.1f} ms, reference analysis {1e3 * t_ref:.1f} ms, score "
          f"{1e3 * t_score:.1f} ms (best of {rounds}); relative to a render: reference "
          f"{t_ref / t_render:.2f}, score {t_score / t_render:.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default=str(ROOT / "scenarios" / "two_speaker.yaml"))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="quick speech (default: full)")
    ap.add_argument("--costs", action="store_true", help="time a unit's parts instead")
    args = ap.parse_args(argv)
    plan, per, inputs = _inputs(args.scenario, args.quick, args.workers)
    if args.costs:
        costs(plan, inputs, max(args.rounds, 5))
        return 0
    bare = replace(inputs, mic_renders={})
    grouped = plan_units(plan.scenes, plan.methods, per.methods, workers=1)
    print(f"{len(plan.scenes)} scenes, {len(plan.methods) + 1} channels, "
          f"{inputs.n / plan.fs:.1f} s of speech, {args.workers} worker processes")
    ex = Executor(args.workers)
    for r in range(args.rounds):
        t0, c0 = time.perf_counter(), _cpu_s()
        old = evaluate(bare, grouped, ex)
        t_old, c_old = time.perf_counter() - t0, _cpu_s() - c0
        t0, c0 = time.perf_counter(), _cpu_s()
        fresh = replace(inputs, mic_renders=mic_renders(inputs, scene_sources(plan.scenes), ex))
        units = plan_units(plan.scenes, plan.methods, per.methods, workers=args.workers)
        new = evaluate(fresh, units, ex)
        t_new, c_new = time.perf_counter() - t0, _cpu_s() - c0
        assert old == new, "the two forms gave different scores"
        print(f"round {r + 1}: per group {t_old:6.2f} s wall, {c_old:6.2f} s CPU "
              f"({len(grouped)} units); engine {t_new:6.2f} s wall, {c_new:6.2f} s CPU "
              f"({len(units)} units): ratio wall {t_old / t_new:.2f}, CPU {c_old / c_new:.2f}",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
