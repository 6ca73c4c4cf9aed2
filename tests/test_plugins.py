"""Plugins and the registries they extend: a plugin file registers a method and a metric
with the package's own decorators; failures are one line and leave nothing behind."""

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from beamforming.colours import LABELS, METHOD_COLOURS, method_colour
from beamforming.fir import fir_freqs
from beamforming.registry import METHODS, design_weights, method_code_hash, register
from sim.geometry import Directions
from sim.head import default_head
from sim.metrics import METRICS, fwsegsnr, register_metric, si_sdr
from sim.scenario import ScenarioError, load_scenario, parse_scenario, plugins

PLUGIN = '''
import numpy as np
from beamforming import register
from sim.metrics import register_metric

@register("{method}", description="test method", label="Test method")
def _m(head, freqs_hz, look, *, transfer, gain: float = 1.0):
    return np.full((len(freqs_hz), head.n_mics), gain / head.n_mics, complex)

@register_metric("{metric}", description="test metric", unit="")
def _level(reference, estimate, fs):
    return float(np.mean(np.square(estimate)))
'''


def _plugin(tmp_path, name="plug.py", method="tp_method", metric="tp_metric", body=PLUGIN):
    path = tmp_path / name
    path.write_text(textwrap.dedent(body.format(method=method, metric=metric)))
    return path


def test_builtin_methods_carry_label_colour_plane():
    assert METHODS["rlsfi_1d"].plane == "horizontal"
    assert METHODS["rlsfip_1d"].plane == "horizontal"
    assert {m.plane for n, m in METHODS.items() if n not in ("rlsfi_1d", "rlsfip_1d")} \
        == {"sphere"}
    assert METHODS["das"].label == "Delay-and-sum" and METHODS["das"].colour == "tab:green"
    assert LABELS["input"] == "Input" and METHOD_COLOURS["rlsfi_2d"] == "tab:red"


def test_builtin_metrics_registered_with_their_columns():
    assert list(METRICS)[:4] == ["fwsegsnr", "si_sdr", "pesq", "stoi"]
    assert [METRICS[m].column("das") for m in METRICS][:4] == [
        "das_db", "das_si_sdr_db", "das_pesq", "das_stoi"]
    assert [METRICS[m].unit for m in METRICS][:4] == ["dB", "dB", "", ""]
    rng = np.random.default_rng(0)
    ref = rng.standard_normal(16000)
    est = ref + 0.1 * rng.standard_normal(16000)
    # the registered SI-SDR is si_sdr itself, with the fs argument it does not need
    assert METRICS["si_sdr"].fn(ref, est, 16000) == si_sdr(ref, est)
    assert METRICS["fwsegsnr"].fn is fwsegsnr


def test_every_builtin_metric_prepared_equals_its_function():
    rng = np.random.default_rng(1)
    ref = 0.1 * rng.standard_normal(16000)
    est = ref + 0.05 * rng.standard_normal(16000)
    for name in ("fwsegsnr", "si_sdr"):
        m = METRICS[name]
        assert m.prepare is not None, name
        # the prepared reference is the function's own analysis, done once
        assert m.scorer(ref, 16000)(est) == pytest.approx(m.fn(ref, est, 16000), rel=1e-12,
                                                          abs=1e-12), name


