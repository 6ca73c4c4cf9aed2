"""sim.study.heads: the head comparison is computed from the runs' tables."""

import numpy as np
import pandas as pd
import pytest

from sim.evaluate.tables import PAPER_AZIMUTHS
from sim.stats import mean_interval
from sim.study.heads import (
    HEAD_SCENARIOS,
    STUDY_GAIN_TOLERANCE_DB,
    comparison_markdown,
    comparison_table,
    gain_intervals,
    gains,
    main,
    paper_figures,
)


def _summary(g1=(2.0, 1.0), g2=(4.0, 4.2), base=7.0) -> pd.DataFrame:
    """A summary with constant gains per interferer elevation (90, 73.3 deg)."""
    rows = []
    for theta, a, b in ((90.0, g1[0], g2[0]), (73.3, g1[1], g2[1])):
        for k, az in enumerate(PAPER_AZIMUTHS):
            inp = base + 0.1 * k
            rows.append({"theta_int_deg": theta, "target_azimuth_deg": az, "input_db": inp,
                         "rlsfi_1d_db": inp + a, "rlsfi_2d_db": inp + b})
    return pd.DataFrame(rows)


def test_gains_of_a_known_table():
    g = gains(_summary())
    assert g["g1d_90"] == pytest.approx(2.0) and g["g1d_73"] == pytest.approx(1.0)
    assert g["d1d"] == pytest.approx(-1.0) and g["d2d"] == pytest.approx(0.2)


def test_paper_figures_match_the_claims_quoted_values():
    """The study's gains from its bar values agree with the figures quoted in
    sim.study.claims (2.14 -> 1.11 dB, 7.39 -> 7.46 dB), computed independently."""
    p = paper_figures()
    assert round(p["g1d_90"], 2) == 2.14 and round(p["g1d_73"], 2) == 1.11
    assert round(p["g2d_90"], 2) == 7.39 and round(p["g2d_73"], 2) == 7.46
    assert round(p["d1d"], 2) == -1.03


def _scenes(g2_90, shifts=(0.0, 0.1, -0.1)):
    """Per-scene rows of three repetitions, the gains of repetition r moved by shifts[r]."""
    parts = []
    for r, d in enumerate(shifts):
        s = _summary(g1=(2.0 + d, 1.0 + 2 * d), g2=(g2_90 + 2 * d, g2_90 - d))
        parts.append(s.assign(repetition=r))
    return pd.concat(parts, ignore_index=True)


def _figs(g2_90):
    sc = _scenes(g2_90)
    s = sc.groupby(["theta_int_deg", "target_azimuth_deg"], sort=False).mean().reset_index()
    out = dict(gains(s), di2d_above11_pct=92.0, di2d_min_db=9.7, di2d_max_db=11.6,
               di1d_below0_pct=100.0, di1d_min_db=-21.7, di1d_min_hz=1922.0,
               di1d_at400_db=-1.1, wng1d_mean_db=-18.9, wng1d_bound_pct=54.0,
               wng2d_mean_db=-8.0, wng2d_bound_pct=14.0,
               margin_2d_1d_min_db=float((s.rlsfi_2d_db - s.rlsfi_1d_db).min()), head="h",
               intervals=gain_intervals(sc))
    out["claim_0"] = ("a claim", True)
    return out


def test_gain_intervals_are_t_intervals_over_the_repetitions():
    sc = _scenes(4.0)
    iv = gain_intervals(sc)
    want = mean_interval([2.0, 2.1, 1.9])                 # 1-D gain at 90 deg per repetition
    assert iv["g1d_90"].estimate == pytest.approx(want.estimate)
    assert (iv["g1d_90"].low, iv["g1d_90"].high) == pytest.approx((want.low, want.high))
    # the change is paired per repetition: (1 + 2d) - (2 + d) = -1 + d
    want = mean_interval([-1.0, -0.9, -1.1])
    assert (iv["d1d"].estimate, iv["d1d"].half_width) == pytest.approx(
        (want.estimate, want.half_width))
    # 2-D minus 1-D per row: 2 + d at 90 deg, 3 - 3d at 73.3 deg; smallest mean: 90 deg
    want = mean_interval([2.0, 2.1, 1.9])
    assert iv["margin_2d_1d_min_db"].estimate == pytest.approx(want.estimate)
    assert iv["margin_2d_1d_min_db"].half_width == pytest.approx(want.half_width)


