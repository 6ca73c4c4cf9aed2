"""The durable results store of a batch or a robustness sweep (client side only): one
SQLite row per finished trial (a sweep's unit: one level and draw)."""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import time
from pathlib import Path

import pandas as pd

__all__ = ["STORE_NAME", "STORE_VERSION", "ResultStore", "damaged_notice", "open_store",
           "scenario_fingerprint"]

STORE_NAME = "results.sqlite"
#: Bump when the meaning of stored trial rows changes.
STORE_VERSION = 2


def scenario_fingerprint(scenario, extra=None) -> str:
    """SHA-256 of the scenario minus ``montecarlo.trials`` (and the store version), and of
    ``extra`` (what else the stored rows depend on, e.g. a sweep's settings)."""
    d = scenario.model_dump(mode="json")
    (d.get("montecarlo") or {}).pop("trials", None)
    if d.get("scene_generator") is None:     # the default: stores written before the
        d.pop("scene_generator", None)      # field existed stay resumable
    doc = {"store": STORE_VERSION, "scenario": d}
    if extra is not None:
        doc["extra"] = extra
    text = json.dumps(doc, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


class ResultStore:
    """SQLite store of finished trials: one row per trial, ``trial`` PRIMARY KEY.

    Each :meth:`add` is its own committed transaction (WAL journal, ``synchronous=FULL``),
    so a crash loses nothing that was added and a trial can never be stored twice
    (a second :meth:`add` of a stored trial is ignored and returns False).

    :meth:`damaged` reads every row on its own and names the trials that cannot be read
    (SQLite errors, text that is not JSON, parts that are not mappings, and what
    ``check_row(row)`` refuses with a ValueError: the caller's own needs);
    :func:`open_store` runs it before any work and, on ``--resume``, drops those rows
    (:attr:`dropped`) so that only they are run again.
    """

    #: ``{trial: why}`` of the damaged rows :func:`open_store` dropped.
    dropped: dict

    def __init__(self, path: str | os.PathLike, check_row=None):
        self.path = Path(path)
        self.dropped = {}
        self.check_row = check_row
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(str(self.path), timeout=30.0)
        try:
            self._init_tables()
        except sqlite3.DatabaseError as exc:
            self.db.close()
            raise ValueError(f"{self.path} is not a readable results store ({exc}): not even "
                             "its tables can be opened; pass another --out (the file is left "
                             "as it is)") from None

    def _init_tables(self):
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=FULL")
        with self.db:
            self.db.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)")
            self.db.execute(
                "CREATE TABLE IF NOT EXISTS trials (trial INTEGER PRIMARY KEY, params TEXT NOT "
                "NULL, metrics TEXT NOT NULL, info TEXT NOT NULL, stored_at REAL NOT NULL)")
            self.db.execute(
                "CREATE TABLE IF NOT EXISTS designs (run INTEGER, method TEXT, look_azimuth_deg REAL,"
                " look_theta_deg REAL, recomputed INTEGER, seconds REAL, worker TEXT)")

    def close(self):
        self.db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def meta(self, key: str, default=None):
        row = self.db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return default if row is None else json.loads(row[0])

    def set_meta(self, key: str, value) -> None:
        with self.db:
            self.db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, json.dumps(value)))

    def trials(self) -> set[int]:
        return {r[0] for r in self.db.execute("SELECT trial FROM trials")}

    def count(self) -> int:
        return int(self.db.execute("SELECT COUNT(*) FROM trials").fetchone()[0])

    def add(self, row: dict) -> bool:
        try:
            with self.db:
                self.db.execute("INSERT INTO trials VALUES (?, ?, ?, ?, ?)", (
                    int(row["trial"]), json.dumps(row["params"]), json.dumps(row["metrics"]),
                    json.dumps(row.get("info", {})), time.time()))
            return True
        except sqlite3.IntegrityError:
            return False

    def add_design(self, run: int, res: dict) -> None:
        with self.db:
            self.db.execute("INSERT INTO designs VALUES (?, ?, ?, ?, ?, ?, ?)", (
                int(run), res["method"], res["look_deg"][0], res["look_deg"][1],
                int(res["recomputed"]), float(res["seconds"]), str(res["worker"])))

    def _row(self, trial: int) -> dict:
        """One stored row, decoded and checked (ValueError saying why it cannot be used)."""
        try:
            rec = self.db.execute("SELECT params, metrics, info FROM trials WHERE trial = ?",
                                  (int(trial),)).fetchone()
        except sqlite3.DatabaseError as exc:
            raise ValueError(f"SQLite cannot read it ({exc})") from None
        if rec is None:
            raise ValueError("it is missing")
        decoded = []
        for name, text in zip(("params", "metrics", "info"), rec):
            try:
                value = json.loads(text)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"its {name} are not JSON ({exc})") from None
            if not isinstance(value, dict):
                raise ValueError(f"its {name} are a {type(value).__name__}, not a mapping")
            decoded.append(value)
        params, metrics, info = decoded
        row = {"trial": int(trial), "params": params, "metrics": metrics, "info": info}
        if self.check_row is not None:
            self.check_row(row)
        return row

    def damaged(self) -> dict[int, str]:
        """``{trial: why}`` of every stored row that cannot be read or decoded."""
        try:
            ids = [int(r[0]) for r in self.db.execute("SELECT trial FROM trials ORDER BY trial")]
        except (sqlite3.DatabaseError, TypeError, ValueError) as exc:
            raise ValueError(f"{self.path}: the list of stored trials cannot be read ({exc}); "
                             "pass another --out (the file is left as it is)") from None
        out = {}
        for t in ids:
            try:
                self._row(t)
            except ValueError as exc:
                out[t] = str(exc)
        return out

    def drop(self, trials) -> None:
        """Delete these trials' rows (damaged ones, to run them again)."""
        trials = [int(t) for t in trials]
        try:
            with self.db:
                self.db.executemany("DELETE FROM trials WHERE trial = ?", [(t,) for t in trials])
        except sqlite3.DatabaseError as exc:
            raise ValueError(f"{self.path}: the damaged trials {_listing(trials)} cannot be "
                             f"removed ({exc}); pass another --out") from None

    def rows(self) -> list[dict]:
        """Every stored row, in trial order (ValueError naming the first that cannot be
        read, and what to do)."""
        out = []
        for t in sorted(self.trials()):
            try:
                out.append(self._row(t))
            except ValueError as exc:
                raise ValueError(f"{self.path}: trial {t} cannot be read: {exc}; rerun with "
                                 "--resume to run that trial again (the other rows are "
                                 "kept)") from None
        return out

    def design_stats(self) -> pd.DataFrame:
        return pd.read_sql_query("SELECT * FROM designs", self.db)


