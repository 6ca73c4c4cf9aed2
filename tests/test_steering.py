"""Closed-loop steering: the static study's ``study.looks``
(oracle / estimated, :mod:`sim.evaluate.looks`) and the moving study's
``follow_estimate`` (:mod:`sim.study.follow`)."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from sim.evaluate.looks import DOA_COLUMNS, estimated_looks, rounded_look
from sim.evaluate.plan import dry_signals
from sim.geometry import Directions
from sim.localize.estimate import FrameEstimates
from sim.scenario import ScenarioError, load_scenario
from sim.study import engine, follow, stages
from sim.study.engine import run_study
from sim.study.looks_report import paired_differences

ROOT = Path(__file__).resolve().parents[1]


def _study(tmp_path, **study):
    d = yaml.safe_load((ROOT / "scenarios" / "two_speaker_estimated.yaml").read_text())
    d["speech"]["quick_duration_s"] = 1.5
    d["study"].update({"target_azimuths_deg": [90], "interferer_azimuths_deg": [45, 165],
                       "interferer_theta_deg": [90.0], "look_duration_s": 1.5, **study})
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_rounded_look_rounds_both_angles():
    d = rounded_look(Directions.from_degrees([91.3], [73.8]))
    assert np.allclose([d.azimuth_deg[0], d.theta_deg[0]], [91.5, 74.0])
    assert np.isclose(rounded_look(Directions.from_degrees([359.9], [90.0])).azimuth_deg[0],
                      0.0)


def test_exact_estimate_steers_as_the_oracle(tmp_path, monkeypatch):
    """With the estimate replaced by the truth, the estimated rows equal the oracle's;
    the scene table and fwsegsnr.csv carry the look column."""
    def exact(plan, head, rirs, dry, study, step, noise_stds=None):
        looks = {s.index: s.look for s in plan.scenes}
        return looks, pd.DataFrame(
            [dict.fromkeys(DOA_COLUMNS, 0.0) | {"scene": s.index, "method": "exact",
                                                 "target_selection": "wake",
                                                 "selected_role": "target",
                                                 "n_sources": "estimated",
                                                 "theta_int_deg": s.theta_int_deg,
                                                 "target_azimuth_deg": s.target_azimuth_deg,
                                                 "interferer_azimuth_deg":
                                                     s.interferer_azimuth_deg}
             for s in plan.scenes])
    monkeypatch.setattr(stages, "estimated_looks", exact)
    out = tmp_path / "out"
    r = run_study(_study(tmp_path), quick=True, progress=False, cache=tmp_path / "c",
                  workers=1, out_dir=out)
    assert list(r.scenes.look) == ["oracle"] * 2 + ["estimated"] * 2
    cols = [c for c in r.scenes.columns if c.endswith("_db")]
    o, e = (r.scenes[r.scenes.look == m][cols].to_numpy() for m in ("oracle", "estimated"))
    assert np.allclose(o, e, rtol=0, atol=1e-9)
    d = paired_differences(r.scenes, r.plan.methods)
    assert np.allclose(d.difference_db, 0.0, atol=1e-9)
    fw = pd.read_csv(out / "fwsegsnr.csv")
    assert fw.columns[0] == "look" and set(fw.look) == {"oracle", "estimated"}
    for f in ("oracle/fwsegsnr.csv", "estimated/fwsegsnr.csv", "doa_errors.csv",
              "looks.md", "results.csv"):
        assert (out / f).exists(), f
    assert set(fw.target_selection.fillna("")) == {"", "wake"}
    md = (out / "looks.md").read_text()
    assert "Target selection: wake" in md and "0.0 % of 2 scenes on the interferer" in md


def test_scenes_of_one_target_with_different_looks_each_use_their_own(tmp_path,
                                                                       monkeypatch):
    """Two scenes of one target: the first steered 40 deg off, the second exactly. The
    second's estimated row equals its oracle row (the scenes of a target are scored in
    one unit per look, not with the first scene's look), the first's does not."""
    def looks(plan, head, rirs, dry, study, step, noise_stds=None):
        s0, s1 = plan.scenes
        off = Directions.from_degrees([s0.look.azimuth_deg[0] + 40.0], [90.0])
        return {s0.index: off, s1.index: s1.look}, None
    monkeypatch.setattr(stages, "estimated_looks", looks)
    r = run_study(_study(tmp_path), quick=True, progress=False, cache=tmp_path / "c",
                  workers=1)
    o, e = (r.scenes[r.scenes.look == m] for m in ("oracle", "estimated"))
    assert np.isclose(o.rlsfi_2d_db.iloc[1], e.rlsfi_2d_db.iloc[1], rtol=0, atol=1e-9)
    assert abs(o.rlsfi_2d_db.iloc[0] - e.rlsfi_2d_db.iloc[0]) > 0.1


@pytest.mark.slow
def test_estimated_looks_find_the_target_in_the_mixture(tmp_path):
    """Scenes with the interferer 45 and 75 deg away: the target localised from 1.5 s of
    the mixture (srp_phat, 64 ms votes) within 3 deg (measured 0.5-1.5 deg), the look
    its rounding to 0.5 deg."""
    sc = load_scenario(_study(tmp_path))
    setup = engine.study_setup(sc, True, tmp_path / "c", 1, None, None)
    rirs = engine.study_rirs(setup)
    dry = dry_signals(setup.plan)
    looks, doa = estimated_looks(setup.plan, setup.head, rirs, dry, sc.study, 5.0)
    assert list(doa.columns) == list(DOA_COLUMNS) and len(doa) == 2
    assert (doa.error_deg < 3.0).all(), doa.error_deg
    assert (doa.interferer_error_deg < 10.0).all(), doa.interferer_error_deg
    for s in setup.plan.scenes:
        assert np.rad2deg(s.look.angle_to(looks[s.index])[0, 0]) < 3.0
        row = doa[doa.scene == s.index].iloc[0]
        assert abs(row.look_azimuth_deg - row.est_azimuth_deg) <= 0.25 + 1e-9


@pytest.mark.parametrize("study, where", [
    ({"looks": "sometimes"}, "study.looks: must be one of oracle, estimated"),
    ({"looks": ["oracle", "oracle"]}, "study.looks: the looks must be distinct"),
    # the keys renamed so that "steering" means pointing the beam only: one line each
    ({"steering": ["oracle"]}, "study.steering: was renamed: write 'looks' instead of "
     "'steering'"),
    ({"steering_method": "music"}, "study.steering_method: was renamed: write "
     "'look_method' instead of 'steering_method'"),
    ({"steering_duration_s": 2.0}, "study.steering_duration_s: was renamed: write "
     "'look_duration_s'"),
    ({"steering_vote_frame_s": 0.064}, "study.steering_vote_frame_s: was renamed: write "
     "'look_vote_frame_s'"),
    ({"look_method": "guess"}, "study.look_method: must be a localiser"),
    ({"look_duration_s": 0}, "study.look_duration_s"),
    ({"target_selection": "nearest"}, "study.target_selection"),
    ({"wake_s": 0}, "study.wake_s"),
    ({"n_sources": 2}, "study.n_sources"),
    ({"look_vote_frame_s": None},
     "study.look_vote_frame_s: the number of talkers is estimated from short-frame votes"),
])
def test_bad_steering_gives_one_line(tmp_path, study, where):
    with pytest.raises(ScenarioError) as e:
        load_scenario(_study(tmp_path, **study))
    msg = str(e.value)
    assert where in msg and len(msg.splitlines()) == 1, msg


@pytest.mark.parametrize("section, key, value, where", [
    ("motion", "follow_method", "guess", "motion.follow_method: must be a localiser"),
    ("study", "looks", "estimated",
     "study.looks: a moving study steers by motion.steering"),
])
def test_bad_moving_steering_gives_one_line(tmp_path, section, key, value, where):
    d = yaml.safe_load((ROOT / "scenarios" / "turning_head_estimated.yaml").read_text())
    d[section][key] = value
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(d))
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    msg = str(e.value)
    assert where in msg and len(msg.splitlines()) == 1, msg


def _fake_frames(times, truth_of, decoy):
    def fake(mixture, fs, head, n_sources, method, grid, *, frame_s, hop_s):
        dirs = tuple(Directions.from_vectors(np.vstack([truth_of(t), decoy]))
                     for t in times)
        return FrameEstimates(np.asarray(times), dirs, np.ones((len(times), 2)), method)
    return fake


def test_follow_holds_the_tracked_target_causally(monkeypatch):
    """Exact framewise estimates (the target and a decoy): each pose is steered by the
    tracked target of the last frame that ended before it; after a 10 deg step of the
    target the Kalman track (sigma_z 5 deg) moves at once, is within 1 deg 0.5 s later
    and within 0.1 deg 1 s later (measured 0.86 and 0.04 deg)."""
    a = Directions.from_degrees([90.0], [90.0]).vectors[0]
    b = Directions.from_degrees([100.0], [90.0]).vectors[0]
    decoy = Directions.from_degrees([200.0], [60.0]).vectors[0]
    frames = np.arange(0.125, 3.0, 0.125)
    step_s = 1.5

    def truth_of(t):
        return a if t < step_s else b
    monkeypatch.setattr(follow, "estimate_doa_frames", _fake_frames(frames, truth_of, decoy))
    poses = np.arange(0.0, 3.0, 0.01)
    truth = Directions.from_vectors(np.array([truth_of(t) for t in poses]))
    f = follow.followed_looks(np.zeros((12, 48000)), 16000, None, poses, "oracle",
                              "srp_phat", 0.25, 0.125, truth=truth)
    got = f.directions
    first_b = frames[frames >= step_s][0] + 0.125      # that frame ends here
    assert np.allclose(got.vectors[poses < first_b - 1e-9], a, atol=1e-6)
    to_a = np.rad2deg(got.angle_to(Directions.from_vectors(a[None, :]))[:, 0])
    to_b = np.rad2deg(got.angle_to(Directions.from_vectors(b[None, :]))[:, 0])
    assert to_a[np.argmax(poses >= first_b + 1e-9)] > 1.0
    assert to_b[poses >= first_b + 0.5].max() < 1.0
    assert to_b[poses >= first_b + 1.0].max() < 0.1
    e = follow.follow_errors(f, poses, truth)
    assert e.error_deg[e.time_s < step_s].max() < 1e-6
    assert set(e.selected_role) == {"target"}
    assert set(e.target_selection) == {"oracle (identity given)"}


@pytest.mark.slow
def test_follow_estimate_on_a_moving_scene(tmp_path):
    """The turning head, one scene, 2 s: follow_estimate rows beside fixed and bank,
    per-frame DOA errors written; tracked looks within 10 deg in most frames (measured:
    median 0.3-2.4 deg)."""
    from sim.study.motion import run_motion_study
    d = yaml.safe_load((ROOT / "scenarios" / "turning_head_estimated.yaml").read_text())
    d["speech"]["quick_duration_s"] = 2.0
    d["study"].update(target_azimuths_deg=[90], interferer_azimuths_deg=[45],
                      interferer_theta_deg=[90.0])
    p = tmp_path / "m.yaml"
    p.write_text(yaml.safe_dump(d))
    out = tmp_path / "out"
    r = run_motion_study(p, quick=True, progress=False, cache=tmp_path / "c", out_dir=out)
    assert set(r.scenes.steering) == {"static", "fixed", "bank", "follow_estimate"}
    assert np.median(r.doa.error_deg) < 10.0
    fw = pd.read_csv(out / "fwsegsnr.csv")
    assert "follow_estimate" in set(fw.steering)
    assert len(pd.read_csv(out / "doa_errors.csv")) == len(r.doa)


def test_follow_holds_the_look_while_only_another_talker_is_tracked(monkeypatch):
    """The target silent from 1 to 2 s (only the decoy estimated, its track confirmed,
    the target's dead): no track within the gate of the target, the look is held."""
    a = Directions.from_degrees([90.0], [90.0]).vectors[0]
    decoy = Directions.from_degrees([30.0], [90.0]).vectors[0]
    frames = np.arange(0.125, 3.0, 0.125)

    def fake(mixture, fs, head, n_sources, method, grid, *, frame_s, hop_s):
        dirs = tuple(Directions.from_vectors(np.vstack(
            [decoy, decoy] if 1.0 <= t < 2.0 else [a, decoy])) for t in frames)
        return FrameEstimates(frames, dirs, np.ones((len(frames), 2)), method)
    monkeypatch.setattr(follow, "estimate_doa_frames", fake)
    poses = np.arange(0.0, 3.0, 0.01)
    truth = Directions.from_vectors(np.repeat(a[None, :], poses.size, axis=0))
    f = follow.followed_looks(np.zeros((12, 48000)), 16000, None, poses, "oracle",
                              "srp_phat", 0.25, 0.125, truth=truth)
    assert np.allclose(f.directions.vectors, a, atol=1e-6)
    assert not f.tracked[(f.times_s >= 1.5) & (f.times_s < 2.0)].any()


def test_asr_steering_differences_pair_the_scenes_and_the_repetitions():
    """Keyword accuracies of two scenes in each of two repetitions under both
    steerings: the difference is the mean of the per-scene differences (hand values:
    repetition 0 -0.1 and -0.3, repetition 1 0.0 and -0.2: -0.15); its interval is the
    t interval over the repetitions of their mean differences (-0.2 and -0.1;
    t_{0.975,1} = 12.706, std 0.07071: half 0.6353), the scenes of a repetition not
    being independent; one repetition gives none."""
    from sim.study.looks_report import asr_look_differences, looks_markdown

    rows = []
    for rep, pairs in enumerate(((("oracle", (0.9, 0.8)), ("estimated", (0.8, 0.5))),
                                 (("oracle", (0.9, 0.8)), ("estimated", (0.9, 0.6))))):
        for look, kwa in pairs:
            for i, k in enumerate(kwa):
                rows.append({"repetition": rep, "theta_int_deg": 90.0,
                             "target_azimuth_deg": 90.0,
                             "interferer_azimuth_deg": 45.0 + 120 * i, "look": look,
                             "input_keyword_accuracy": 0.5,
                             "rlsfi_2d_keyword_accuracy": k})
    df = pd.DataFrame(rows)
    d = asr_look_differences(df, ["rlsfi_2d"]).set_index("channel")
    r = d.loc["rlsfi_2d"]
    assert r.look == "estimated" and r.n_scenes == 4 and r.n_repetitions == 2
    assert r.reference_kwa == pytest.approx(0.85) and r.steered_kwa == pytest.approx(0.7)
    assert r.difference_kwa == pytest.approx(-0.15)
    assert (r.ci95_low_kwa, r.ci95_high_kwa) == pytest.approx((-0.7853, 0.4853), abs=1e-4)
    assert d.loc["input"].difference_kwa == 0.0
    one = asr_look_differences(df[df.repetition == 0].drop(columns="repetition"),
                                   ["rlsfi_2d"]).set_index("channel").loc["rlsfi_2d"]
    assert one.n_repetitions == 1 and one.difference_kwa == pytest.approx(-0.2)
    assert np.isnan(one.ci95_low_kwa) and np.isnan(one.ci95_high_kwa)
    # the page says so instead of printing an interval
    scenes = df[df.repetition == 0].drop(columns="repetition").assign(
        input_db=1.0, rlsfi_2d_db=2.0)
    doa = pd.DataFrame({"theta_int_deg": 90.0, "target_azimuth_deg": 90.0,
                        "interferer_azimuth_deg": [45.0, 165.0], "error_deg": [1.0, 3.0],
                        "method": "srp_phat", "target_selection": "wake",
                        "n_sources": "estimated", "n_estimated": 2,
                        "selected_role": "target"})
    text = looks_markdown(scenes, doa, ["rlsfi_2d"], "x")
    assert "n/a (one repetition)" in text and "[+" not in text


def _policy_frames(monkeypatch, wake_s=1.0):
    """Frames every 0.125 s: only the target ``a`` before ``wake_s``, then the target
    and a decoy whose peak is stronger (listed first, as the localiser orders them)."""
    a = Directions.from_degrees([60.0], [90.0]).vectors[0]
    decoy = Directions.from_degrees([95.0], [90.0]).vectors[0]
    frames = np.arange(0.125, 4.0, 0.125)

    def fake(mixture, fs, head, n_sources, method, grid, *, frame_s, hop_s):
        dirs, power = [], []
        for t in frames:
            if t < wake_s:
                dirs.append(Directions.from_vectors(np.vstack([a, -a])))
                power.append([0.9, 0.1])                 # the second below the threshold
            else:
                dirs.append(Directions.from_vectors(np.vstack([decoy, a])))
                power.append([0.9, 0.8])
        return FrameEstimates(frames, tuple(dirs), np.array(power), method)
    monkeypatch.setattr(follow, "estimate_doa_frames", fake)
    return a, decoy, frames


@pytest.mark.parametrize("policy, expect", [("wake", "a"), ("loudest", "decoy"),
                                            ("front", "decoy")])
def test_follow_policies_choose_without_the_truth(monkeypatch, policy, expect):
    """The target alone for the first second, then a stronger decoy nearer the front:
    wake keeps the target's track, loudest and front go to the decoy once it speaks;
    none of them is given the truth (passing it is refused)."""
    a, decoy, frames = _policy_frames(monkeypatch)
    poses = np.arange(0.0, 4.0, 0.01)
    f = follow.followed_looks(np.zeros((12, 64000)), 16000, None, poses, policy,
                              "srp_phat", 0.25, 0.125, wake_s=1.0, ratio=0.6)
    want = a if expect == "a" else decoy
    late = poses >= 2.0
    assert np.rad2deg(np.arccos(np.clip(f.directions.vectors[late] @ want, -1, 1))).max() < 1.0
    truth = Directions.from_vectors(np.repeat(a[None, :], poses.size, axis=0))
    e = follow.follow_errors(f, poses, truth, [(poses, Directions.from_vectors(
        np.repeat(decoy[None, :], poses.size, axis=0)))])
    role = "target" if expect == "a" else "interferer"
    assert set(e.selected_role[e.time_s >= 2.0]) == {role}
    with pytest.raises(ValueError, match="must not be given it"):
        follow.followed_looks(np.zeros((12, 64000)), 16000, None, poses, policy,
                              "srp_phat", 0.25, 0.125, truth=truth)


def test_follow_wake_keeps_the_identity_when_the_track_is_lost(monkeypatch):
    """The wake track dies (the target pauses 2-2.5 s, then returns 5 deg on): the
    look is held in the pause and the new track near the last look is taken, not the
    louder decoy."""
    a = Directions.from_degrees([60.0], [90.0]).vectors[0]
    a2 = Directions.from_degrees([65.0], [90.0]).vectors[0]
    decoy = Directions.from_degrees([95.0], [90.0]).vectors[0]
    frames = np.arange(0.125, 4.0, 0.125)

    def fake(mixture, fs, head, n_sources, method, grid, *, frame_s, hop_s):
        dirs, power = [], []
        for t in frames:
            if t < 1.0:
                v, p = [a, -a], [0.9, 0.1]
            elif 2.0 <= t < 2.5:
                v, p = [decoy, -decoy], [0.9, 0.1]
            else:
                v, p = [decoy, a if t < 2.0 else a2], [0.9, 0.8]
            dirs.append(Directions.from_vectors(np.vstack(v)))
            power.append(p)
        return FrameEstimates(frames, tuple(dirs), np.array(power), method)
    monkeypatch.setattr(follow, "estimate_doa_frames", fake)
    poses = np.arange(0.0, 4.0, 0.01)
    f = follow.followed_looks(np.zeros((12, 64000)), 16000, None, poses, "wake",
                              "srp_phat", 0.25, 0.125, wake_s=1.0, ratio=0.6)
    to_decoy = np.rad2deg(np.arccos(np.clip(f.looks @ decoy, -1, 1)))
    assert to_decoy.min() > 25.0
    assert np.rad2deg(np.arccos(np.clip(f.looks[-1] @ a2, -1, 1))) < 1.0
    # wake's measured default (0.9): the returning target's peak, 0.8 of the decoy's,
    # is no talker, so the look stays where the target was last heard (held, 5 deg off)
    assert follow.FOLLOW_DETECTION_RATIO["wake"] == 0.9
    held = follow.followed_looks(np.zeros((12, 64000)), 16000, None, poses, "wake",
                                 "srp_phat", 0.25, 0.125, wake_s=1.0)
    assert np.rad2deg(np.arccos(np.clip(held.looks[-1] @ a, -1, 1))) < 1.0
    assert np.rad2deg(np.arccos(np.clip(held.looks @ decoy, -1, 1))).min() > 25.0
    assert set(follow.FOLLOW_DETECTION_RATIO) == set(follow.POLICIES)
    for bad in (0.0, 1.5):
        with pytest.raises(ValueError, match=r"ratio must lie in \(0, 1\]"):
            follow.followed_looks(np.zeros((12, 64000)), 16000, None, poses, "wake",
                                  "srp_phat", 0.25, 0.125, ratio=bad)


def _detected(vectors, strength):
    from sim.localize.selection import Detected
    return Detected(Directions.from_vectors(np.asarray(vectors, float)),
                    np.asarray(strength, float))


def test_choose_look_policies_and_no_truth_argument():
    """loudest: the first (strongest); front: the one nearest azimuth 90, theta 90;
    wake: the wake segment's; oracle is refused (it is oracle_choice, given the truth),
    and choose_look has no parameter through which a truth could reach it."""
    import inspect

    from sim.localize.selection import choose_look, oracle_choice
    near_front = Directions.from_degrees([100.0], [90.0]).vectors[0]
    side = Directions.from_degrees([10.0], [90.0]).vectors[0]
    det = _detected([side, near_front], [2.0, 1.0])
    wake = _detected([Directions.from_degrees([30.0], [80.0]).vectors[0]], [1.0])
    assert np.allclose(choose_look("loudest", det).vectors[0], side)
    assert np.allclose(choose_look("front", det).vectors[0], near_front)
    assert np.allclose(choose_look("wake", det, wake).vectors[0], wake.directions.vectors[0])
    with pytest.raises(ValueError, match="oracle_choice"):
        choose_look("oracle", det)
    assert list(inspect.signature(choose_look).parameters) == ["policy", "detected", "wake"]
    truth = Directions.from_degrees([95.0], [90.0])
    assert np.allclose(oracle_choice(det, truth).vectors[0], near_front)


def _swapped(plan):
    """The plan's scenes with the target and its interferer exchanged (the true look and
    the interferer direction swapped with them)."""
    from dataclasses import replace as dc_replace
    out = []
    for s in plan.scenes:
        (iname, ikey), = s.interferers
        (ia, it), = s.null_directions_deg
        out.append(dc_replace(
            s, target=iname, target_position=ikey, interferers=((s.target, s.target_position),),
            look=Directions.from_degrees([ia], [it]),
            interferer_directions_deg=((float(s.look.azimuth_deg[0]),
                                        float(s.look.theta_deg[0])),)))
    return dc_replace(plan, scenes=out)


def test_role_swap_leaves_every_truthless_look_unchanged(tmp_path):
    """Both talkers say the same signal; exchanging their role labels (and with them the
    true directions the table scores against) gives the same look under front and
    loudest (the talker it is on, scored after the choice, swaps with the labels), and
    under wake the look follows the talker who spoke first (the new target); under
    oracle each labelling takes the detection nearest its own target (identity given).
    1.5 s of mixture, srp_phat 64 ms votes, the count estimated. (Two copies of one
    signal are coherent sources, so a detection need not sit on either talker.)"""
    sc = load_scenario(_study(tmp_path, interferer_azimuths_deg=[165]))
    setup = engine.study_setup(sc, True, tmp_path / "c", 1, None, None)
    rirs = engine.study_rirs(setup)
    dry = dry_signals(setup.plan)
    same = dict.fromkeys(dry, dry[setup.plan.scenes[0].target])
    plan, swapped = setup.plan, _swapped(setup.plan)
    looks = {}
    for policy in ("front", "loudest", "wake", "oracle"):
        study = sc.study.model_copy(update={"target_selection": policy})
        for name, p in (("as is", plan), ("swapped", swapped)):
            lk, doa = estimated_looks(p, setup.head, rirs, same, study, 5.0)
            looks[policy, name] = (lk[p.scenes[0].index], doa.iloc[0])
    mirror = {"target": "interferer", "interferer": "target", "none": "none"}
    for policy in ("front", "loudest"):
        a, b = looks[policy, "as is"][0], looks[policy, "swapped"][0]
        assert np.rad2deg(a.angle_to(b)[0, 0]) < 0.6, policy     # the 0.5-deg rounding
        ra, rb = (looks[policy, n][1].selected_role for n in ("as is", "swapped"))
        assert rb == mirror[ra], (policy, ra, rb)                # scored after the choice
    for n in ("as is", "swapped"):                               # the one who spoke first
        assert looks["wake", n][1].selected_role == "target", n
    # oracle: of the same detections, each labelling takes the one nearest its own target
    ta, tb = plan.scenes[0].look, swapped.scenes[0].look
    oa, ob = looks["oracle", "as is"][0], looks["oracle", "swapped"][0]
    assert ta.angle_to(oa)[0, 0] <= ta.angle_to(ob)[0, 0] + 1e-9
    assert tb.angle_to(ob)[0, 0] <= tb.angle_to(oa)[0, 0] + 1e-9
    assert looks["oracle", "as is"][1].target_selection == "oracle"