def test_target_scorer_reaches_every_metric_through_the_registry(clean_registries):
    """A built-in name is no special case: replacing its entry changes what is scored,
    and a metric's ``prepare`` analyses the reference once for many estimates."""
    import dataclasses

    from sim.evaluate.scoring import TargetScorer

    rng = np.random.default_rng(2)
    ref = 0.1 * rng.standard_normal(8000)
    calls = {"prepare": 0, "score": 0}

    def prepare(reference, fs, *, dtype):
        calls["prepare"] += 1
        energy = float(np.sum(np.square(reference)))

        def score(estimate):
            calls["score"] += 1
            return energy / float(np.sum(np.square(estimate)))
        return score

    register_metric("tp_ratio", description="test", unit="", prepare=prepare)(
        lambda r, e, fs: float(np.sum(np.square(r)) / np.sum(np.square(e))))
    METRICS["si_sdr"] = dataclasses.replace(METRICS["si_sdr"], prepare=None,
                                            fn=lambda r, e, fs: 42.0)
    sc = TargetScorer(ref, 8000, ["fwsegsnr", "si_sdr", "tp_ratio"])
    for gain in (1.0, 2.0, 4.0):
        got = sc.score(gain * ref)
        assert got["si_sdr"] == 42.0
        assert got["tp_ratio"] == pytest.approx(1.0 / gain ** 2)
    assert calls == {"prepare": 1, "score": 3}
    with pytest.raises(ValueError, match="prepare of metric 'tp_bad'"):
        register_metric("tp_bad", description="x", prepare=3)
    with pytest.raises(ValueError, match="unknown metric 'nope'"):
        TargetScorer(ref, 8000, ["nope"])


def test_plugin_file_registers_method_and_metric_once(tmp_path, clean_registries):
    path = str(_plugin(tmp_path))
    plugins.import_plugins([path])
    plugins.import_plugins([path])             # idempotent: no "registered twice"
    m = METHODS["tp_method"]
    assert (m.label, m.plane, m.defaults) == ("Test method", "sphere", {"gain": 1.0})
    assert method_colour("tp_method") not in [c for n, c in METHOD_COLOURS.items()
                                              if n != "tp_method"]
    assert METRICS["tp_metric"].column("das") == "das_tp_metric"
    assert METRICS["tp_metric"].fn(None, np.ones(4), 16000) == 1.0


def test_module_name_plugin(tmp_path, monkeypatch, clean_registries):
    _plugin(tmp_path, "tp_module_plugin.py")
    monkeypatch.syspath_prepend(str(tmp_path))
    plugins.import_plugins(["tp_module_plugin"])
    assert "tp_method" in METHODS and "tp_metric" in METRICS


@pytest.mark.parametrize("body, cause", [
    ("import numpy\nraise RuntimeError('boom')\n", "RuntimeError: boom"),
    ("def broken(:\n", "SyntaxError"),
])
def test_failing_plugin_is_one_line_and_registers_nothing(tmp_path, clean_registries,
                                                          body, cause):
    path = _plugin(tmp_path, body=PLUGIN + body)
    with pytest.raises(ScenarioError) as e:
        plugins.import_plugins([str(path)], source="s.yaml")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("s.yaml: plugins: plugin ") and cause in msg
    assert str(path) in msg
    assert "tp_method" not in METHODS and "tp_metric" not in METRICS


def test_duplicate_names_refused(tmp_path, clean_registries):
    with pytest.raises(ScenarioError, match=r"failed to import: ValueError: beamformer "
                       r"method 'das' is registered twice"):
        plugins.import_plugins([str(_plugin(tmp_path, method="das"))])
    assert "tp_metric" not in METRICS          # rolled back with the failed method
    with pytest.raises(ScenarioError, match="metric 'si_sdr' is registered twice"):
        plugins.import_plugins([str(_plugin(tmp_path, "b.py", metric="si_sdr"))])
    with pytest.raises(ScenarioError, match="no such file"):
        plugins.import_plugins([str(tmp_path / "missing.py")])
    with pytest.raises(ScenarioError, match="ModuleNotFoundError"):
        plugins.import_plugins(["no_such_module_xyz"])


def test_register_keywords_checked(clean_registries):
    def fn(head, freqs_hz, look, *, transfer):
        return None

    with pytest.raises(ValueError, match="plane must be one of"):
        register("tp_x", plane="ring")
    with pytest.raises(ValueError, match="already the colour of 'das'"):
        register("tp_x", colour="tab:green")(fn)
    with pytest.raises(ValueError, match="already the colour of 'input'"):
        register("tp_x", colour="0.6")(fn)
    with pytest.raises(ValueError, match="identifier"):
        register("tp x")
    with pytest.raises(ValueError, match="registered twice"):
        register_metric("asr", description="x")(fn)
    with pytest.raises(ValueError, match="columns <channel>_db of metric 'fwsegsnr'"):
        register_metric("tp_y", description="x", suffix="db")(fn)


