"""An example plugin: a user's own head model, registered from outside the package with
the package's own decorator.

List it in a scenario (``plugins: [plugin_head.py]``, relative to the scenario file)
and every runner knows its name: ``head.model: ring_array`` builds the head below, with
its own parameter in ``head.params`` (``{n_ring: 6}``) and the section's ``radius_m``
and ``design_distance_m``. See ``docs/howto/plugins.md`` and ``scenarios/README.md``.

``ring_array`` is ``n_ring`` microphones evenly spaced on a horizontal ring of
``radius_m`` (default 0.05 m) in free field, the first at the front (+y): a head-less
reference array. A builder takes, by keyword, the head-section options it reads
(:data:`sim.head.registry.OPTION_KEYS`; None where the scenario leaves them out), ``fs``
if it needs the sampling rate, and its own parameters with their defaults; it returns
any object of the :class:`sim.head.base.HeadModel` contract
(:func:`sim.head.contract.check_head_model` checks it).
"""

import numpy as np

from sim.head import FreeFieldArray, register_head_model


@register_head_model("ring_array", description="n_ring microphones on a horizontal ring "
                     "in free field (no head)")
def ring_array(*, radius_m=None, design_distance_m=None, n_ring: int = 8):
    if not isinstance(n_ring, int) or isinstance(n_ring, bool) or not 2 <= n_ring <= 64:
        raise ValueError(f"n_ring must be an integer in [2, 64], got {n_ring!r}")
    r = 0.05 if radius_m is None else float(radius_m)
    phi = np.pi / 2 + 2 * np.pi * np.arange(n_ring) / n_ring   # from the front, +y
    positions = r * np.stack([np.cos(phi), np.sin(phi), np.zeros(n_ring)], axis=1)
    return FreeFieldArray(positions, source_distance=design_distance_m,
                          layout=f"ring of {n_ring}")
