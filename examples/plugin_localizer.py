"""An example plugin: a user's own localiser, registered from outside the package with
the package's own decorator.

List it in a scenario (``plugins: [plugin_localizer.py]``, relative to the scenario
file) and every runner knows its name: ``steered_power`` under
``localization.methods`` (``python -m sim.localize tasks`` writes its rows beside
``srp_phat``'s), as ``study.look_method`` (``study.looks: estimated``) or as
``motion.follow_method``. See ``examples/plugin_tasks.yaml`` and ``scenarios/README.md``.

``steered_power`` is the conventional (Bartlett, delay-and-sum) steered response power
with the head's transfer functions: for each grid direction ``d`` the power
``sum_f a(f, d)^H R(f) a(f, d)`` of the band's spatial covariances ``R(f)`` through the
unit-norm steering vector ``a(f, d)`` of the head, and its ``n_sources`` largest local
maxima on the grid (no refinement below the grid spacing). Without SRP-PHAT's
whitening its peaks are as wide as the array's beam at low frequencies: on task 1 of
``examples/plugin_tasks.yaml`` (one talker, 4 s, 0.5-s frames) its mean great-circle
error was 7.2 deg (polar angle 5.6 deg, azimuth 2.5 deg) against ``srp_phat``'s 0.5 deg.

A localiser takes ``(signals (N, T), fs, head, n_sources, grid, band_hz)`` and returns
a :class:`sim.geometry.Directions` of length ``n_sources``, strongest first, head frame.
"""

import numpy as np

from sim.localize import register_localizer
from sim.localize.estimate import steering_cache
from sim.localize.frames import spatial_covariances
from sim.localize.peaks import peak_grid


@register_localizer("steered_power", description="conventional steered response power "
                    "with the head's transfer functions (example plugin)")
def steered_power(signals, fs, head, n_sources, grid, band_hz):
    """The ``n_sources`` strongest grid directions of the steered power, head frame."""
    cov = spatial_covariances(signals, fs, band_hz)            # one frame: (F, 1, N, N)
    # the grid's steering vectors, remembered per head (as the package's own localisers)
    a = steering_cache(head).get(cov.freqs_hz, grid, freefield=False,
                                 normalisation="unit")          # (F, M, N)
    power = np.einsum("fmn,fnk,fmk->m", a.conj(), cov.matrices[:, 0], a).real
    return grid[peak_grid(grid).find_peaks(power, n_sources)]
