"""Monte-Carlo batches (sim.batch) on real Dask processes (loopback only).

A scheduler and two workers are started as subprocesses with the venv's ``dask``
executable (``dask scheduler --host 127.0.0.1``, ``dask worker ... --nworkers 1
--nthreads 1``; their HTTP servers, which run even with ``--no-dashboard``, are bound
to 127.0.0.1 too) and always torn down in fixture finalisers. Trials are tiny (ISM
order 1, 2 s of speech, 256-tap designs on a 10-deg grid).
"""

from __future__ import annotations

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from manifest_check import assert_same_signal, check_tiling, rebuilt_dry

from sim import batch
from sim.scenario import ScenarioError, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "montecarlo.yaml"
DASK = Path(sys.executable).with_name("dask")
N = 6


def _small_dict() -> dict:
    d = yaml.safe_load(SCENARIO.read_text())
    d["room"]["engine"] = "ism"
    d["room"]["max_order"] = 1
    d["montecarlo"]["duration_s"] = 2.0
    d["montecarlo"]["look_step_deg"] = 10.0
    d["beamformer"].update(fir_length=256, grid_step_deg=10.0)
    return d


def _small():
    return parse_scenario(_small_dict(), base_dir=SCENARIO.parent)


def _yaml(tmp: Path) -> Path:
    p = tmp / "mc_small.yaml"
    p.write_text(yaml.safe_dump(_small_dict()))
    return p


# ----------------------------------------------------------------------------- cluster
def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_port(port: int, timeout: float = 30.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.2)
    raise RuntimeError(f"dask scheduler did not open 127.0.0.1:{port}")


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is not None:
        return
    for sig, wait in ((signal.SIGTERM, 10), (signal.SIGKILL, 10)):
        try:
            os.killpg(proc.pid, sig)          # the process group we started (nanny + worker)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


class Cluster:
    def __init__(self, cache: Path, logs: Path):
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.env = dict(os.environ, HEADROOM_CACHE=str(cache),
                        PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.logs = logs
        self.procs: list[subprocess.Popen] = []
        self.workers: list[subprocess.Popen] = []

    def _spawn(self, args, name):
        log = open(self.logs / f"{name}.log", "wb")
        p = subprocess.Popen([str(DASK), *args], cwd=ROOT, env=self.env, stdout=log,
                             stderr=subprocess.STDOUT, start_new_session=True)
        log.close()
        self.procs.append(p)
        return p

    def start(self, n_workers: int = 2):
        self._spawn(["scheduler", "--host", "127.0.0.1", "--port", str(self.port),
                     "--no-dashboard", "--dashboard-address", "127.0.0.1:0"], "scheduler")
        _wait_port(self.port)
        for k in range(n_workers):
            self.workers.append(self._spawn(
                ["worker", self.address, "--nworkers", "1", "--nthreads", "1",
                 "--no-dashboard", "--dashboard-address", "127.0.0.1:0", "--host", "127.0.0.1",
                 "--name", f"w{k}"], f"worker{k}"))
        from distributed import Client

        with Client(self.address, timeout="30s") as c:
            c.wait_for_workers(n_workers, timeout=60)
        return self

    def close(self):
        for p in reversed(self.procs):
            _stop(p)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("hr_cache")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory, cache_dir):
    c = Cluster(cache_dir, tmp_path_factory.mktemp("dask_logs"))
    try:
        yield c.start(2)
    finally:
        c.close()


@pytest.fixture(scope="module")
def local_out(tmp_path_factory):
    return tmp_path_factory.mktemp("local")


@pytest.fixture(scope="module")
def local_run(local_out, cache_dir):
    """The reference: the same batch in this process (no Dask), fills the cache."""
    out = local_out
    res = batch.run_batch(_small(), out, trials=N, workers=0, cache_dir=cache_dir,
                          progress=False)
    assert not res.failed and sorted(res.ran) == list(range(N))
    return {r["trial"]: r for r in _rows(out)}


def _rows(out: Path) -> list[dict]:
    with batch.ResultStore(Path(out) / batch.STORE_NAME) as st:
        return st.rows()


