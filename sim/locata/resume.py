"""What a finished task folder of ``python -m sim.localize tasks`` is, and the top-level
table of every one present.

A task folder ``DIR/task<K>`` is *finished* when its four outputs (``doa.csv``,
``tracking.csv``, ``table.csv``, ``doa.png``) exist and its ``done.json`` -- written
last, after them -- holds the fingerprint of what made them (:func:`task_fingerprint`):
the task's scenario (:func:`sim.locata.tasks.task_scenario`, the localisation settings
without the list of the other tasks, the task itself) and the code (every source file of
``sim`` and ``beamforming``, :func:`sim.cache.code_fingerprint`: any change of the code
recomputes, which is conservative but never stale). A rerun skips a finished task;
one changed or made by other code is computed again. One interrupted while it ran its
realisations resumes there: its ``started.json`` (:data:`STARTED`, written once the
first four outputs exist) holds the same fingerprint, so the first outputs and the rows
of ``locata_realisations.csv`` (rewritten after every render) are kept
(:func:`resumable_rows`) and only the missing (realisation, mismatch) renders are made.

The top-level ``DIR/table.csv`` is made from every finished folder present
(:func:`collect_tables`), so rerunning some tasks into a folder that holds all six keeps
the others in it; a folder left out (unfinished, or made from another scenario or code)
is named with the reason.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import pandas as pd

from sim.cache import code_fingerprint

__all__ = ["OUTPUTS", "MARKER", "STARTED", "ROWS", "code_fingerprint_of_tasks",
           "task_fingerprint", "is_finished", "mark_finished", "mark_started",
           "resumable_rows", "task_folders", "collect_tables"]

#: The outputs of a finished task folder.
OUTPUTS = ("doa.csv", "tracking.csv", "table.csv", "doa.png")
#: The file that marks a task folder finished (written last).
MARKER = "done.json"
#: The file that marks a task's first outputs written (its realisations under way).
STARTED = "started.json"
#: The rows of the realisations, rewritten after every render.
ROWS = "locata_realisations.csv"
_FOLDER = re.compile(r"task(\d+)$")


def code_fingerprint_of_tasks() -> str:
    """The code part of :func:`task_fingerprint` (every source file of ``sim`` and
    ``beamforming``); compute it once per run."""
    return code_fingerprint("sim", "beamforming")


def task_fingerprint(task_sc, task, code: str | None = None) -> str:
    """SHA-256 of what a task's outputs depend on: ``task_sc`` (the task's scenario),
    ``task`` (its :class:`LocalizationTask`) and the code."""
    d = task_sc.model_dump(mode="json")
    d.pop("path", None)
    loc = dict(d.get("localization") or {})
    loc.pop("tasks", None)
    d["localization"] = loc
    doc = {"scenario": d, "task": task.model_dump(mode="json"),
           "code": code_fingerprint_of_tasks() if code is None else code}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def _marker(folder: Path) -> dict | None:
    try:
        m = json.loads((Path(folder) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    return m if isinstance(m, dict) else None


def is_finished(folder, fingerprint: str) -> bool:
    """Whether ``folder`` holds every output of the task made with ``fingerprint``."""
    folder = Path(folder)
    m = _marker(folder)
    return (m is not None and m.get("fingerprint") == fingerprint
            and all((folder / f).is_file() and (folder / f).stat().st_size
                    for f in OUTPUTS))


def mark_finished(folder, fingerprint: str, task: int) -> Path:
    """Write ``done.json`` (after the outputs: a folder interrupted before has none)."""
    p = Path(folder) / MARKER
    tmp = p.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"task": int(task), "fingerprint": fingerprint}, indent=1)
                   + "\n")
    tmp.replace(p)
    return p


def mark_started(folder, fingerprint: str, task: int) -> Path:
    """Write ``started.json``: the first outputs exist, made with ``fingerprint``."""
    p = Path(folder) / STARTED
    tmp = p.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({"task": int(task), "fingerprint": fingerprint}, indent=1)
                   + "\n")
    tmp.replace(p)
    return p


def resumable_rows(folder, fingerprint: str) -> pd.DataFrame | None:
    """The realisation rows an interrupted run of the task left in ``folder`` (empty
    when it wrote none yet), or None when the folder cannot be resumed (its first
    outputs missing, or made with another fingerprint)."""
    folder = Path(folder)
    try:
        m = json.loads((folder / STARTED).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(m, dict) or m.get("fingerprint") != fingerprint or not all(
            (folder / f).is_file() and (folder / f).stat().st_size for f in OUTPUTS):
        return None
    try:
        return pd.read_csv(folder / ROWS)
    except (OSError, ValueError, pd.errors.EmptyDataError):
        return pd.DataFrame()


def task_folders(out) -> dict[int, Path]:
    """``{K: DIR/task<K>}`` of every task folder present, in task order."""
    found = {}
    for d in Path(out).iterdir() if Path(out).is_dir() else ():
        m = _FOLDER.match(d.name)
        if m and d.is_dir():
            found[int(m.group(1))] = d
    return dict(sorted(found.items()))


def collect_tables(out, fingerprints: dict[int, str]) -> tuple[pd.DataFrame | None,
                                                               dict[int, str]]:
    """The table of every finished task folder in ``out`` (``fingerprints``: the
    scenario's task -> :func:`task_fingerprint`), and ``{task: why}`` of the folders
    left out."""
    tables, left = [], {}
    for k, d in task_folders(out).items():
        if k not in fingerprints:
            left[k] = "the scenario has no such task"
        elif _marker(d) is None:
            left[k] = "not finished (no done.json; interrupted?)"
        elif not is_finished(d, fingerprints[k]):
            left[k] = ("made from another scenario or code, or an output is missing")
        else:
            tables.append(pd.read_csv(d / "table.csv"))
    return (pd.concat(tables, ignore_index=True) if tables else None), left
