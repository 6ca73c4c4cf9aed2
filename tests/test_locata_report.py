"""tools/locata_report.py: the LOCATA report is made from the run's CSVs only, the mean
over the tasks is taken per realisation and the change from the nominal head is paired."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from sim.locata.task_runs import MEASURES, interval_table  # noqa: E402
from tools import locata_report as lr  # noqa: E402

METHODS = ("srp_phat", "srp_phat_freefield")
KINDS = (("none", 0.0), ("ear_offset_kemar", 15.6))


def _runs(realisations: int = 4, seed: int = 5) -> pd.DataFrame:
    """Seeded synthetic rows as ``sim.locata.task_runs.run_task`` writes them."""
    rng = np.random.default_rng(seed)
    rows = []
    for task in (1, 2):
        for r in range(realisations):
            for kind, rms in KINDS:
                for k, method in enumerate(METHODS):
                    row = {m: float(rng.uniform(0.1, 1.0)) for m in MEASURES}
                    row["ospa_p1_deg"] = 5.0 + 3.0 * k + (4.0 if kind != "none" else 0.0) \
                        + rng.normal(0.0, 0.5)
                    rows.append(dict(task=task, method=method, **row, realisation=r,
                                     mismatch=kind, mismatch_rms_mm=rms))
    return pd.DataFrame(rows)


def test_every_measure_has_a_column():
    assert set(lr.MEASURES_ORDER) == set(MEASURES)


def test_interval_text():
    assert lr.interval_text(0.4321, 0.2, 0.6) == "0.43 [0.20, 0.60]"
    assert lr.interval_text(0.5, np.nan, np.nan) == "0.50 (no interval)"
    assert lr.interval_text(np.nan, np.nan, np.nan) == "n/a"


def test_the_summary_averages_tasks_per_realisation_and_pairs_the_change():
    runs = _runs()
    s = lr.mismatch_summary(runs).set_index(["method", "mismatch"])
    g = runs[runs.method == "srp_phat"]
    per = g.groupby(["mismatch", "realisation"]).ospa_p1_deg.mean()
    x = per["ear_offset_kemar"]
    d = (x - per["none"]).to_numpy()
    row = s.loc[("srp_phat", "ear_offset_kemar")]
    assert row.tasks == 2 and row.realisations == 4
    assert row.mismatch_rms_mm == pytest.approx(15.6)
    assert row.ospa_p1_deg == pytest.approx(x.mean())
    half = stats.t.ppf(0.975, 3) * d.std(ddof=1) / np.sqrt(4)     # independent t interval
    assert row.ospa_p1_deg_change == pytest.approx(d.mean())
    assert row.ospa_p1_deg_change_ci95_low == pytest.approx(d.mean() - half)
    assert row.ospa_p1_deg_change_ci95_high == pytest.approx(d.mean() + half)
    assert 2.0 < row.ospa_p1_deg_change < 6.0                     # the +4 deg put in
    assert s.loc[("srp_phat", "none")].ospa_p1_deg_change == pytest.approx(0.0)


def test_the_report_states_every_measure_and_its_findings_come_from_the_data():
    runs = _runs()
    iv = interval_table(runs)
    text = lr.report_markdown(iv, runs, lr.mismatch_summary(runs), "python -m x")
    for label in lr.LABELS.values():
        assert label in text
    assert "Run: `python -m x`" in text
    nominal = text.split("## Nominal head")[1].split("##")[0]
    assert nominal.count("\n| 1 |") + nominal.count("\n| 2 |") == 4      # tasks x methods
    # the head-related method is 3 deg better by construction: the paired interval says so
    line = next(s for s in text.splitlines() if "minus `srp_phat_freefield`" in s
                and "`none`" in s)
    assert "head-related lower" in line
    assert "no interval is stated" not in text


def test_one_realisation_states_no_interval():
    runs = _runs(realisations=1)
    iv = interval_table(runs)
    text = lr.report_markdown(iv, runs, lr.mismatch_summary(runs))
    assert "One realisation: no interval is stated." in text
    assert "(no interval)" in text and "[" not in text.split("## Nominal head")[1]


def test_cli_writes_the_reports_and_refuses_a_missing_run(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    assert lr.main([str(run), "--reports", str(tmp_path / "rep")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "locata.csv is missing" in err[0]
    runs = _runs()
    runs.to_csv(run / "locata_realisations.csv", index=False)
    interval_table(runs).to_csv(run / "locata.csv", index=False)
    assert lr.main([str(run), "--reports", str(tmp_path / "rep")]) == 0
    rep = tmp_path / "rep"
    for f in ("locata_tasks.csv", "locata_tasks_realisations.csv", "locata_tasks.md",
              "locata_mismatch.csv", "locata_mismatch.png"):
        assert (rep / f).is_file() and (rep / f).stat().st_size, f
    again = (rep / "locata_tasks.md").read_bytes()
    assert lr.main([str(run), "--reports", str(rep)]) == 0
    assert (rep / "locata_tasks.md").read_bytes() == again               # same bytes


def test_two_runs_of_other_methods_go_together_and_a_duplicate_is_refused(tmp_path,
                                                                          capsys):
    runs = _runs()
    for name, methods in (("a", ["srp_phat"]), ("b", ["srp_phat_freefield"])):
        d = tmp_path / name
        d.mkdir()
        part = runs[runs.method.isin(methods)]
        part.to_csv(d / "locata_realisations.csv", index=False)
        interval_table(part).to_csv(d / "locata.csv", index=False)
    rep = tmp_path / "rep"
    assert lr.main([str(tmp_path / "a"), str(tmp_path / "b"), "--reports", str(rep)]) == 0
    s = pd.read_csv(rep / "locata_mismatch.csv")
    assert sorted(s.method.unique()) == sorted(METHODS) and set(s.tasks) == {2}
    assert "minus `srp_phat_freefield`" in (rep / "locata_tasks.md").read_text()
    assert lr.main([str(tmp_path / "a"), str(tmp_path / "a"), "--reports", str(rep)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is in more than one of" in err[0]


def test_the_report_says_what_each_task_poses():
    from sim.scenario import load_scenario

    lines = lr.task_lines(load_scenario(ROOT / "scenarios" / "locata_tasks.yaml"))
    assert lines[0] == "- task 1: 1 talker (talker1), static, the head still"
    assert lines[5] == ("- task 6: 2 talkers (talker1, talker2), moving, the head turning "
                        "and walking")


def test_the_docs_tables_come_from_the_reports_and_follow_them(tmp_path):
    from tools import measurement_tables as mt

    runs = _runs()
    run = tmp_path / "run"
    run.mkdir()
    runs.to_csv(run / "locata_realisations.csv", index=False)
    interval_table(runs).to_csv(run / "locata.csv", index=False)
    reports = tmp_path / "reports"
    assert lr.main([str(run), "--reports", str(reports / "localisation")]) == 0
    before = [f(reports) for f in (mt.locata_tasks_table, mt.locata_mismatch_table,
                                   mt.locata_findings)]
    assert before[0].count("\n") == 2 + 4 and before[1].count("\n") == 2 + 4
    assert "head-related" in before[2]
    csv = reports / "localisation" / "locata_tasks.csv"
    df = pd.read_csv(csv)
    df.loc[0, "ospa_p1_deg"] += 0.01                 # a report moved: its table moves
    df.to_csv(csv, index=False)
    assert mt.locata_tasks_table(reports) != before[0]
