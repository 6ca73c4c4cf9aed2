"""Intervals and tests of the reported figures (scipy.stats underneath).

Which interval fits which figure:

* a figure averaged over the scenes of one run (a fwSegSNR mean, a gain) varies from
  seed to seed through the speech material, the diffuse tail's realisation and every
  other random draw. A study run with ``study.repetitions = R`` gives R independent
  values of it, one per seed (:func:`sim.evaluate.plan.repetition_seed`), and the
  Student t interval of their mean (:func:`mean_interval`) holds, with probability
  0.95, the *mean of the distribution of repetition means*: the figure an endless
  number of seeds would give, whenever the per-repetition value is close to normal
  (a mean over thousands of frames and several scenes is, by the central limit
  theorem). It holds another run's mean less often, since that mean has its own
  spread: :func:`holds_mean_probability` computes it, 0.907 for another run of 3
  repetitions (0.834 in the limit of many repetitions, so 0.83-0.91 for any R), and
  0.944 for the mean of 7 other runs of 3 repetitions, 0.937 of 8 (``tools/calibration.py``
  checks this). Normality is the assumption to watch: with a voice pool the repetition
  values are a mixture over a few talker pairs, and the study's pairs give about one
  point less (0.928 for 8 repetitions, ``tools/calibration.py --simulate``).
  What the interval covers is what varies between the repetitions:
  with a voice pool (``speech.voices``, :mod:`sim.signals.speech_draw`) the talkers and the
  sentences, the diffuse tail and every seeded draw; without one the sources' voices
  are fixed, and the interval does not cover talkers;
* a recognition accuracy is a proportion of keywords, but the two keywords of an
  utterance are not independent trials (an utterance drowned by the interferer loses
  both): the percentile bootstrap over utterances, the cluster (:func:`cluster_interval`),
  resamples whole utterances and keeps that correlation; Wilson's score interval
  (:func:`proportion_interval`) holds for independent trials only;
* a difference between two signals scored on the same material is paired: the t
  interval of the per-repetition differences (:func:`mean_interval` of them); for
  recognition, the per-utterance differences of hits resampled by utterance
  (:func:`cluster_interval`);
* "does not change" is an equivalence test, two one-sided t tests against a stated
  margin (:func:`equivalent`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["BOOTSTRAP_RESAMPLES", "CONFIDENCE", "Interval", "cluster_interval",
           "mean_interval", "proportion_interval", "equivalent", "intervals_agree",
           "holds_mean_probability", "p_text"]

#: Confidence level of every reported interval.
CONFIDENCE = 0.95
#: Resamples of every bootstrap interval (:func:`cluster_interval`).
BOOTSTRAP_RESAMPLES = 2000


@dataclass(frozen=True)
class Interval:
    """An estimate and its interval (NaN bounds where there is too little data)."""

    estimate: float
    low: float
    high: float
    n: int

    @property
    def half_width(self) -> float:
        """Half the interval's width (NaN without an interval)."""
        return 0.5 * (self.high - self.low)

    def text(self, nd: int = 2, sign: bool = False) -> str:
        """``"7.12 ± 0.10"`` (``±`` the half-width; the estimate alone without one)."""
        est = f"{self.estimate:+.{nd}f}" if sign else f"{self.estimate:.{nd}f}"
        return est if not np.isfinite(self.half_width) else f"{est} ± {self.half_width:.{nd}f}"


def mean_interval(values, confidence: float = CONFIDENCE) -> Interval:
    """The mean of independent values and its Student t interval (``n - 1`` degrees of
    freedom); NaN bounds for fewer than two values."""
    x = np.asarray(values, dtype=float).ravel()
    mean = float(x.mean()) if x.size else float("nan")
    if x.size < 2:
        return Interval(mean, float("nan"), float("nan"), int(x.size))
    sem = float(stats.sem(x))
    if sem == 0.0:
        return Interval(mean, mean, mean, int(x.size))
    low, high = stats.t.interval(confidence, x.size - 1, loc=mean, scale=sem)
    return Interval(mean, float(low), float(high), int(x.size))


def holds_mean_probability(n: int, n_others: float = 1, width_factor: float = 1.0,
                           confidence: float = CONFIDENCE) -> float:
    """The chance that one run's t interval (:func:`mean_interval` over ``n``
    repetitions) holds the mean of ``n_others`` other runs' means (each also of ``n``
    repetitions), for normal repetition values.

    With repetition values of spread ``sigma``, one run's mean minus the others'
    mean is normal with variance ``sigma**2 / n * (1 + 1 / n_others)``, and the
    interval's half-width is ``width_factor * t * s / sqrt(n)`` (``t`` the quantile of
    :func:`mean_interval`, ``s`` the run's sample standard deviation), so the chance is
    ``P(|T| <= width_factor * t / sqrt(1 + 1 / n_others))`` for ``T`` Student t with
    ``n - 1`` degrees of freedom. ``n_others = inf`` gives the interval's coverage of
    the true mean (``confidence`` for ``width_factor = 1``).

    Parameters
    ----------
    n : int
        Repetitions per run (>= 2).
    n_others : float, optional
        Number of other runs whose mean is to be held (>= 1; ``numpy.inf`` allowed).
    width_factor : float, optional
        The interval's half-width relative to a calibrated one (0.5: 2x too narrow).
    confidence : float, optional
        The interval's nominal confidence.

    Returns
    -------
    float
        The probability. Examples: ``n=3``: 0.907 for one other run, 0.944 for 7 other
        runs, 0.818 for 7 other runs with ``width_factor=0.5``; ``n`` -> infinity and
        one other run: 0.834.
    """
    if int(n) < 2 or not n_others >= 1 or not width_factor > 0:
        raise ValueError(f"need n >= 2, n_others >= 1, width_factor > 0; got n={n!r}, "
                         f"n_others={n_others!r}, width_factor={width_factor!r}")
    df = int(n) - 1
    t = stats.t.ppf(0.5 + confidence / 2, df)
    x = width_factor * t / np.sqrt(1.0 + 1.0 / float(n_others))
    return float(2.0 * stats.t.cdf(x, df) - 1.0)