def _same(a: dict, b: dict) -> None:
    assert a["params"] == b["params"]
    assert a["metrics"].keys() == b["metrics"].keys()
    for k, v in a["metrics"].items():
        assert b["metrics"][k] == pytest.approx(v, abs=1e-9), k


# ----------------------------------------------------------------------------- tests
def test_speech_manifest_says_what_each_trial_spoke(local_run, local_out):
    """speech_manifest.csv: one block per trial (``repetition`` = trial), each source's
    utterances back to back over the trial's 2 s, the very signal the trial rendered
    (rebuilt from the files it names), and the trials' own speech seeds."""
    from sim.batch.draws import trial_params, trial_scenario
    from sim.batch.tasks import trial_plan
    from sim.evaluate.plan import dry_signals

    m = pd.read_csv(local_out / "speech_manifest.csv")
    check_tiling(m, 2.0)
    assert sorted(set(m.repetition)) == list(range(N))
    assert set(m.role) == {"target", "interferer"}
    sc = _small()
    for i in (0, 3):
        plan = trial_plan(sc, trial_scenario(sc, trial_params(sc, i)), i)
        dry = dry_signals(plan)
        rows = m[m.repetition == i]
        assert set(rows.source) == set(dry)
        for name, g in rows.groupby("source"):
            assert g.voice.iloc[0] == plan.speech[name]
            assert_same_signal(rebuilt_dry(g, plan.fs), dry[name])
    first = m.groupby(["repetition", "source"]).utterance.first().unstack()
    assert first.nunique().max() > 1            # the trials do not all start alike


def test_trial_params_depend_on_seed_and_index_only():
    sc = _small()
    fwd = [batch.trial_params(sc, i) for i in range(8)]
    back = [batch.trial_params(sc, i) for i in reversed(range(8))][::-1]
    assert fwd == back
    assert batch.trial_params(sc, 3) == fwd[3]               # independent of batch size
    d = _small_dict()
    d["montecarlo"]["trials"] = 3                            # ... and of the trial count
    assert batch.trial_params(parse_scenario(d, base_dir=SCENARIO.parent), 5) == \
        batch.trial_params(sc, 5)
    d["montecarlo"]["seed"] = 99
    assert batch.trial_params(parse_scenario(d, base_dir=SCENARIO.parent), 5) != fwd[5]
    for p in fwd:
        assert 1 <= p["n_interferers"] <= 3
        assert p["target"]["azimuth_deg"] % 10 == 0           # snapped to the look grid
        for x in p["interferers"]:
            assert 60 <= x["theta_deg"] <= 120 and 1 <= x["distance_m"] <= 2
        batch.trial_scenario(sc, p)                          # a valid concrete scene


def test_montecarlo_schema_errors():
    d = _small_dict()
    d["montecarlo"]["interferers"]["distance_m"] = {"uniform": [2.0, 1.0]}
    d["montecarlo"]["interferers"]["count"] = {"uniform": [1, 3]}
    d["montecarlo"]["bogus"] = 1
    with pytest.raises(ScenarioError) as e:
        parse_scenario(d, base_dir=SCENARIO.parent, source="mc.yaml")
    text = str(e.value)
    assert "mc.yaml: montecarlo.interferers.distance_m.uniform: low must be <= high" in text
    assert "montecarlo.bogus: unknown key" in text
    d = _small_dict()
    d["montecarlo"]["interferers"]["count"] = {"uniform": [1, 3]}
    with pytest.raises(ScenarioError, match=r"montecarlo\.interferers\.count\.uniform: number "
                       "of interferers must be a whole number"):
        parse_scenario(d, base_dir=SCENARIO.parent)
    d = _small_dict()
    d["montecarlo"]["room"]["dimensions_m"][0] = {"uniform": [3.0, 8.0]}
    with pytest.raises(ScenarioError, match=r"montecarlo\.room\.dimensions_m\[0\]: room x "
                       "extent 3 m"):
        parse_scenario(d, base_dir=SCENARIO.parent)


