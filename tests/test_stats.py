"""sim.stats: the intervals cover what they claim (seeded simulations) and agree with
independent formulas; the study's interval tables, claims and reference option."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy import stats

from sim.evaluate.scorer import early_response, response_measures
from sim.evaluate.tables import gains_table, pooled_interval, summary_table
from sim.stats import (
    Interval,
    cluster_interval,
    equivalent,
    holds_mean_probability,
    intervals_agree,
    mean_interval,
    p_text,
    proportion_interval,
)
from sim.study.claims import claims


def test_mean_interval_is_the_t_interval_and_covers_95_percent():
    x = np.array([1.0, 2.0, 4.0])
    iv = mean_interval(x)
    # t_{0.975, 2} = 4.302653 (tables), sem = s / sqrt(3)
    half = 4.302653 * np.std(x, ddof=1) / np.sqrt(3)
    assert iv.estimate == pytest.approx(7 / 3)
    assert iv.half_width == pytest.approx(half, rel=1e-6)
    rng = np.random.default_rng(1)
    draws = rng.normal(5.0, 0.2, (4000, 3))
    cover = np.mean([(lambda i: i.low <= 5.0 <= i.high)(mean_interval(d)) for d in draws])
    assert 0.94 <= cover <= 0.96          # measured 0.951
    assert np.isnan(mean_interval([1.0]).half_width)


@pytest.mark.slow
def test_two_runs_agree_within_combined_intervals_about_95_percent():
    rng = np.random.default_rng(2)
    ok = [intervals_agree(mean_interval(rng.normal(0, 1, 3)), mean_interval(rng.normal(0, 1, 3)))
          for _ in range(4000)]
    # the root sum of squares of two t half-widths (2 degrees of freedom each) is
    # conservative against the difference's own Welch interval: measured 0.987
    assert 0.97 <= np.mean(ok) <= 0.995


def _held_share(rng, n_runs, n, width_factor, trials):
    """Share of (trial, run) in which run i's t interval over n normal repetitions,
    its half-width times width_factor, holds the mean of the other runs' means."""
    x = rng.normal(0.0, 1.0, (trials, n_runs, n))
    means = x.mean(axis=2)
    half = width_factor * stats.t.ppf(0.975, n - 1) * x.std(axis=2, ddof=1) / np.sqrt(n)
    others = (means.sum(axis=1, keepdims=True) - means) / (n_runs - 1)
    return float(np.mean(np.abs(means - others) <= half))


def test_holds_mean_probability_is_what_a_simulation_of_runs_gives():
    # the figures the calibration check (tools/calibration.py) and sim/stats.py quote
    assert holds_mean_probability(3, 7) == pytest.approx(0.9435, abs=5e-4)
    assert holds_mean_probability(3, 7, 0.5) == pytest.approx(0.8182, abs=5e-4)
    assert holds_mean_probability(3, 1) == pytest.approx(0.9068, abs=5e-4)
    assert holds_mean_probability(10 ** 6, 1) == pytest.approx(0.8342, abs=5e-4)
    assert holds_mean_probability(3, np.inf) == pytest.approx(0.95, abs=1e-12)
    rng = np.random.default_rng(27)
    # eight runs of three repetitions, 20 000 trials (160 000 run-rows): the binomial
    # standard error is 0.0006 at 0.94 and 0.001 at 0.82
    assert _held_share(rng, 8, 3, 1.0, 20000) == pytest.approx(0.9435, abs=0.005)
    assert _held_share(rng, 8, 3, 0.5, 20000) == pytest.approx(0.8182, abs=0.006)
    assert _held_share(rng, 2, 3, 1.0, 40000) == pytest.approx(0.9068, abs=0.005)
    with pytest.raises(ValueError, match="n >= 2"):
        holds_mean_probability(1)


