"""The two-speaker study (``python -m sim.run``) and its report.

Modules: :mod:`~sim.study.engine` (:func:`run_study`, on :mod:`sim.evaluate`),
:mod:`~sim.study.motion` (the moving-head study), :mod:`~sim.study.scoring` (the linear
shortcut and the metrics), :mod:`~sim.study.tables`, :mod:`~sim.study.claims` and
:mod:`~sim.study.report` (the report files), :mod:`~sim.study.asr` (the metric ``asr``)
and :mod:`~sim.study.page` (the listening page ``index.html``).

The names below are imported on first use (PEP 562), so that importing one module of
the package (e.g. :mod:`sim.study.scoring` from :mod:`sim.evaluate`) does not import
the engine.
"""

from importlib import import_module

_HOMES = {
    "StudyResult": "sim.study.engine", "run_study": "sim.study.engine",
    "write_report": "sim.study.report",
    "TargetScorer": "sim.study.scoring", "effective_response": "sim.study.scoring",
    "naive_output": "sim.study.scoring",
    "render": "sim.study.scoring",
    "LABELS": "sim.study.tables", "METHOD_COLOURS": "sim.study.tables",
    "PAPER": "sim.study.tables", "PAPER_DI": "sim.study.tables",
    "design_table": "sim.study.tables", "paper_table": "sim.study.tables",
    "summary_table": "sim.study.tables",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module 'sim.study' has no attribute {name!r}")
    return getattr(import_module(_HOMES[name]), name)