def test_table_and_markdown_come_from_the_figures():
    p = paper_figures()
    figs = {"ears": _figs(p["g2d_90"] + STUDY_GAIN_TOLERANCE_DB / 2),
            "old_layout": _figs(4.0)}
    tab = comparison_table(figs).set_index("key")
    assert tab.loc["g2d_90", "ears"] == pytest.approx(p["g2d_90"] + 0.25)
    assert tab.loc["d1d", "study"] == pytest.approx(p["d1d"])
    assert np.isnan(tab.loc["di2d_above11_pct", "study"])
    md = comparison_markdown(figs, quick=True)
    row = next(line for line in md.splitlines() if line.startswith("| 2-D gain level at theta_int 90"))
    h = figs["ears"]["intervals"]["g2d_90"].half_width
    assert f"| yes (+7.64 ± {h:.2f} dB) | **no** (+4.00 ± {h:.2f} dB) |" in row
    assert "| a claim | yes | yes |" in md and "--quick" in md
    assert set(HEAD_SCENARIOS) == {"ears", "old_layout", "mesh_nao_like", "mesh_head_torso"}
    # the gap closed: (4.00 - 7.64) / (7.39 - 7.64) of the reference's gap
    assert tab.loc["gap_closed_pct", "old_layout"] == pytest.approx(
        100 * (4.0 - (p["g2d_90"] + 0.25)) / (p["g2d_90"] - (p["g2d_90"] + 0.25)))
    assert tab.loc["gap_closed_pct", "ears"] == 0.0
    assert tab.loc["di1d_at400_db", "study"] == 8.0
    # every fwSegSNR figure of the table carries its interval, the DI figures none
    rows = {line.split(" | ")[0][2:]: line for line in md.splitlines() if line.startswith("| ")}
    for q, k in zip(tab.quantity, tab.index):
        cells = rows[q].split(" | ")[1:3]
        assert all(("±" in c) == (k in figs["ears"]["intervals"]) for c in cells), rows[q]
    assert sum("±" in rows[q] for q in tab.quantity) == 7
    assert "95 % t interval over the 3 repetitions of each run" in md
    assert tab.loc["g2d_90", "ears_ci95_low"] == pytest.approx(
        figs["ears"]["intervals"]["g2d_90"].low)
    assert np.isnan(tab.loc["di2d_min_db", "ears_ci95_high"])


def test_compared_scenarios_differ_only_in_the_head():
    """The runs are the same study (repetitions included, so that every head's figures
    carry intervals) but for the head section and the name."""
    import yaml

    first, *rest = (yaml.safe_load(p.read_text()) for p in HEAD_SCENARIOS.values())
    for d in (first, *rest):
        d.pop("name"), d.pop("head")
    assert all(d == first for d in rest)
    assert first["study"]["repetitions"] == 3


def test_cli_bad_workers_is_one_line(capsys, tmp_path):
    assert main(["--workers", "0", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--workers" in err[0]


def test_head_figures_read_the_designs_wng_against_their_bound():
    """The WNG figures of a run: the mean over 300..5000 Hz and the share of it at the
    scenario's bound, from the design curves (here 3 of 5 frequencies of the 1-D design
    at -20 dB, none of the 2-D design's)."""
    from types import SimpleNamespace

    from sim.study.heads import head_figures
    from sim.study.result import StudyResult

    f = np.array([500.0, 1000.0, 2000.0, 3000.0, 4000.0])
    curves = pd.concat([pd.DataFrame({
        "freq_hz": f, "method": m, "look_azimuth_deg": 90.0, "look_theta_deg": 90.0,
        "wng_db": w, "di_db": di}) for m, w, di in (
            ("rlsfi_1d", [-20.0, -20.0, -19.995, -12.0, -8.0], [-2.0, -5, -9, -3, 1]),
            ("rlsfi_2d", [-19.5, -10.0, -5.0, 0.0, 2.5], [9.0, 10, 11.5, 12, 11.8]))],
        ignore_index=True)
    plan = SimpleNamespace(methods=("rlsfi_1d", "rlsfi_2d"), metrics=("fwsegsnr",),
                           method_params={"rlsfi_1d": {"wng_db": -20.0},
                                          "rlsfi_2d": {"wng_db": -20.0}})
    scenes = _scenes(4.0).assign(interferer_azimuth_deg=15.0)
    res = StudyResult(scenes=scenes, designs={}, design_curves=curves, plan=plan)
    fig = head_figures(res)
    assert fig["wng1d_mean_db"] == pytest.approx(np.mean([-20, -20, -19.995, -12, -8]))
    assert fig["wng1d_bound_pct"] == pytest.approx(60.0)
    assert fig["wng2d_bound_pct"] == 0.0 and fig["wng2d_mean_db"] == pytest.approx(-6.4)
    assert fig["di1d_at400_db"] == -2.0 and fig["di2d_max_db"] == 12.0