def test_combined_interval_check_barely_tells_calibrated_from_too_narrow():
    rng = np.random.default_rng(3)
    t = stats.t.ppf(0.975, 2)
    a, b = rng.normal(size=(2, 200000, 3))
    diff = np.abs(a.mean(axis=1) - b.mean(axis=1))
    agree = {f: float(np.mean(diff <= f * t * np.hypot(a.std(axis=1, ddof=1),
                                                     b.std(axis=1, ddof=1)) / np.sqrt(3)))
             for f in (1.0, 1 / 1.5, 0.5)}
    # the figures of sim.stats.intervals_agree's docstring: 98.8, 95.5, 90.3 %
    assert agree[1.0] == pytest.approx(0.988, abs=0.003)
    assert agree[1 / 1.5] == pytest.approx(0.955, abs=0.003)
    assert agree[0.5] == pytest.approx(0.903, abs=0.003)


def test_wilson_interval_matches_the_closed_form():
    k, n, z = 17, 40, 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    iv = proportion_interval(k, n)
    assert iv.estimate == p
    assert (iv.low, iv.high) == pytest.approx((centre - half, centre + half), rel=1e-9)


def test_tost_is_the_90_percent_interval_inside_the_margin():
    rng = np.random.default_rng(4)
    for _ in range(200):
        x = rng.normal(rng.uniform(-0.6, 0.6), 0.1, 3)
        iv = mean_interval(x, confidence=0.90)
        inside = -0.5 < iv.low and iv.high < 0.5
        assert equivalent(x, 0.5)[0] == inside


def _scenes(gains_by_rep):
    """Scenes of two rows (theta 90, az 0 and 90), two interferer positions each, with
    rlsfi_1d / rlsfi_2d gains over the input given per repetition."""
    rows = []
    for r, (g1, g2) in enumerate(gains_by_rep):
        for az in (0.0, 90.0):
            for theta in (90.0, 73.3):
                for k, ia in enumerate((15.0, 45.0)):
                    base = 6.0 + k
                    rows.append({"repetition": r, "theta_int_deg": theta,
                                 "target_azimuth_deg": az, "interferer_azimuth_deg": ia,
                                 "input_db": base, "rlsfi_1d_db": base + g1 - (theta < 90),
                                 "rlsfi_2d_db": base + g2})
    return pd.DataFrame(rows)


def test_gains_table_intervals_are_over_the_repetitions():
    sc = _scenes([(2.0, 4.0), (2.2, 4.1), (1.9, 3.8)])
    g = gains_table(sc, ["rlsfi_1d", "rlsfi_2d"])
    assert list(g.columns) == ["theta_int_deg", "target_azimuth_deg", "method", "gain_db",
                               "ci95_low_db", "ci95_high_db", "n_repetitions"]
    row = g[(g.theta_int_deg == 90) & (g.target_azimuth_deg == 0) & (g.method == "rlsfi_2d")]
    want = mean_interval([4.0, 4.1, 3.8])
    assert row.gain_db.item() == pytest.approx(want.estimate)
    assert (row.ci95_low_db.item(), row.ci95_high_db.item()) == pytest.approx((want.low, want.high))
    s = summary_table(sc)
    assert s.attrs["repetitions"] == 3 and "rlsfi_2d_ci95_low_db" in s
    sub = sc[sc.theta_int_deg == 90]
    assert pooled_interval(sub, sub.rlsfi_2d_db - sub.input_db).estimate == pytest.approx(3.9667,
                                                                                          abs=1e-4)


def test_claims_decided_with_intervals_and_tost():
    ok = claims(summary_table(_scenes([(2.0, 4.0), (2.2, 4.1), (1.9, 3.8)])),
                scenes=_scenes([(2.0, 4.0), (2.2, 4.1), (1.9, 3.8)]))
    assert [c["reproduced"] for c in ok] == [True, True, True]
    assert "TOST" in ok[2]["evidence"]
    # the 2-D change is exactly 0 in every repetition: no spread, TOST p = 0 -> "< 0.001"
    assert "p < 0.001" in ok[2]["evidence"] and "p = 0.0" not in ok[2]["evidence"]
    # with spread: the p value of the two one-sided t tests, two significant digits
    x = np.array([0.21, 0.05, 0.33])
    p = equivalent(x, 0.5)[1]
    assert p == pytest.approx(0.0323, abs=1e-4)        # scipy ttest_1samp, measured 0.03232
    spread = _scenes([(2.0, 4.0), (2.2, 4.1), (1.9, 3.8)])
    spread.loc[spread.theta_int_deg < 90, "rlsfi_2d_db"] += np.repeat(x, 4)
    ev = claims(summary_table(spread), scenes=spread)[2]["evidence"]
    assert "p = 0.032;" in ev