def _listing(trials, most: int = 10) -> str:
    trials = sorted(trials)
    text = ", ".join(map(str, trials[:most]))
    return text + (f" and {len(trials) - most} more" if len(trials) > most else "")


def damaged_notice(store: ResultStore) -> str | None:
    """One line on the damaged rows :func:`open_store` dropped (None: none)."""
    d = store.dropped
    if not d:
        return None
    first = min(d)
    return (f"{store.path}: {len(d)} stored trial{'s' if len(d) > 1 else ''} could not be "
            f"read (trial {_listing(d)}; trial {first}: {d[first]}); "
            f"{'they are' if len(d) > 1 else 'it is'} run again, the other "
            f"{store.count()} rows are kept")


def open_store(out_dir, scenario, *, resume: bool, extra=None, check_row=None) -> ResultStore:
    """Open (or create) the store of ``out_dir`` for ``scenario`` (and ``extra``, see
    :func:`scenario_fingerprint`), checked before any work: with ``resume``, rows that
    cannot be read are dropped (``store.dropped``, :func:`damaged_notice`) so that only
    those trials run again.

    Raises ValueError when the store holds trials and ``resume`` is False, or when it
    was written for a different scenario. ``check_row``: see :class:`ResultStore`.
    """
    store = ResultStore(Path(out_dir) / STORE_NAME, check_row)
    fp = scenario_fingerprint(scenario, extra)
    old = store.meta("fingerprint")
    n = store.count()
    if old is not None and old != fp and n:
        store.close()
        raise ValueError(f"{store.path} holds {n} trials of a different scenario (or "
                         "different settings); use another --out directory")
    if n and not resume:
        store.close()
        raise ValueError(f"{store.path} already holds {n} trials; pass --resume to run only "
                         "the missing ones, or use another --out directory")
    if n:
        bad = store.damaged()
        if bad:
            store.drop(bad)
            store.dropped = bad
    store.set_meta("fingerprint", fp)
    store.set_meta("scenario", scenario.name)
    store.set_meta("scenario_path", getattr(scenario, "path", None))
    return store
