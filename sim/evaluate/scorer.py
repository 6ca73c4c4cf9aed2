"""Every registered metric of many processed signals against one reference.

The package's own metrics go through :class:`sim.study.scoring.TargetScorer`, which
analyses the reference once; any other metric of :data:`sim.metrics.METRICS` (a
plugin's) is its function ``fn(reference, estimate, fs) -> float`` called per signal.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sim.evaluate.plan import KNOWN_METRICS
from sim.metrics import METRICS
from sim.study.scoring import TargetScorer

__all__ = ["MetricScorer"]


class MetricScorer:
    """``score(processed) -> {metric: value}`` for the metrics asked for (``asr`` is
    scored apart, :mod:`sim.study.asr`); ``dtype`` is the precision of the fwSegSNR
    analysis (:class:`sim.study.scoring.TargetScorer`)."""

    def __init__(self, reference: np.ndarray, fs: float, metrics: Sequence[str], *,
                 dtype=np.float64):
        metrics = [m for m in metrics if m != "asr"]
        unknown = [m for m in metrics if m not in METRICS]
        if unknown:
            raise ValueError(f"unknown metrics {unknown}; registered: {sorted(METRICS)}")
        self.reference, self.fs, self.metrics = reference, float(fs), tuple(metrics)
        self._native = TargetScorer(reference, fs, [m for m in metrics if m in KNOWN_METRICS],
                                    dtype=dtype)
        self._others = [METRICS[m] for m in metrics if m not in KNOWN_METRICS]

    def score(self, processed: np.ndarray) -> dict[str, float]:
        """``{metric: value}`` in the order asked for."""
        got = self._native.score(processed)
        for m in self._others:
            got[m.name] = float(m.fn(self.reference, processed, self.fs))
        return {m: got[m] for m in self.metrics}