def test_one_repetition_makes_no_interval_claim():
    one = _scenes([(2.0, 4.0)])
    cl = claims(summary_table(one), scenes=one)
    text = " ".join(c["evidence"] for c in cl)
    assert "interval above 0" not in text and "at 95 %" not in text and "TOST" not in text
    assert "interval below 0" not in text and "criterion: the estimate below 0" in text
    assert "one repetition" in cl[0]["evidence"] and "one repetition" in cl[1]["evidence"]
    assert "cannot be tested with one repetition" in cl[2]["evidence"]
    assert cl[0]["reproduced"] is True            # the estimates still decide the claim


def test_p_values_are_never_printed_as_zero():
    assert p_text(0.0004) == "p < 0.001" and p_text(0.0) == "p < 0.001"
    assert p_text(0.04) == "p = 0.04" and p_text(0.0012) == "p = 0.0012"
    assert p_text(0.123) == "p = 0.12" and p_text(0.999) == "p > 0.99"
    assert p_text(float("nan")) == "p = n/a"


def test_early_response_and_measures():
    fs = 16000
    h = np.zeros(4000)
    h[100], h[100 + 1600] = 1.0, 0.5            # direct sound, a reflection 100 ms later
    e = early_response(h, fs, 0.05)
    assert e[100] == 1.0 and not e[101:].any()
    drr, c50 = response_measures(h, fs)
    assert drr == pytest.approx(10 * np.log10(1 / 0.25)) and c50 == pytest.approx(drr)
    h[100 + 320] = 0.5                          # a reflection inside 50 ms: C50 only
    drr2, c50b = response_measures(h, fs)
    assert drr2 == pytest.approx(10 * np.log10(1 / 0.5))
    assert c50b == pytest.approx(10 * np.log10(1.25 / 0.25))


def test_interval_text():
    assert Interval(7.123, 7.0, 7.2, 3).text() == "7.12 ± 0.10"
    assert Interval(1.0, np.nan, np.nan, 1).text(sign=True) == "+1.00"


def test_direct_reference_counts_the_reverberation(tmp_path):
    """``reference: direct`` scores late reverberation as distortion: the input drops
    (measured 1.9..2.1 dB), the 1-D output, whose DRR is ~13 dB below the microphone's,
    loses most of its gain (measured 0.5..1.1 dB lost), the 2-D output keeps it
    (measured +0.07..+0.37 dB). Frontal target, 4 scenes, 4 s of speech."""
    from sim.scenario import load_scenario
    from sim.study import run_study

    sc = load_scenario("scenarios/two_speaker.yaml")
    # the figures above were measured with slt / rms and their seeded 4 s: keep them
    # (the voice pool draws other speech; with it the input drops 1.41..1.55 dB)
    sc = sc.model_copy(update={"speech": sc.speech.model_copy(update={"voices": []})})

    def keep(s):
        return s.target_azimuth_deg == 90 and s.interferer_azimuth_deg in (45.0, 135.0)

    got = {}
    for ref in ("image", "direct"):
        s = sc.model_copy(update={"study": sc.study.model_copy(
            update={"repetitions": 1, "reference": ref})})
        got[ref] = run_study(s, progress=False, scene_filter=keep, duration_s=4.0,
                             cache=tmp_path, workers=1).scenes
    a, b = got["image"], got["direct"]
    assert ((a.input_db - b.input_db) > 1.5).all()
    g = {k: (v.rlsfi_1d_db - v.input_db, v.rlsfi_2d_db - v.input_db) for k, v in got.items()}
    assert ((g["image"][0] - g["direct"][0]) > 0.3).all()
    assert ((g["direct"][1] - g["image"][1]) > -0.1).all()
    # the same target responses: DRR / C50 do not depend on the reference
    assert np.array_equal(a.rlsfi_1d_drr_db, b.rlsfi_1d_drr_db)


