"""Scene generators by name: the built-ins (``grid``, ``sources``, ``montecarlo``) through
the registry, a plugin's generator in the study, fixed sources and noise fields beside
the Monte-Carlo draws, and every refusal in one line."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from sim.batch.draws import trial_params, trial_scenario
from sim.evaluate.plan import study_plan
from sim.scenario import SCENE_GENERATORS, ScenarioError, load_scenario, parse_scenario, plugins
from sim.scenario.registries import registries_text

ROOT = Path(__file__).resolve().parents[1]
SC = ROOT / "scenarios"

RING = '''
from sim.scenario import SceneSpec, place_source, register_scene_generator

@register_scene_generator("{name}", description="a target ahead, n interferers on a ring")
def ring(scenario, n=3, radius_m=1.2):
    out = []
    for k in range(n):
        az = 90.0 + 360.0 * (k + 1) / (n + 1)
        t = place_source(scenario, "target", "target", 90.0, distance_m=1.0)
        i = place_source(scenario, "other", "interferer", az, distance_m=radius_m)
        out.append(SceneSpec(7, f"ring{{k}}", (t, i)))
    return out
'''


def _anechoic() -> dict:
    return yaml.safe_load((SC / "two_speaker_anechoic.yaml").read_text())


def _ring_scenario(tmp_path, name="ring_t", params=None, body=RING) -> dict:
    (tmp_path / "ring.py").write_text(textwrap.dedent(body.format(name=name)))
    d = _anechoic()
    d["plugins"] = ["ring.py"]
    d["study"] = {k: v for k, v in d["study"].items()
                  if k not in ("target_azimuths_deg", "interferer_azimuths_deg",
                               "interferer_theta_deg", "target_theta_deg",
                               "target_distance_m", "interferer_horizontal_distance_m",
                               "target_level_db", "interferer_level_db",
                               "source_directivity")}
    d["scene_generator"] = {"name": name, "params": params or {"n": 3}}
    return d


def _one_line_error(d, base_dir, where, every_line=False):
    """The error of ``d``: one line naming ``where`` (``every_line``: one line per
    problem, each naming it)."""
    with pytest.raises(ScenarioError) as e:
        parse_scenario(d, base_dir=base_dir)
    msg = str(e.value)
    lines = msg.strip().splitlines()
    assert where in msg, msg
    assert (all(where in line for line in lines) if every_line else len(lines) == 1), msg
    return msg


# --- the built-ins through the registry ----------------------------------------------
def test_builtins_registered_and_selected_by_default():
    assert {"grid", "sources", "montecarlo"} <= set(SCENE_GENERATORS)
    assert SCENE_GENERATORS["montecarlo"].kind == "trials"
    assert SCENE_GENERATORS["grid"].section == "study"
    grid = load_scenario(SC / "two_speaker.yaml")
    mc = load_scenario(SC / "montecarlo.yaml")
    assert (grid.generator_name, grid.n_scenes, len(grid.scenes())) == ("grid", 84, 84)
    assert (mc.generator_name, mc.n_scenes, mc.scenes()) == ("montecarlo", 0, [])
    text = registries_text(grid)
    assert "scene generators (scene_generator" in text and "  grid (scenes, reads study)" in text
    assert "scene generator: grid" in text


def test_naming_the_builtin_changes_nothing():
    d = yaml.safe_load((SC / "two_speaker.yaml").read_text())
    a = parse_scenario(d, base_dir=SC)
    b = parse_scenario(dict(d, scene_generator="grid"), base_dir=SC)
    assert [s.label for s in a.scenes()] == [s.label for s in b.scenes()]
    assert all(np.array_equal(x.position_m, y.position_m) for s, t in zip(a.scenes(), b.scenes())
               for x, y in zip(s.sources, t.sources))


@pytest.mark.parametrize("edit, where", [
    (lambda d: d.update(scene_generator="nope"), "scene_generator.name: unknown scene "
                                                 "generator 'nope'"),
    (lambda d: d.update(scene_generator={"name": "grid", "params": {"n": 2}}),
     "scene_generator.params"),
    (lambda d: d.update(scene_generator="montecarlo"), "scene_generator.name: generator "
                                                       "'montecarlo' reads the 'montecarlo'"),
    (lambda d: d.update(scene_generator="sources", sources=[
        {"name": "t", "role": "target", "azimuth_deg": 90.0, "distance_m": 1.0}]),
     "study.target_azimuths_deg: is read by the 'grid' generator only"),
])
def test_generator_refusals_are_one_line(edit, where):
    d = yaml.safe_load((SC / "two_speaker.yaml").read_text())
    edit(d)
    _one_line_error(d, SC, where)


# --- a plugin's generator --------------------------------------------------------------
@pytest.mark.usefixtures("clean_registries")
def test_plugin_generator_scenes_and_study_plan(tmp_path):
    sc = parse_scenario(_ring_scenario(tmp_path, params={"n": 4, "radius_m": 1.5}),
                        base_dir=tmp_path)
    scenes = sc.scenes()
    assert sc.generator_name == "ring_t" and sc.n_scenes == 4
    assert [s.index for s in scenes] == [0, 1, 2, 3]          # re-indexed
    head = np.asarray(sc.head.position_m)
    for k, s in enumerate(scenes):
        i = s.source("other")
        assert i.azimuth_deg == pytest.approx((90.0 + 360.0 * (k + 1) / 5) % 360.0)
        assert np.linalg.norm(i.position_m - head) == pytest.approx(1.5)
        # the study coordinates come from the first target and interferer
        assert (s.target_azimuth_deg, s.interferer_azimuth_deg, s.interferer_theta_deg) \
            == pytest.approx((90.0, i.azimuth_deg, 90.0))
    plan = study_plan(sc, quick=True)
    assert [s.interferers[0][0] for s in plan.scenes] == ["other"] * 4
    assert "  ring_t (scenes): a target ahead" in registries_text(sc)


@pytest.mark.usefixtures("clean_registries")
def test_plugin_generator_scenes_are_checked_at_load(tmp_path):
    # a ring of 9 m leaves the 6 x 5 m room: refused by the scenario's geometry check
    msg = _one_line_error(_ring_scenario(tmp_path, name="ring_far", params={"radius_m": 9.0}),
                          tmp_path, "scene_generator: source 'other'", every_line=True)
    assert "outside the room" in msg
    plugins._IMPORTED.clear()
    _one_line_error(_ring_scenario(tmp_path, name="ring_bad", params={"radius": 1.0}),
                    tmp_path, "scene_generator: generator 'ring_bad' failed: TypeError")


@pytest.mark.usefixtures("clean_registries")
def test_plugin_generator_failure_rolls_back(tmp_path):
    body = RING + "\nraise RuntimeError('broken after registering')\n"
    d = _ring_scenario(tmp_path, name="ring_rb", body=body)
    _one_line_error(d, tmp_path, "plugins: plugin")
    assert "ring_rb" not in SCENE_GENERATORS


@pytest.mark.usefixtures("clean_registries")
def test_plugin_generator_refuses_grid_fields_and_sources(tmp_path):
    d = _ring_scenario(tmp_path, name="ring_g")
    d["study"]["target_azimuths_deg"] = [0.0]
    _one_line_error(d, tmp_path, "study.target_azimuths_deg: is read by the 'grid'")
    d = _ring_scenario(tmp_path, name="ring_g")
    d["sources"] = [{"name": "x", "role": "interferer", "azimuth_deg": 0, "distance_m": 1}]
    _one_line_error(d, tmp_path, "sources: generator 'ring_g' places every talker")


# --- fixed sources and noise beside the Monte-Carlo draws --------------------------------
def _mc() -> dict:
    d = yaml.safe_load((SC / "montecarlo.yaml").read_text())
    d["room"]["engine"] = "anechoic"
    return d


FIXED = {"name": "radio", "role": "interferer", "azimuth_deg": 200.0, "theta_deg": 80.0,
         "distance_m": 1.3, "speech": "builtin:awb", "level_db": -3.0}


def test_fixed_source_and_noise_in_every_trial():
    d = _mc()
    d["sources"] = [FIXED]
    d["noise"] = [{"name": "babble", "kind": "babble", "level_db": -10.0}]
    sc = parse_scenario(d, base_dir=SC)
    plain = parse_scenario(_mc(), base_dir=SC)
    for i in range(3):
        p = trial_params(sc, i)
        assert p == trial_params(plain, i)               # the draws are unchanged
        tsc = trial_scenario(sc, p)
        scene = tsc.scenes()[0]
        drawn = ["target"] + [f"interferer{k + 1}" for k in range(p["n_interferers"])]
        assert scene.names == drawn + ["radio"]
        r = scene.source("radio")
        assert (r.azimuth_deg, r.theta_deg, r.distance_m, r.level_db) == \
            pytest.approx((200.0, 80.0, 1.3, -3.0))
        assert (r.role, r.speech) == ("interferer", sc.sources[0].speech)
        head = np.asarray(p["head_position_m"])
        assert np.linalg.norm(r.position_m - head) == pytest.approx(1.3)
        assert [f.name for f in tsc.noise] == ["babble"]
        # the same trial without the fixed source: the drawn sources sit where they were
        base = trial_scenario(plain, p).scenes()[0]
        for a, b in zip(base.sources, scene.sources):
            assert np.allclose(a.position_m, b.position_m)


@pytest.mark.parametrize("edit, where", [
    (lambda s: s.update(role="target"), "sources[0].role: beside the montecarlo draws"),
    (lambda s: s.update(name="interferer2"), "sources[0].name: 'interferer2' is a name"),
    (lambda s: (s.pop("azimuth_deg"), s.pop("theta_deg"), s.pop("distance_m"),
                s.update(position_m=[1.0, 1.0, 1.0])), "sources[0].position_m: the "
                                                        "montecarlo room"),
    (lambda s: s.update(distance_m=0.05), "sources[0].distance_m: source 'radio' is inside"),
    (lambda s: s.update(distance_m=2.9), "room y extent 5 m (smallest) is too small"),
])
def test_fixed_sources_beside_draws_refused(edit, where):
    d = _mc()
    src = dict(FIXED)
    edit(src)
    d["sources"] = [src]
    _one_line_error(d, SC, where)


def test_noise_name_of_a_drawn_source_refused():
    d = _mc()
    d["noise"] = [{"name": "interferer1", "kind": "babble", "level_db": -10.0}]
    _one_line_error(d, SC, "noise[0].name: 'interferer1' is a name the draws")


# --- end to end ----------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.usefixtures("clean_registries")
def test_plugin_generator_runs_through_the_study(tmp_path):
    from sim.study import run_study

    d = _ring_scenario(tmp_path, name="ring_run", params={"n": 2, "radius_m": 1.2})
    d["speech"]["quick_duration_s"] = 2.0
    d["beamformer"]["methods"] = ["rlsfi_2d"]
    sc = parse_scenario(d, base_dir=tmp_path)
    res = run_study(sc, quick=True, out_dir=tmp_path / "out", progress=False,
                    cache=str(tmp_path / "cache"), workers=1)
    t = res.scenes.sort_values("interferer_azimuth_deg")
    assert len(t) == 2
    assert t["interferer_azimuth_deg"].to_numpy() == pytest.approx([210.0, 330.0])
    assert np.isfinite(t[["input_db", "rlsfi_2d_db"]].to_numpy()).all()
    # an anechoic talker behind the head, the target ahead: the beamformer gains
    assert (t["rlsfi_2d_db"] > t["input_db"]).all()


@pytest.mark.slow
def test_batch_trial_scores_the_fixed_source(tmp_path):
    from sim.batch.draws import look_of
    from sim.batch.tasks import BatchWork, design_task, trial_task

    out = {}
    for tag, srcs in (("with", [dict(FIXED, level_db=6.0)]), ("without", [])):
        d = _mc()
        d["montecarlo"]["duration_s"] = 2.0
        d["montecarlo"]["interferers"]["count"] = 1
        d["beamformer"]["methods"] = ["rlsfi_2d"]
        d["sources"] = srcs
        sc = parse_scenario(d, base_dir=SC)
        p = trial_params(sc, 0)
        work = BatchWork(sc, cache_dir=None, cache_rirs=False)
        fir = design_task(work, (look_of(p), "rlsfi_2d"))["fir"]
        work = BatchWork(sc, cache_dir=None, cache_rirs=False,
                         firs={(look_of(p), "rlsfi_2d"): fir})
        out[tag] = trial_task(work, 0)
    assert out["with"]["params"] == out["without"]["params"]
    w, wo = out["with"]["metrics"], out["without"]["metrics"]
    # a third talker 6 dB louder lowers the input SNR by several dB
    assert w["input_db"] < wo["input_db"] - 2.0


@pytest.mark.usefixtures("clean_registries")
def test_example_plugin_generator():
    sc = load_scenario(ROOT / "examples" / "plugin_scenes.yaml")
    scenes = sc.scenes()
    assert sc.generator_name == "talker_ring" and [s.label for s in scenes] == \
        ["offset45", "offset90"]
    az = [[round(x.azimuth_deg, 9) for x in s.sources] for s in scenes]
    assert az == [[90.0, 135.0, 45.0], [90.0, 180.0, 0.0]]
    assert [x.speech for x in scenes[0].sources] == ["builtin:slt", "builtin:rms",
                                                     "builtin:awb"]
    assert [f.name for f in sc.noise] == ["babble"]
    assert len(study_plan(sc, quick=True).scenes) == 2


def test_sources_generator_under_a_study():
    d = _anechoic()
    d["study"] = {"repetitions": 1}
    d["scene_generator"] = "sources"
    d["sources"] = [{"name": "t", "role": "target", "azimuth_deg": 90.0, "distance_m": 1.0},
                    {"name": "i", "role": "interferer", "azimuth_deg": 200.0,
                     "theta_deg": 80.0, "distance_m": 1.5}]
    scene = study_plan(parse_scenario(d, base_dir=SC), quick=True).scenes[0]
    assert (scene.target_azimuth_deg, scene.interferer_azimuth_deg, scene.theta_int_deg) \
        == pytest.approx((90.0, 200.0, 80.0))
    d["sources"] = d["sources"][:1]
    _one_line_error(d, SC, "scene_generator: scene 0 ('t') has 1 targets and 0 interferers")
    # without a study the one scene keeps no grid coordinates (as before)
    d.pop("study")
    d.pop("scene_generator")
    assert parse_scenario(d, base_dir=SC).scenes()[0].target_azimuth_deg is None
