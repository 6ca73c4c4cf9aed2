"""LOCATA-style tasks (sim.locata.tasks, python -m sim.localize): the six tasks'
scenarios, one short task end to end, the command line's one-line errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from sim.localize.__main__ import main
from sim.locata.tasks import task_scenario
from sim.scenario import ScenarioError, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "scenarios" / "locata_tasks.yaml"


def test_the_six_tasks_pose_what_locata_poses():
    sc = load_scenario(TASKS)
    tasks = {t.task: t for t in sc.localization.tasks}
    assert sorted(tasks) == [1, 2, 3, 4, 5, 6]
    for k, t in tasks.items():
        sub = task_scenario(sc, t)
        assert [s.name for s in sub.sources] == t.sources
        assert sub.sources[0].role == "target"
        several = k in (2, 4, 6)
        assert len(t.sources) == (2 if several else 1)
        if k in (1, 2):
            assert sub.motion is None
        else:
            assert sorted(sub.motion.sources) == sorted(t.sources)
            moving_head = k in (5, 6)
            assert (sub.motion.head.yaw_deg != 0.0) == moving_head
            sub.scene(0)                      # the subset still expands to a scene


def test_the_head_of_tasks_5_and_6_translates_as_well_as_rotates():
    from sim.scene.moving import scene_schedule

    sc = load_scenario(TASKS)
    for t in sc.localization.tasks:
        sub = task_scenario(sc, t)
        if sub.motion is None:
            continue
        n = 3 * sc.fs
        sch = scene_schedule(sub, sub.scene(0), n, np.asarray(sub.head.position_m))
        moved = sch.head_positions[-1] - sch.head_positions[0]
        turned = np.rad2deg(sch.head_angles[-1, 0] - sch.head_angles[0, 0])
        if t.task in (5, 6):        # 0.15 m/s along (0.3, 0.3, 0) m: 0.42 m in 2.8 s
            np.testing.assert_allclose(moved, [0.3, 0.3, 0.0], atol=0.02)
            assert abs(turned) > 30.0
            # the head frame's truth follows the translation, not only the rotation
            d, _ = sch.directions(t.sources[0])
            v = sch.sources[t.sources[0]][-1] - sch.head_positions[0]      # unmoved head
            vh = sch.head_rotations[-1].T @ v
            assert np.rad2deg(np.arccos(np.clip(d.vectors[-1] @ vh / np.linalg.norm(vh),
                                                -1, 1))) > 5.0
        else:
            np.testing.assert_allclose(moved, 0.0, atol=1e-12)
            assert turned == 0.0


def test_unknown_task_source_is_one_line():
    d = yaml.safe_load(TASKS.read_text())
    d["localization"]["tasks"] = [{"task": 1, "sources": ["nobody"]}]
    with pytest.raises(ScenarioError, match=r"localization\.tasks\[0\]\.sources: task 1: no "
                       r"source named 'nobody' \(sources: talker1, talker2\)"):
        parse_scenario(d)                     # at load, before any task is rendered


def test_section_refuses_bad_values():
    d = yaml.safe_load(TASKS.read_text())
    d["localization"]["tasks"].append({"task": 1, "sources": ["talker1"]})
    d["localization"]["frame_s"] = 9.0
    d["localization"]["methods"] = ["srp_phat", "beamscan"]
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(d)
    msg = str(exc.value)
    assert "localization.methods" in msg
    d["localization"]["methods"] = ["srp_phat"]
    with pytest.raises(ScenarioError, match=r"task 1 is listed twice"):
        parse_scenario(d)


def _short_yaml(tmp_path, **loc) -> Path:
    d = yaml.safe_load(TASKS.read_text())
    d["localization"].update(dict(duration_s=1.5, methods=["srp_phat", "srp_phat_freefield"]),
                             **loc)
    p = tmp_path / "locata_tasks.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_one_task_end_to_end(tmp_path, capsys):
    """Task 1 on 1.5 s: the files, their columns, and a talker found within a few
    degrees in every active frame (measured 0.5-0.9 deg mean on 4 s, table in
    docs/measurements.md)."""
    out = tmp_path / "out"
    # --duration and --method stand for the section's duration_s and methods
    assert main(["tasks", str(TASKS), "--task", "1", "--out", str(out), "--realisations",
                 "2", "--duration", "1.5", "--method", "srp_phat", "srp_phat_freefield"]) == 0
    doa = pd.read_csv(out / "task1" / "doa.csv")
    for col in ("task", "scene", "frame_s", "source", "true_azimuth_deg", "true_theta_deg",
                "est_azimuth_deg", "est_theta_deg", "error_deg", "method"):
        assert col in doa.columns
    trk = pd.read_csv(out / "task1" / "tracking.csv")
    assert {"track_id", "ospa_deg", "azimuth_deg", "theta_deg"} <= set(trk.columns)
    table = pd.read_csv(out / "table.csv")
    assert list(table.method) == ["srp_phat", "srp_phat_freefield"]
    hits = doa[(doa.method == "srp_phat") & (doa.detection == "hit")]
    assert len(hits) >= 3 and hits.error_deg.max() < 3.0
    np.testing.assert_allclose(hits.true_azimuth_deg, 60.0, atol=1e-6)
    assert (out / "task1" / "doa.png").stat().st_size > 10_000
    assert "task 1: wrote" in capsys.readouterr().out
    runs = pd.read_csv(out / "locata_realisations.csv")
    assert sorted(set(runs.realisation)) == [0, 1] and set(runs.mismatch) == {"none"}
    assert set(runs.duration_s) == {1.5}
    iv = pd.read_csv(out / "locata.csv").set_index("method")
    for m in ("probability_of_detection", "false_alarm_rate_hz", "track_latency_s",
              "swap_rate_hz", "fragmentation_rate_hz", "azimuth_error_deg",
              "theta_error_deg", "ospa_p1_deg", "ospa_p5_deg"):
        assert {m, f"{m}_ci95_low", f"{m}_ci95_high"} <= set(iv.columns), m
    r = iv.loc["srp_phat"]
    assert r.realisations == 2
    assert r.probability_of_detection > 0.5 and r.azimuth_error_deg < 5.0


@pytest.mark.parametrize("argv, message", [
    (["tasks", str(TASKS), "--task", "9", "--out", "{tmp}"], "--task 9: "),
    (["tasks", str(TASKS), "--out", "/proc/forbidden"], "--out /proc/forbidden cannot be "
     "written"),
    (["tasks", str(ROOT / "scenarios" / "two_speaker.yaml"), "--out", "{tmp}"],
     "has no 'localization' section"),
    (["scenes", str(ROOT / "scenarios" / "two_speaker.yaml"), "--scene", "84", "--out",
      "{tmp}"], "--scene 84 is out of range"),
    (["scenes", str(ROOT / "scenarios" / "two_speaker.yaml"), "--duration", "0", "--out",
      "{tmp}"], "--duration must lie in (0, 60] s"),
    (["scenes", str(TASKS), "--out", "{tmp}"], "needs a 'study' grid"),
    (["scenes", str(ROOT / "scenarios" / "two_speaker.yaml"), "--vote-frame", "5", "--out",
      "{tmp}"], "--vote-frame must lie in (0, duration / 2 = 2] s, got 5"),
    (["tasks", str(TASKS), "--duration", "0.1", "--out", "{tmp}"],
     "--duration must lie in [frame_s = 0.5, 60] s, got 0.1"),
    (["tasks", str(TASKS), "--method", "srp_phat", "beamscan", "--out", "{tmp}"],
     "--method beamscan: not a localiser; pass names of srp_phat"),
    (["tasks"], "the following arguments are required"),
])
def test_cli_errors_are_one_line(argv, message, tmp_path, capsys):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sim.localize: error: ")
    assert message in err[0]


def test_ctrl_c_is_130_and_names_the_finished_work(tmp_path, capsys, monkeypatch):
    import sim.localize.__main__ as cli

    def interrupted(*_a, **_k):
        raise KeyboardInterrupt
    monkeypatch.setattr(cli, "render_task", interrupted)
    assert main(["tasks", str(TASKS), "--task", "1", "--out", str(tmp_path)]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sim.localize: interrupted; no task finished")


def test_every_option_states_its_default():
    from sim.localize.__main__ import _parser

    parser = _parser()
    subs = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    for sub in subs[0].choices.values():
        for action in sub._actions:
            if not action.option_strings or "-h" in action.option_strings:
                continue
            text = sub._get_formatter()._get_help_string(action) or ""
            assert "default" in text.lower() or "required" in text.lower(), action.help