def test_repetitions_seeds_and_refusals():
    from sim.evaluate.plan import repetition_plan, run_plan, study_plan
    from sim.scenario import ScenarioError, load_scenario, parse_scenario

    sc = load_scenario("scenarios/two_speaker.yaml")
    plan = study_plan(sc)
    assert plan.repetitions == 3 and plan.reference == "image"
    seeds = [repetition_plan(plan, r) for r in range(3)]
    assert seeds[0].seed == sc.seed and seeds[0].speech_seeds == plan.speech_seeds
    assert len({p.seed for p in seeds}) == 3
    assert len({p.speech_seeds["target"] for p in seeds}) == 3
    # an engine that runs one repetition (the moving-head study) refuses more
    with pytest.raises(NotImplementedError, match="study.repetitions"):
        run_plan(sc)
    text = open("scenarios/two_speaker.yaml").read()
    for old, bad in (("repetitions: 3", "repetitions: 0"), ("reference: image", "reference: late")):
        with pytest.raises(ScenarioError, match=bad.split(":")[0]):
            parse_scenario(yaml.safe_load(text.replace(old, bad)))


def test_fwsegsnr_figure_whiskers_are_the_tables_intervals():
    """fwsegsnr.png: the whiskers span the summary table's 95 % interval columns (the t
    interval over the repetitions), not the min..max over the interferer azimuths,
    which are drawn as separate marks; one repetition: no whiskers."""
    import matplotlib.pyplot as plt
    from matplotlib.container import BarContainer

    from sim.evaluate.tables import channels
    from sim.study.figures import fwsegsnr_figure

    methods = ["rlsfi_1d", "rlsfi_2d"]
    sc = _scenes([(2.0, 4.0), (2.2, 4.1), (1.9, 3.8)])
    sc.loc[sc.repetition == 1, "input_db"] += 0.3          # every channel with spread
    s = summary_table(sc)
    fig = fwsegsnr_figure(s, methods, "test")
    thetas = list(dict.fromkeys(s.theta_int_deg))
    assert len(fig.axes) == len(thetas)
    for ax, theta in zip(fig.axes, thetas):
        part = s[s.theta_int_deg == theta]
        bars = [c for c in ax.containers if isinstance(c, BarContainer)]
        assert len(bars) == len(channels(methods))
        for bc, ch in zip(bars, channels(methods)):
            segs = bc.errorbar.lines[2][0].get_segments()
            low = [min(sg[:, 1]) for sg in segs]
            high = [max(sg[:, 1]) for sg in segs]
            np.testing.assert_allclose(low, part[f"{ch}_ci95_low_db"], rtol=0, atol=1e-12)
            np.testing.assert_allclose(high, part[f"{ch}_ci95_high_db"], rtol=0, atol=1e-12)
            assert not np.allclose(low, part[f"{ch}_min_db"])
        labels = ax.get_legend_handles_labels()[1]
        if ax is fig.axes[0]:
            assert "lowest scene (interferer azimuth)" in labels
            assert "highest scene (interferer azimuth)" in labels
    assert "95 % t interval over 3 repetitions" in fig.texts[0].get_text()
    plt.close(fig)
    one = summary_table(sc[sc.repetition == 0])
    fig = fwsegsnr_figure(one, methods, "test")
    bars = [c for c in fig.axes[0].containers if isinstance(c, BarContainer)]
    assert all(bc.errorbar is None for bc in bars)
    assert "one repetition: no interval" in fig.texts[0].get_text()
    plt.close(fig)


