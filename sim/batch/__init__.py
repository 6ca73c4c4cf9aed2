"""Monte-Carlo batches of random scenes: ``python -m sim.batch``.

A scenario with a ``montecarlo`` section (``scenarios/README.md``) describes
distributions of the scene parameters (target direction, number and positions of the
interferers, room size, T60, head position). This module draws trial ``i`` from
``np.random.SeedSequence([seed, i, crc32(parameter name)])`` -- from the scenario seed
and the trial index alone, one stream per parameter -- so a trial's scene does not
depend on the number of workers, the order in which trials run, or on how many trials
the batch has. Each trial is a one-scene plan scored by the study's own stages
(:mod:`sim.evaluate`): the room (:mod:`sim.room`), the sensor self-noise and microphone
mismatch of the ``head`` section, the fixed designs and the per-scene ones (``lcmv``
with a null on every interferer, ``mvdr_oracle``), every registered metric.

Execution
---------
* One executor (:class:`sim.evaluate.executor.Executor`): ``--workers K`` local worker
  processes (1 BLAS thread each; ``workers`` 0 or 1 runs in this process), or with
  ``--scheduler tcp://HOST:PORT`` a running Dask scheduler (``dask scheduler`` /
  ``dask worker``). Every worker imports the scenario's plugins before any work.
* **Designs** are tasks of their own, one per distinct (look direction, method): the
  target direction of every trial is snapped to the ``look_step_deg`` grid (the target
  is *placed* at the snapped direction, so the look direction is exact), the distinct
  looks of the batch are collected on the client, and each design is computed once
  (:func:`sim.evaluate.designs.design_cached`, content-addressed on disk in
  :mod:`sim.cache`; the head transfer matrix ``G`` of each design grid is computed
  once per worker process and kept in memory). Trials receive the FIR filters with
  their shared input (scattered once to a Dask cluster), so a design is computed at
  most once per run even without a shared cache directory. ``look_step_deg: null`` designs for the exact drawn look
  (one design per trial, from the in-memory ``G``: about 1-2 s per design at
  ``fir_length`` 1024).
* **RIRs** are cached by content (room, head, position, code): a rerun or resume of
  the same trials reuses them.
* **Results** are written by the client only, one SQLite row per trial
  (``DIR/results.sqlite``, ``trial`` is the PRIMARY KEY, WAL journal, committed per
  trial): a crash or Ctrl-C loses no stored trial and can never store one twice.
  ``--resume`` runs only the trials missing from the store (the store remembers the
  scenario's fingerprint and refuses to mix scenarios).
* A worker that dies mid-trial: its trial is resubmitted (on Dask under a new key, on
  local processes on a fresh pool) up to ``resubmits`` times; trials that fail for good are reported and
  the exit code is 1 (rerun with ``--resume``).

Outputs in DIR: ``results.sqlite``, ``trials.csv`` (one flat row per trial),
``summary.csv`` / ``summary.md`` (mean gain over the input and its 95 % confidence
interval, Student t, per design, metric and condition: all trials, by number of
interferers, by whether an interferer is out of the horizontal plane by more than
``elevated_threshold_deg``), ``gains.png`` (gain distributions),
``gains_by_condition.png`` and ``speech_manifest.csv`` (every trial's utterances, its
``repetition`` column the trial index; :func:`sim.batch.tasks.trials_manifest`).

Modules: :mod:`~sim.batch.draws` (trial parameters from (seed, i)),
:mod:`~sim.batch.tasks` (worker-side design and trial tasks), :mod:`~sim.batch.store`
(the SQLite results store), :mod:`~sim.batch.runner` (:func:`run_batch`),
:mod:`~sim.batch.summary` (tables, confidence intervals, figures),
:mod:`~sim.batch.__main__` (the command line).
"""

from sim.batch.cli import main
from sim.batch.draws import look_of, mc_seed, trial_params, trial_scenario
from sim.batch.runner import BatchResult, run_batch
from sim.batch.store import STORE_NAME, ResultStore, open_store, scenario_fingerprint
from sim.batch.summary import load_results, plot_gains, summarize, summary_markdown, write_outputs
from sim.batch.tasks import BatchWork, design_task, trial_task

__all__ = [
    "BatchResult", "BatchWork", "ResultStore", "STORE_NAME", "trial_params", "trial_scenario",
    "design_task", "trial_task", "run_batch", "load_results", "summarize",
    "summary_markdown", "plot_gains", "write_outputs", "open_store", "scenario_fingerprint",
    "look_of", "mc_seed", "main",
]
