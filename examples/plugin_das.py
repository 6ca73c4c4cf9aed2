"""An example plugin: a user's own beamformer and metric, registered from outside the
package with the package's own decorators.

List it in a scenario (``plugins: [plugin_das.py]``, relative to the scenario file) and
every runner knows its names: ``plugin_das`` under ``beamformer.methods``, ``level``
under ``metrics``. See ``examples/plugin_study.yaml`` and ``scenarios/README.md``.

* ``plugin_das``: delay-and-sum matched to the head, ``w = conj(d) / ||d||^2`` with ``d``
  the head's transfer vector towards the look direction at each frequency: it passes
  the look direction undistorted (``d^T w = 1``) and has the largest white-noise gain,
  ``||d||^2``. It is the built-in ``das`` written again, so the two give the same
  scores (``tests/test_plugins.py`` checks that through ``python -m sim.run``).
* ``level``: the output level ``10 log10(mean(estimate^2))`` in dB re full scale
  (a signal metric needs ``(reference, estimate, fs)`` even when it ignores some).
"""

import numpy as np

from beamforming import register
from sim.metrics import register_metric


@register("plugin_das", description="delay-and-sum from the example plugin (equals das)",
          label="Delay-and-sum (plugin)", colour="tab:pink")
def plugin_das(head, freqs_hz, look, *, transfer):
    """Weights (F, N) for ``Y = sum_n w_n X_n``; ``transfer(freqs_hz, directions)`` gives
    the head's (F, M, N) transfer matrices (M = 1 direction here)."""
    d = np.asarray(transfer(freqs_hz, look))[:, 0, :]
    return np.conj(d) / np.sum(np.abs(d) ** 2, axis=1, keepdims=True)


@register_metric("level", description="output level, dB re full scale", label="Level")
def level(reference, estimate, fs):
    """``10 log10(mean(estimate^2))``, dB (``-inf`` for silence)."""
    power = float(np.mean(np.square(np.asarray(estimate, dtype=float))))
    return 10.0 * np.log10(power) if power > 0 else float("-inf")