def test_method_code_hash_follows_the_plugin_source(tmp_path, clean_registries):
    path = _plugin(tmp_path)
    plugins.import_plugins([str(path)])
    before = method_code_hash("tp_method")
    assert before == method_code_hash("tp_method") != method_code_hash("das")
    path.write_text(path.read_text() + "\n# changed\n")
    assert method_code_hash("tp_method") != before


def test_scenario_plugins_resolved_against_the_scenario(tmp_path, clean_registries):
    (tmp_path / "sub").mkdir()
    _plugin(tmp_path / "sub")
    yaml_text = textwrap.dedent("""
        name: p
        room: {dimensions_m: [5, 4, 3], t60_s: 0.3}
        head: {position_m: [2.5, 2, 1.5]}
        plugins: [sub/plug.py]
        study: {target_azimuths_deg: [90], interferer_azimuths_deg: [45],
                interferer_theta_deg: [90]}
        beamformer: {methods: [das, tp_method]}
        metrics: [fwsegsnr, tp_metric]
    """)
    (tmp_path / "s.yaml").write_text(yaml_text)
    sc = load_scenario(tmp_path / "s.yaml")
    assert sc.plugins == (str((tmp_path / "sub" / "plug.py").resolve()),)
    assert sc.beamformer.names == ("das", "tp_method") and "tp_metric" in sc.metrics


def test_scenario_unknown_names_and_bad_plugins_are_one_line(tmp_path, clean_registries):
    base = {"name": "p", "room": {"dimensions_m": [5, 4, 3], "t60_s": 0.3},
            "head": {"position_m": [2.5, 2, 1.5]},
            "study": {"target_azimuths_deg": [90], "interferer_azimuths_deg": [45],
                      "interferer_theta_deg": [90]}}
    with pytest.raises(ScenarioError, match=r"^s: metrics\[0\]: unknown metric 'nope'"):
        parse_scenario({**base, "metrics": ["nope"]}, source="s")
    with pytest.raises(ScenarioError, match="unknown beamformer method 'tp_method'"):
        parse_scenario({**base, "beamformer": {"methods": ["tp_method"]}}, source="s")
    with pytest.raises(ScenarioError) as e:
        parse_scenario({**base, "plugins": ["missing.py"], "beamformer": {
            "methods": ["tp_method"]}}, base_dir=tmp_path, source="s")
    assert str(e.value).count("\n") == 0 and "s: plugins: plugin " in str(e.value)
    with pytest.raises(ScenarioError, match="plugins: must be a list of plugin files"):
        parse_scenario({**base, "plugins": "x.py"}, source="s")


# --- the example plugin, end to end through the study's command line -------------------

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "plugin_study.yaml"


def _sim_run(scenario, out, cache):
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "sim.run", str(scenario), "--quick",
                           "--out", str(out), "--cache", str(cache), "--no-progress"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_example_plugin_runs_through_sim_run_and_equals_das(tmp_path):
    r = _sim_run(EXAMPLE, tmp_path / "out", tmp_path / "cache")
    assert r.returncode == 0, r.stderr
    scenes = pd.read_csv(tmp_path / "out" / "results.csv")
    summary = pd.read_csv(tmp_path / "out" / "fwsegsnr.csv")
    for suffix in ("db", "si_sdr_db", "level_db"):
        for table in (scenes, summary):
            # the plugin's delay-and-sum is the built-in one written again: same scores
            np.testing.assert_allclose(table[f"plugin_das_{suffix}"], table[f"das_{suffix}"],
                                       rtol=0, atol=1e-6)
    assert np.all(np.isfinite(scenes["input_level_db"]))
    text = (tmp_path / "out" / "metrics.md").read_text()
    assert "Level / dB" in text and "Delay-and-sum (plugin)" in text


