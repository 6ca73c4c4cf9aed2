"""Intervals and tests of the reported figures (scipy.stats underneath).

Which interval fits which figure:

* a figure averaged over the scenes of one run (a fwSegSNR mean, a gain) varies from
  seed to seed through the speech material, the diffuse tail's realisation and every
  other random draw. A study run with ``study.repetitions = R`` gives R independent
  values of it, one per seed (:func:`sim.evaluate.plan.repetition_seed`), so the
  Student t interval of their mean (:func:`mean_interval`) covers what another set of
  R seeds gives with probability 0.95 whenever the per-repetition value is close to
  normal (a mean over thousands of frames and several scenes is, by the central limit
  theorem);
* a recognition accuracy is a proportion of keywords: Wilson's score interval
  (:func:`proportion_interval`);
* a difference between two signals scored on the same material is paired: the t
  interval of the per-repetition differences (:func:`mean_interval` of them);
* "does not change" is an equivalence test, two one-sided t tests against a stated
  margin (:func:`equivalent`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["CONFIDENCE", "Interval", "mean_interval", "proportion_interval",
           "equivalent", "intervals_agree", "p_text"]

#: Confidence level of every reported interval.
CONFIDENCE = 0.95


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


def proportion_interval(successes: int, trials: int,
                        confidence: float = CONFIDENCE) -> Interval:
    """The proportion ``successes / trials`` and its Wilson score interval."""
    if trials <= 0:
        return Interval(float("nan"), float("nan"), float("nan"), 0)
    ci = stats.binomtest(int(successes), int(trials)).proportion_ci(confidence, "wilson")
    return Interval(successes / trials, float(ci.low), float(ci.high), int(trials))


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
    ``|a - b|`` at most the root sum of squares of their half-widths."""
    return bool(abs(a.estimate - b.estimate) <= np.hypot(a.half_width, b.half_width))