def proportion_interval(successes: int, trials: int,
                        confidence: float = CONFIDENCE) -> Interval:
    """The proportion ``successes / trials`` and its Wilson score interval."""
    if trials <= 0:
        return Interval(float("nan"), float("nan"), float("nan"), 0)
    ci = stats.binomtest(int(successes), int(trials)).proportion_ci(confidence, "wilson")
    return Interval(successes / trials, float(ci.low), float(ci.high), int(trials))


def _ratio(sums, counts, axis=-1):
    return np.sum(sums, axis=axis) / np.sum(counts, axis=axis)


def cluster_interval(sums, counts, seed: int, confidence: float = CONFIDENCE,
                     n_resamples: int = BOOTSTRAP_RESAMPLES) -> Interval:
    """The ratio ``sum(sums) / sum(counts)`` over independent clusters and its percentile
    bootstrap interval, resampling whole clusters (:func:`scipy.stats.bootstrap`, paired).

    Parameters
    ----------
    sums, counts : array_like, shape (n,)
        Per cluster (e.g. an utterance): the summed outcomes (keyword hits, 0..2; or a
        paired difference of hits) and the trials they count (2 keywords).
    seed : int
        Seed of the resampling (same seed, same interval).

    Returns
    -------
    Interval
        ``n`` is the number of clusters; NaN bounds for fewer than two, the estimate
        itself as both bounds where every cluster has the same ratio.
    """
    s = np.asarray(sums, dtype=float).ravel()
    c = np.asarray(counts, dtype=float).ravel()
    if s.shape != c.shape or np.any(c <= 0):
        raise ValueError(f"sums and counts must have one positive count per cluster, got "
                         f"shapes {s.shape} and {c.shape}")
    est = float(_ratio(s, c)) if s.size else float("nan")
    if s.size < 2:
        return Interval(est, float("nan"), float("nan"), int(s.size))
    if np.ptp(s / c) == 0.0:
        return Interval(est, est, est, int(s.size))
    res = stats.bootstrap((s, c), _ratio, paired=True, vectorized=True, method="percentile",
                          confidence_level=confidence, n_resamples=n_resamples,
                          rng=np.random.default_rng(seed))
    ci = res.confidence_interval
    return Interval(est, float(ci.low), float(ci.high), int(s.size))


def equivalent(values, margin: float, alpha: float = 1 - CONFIDENCE) -> tuple[bool, float]:
    """Two one-sided t tests (TOST) that the mean of ``values`` lies within
    ``(-margin, +margin)``: ``(equivalent at level alpha, p value)``.

    The p value is the larger of the two one-sided tests' (``H0: mean <= -margin`` and
    ``H0: mean >= +margin``); equivalence holds when it is below ``alpha``, i.e. when
    the ``1 - 2 alpha`` t interval lies inside the margin. Fewer than two values (or
    no spread) cannot show equivalence unless the values are all inside the margin
    exactly: ``p`` is then 0 or 1.
    """
    x = np.asarray(values, dtype=float).ravel()
    if x.size < 2 or np.ptp(x) == 0.0:
        inside = bool(x.size >= 2 and abs(float(x.mean())) < margin)
        return inside, 0.0 if inside else 1.0
    lower = stats.ttest_1samp(x, -margin, alternative="greater").pvalue
    upper = stats.ttest_1samp(x, margin, alternative="less").pvalue
    p = float(max(lower, upper))
    return p < alpha, p


def p_text(p: float) -> str:
    """A p value for reports: ``"p < 0.001"`` below 0.001, ``"p > 0.99"`` above 0.99,
    else two significant digits (``"p = 0.0012"``, ``"p = 0.04"``, ``"p = 0.12"``);
    ``"p = n/a"`` for NaN. Never ``"p = 0.000"``: a test's p value is not 0."""
    p = float(p)
    if not np.isfinite(p):
        return "p = n/a"
    if p < 1e-3:
        return "p < 0.001"
    if p > 0.99:
        return "p > 0.99"
    return f"p = {p:.2g}"


def intervals_agree(a: Interval, b: Interval) -> bool:
    """Whether two independent estimates agree within their combined 95 % interval:
    ``|a - b|`` at most the root sum of squares of their half-widths.

    A weak check of calibration for t intervals over few repetitions: with 2 degrees
    of freedom the combined half-width is about 4.3 standard errors of the difference
    (``t = 4.30`` against 1.96): simulated with 200 000 pairs of normal runs of 3,
    calibrated intervals agree 98.8 % of the time, intervals 1.5x too narrow 95.5 %
    and 2x too narrow 90.3 % (``tests/test_stats.py``). ``tools/calibration.py`` uses
    :func:`holds_mean_probability`'s check instead."""
    return bool(abs(a.estimate - b.estimate) <= np.hypot(a.half_width, b.half_width))