@pytest.mark.slow
def test_example_plugin_in_a_moving_scene(tmp_path):
    # the example plugin in the moving-head study (one scene of a yaw sweep, both
    # steering modes): the plugin's columns in fwsegsnr.csv, equal to das's
    scenario = {
        "name": "plugin_turning", "fs": 16000, "seed": 2017,
        "plugins": [str(EXAMPLE.parent / "plugin_das.py")],
        "room": {"dimensions_m": [6.0, 5.0, 3.0], "t60_s": 0.4},
        "head": {"position_m": [2.8, 2.2, 1.2]},
        "speech": {"quick_duration_s": 3.0},
        "study": {"target_azimuths_deg": [120.0], "interferer_azimuths_deg": [45.0],
                  "interferer_theta_deg": [90.0]},
        "beamformer": {"methods": ["das", "plugin_das"]},
        "metrics": ["fwsegsnr", "si_sdr", "level"],
        "motion": {"head": {"yaw_deg": {"times_s": [0.5, 2.5], "values_deg": [0.0, 60.0],
                                        "interpolation": "smooth"}},
                   "steering": ["fixed", "bank"]}}
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(scenario))
    r = _sim_run(tmp_path / "s.yaml", tmp_path / "out", tmp_path / "cache")
    assert r.returncode == 0, r.stderr
    table = pd.read_csv(tmp_path / "out" / "fwsegsnr.csv")
    assert sorted(table.steering) == ["bank", "fixed", "static"]   # static: still head
    for suffix in ("db", "si_sdr_db", "level_db"):
        np.testing.assert_allclose(table[f"plugin_das_{suffix}"], table[f"das_{suffix}"],
                                   rtol=0, atol=1e-6)


def test_example_plugin_weights_and_level(clean_registries):
    plugins.import_plugins([str(EXAMPLE.parent / "plugin_das.py")])
    head = default_head()
    freqs, look = fir_freqs(256, 16000)[1:], Directions.from_degrees(60, 90)
    np.testing.assert_allclose(design_weights("plugin_das", head, freqs, look),
                               design_weights("das", head, freqs, look), rtol=1e-12, atol=0)
    # a full-scale sine has mean power 1/2: -3.0103 dB
    t = np.arange(16000) / 16000
    assert METRICS["level"].fn(None, np.sin(2 * np.pi * 1000 * t), 16000) == \
        pytest.approx(10 * np.log10(0.5), abs=1e-9)
    assert METRICS["level"].fn(None, np.zeros(8), 16000) == -np.inf


def _broken_copy(tmp_path, old, new, extra=None):
    text = EXAMPLE.read_text().replace(old, new)
    assert text != EXAMPLE.read_text()
    (tmp_path / "s.yaml").write_text(text)
    if extra:
        (tmp_path / extra[0]).write_text(extra[1])
    return tmp_path / "s.yaml"


@pytest.mark.parametrize("old, new, extra, expected", [
    ("plugins: [plugin_das.py]", "plugins: [missing.py]", None,
     "plugins: plugin '.*missing.py' failed to import: FileNotFoundError"),
    ("plugins: [plugin_das.py]", "plugins: [dup.py]",
     ("dup.py", "from sim.metrics import register_metric\n"
                "register_metric('stoi', description='x')(lambda r, e, fs: 0.0)\n"),
     "metric 'stoi' is registered twice"),
    ("methods: [das, plugin_das]", "methods: [das, plugin_dass]", None,
     r"beamformer.methods\[1\]: unknown beamformer method 'plugin_dass'"),
    ("metrics: [fwsegsnr, si_sdr, level]", "metrics: [fwsegsnr, levl]", None,
     r"metrics\[1\]: unknown metric 'levl'"),
])
def test_plugin_problems_are_one_line_exit_2_before_any_work(tmp_path, old, new, extra,
                                                             expected):
    scenario = _broken_copy(tmp_path, old, new, extra)
    if "missing" not in new and "dup" not in new:           # keep the real plugin path
        scenario.write_text(scenario.read_text().replace(
            "plugins: [plugin_das.py]", f"plugins: [{EXAMPLE.parent / 'plugin_das.py'}]"))
    r = _sim_run(scenario, tmp_path / "out", tmp_path / "cache")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and re.search(expected, lines[0]), r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "out").exists()


