"""``python -m sim.localize tasks`` resumes per task, and its top-level table covers
every finished task folder present (sim.locata.resume)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
import yaml

import sim.localize.__main__ as cli
import sim.locata.task_runs as task_runs
from sim.locata.resume import MARKER, ROWS, STARTED

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "scenarios" / "locata_tasks.yaml"


def _yaml(tmp: Path, **loc) -> Path:
    d = yaml.safe_load(TASKS.read_text())
    d["head"]["layout"] = "nao_like"                      # no ../shared data needed
    d["room"].update(engine="ism", max_order=2)          # seconds per task
    d["localization"].update(dict(duration_s=1.5, methods=["srp_phat"], grid_step_deg=10.0),
                             **loc)
    d["localization"]["tasks"] = [t for t in d["localization"]["tasks"] if t["task"] in (1, 2)]
    p = tmp / "tasks.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("loc")
    out = tmp / "out"
    assert cli.main(["tasks", str(_yaml(tmp)), "--out", str(out)]) == 0
    return tmp, out


def _copy(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


def _counting(monkeypatch):
    calls = []
    real = cli.render_task

    def render(sc, t):
        calls.append(t.task)
        return real(sc, t)
    monkeypatch.setattr(cli, "render_task", render)
    return calls


def test_finished_tasks_are_not_recomputed(finished, tmp_path, monkeypatch, capsys):
    tmp, src = finished
    out = _copy(src, tmp_path / "out")
    stamps = {f: f.stat().st_mtime_ns for f in out.rglob("task*/*")}
    calls = _counting(monkeypatch)
    assert cli.main(["tasks", str(tmp / "tasks.yaml"), "--out", str(out)]) == 0
    assert calls == []                                                  # nothing rendered
    assert {f: f.stat().st_mtime_ns for f in out.rglob("task*/*")} == stamps
    assert "task 1: finished in" in capsys.readouterr().out
    assert sorted(pd.read_csv(out / "table.csv")["task"].unique()) == [1, 2]


def test_rerunning_one_task_keeps_the_others_in_the_table(finished, tmp_path, monkeypatch):
    tmp, src = finished
    out = _copy(src, tmp_path / "out")
    before = pd.read_csv(out / "table.csv")
    (out / "task2" / MARKER).unlink()               # task 2 as if interrupted before
    (out / "task2" / STARTED).unlink()              # its realisations began
    calls = _counting(monkeypatch)
    assert cli.main(["tasks", str(tmp / "tasks.yaml"), "--task", "2", "--out", str(out)]) == 0
    assert calls == [2]                             # only the unfinished task
    after = pd.read_csv(out / "table.csv")
    assert sorted(after["task"].unique()) == [1, 2]                     # task 1 kept
    pd.testing.assert_frame_equal(after, before)    # same seed, same table


def test_interrupted_task_is_computed_again(finished, tmp_path, monkeypatch):
    tmp, src = finished
    out = _copy(src, tmp_path / "out")
    (out / "task1" / "tracking.csv").unlink()        # an output missing: not finished
    calls = _counting(monkeypatch)
    assert cli.main(["tasks", str(tmp / "tasks.yaml"), "--out", str(out)]) == 0
    assert calls == [1]
    assert (out / "task1" / "tracking.csv").is_file()


def test_changed_scenario_recomputes_and_stale_folders_are_named(finished, tmp_path,
                                                                 monkeypatch, capsys):
    _, src = finished
    out = _copy(src, tmp_path / "out")
    changed = _yaml(tmp_path, gate_deg=20.0)          # another scoring: other results
    calls = _counting(monkeypatch)
    assert cli.main(["tasks", str(changed), "--task", "1", "--out", str(out)]) == 0
    assert calls == [1]
    err = capsys.readouterr().err
    assert "task2: left out of" in err and "another scenario or code" in err, err
    assert sorted(pd.read_csv(out / "table.csv")["task"].unique()) == [1]


def test_a_task_interrupted_in_its_realisations_resumes_after_the_last_render(
        finished, tmp_path, monkeypatch):
    tmp, src = finished
    out = _copy(src, tmp_path / "out")
    full = pd.read_csv(out / "task1" / ROWS)
    assert sorted(full.realisation.unique()) == [0, 1, 2, 3, 4]   # the default 5
    before = {f: (out / f).read_bytes() for f in ("table.csv", "locata.csv",
                                                  "locata_realisations.csv")}
    (out / "task1" / MARKER).unlink()               # interrupted after 2 realisations
    full[full.realisation < 2].to_csv(out / "task1" / ROWS, index=False, float_format="%.5f")
    calls = _counting(monkeypatch)
    renders = []
    real = task_runs.render_task

    def render(sc, t, room_head=None):
        renders.append((t.task, sc.seed))
        return real(sc, t, room_head=room_head)
    monkeypatch.setattr(task_runs, "render_task", render)
    assert cli.main(["tasks", str(tmp / "tasks.yaml"), "--task", "1", "2",
                     "--out", str(out)]) == 0
    assert calls == []                               # the first outputs kept
    assert [t for t, _ in renders] == [1, 1, 1]      # realisations 2, 3, 4 only
    assert len(set(s for _, s in renders)) == 3
    after = {f: (out / f).read_bytes() for f in before}
    assert after == before                           # same bytes as the run in one go
    assert (out / "task1" / MARKER).is_file()


def test_a_started_folder_of_another_scenario_is_not_resumed(finished, tmp_path,
                                                             monkeypatch):
    _, src = finished
    out = _copy(src, tmp_path / "out")
    (out / "task1" / MARKER).unlink()
    changed = _yaml(tmp_path, gate_deg=20.0)
    calls = _counting(monkeypatch)
    assert cli.main(["tasks", str(changed), "--task", "1", "--out", str(out)]) == 0
    assert calls == [1]                              # computed again from the start
