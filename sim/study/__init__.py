"""The two-speaker study (``python -m sim.run``) and its report.

Modules: :mod:`~sim.study.engine` (:func:`run_study`, on :mod:`sim.evaluate`; its
stages :mod:`~sim.study.stages`, tables :mod:`~sim.study.run_tables`, result
:mod:`~sim.study.result`),
:mod:`~sim.study.motion` (the moving-head study), :mod:`~sim.study.claims` and
:mod:`~sim.study.report` (the report files), :mod:`~sim.study.page` (the listening page
``index.html``, written by :mod:`~sim.study.page_writer`). What scores a scene (the
linear shortcut, the tables, the metric ``asr``) is :mod:`sim.evaluate`'s.
"""

from sim.study.engine import StudyResult, run_study
from sim.study.report import write_report

__all__ = ["StudyResult", "run_study", "write_report"]
