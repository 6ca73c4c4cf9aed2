"""Checks at load time that a later stage would otherwise find after the work, or not
at all: the localisation band against fs, the talkers against the head and
the sources, moving tasks against the motion section, and positions files with
coincident microphones, a microphone at the origin or a fit that moves a microphone by
more than :data:`sim.head.measured.MAX_FIT_RESIDUAL_M`. Each refusal is one line naming
the file or key and what to pass."""

import copy
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from sim.head.measured import MAX_FIT_RESIDUAL_M, measured_head
from sim.scenario import ScenarioError, parse_scenario

ROOT = Path(__file__).resolve().parents[1]
TASKS = yaml.safe_load((ROOT / "scenarios" / "locata_tasks.yaml").read_text())
TASKS["head"]["layout"] = "nao_like"           # 12 microphones, no measured data needed


def _talkers(n):
    return [{"name": f"t{i}", "role": "target" if i == 0 else "interferer",
             "azimuth_deg": 30.0 * i, "theta_deg": 90.0, "distance_m": 1.2}
            for i in range(n)]


def _many(d, n, head=None):
    d["sources"] = _talkers(n)
    d.pop("motion")
    d["localization"]["tasks"] = [{"task": 1, "sources": [f"t{i}" for i in range(n)]}]
    if head:
        d["head"].update(head)


@pytest.mark.parametrize("change, where", [
    (lambda d: d["localization"].update(band_hz=[200.0, 9000.0]),
     r"localization\.band_hz: high edge 9000 Hz must be below fs/2 = 8000 Hz \(fs = 16000 "
     r"Hz\); pass band_hz: \[200, 4000\]"),
    (lambda d: d.update(fs=8000),
     r"localization\.band_hz: high edge 4000 Hz must be below fs/2 = 4000 Hz"),
    (lambda d: d["localization"].update(frame_s=0.01, hop_s=0.01),
     r"localization\.frame_s: 0\.01 s is shorter than one STFT frame"),
    (lambda d: _many(d, 12),
     r"localization\.tasks\[0\]\.sources: task 1 has 12 talkers; a head of 12 microphones "
     r"localises at most 11 \(n_mics - 1\)"),
    (lambda d: _many(d, 3, {"layout": None,
                            "mic_directions_deg": [[0, 90], [120, 90], [240, 90]]}),
     r"task 1 has 3 talkers; a head of 3 microphones localises at most 2"),
    (lambda d: d["motion"].pop("head"),
     r"localization\.tasks\[4\]\.moving_head: task 5 is a moving-head task but the "
     r"scenario's motion\.head never moves the head"),
    (lambda d: d["motion"].update(head={"yaw_deg": 10.0}), r"task 5 is a moving-head task"),
    (lambda d: d["motion"].update(head={"yaw_deg": {"amplitude_deg": 0.0,
                                                    "period_s": 2.0}}),
     r"task 5 is a moving-head task"),
    (lambda d: d["motion"].update(sources={}),
     r"localization\.tasks\[2\]\.moving_sources: task 3 moves its talkers but none of "
     r"talker1 has a path under motion\.sources"),
    (lambda d: d["localization"].update(tasks=[{"task": 1, "sources": ["nobody"]}]),
     r"localization\.tasks\[0\]\.sources: task 1: no source named 'nobody'"),
])
def test_localization_is_checked_at_load(change, where):
    d = copy.deepcopy(TASKS)
    change(d)
    with pytest.raises(ScenarioError, match=where) as e:
        parse_scenario(d)
    for line in str(e.value).splitlines():
        assert "localization" in line


def test_the_shipped_tasks_load():
    sc = parse_scenario(copy.deepcopy(TASKS))
    assert len(sc.localization.tasks) == 6
    d = copy.deepcopy(TASKS)
    _many(d, 11)                                  # 11 talkers on 12 microphones: fine
    parse_scenario(d)


