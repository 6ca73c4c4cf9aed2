"""Plugins and the registries they extend: a plugin file registers a method and a metric
with the package's own decorators; failures are one line and leave nothing behind."""

import textwrap

import numpy as np
import pytest

from beamforming.colours import LABELS, METHOD_COLOURS, method_colour
from beamforming.registry import METHODS, method_code_hash, register
from sim import plugins
from sim.metrics import METRICS, fwsegsnr, register_metric, si_sdr
from sim.scenario import ScenarioError, load_scenario, parse_scenario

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


@pytest.fixture
def clean_registries():
    """Restore the registries (and the record of imported plugins) after the test."""
    methods, metrics, imported = dict(METHODS), dict(METRICS), dict(plugins._IMPORTED)
    yield
    for reg, saved in ((METHODS, methods), (METRICS, metrics), (plugins._IMPORTED, imported)):
        reg.clear()
        reg.update(saved)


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