# --------------------------------------------------------------- bootstrap by utterance
def _keywords(rng, n):
    """Hits (0..2) of n utterances whose two keywords fail together: an utterance is
    masked with probability 0.3 (each keyword then hit with 0.1), else each keyword is
    hit with 0.9; the accuracy is 0.3 * 0.1 + 0.7 * 0.9 = 0.66."""
    p = np.where(rng.random(n) < 0.3, 0.1, 0.9)
    return rng.binomial(2, p)


def test_cluster_interval_holds_the_ratio_shrinks_as_root_n_and_is_seeded():
    rng = np.random.default_rng(3)
    k = _keywords(rng, 3200)
    widths = []
    for n in (200, 800, 3200):
        iv = cluster_interval(k[:n], np.full(n, 2), seed=5)
        assert iv.n == n and iv.low <= iv.estimate <= iv.high
        assert iv.estimate == pytest.approx(k[:n].sum() / (2 * n))
        widths.append(iv.high - iv.low)
    # 4x the utterances, half the width (measured ratios 1.93 and 1.98)
    assert widths[0] / widths[1] == pytest.approx(2, rel=0.06)
    assert widths[1] / widths[2] == pytest.approx(2, rel=0.06)
    # the half-width is near 1.96 standard errors of the mean of k/2 over utterances
    # (measured 0.986 of it)
    se = np.std(k[:800] / 2, ddof=1) / np.sqrt(800)
    assert widths[1] / 2 == pytest.approx(1.96 * se, rel=0.04)
    assert cluster_interval(k[:50], np.full(50, 2), seed=1) == \
        cluster_interval(k[:50], np.full(50, 2), seed=1)
    same = cluster_interval([2, 2, 2], [2, 2, 2], seed=0)
    assert (same.low, same.high) == (1.0, 1.0)
    assert np.isnan(cluster_interval([1], [2], seed=0).low)
    with pytest.raises(ValueError, match="one positive count"):
        cluster_interval([1, 2], [2, 0], seed=0)


def test_cluster_interval_covers_95_percent_of_correlated_keywords_where_wilson_does_not():
    # 400 seeded experiments of 60 utterances; measured coverage: bootstrap 0.960 here
    # (0.935 and 0.963 with 24 and 200 utterances), Wilson over the 2 n keywords 0.905
    # (0.868, 0.918: its trials are not independent). Binomial error of 400 experiments
    # at 0.95: +-0.022.
    rng = np.random.default_rng(11)
    truth, n, runs = 0.66, 60, 400
    boot = wilson = 0
    for m in range(runs):
        k = _keywords(rng, n)
        iv = cluster_interval(k, np.full(n, 2), seed=m)
        boot += iv.low <= truth <= iv.high
        w = proportion_interval(int(k.sum()), 2 * n)
        wilson += w.low <= truth <= w.high
    assert 0.925 <= boot / runs <= 0.975
    assert wilson / runs <= boot / runs - 0.04


def test_paired_cluster_interval_of_differences():
    # two signals on the same utterances: b is a's hits plus a gain on a random quarter;
    # the paired interval (differences per utterance) is far narrower than the
    # unpaired sum of the two intervals' half-widths and covers the true gain
    rng = np.random.default_rng(4)
    n, runs, cover = 200, 200, 0
    # a quarter of the utterances with a < 2 gain one of their 2 keywords
    truth = 0.25 * (1 - 0.3 * 0.1 ** 2 - 0.7 * 0.9 ** 2) / 2
    for m in range(runs):
        a = _keywords(rng, n)
        b = np.minimum(a + (rng.random(n) < 0.25), 2)
        d = cluster_interval(b - a, np.full(n, 2), seed=m)
        cover += d.low <= truth <= d.high
        assert d.estimate == pytest.approx((b - a).mean() / 2)
    ia = cluster_interval(a, np.full(n, 2), seed=0)
    ib = cluster_interval(b, np.full(n, 2), seed=0)
    # measured: 0.27 of the unpaired width; coverage 0.94 of 200 (binomial error +-0.03)
    assert d.half_width < 0.35 * np.hypot(ia.half_width, ib.half_width)
    assert 0.91 <= cover / runs <= 0.98