# -- positions files --------------------------------------------------------------------
def _sphere(n=12, radius=0.06, seed=0):
    u = np.random.default_rng(seed).standard_normal((n, 3))
    return radius * u / np.linalg.norm(u, axis=1, keepdims=True)


def _csv(path, pos, labels=None):
    df = pd.DataFrame(pos, columns=["x_m", "y_m", "z_m"])
    if labels is not None:
        df.insert(0, "mic", labels)
    df.to_csv(path, index=False)
    return path


@pytest.mark.parametrize("placement", ["project", "exact"])
@pytest.mark.parametrize("make, where", [
    (lambda p: np.vstack([p, p[3:4]]), r"rows 4 and 13 \(mics 4 and 13\) are 0 mm apart, "
     r"closer than 1 mm"),
    (lambda p: np.vstack([p, p[3:4] + 4e-4]), r"rows 4 and 13 .* apart, closer than 1 mm"),
    (lambda p: np.vstack([p[:-1], [[0.0, 0.0, 0.0]]]), r"row 12 \(mic 12\) is at the origin"),
    (lambda p: np.tile(p[:1], (12, 1)), r"rows 1 and 2 \(mics 1 and 2\) are 0 mm apart"),
])
def test_degenerate_microphones_are_refused(tmp_path, make, where, placement):
    path = _csv(tmp_path / "p.csv", make(_sphere()))
    with pytest.raises(ValueError, match=where) as e:
        measured_head(path, placement=placement)
    assert str(e.value).startswith(str(path)) and "\n" not in str(e.value)


def test_a_fit_that_moves_a_microphone_too_far_names_it(tmp_path):
    """One microphone 15 mm inside the sphere of the others: the fit would move it
    (and the others) by more than 5 mm; refused naming it, unless placement 'exact'."""
    p = _sphere()
    p[7] *= (0.06 - 0.015) / 0.06
    path = _csv(tmp_path / "p.csv", p, labels=[f"m{i}" for i in range(12)])
    with pytest.raises(ValueError, match=r"p\.csv: mic m7 is [0-9.]+ mm off the fitted "
                       r"sphere .* more than the 5 mm the fit may move a microphone; "
                       r"correct its row, or pass placement 'exact'"):
        measured_head(path)
    assert measured_head(path, placement="exact").n_mics == 12
    d = copy.deepcopy(TASKS)
    d["head"].update(layout=None, positions_file=str(path))
    with pytest.raises(ScenarioError, match=r"head\.positions_file: .*mic m7 is"):
        parse_scenario(d)


def test_a_fit_within_the_bound_is_kept(tmp_path):
    p = _sphere()
    p[2] *= (0.06 + 0.6 * MAX_FIT_RESIDUAL_M) / 0.06
    head = measured_head(_csv(tmp_path / "p.csv", p))
    assert head.n_mics == 12
    assert "mics within" in head.layout


ESTIMATED = yaml.safe_load((ROOT / "scenarios" / "two_speaker_estimated.yaml").read_text())
ESTIMATED["head"]["layout"] = "nao_like"


@pytest.mark.parametrize("study, where", [
    ({"look_vote_frame_s": 0.001}, r"study\.look_vote_frame_s: 0\.001 s is shorter "
     r"than one STFT frame of the localiser \(512 samples = 0\.032 s"),
    ({"look_duration_s": 0.01, "look_vote_frame_s": None, "n_sources": "known"},
     r"study\.look_duration_s: 0\.01 s is shorter than one STFT frame"),
    ({"look_duration_s": 0.5, "look_vote_frame_s": 0.8},
     r"study\.look_vote_frame_s: 0\.8 s is longer than the localised stretch"),
])
def test_estimated_steering_is_checked_at_load(study, where):
    d = copy.deepcopy(ESTIMATED)
    d["study"].update(study)
    with pytest.raises(ScenarioError, match=where):
        parse_scenario(d)
    d["study"]["looks"] = ["oracle"]            # not localised: nothing to check
    parse_scenario(d)