@pytest.mark.slow
def test_distributed_matches_local(cluster, local_run, tmp_path, cache_dir):
    out = tmp_path / "dist"
    rc = batch.main([str(_yaml(tmp_path)), "--trials", str(N), "--scheduler", cluster.address,
                     "--out", str(out), "--no-progress", "--cache", str(cache_dir)])
    assert rc == 0
    rows = {r["trial"]: r for r in _rows(out)}
    assert sorted(rows) == list(range(N))
    for i in range(N):
        _same(local_run[i], rows[i])                  # same params & metrics, 1 vs 2 workers
        assert rows[i]["params"] == batch.trial_params(_small(), i)
    assert all(r["info"]["worker"] in ("w0", "w1") for r in rows.values())
    for f in ("summary.csv", "summary.md", "gains.png", "gains_by_condition.png", "trials.csv"):
        assert (out / f).is_file(), f
    # the designs were shared: every (look, design) pair was computed once at most
    with batch.ResultStore(out / batch.STORE_NAME) as st:
        ds = st.design_stats()
    looks = {batch.look_of(r["params"]) for r in rows.values()}
    assert len(ds) == 2 * len(looks) and ds["recomputed"].sum() == 0   # local run cached them
    # a second run into the same store without --resume is refused
    assert batch.main([str(_yaml(tmp_path)), "--trials", str(N), "--scheduler",
                       cluster.address, "--out", str(out), "--no-progress"]) == 2


@pytest.mark.slow
def test_resume_runs_only_missing(cluster, local_run, tmp_path, cache_dir):
    out = tmp_path / "resume"
    first = batch.run_batch(_small(), out, trials=N, workers=0, only=[0, 2, 4],
                            cache_dir=cache_dir, progress=False, write_report=False)
    assert sorted(first.ran) == [0, 2, 4]
    res = batch.run_batch(_small(), out, trials=N, scheduler=cluster.address, resume=True,
                          cache_dir=cache_dir, progress=False)
    assert sorted(res.ran) == [1, 3, 5] and res.skipped == 3 and not res.failed
    rows = {r["trial"]: r for r in _rows(out)}
    assert sorted(rows) == list(range(N))
    for i in range(N):
        _same(local_run[i], rows[i])
    again = batch.run_batch(_small(), out, trials=N, scheduler=cluster.address, resume=True,
                            cache_dir=cache_dir, progress=False, write_report=False)
    assert again.ran == [] and again.skipped == N


@pytest.mark.slow
def test_killed_worker_loses_and_duplicates_nothing(tmp_path, local_run, cache_dir):
    c = Cluster(cache_dir, tmp_path)
    try:
        c.start(2)
        n = 10
        killed, killed_at = [], []

        def on_stored(i, row):
            if not killed:                        # after the first stored trial
                victim = c.workers[1]
                os.killpg(victim.pid, signal.SIGKILL)
                victim.wait(timeout=10)
                killed.append(i)
                killed_at.append(time.time())

        out = tmp_path / "fault"
        res = batch.run_batch(_small(), out, trials=n, scheduler=c.address,
                              cache_dir=cache_dir, progress=False, on_stored=on_stored,
                              write_report=False)
        assert killed and c.workers[1].poll() is not None
        assert not res.failed and sorted(res.ran) == list(range(n))
        con = sqlite3.connect(out / batch.STORE_NAME)
        total, distinct = con.execute(
            "SELECT COUNT(*), COUNT(DISTINCT trial) FROM trials").fetchone()
        con.close()
        assert total == distinct == n
        rows = {r["trial"]: r for r in _rows(out)}
        assert sorted(rows) == list(range(n))
        for i in range(N):
            _same(local_run[i], rows[i])
        # no trial finished on the killed worker after the kill: every later one ran on
        # the survivor (w1's results from before the kill may still be stored later)
        late = [r for r in rows.values() if r["info"]["finished_unix_s"] > killed_at[0]]
        assert late and all(r["info"]["worker"] == "w0" for r in late), \
            [(r["trial"], r["info"]["worker"]) for r in late]
        assert {r["info"]["worker"] for r in rows.values()} <= {"w0", "w1"}
    finally:
        c.close()