def test_cached_design_refreshed_when_the_plugin_code_changes(tmp_path, clean_registries):
    from sim.cache import Cache
    from sim.evaluate.designs import design_cached

    path = _plugin(tmp_path)
    plugins.import_plugins([str(path)])
    cache, head, look = Cache(tmp_path / "cache"), default_head(), Directions.from_degrees(90, 90)
    design_cached(head, look, "tp_method", fs=16000, length=64, cache=cache)
    design_cached(head, look, "tp_method", fs=16000, length=64, cache=cache)
    assert (cache.stats.hits, cache.stats.misses) == (1, 1)
    path.write_text(path.read_text() + "\n# an edit of the method's own module\n")
    design_cached(head, look, "tp_method", fs=16000, length=64, cache=cache)
    assert cache.stats.misses == 2


# --- localisers ---------------------------------------------------------------------

def test_builtin_localisers_registered_through_register_localizer():
    from sim.localize import LOCALIZERS, estimate_doa

    assert list(LOCALIZERS)[:4] == ["srp_phat", "music", "srp_phat_freefield",
                                    "music_freefield"]
    for name in list(LOCALIZERS)[:4]:
        assert LOCALIZERS[name].fn.__module__ == "sim.localize.estimate"
        assert LOCALIZERS[name].frames is not None
    assert callable(estimate_doa)


def test_register_localizer_checks(clean_registries):
    from sim.localize import register_localizer

    def fn(signals, fs, head, n_sources, grid, band_hz):
        return grid[:n_sources]

    with pytest.raises(ValueError, match="registered twice"):
        register_localizer("srp_phat", description="x")(fn)
    with pytest.raises(ValueError, match="identifier"):
        register_localizer("my loc", description="x")
    with pytest.raises(ValueError, match="already the colour of 'srp_phat'"):
        register_localizer("tp_loc", description="x", colour="darkred")(fn)
    with pytest.raises(ValueError, match="needs a description"):
        register_localizer("tp_loc", description="")


def test_a_plugin_localiser_runs_framewise_and_voted(clean_registries):
    """A registered function is all a localiser needs: estimate_doa_frames calls it per
    frame (the frames and times of the built-ins' convention), estimate_doa per vote."""
    from sim.localize import LOCALIZERS, estimate_doa, estimate_doa_frames, register_localizer

    calls = []

    @register_localizer("tp_first", description="the first grid directions")
    def first(signals, fs, head, n_sources, grid, band_hz):
        calls.append(signals.shape)
        return grid[np.arange(n_sources)]

    head = default_head()
    grid = Directions.from_degrees([10.0, 20.0, 30.0], [90.0, 90.0, 90.0])
    x = np.random.default_rng(3).standard_normal((head.n_mics, 16000))
    est = estimate_doa_frames(x, 16000, head, 2, "tp_first", grid, frame_s=0.5, hop_s=0.25)
    assert calls == [(head.n_mics, 8000)] * 3                   # frames at 0, 0.25, 0.5 s
    np.testing.assert_allclose(est.times_s, [0.25, 0.5, 0.75])
    assert all(d.n == 2 for d in est.directions) and np.isnan(est.power).all()
    d = estimate_doa(x, 16000, head, 1, "tp_first", grid, vote_frame_s=0.25)
    np.testing.assert_allclose(d.azimuth_deg, [10.0], atol=1e-6)   # every vote alike
    assert LOCALIZERS["tp_first"].colour == "darkgreen"            # the first spare colour

    @register_localizer("tp_bad", description="returns too few")
    def bad(signals, fs, head, n_sources, grid, band_hz):
        return grid[:1]
    with pytest.raises(RuntimeError, match="localiser 'tp_bad' returned"):
        estimate_doa_frames(x, 16000, head, 2, "tp_bad", grid, frame_s=0.5, hop_s=0.5)


