"""sim.study.heads: the head comparison is computed from the runs' tables."""

import numpy as np
import pandas as pd
import pytest

from sim.study.heads import (
    HEAD_SCENARIOS,
    STUDY_GAIN_TOLERANCE_DB,
    comparison_markdown,
    comparison_table,
    gains,
    main,
    paper_figures,
)
from sim.study.tables import PAPER_AZIMUTHS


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


def _figs(g2_90):
    s = _summary(g2=(g2_90, g2_90))
    out = dict(gains(s), di2d_above11_pct=92.0, di2d_min_db=9.7, di2d_max_db=11.6,
               di1d_below0_pct=100.0, di1d_min_db=-21.7, di1d_min_hz=1922.0,
               margin_2d_1d_min_db=float((s.rlsfi_2d_db - s.rlsfi_1d_db).min()), head="h")
    out["claim_0"] = ("a claim", True)
    return out


def test_table_and_markdown_come_from_the_figures():
    p = paper_figures()
    figs = {"ears": _figs(p["g2d_90"] + STUDY_GAIN_TOLERANCE_DB / 2), "nao_like": _figs(4.0)}
    tab = comparison_table(figs).set_index("key")
    assert tab.loc["g2d_90", "ears"] == pytest.approx(p["g2d_90"] + 0.25)
    assert tab.loc["d1d", "study"] == pytest.approx(p["d1d"])
    assert np.isnan(tab.loc["di2d_above11_pct", "study"])
    md = comparison_markdown(figs, quick=True)
    row = next(line for line in md.splitlines() if line.startswith("| 2-D gain level at theta_int 90"))
    assert "| yes (+7.64 dB) | **no** (+4.00 dB) |" in row
    assert "| a claim | yes | yes |" in md and "--quick" in md
    assert set(HEAD_SCENARIOS) == {"ears", "nao_like"}


def test_cli_bad_workers_is_one_line(capsys, tmp_path):
    assert main(["--workers", "0", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--workers" in err[0]
