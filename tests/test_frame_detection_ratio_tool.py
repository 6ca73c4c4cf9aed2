"""tools/frame_detection_ratio.py: every ratio and policy on the same framewise
estimates, scored after the wake, and the best ratio chosen."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sim.geometry import Directions
from sim.localize.estimate import FrameEstimates
from sim.localize.selection import POLICIES

TOOL = Path(__file__).resolve().parents[1] / "tools" / "frame_detection_ratio.py"


def _tool():
    spec = importlib.util.spec_from_file_location("frame_detection_ratio", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _scene():
    """The target at 60 deg alone for 1 s, then with a louder decoy at 95 deg (its peak
    0.9, the target's 0.8: a talker at ratio 0.6, none at 0.9)."""
    a = Directions.from_degrees([60.0], [90.0]).vectors[0]
    decoy = Directions.from_degrees([95.0], [90.0]).vectors[0]
    frames = np.arange(0.125, 4.0, 0.125)
    dirs, power = [], []
    for t in frames:
        v, p = ([a, -a], [0.9, 0.1]) if t < 1.0 else ([decoy, a], [0.9, 0.8])
        dirs.append(Directions.from_vectors(np.vstack(v)))
        power.append(p)
    est = FrameEstimates(frames, tuple(dirs), np.array(power), "srp_phat")
    poses = np.arange(0.0, 4.0, 0.01)
    truth = Directions.from_vectors(np.repeat(a[None, :], poses.size, axis=0))
    decoys = Directions.from_vectors(np.repeat(decoy[None, :], poses.size, axis=0))
    return (None, poses, truth, [(poses, decoys)], est)


def test_ratio_table_scores_every_policy_after_the_wake():
    tool = _tool()
    t = tool.ratio_table([_scene()], [0.6, 1.0], 0.25, 1.0)
    assert list(t.target_selection.unique()) == list(POLICIES)
    assert len(t) == 2 * len(POLICIES)
    assert (t.frames == int(np.sum(np.arange(0.125, 4.0, 0.125) >= 1.0))).all()
    by = t.set_index(["target_selection", "ratio"])
    # wake keeps the target it heard alone; loudest takes the louder decoy at any ratio
    assert by.loc[("wake", 0.6), "target_pct"] == pytest.approx(100.0)
    assert by.loc[("wake", 0.6), "median_error_deg"] < 1.0
    assert by.loc[("oracle", 0.6), "target_pct"] == pytest.approx(100.0)   # given the truth
    # (all but the frame before the decoy's track is confirmed; measured 23 of 24)
    for r in (0.6, 1.0):
        assert by.loc[("loudest", r), "interferer_pct"] > 90.0
        assert by.loc[("loudest", r), ["interferer_pct", "target_pct"]].sum() == \
            pytest.approx(100.0)


def test_best_ratio_takes_the_most_frames_on_the_target_then_the_smaller_error():
    tool = _tool()
    t = pd.DataFrame({"target_selection": ["wake"] * 4 + ["front"],
                      "ratio": [0.6, 0.9, 0.95, 1.0, 0.6],
                      "target_pct": [77.8, 90.2, 90.2, 83.0, 69.3],
                      "median_error_deg": [4.0, 2.85, 2.93, 2.9, 4.2]})
    assert tool.best_ratio(t, "wake") == 0.9
    assert tool.best_ratio(t, "front") == 0.6
    tie = t.assign(median_error_deg=3.0)
    assert tool.best_ratio(tie, "wake") == 0.9          # ties: the smaller ratio


def test_bad_ratios_give_one_line_exit_2(capsys):
    assert _tool().main(["scenarios/turning_head_estimated.yaml", "--ratios", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--ratios" in err[0]