EXAMPLE_TASKS = Path(__file__).resolve().parents[1] / "examples" / "plugin_tasks.yaml"


def test_example_plugin_localiser_in_the_tasks_runner(tmp_path, clean_registries):
    """examples/plugin_localizer.py through ``python -m sim.localize tasks``: its rows
    beside srp_phat's in every table (task 1 on 1.5 s: 6 hits, median error measured
    2.5 deg, on the 5-deg grid)."""
    from sim.localize.__main__ import main as localize_main

    d = yaml.safe_load(EXAMPLE_TASKS.read_text())
    d["plugins"] = [str(EXAMPLE_TASKS.parent / "plugin_localizer.py")]
    d["localization"]["duration_s"] = 1.5
    p = tmp_path / "tasks.yaml"
    p.write_text(yaml.safe_dump(d))
    out = tmp_path / "out"
    assert localize_main(["tasks", str(p), "--task", "1", "--out", str(out)]) == 0
    table = pd.read_csv(out / "table.csv")
    assert list(table.method) == ["srp_phat", "steered_power"]
    doa = pd.read_csv(out / "task1" / "doa.csv")
    assert set(doa.method) == {"srp_phat", "steered_power"}
    hits = doa[(doa.method == "steered_power") & (doa.detection == "hit")]
    assert len(hits) >= 4 and hits.error_deg.median() < 5.0, hits.error_deg
    trk = pd.read_csv(out / "task1" / "tracking.csv")
    assert set(trk.method) == {"srp_phat", "steered_power"}


def test_example_plugin_localiser_steers_the_estimated_study(tmp_path, clean_registries):
    """``study.look_method: steered_power`` (the example plugin) steers
    ``study.looks: estimated`` as srp_phat does: one row per scene in the DOA table
    with method steered_power, the target found within about a grid step (measured
    4.8 deg; 64-ms votes, each weighing 1)."""
    from sim.evaluate.looks import estimated_looks
    from sim.evaluate.plan import dry_signals
    from sim.study import engine

    d = yaml.safe_load((Path(__file__).resolve().parents[1] / "scenarios" /
                        "two_speaker_estimated.yaml").read_text())
    d["plugins"] = [str(EXAMPLE_TASKS.parent / "plugin_localizer.py")]
    d["speech"]["quick_duration_s"] = 1.5
    d["study"].update({"target_azimuths_deg": [90], "interferer_azimuths_deg": [165],
                       "interferer_theta_deg": [90.0], "look_duration_s": 1.5,
                       "look_method": "steered_power"})
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(d))
    sc = load_scenario(p)
    setup = engine.study_setup(sc, True, tmp_path / "c", 1, None, None)
    looks, doa = estimated_looks(setup.plan, setup.head, engine.study_rirs(setup),
                                 dry_signals(setup.plan), sc.study, 5.0)
    assert list(doa.method) == ["steered_power"]
    assert (doa.error_deg < 7.5).all(), doa.error_deg


def test_run_list_shows_every_registry_and_the_scenarios_plugins(capsys, clean_registries):
    from sim.run import main as run_main

    assert run_main(["--list"]) == 0
    out = capsys.readouterr().out
    for head in ("beamformer methods", "metrics (metrics):", "localisers (", "room engines"):
        assert head in out
    assert "plugin_das" not in out and "  hybrid (reflections, diffuse tail, image order 3)" \
        in out
    example = Path(__file__).resolve().parents[1] / "examples" / "plugin_study.yaml"
    assert run_main(["--list", str(example)]) == 0
    out = capsys.readouterr().out
    assert "  plugin_das (fixed): delay-and-sum from the example plugin" in out
    assert "  level (Level, dB): output level, dB re full scale" in out
    assert "  metrics: fwsegsnr, si_sdr, level; room engine: hybrid" in out
