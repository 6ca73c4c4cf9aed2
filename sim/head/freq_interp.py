"""Transfer functions between solved frequencies: local Lagrange interpolation.

Why: a BEM solve per frequency costs seconds to minutes (:mod:`sim.head.bem_solve`),
and the FIR design wants 512 frequencies. A rigid head's transfer, relative to the free
field at the head centre, is smooth in frequency: it varies on the scale ``c / (2 L)``
of the body's size ``L`` (the creeping wave around the head, a torso's reflection). So
:class:`sim.head.mesh.MeshHead` solves on a grid of nodes (every ``step`` Hz up to
``change``, then every ``coarse_step``: :func:`grid_nodes`) and interpolates with an
``order``-point Lagrange stencil around each requested frequency. The fine low end is
for point sources, whose near field varies on the scale ``k r ~ 1`` (50 Hz at 1.1 m);
above, the head's own scale sets the step.

Removing each microphone's free-field lead first (``exp(-i 2 pi f u.x_m / c)``) does not
help: on the rigid-sphere series it made the error 3-5 dB *worse* at every step and
order tried (125-500 Hz, 4 and 6 points; the head's own phase on its surface is not the
free field's), so the transfer is interpolated as it is.

The grid's low end needs no solve for plane waves: ``H(0) = 1`` exactly (a rigid body
in a uniform static pressure, normalised to the centre), and a real impulse response
has ``H(-f) = conj(H(f))``, so the stencil of the lowest frequencies reaches across 0
by conjugation. A point source at a finite distance has no such limit (its static
field differs between the microphones by ``r / |r u - x_m|``, about 5 % at 1.1 m, and
its near field varies on the scale ``k r ~ 1``, 50 Hz at 1.1 m): there the stencil of a
frequency below ``order / 2`` steps is moved up to the first ``order`` solved grid
points (one-sided, an extrapolation towards 0), the least accurate part.

The error against direct solves is measured by ``tools/bem_interpolation.py`` (the
default step and order of :class:`~sim.head.mesh.MeshHead` say what was measured).
"""

from __future__ import annotations

import numpy as np

__all__ = ["grid_nodes", "stencil", "interpolate"]


def grid_nodes(fmax_hz: float, grid_hz: tuple, order: int) -> np.ndarray:
    """The solved frequencies (positive, ascending) that cover ``fmax_hz`` with a full
    stencil above it.

    Parameters
    ----------
    fmax_hz : float
        The highest frequency to interpolate, Hz.
    grid_hz : (float, float, float)
        ``(step, change, coarse_step)``: every ``step`` Hz up to ``change``, then every
        ``coarse_step`` Hz (``change`` a multiple of ``step``).
    order : int
        Stencil points (:func:`stencil`).
    """
    step, change, coarse = (float(x) for x in grid_hz)
    fine = step * np.arange(1, int(round(change / step)) + 1)
    top = max(float(fmax_hz), change) + (order // 2 + 1) * coarse
    return np.concatenate([fine, change + coarse * np.arange(1, int((top - change) / coarse) + 1)])


def stencil(freqs_hz, nodes_hz, order: int = 4,
            static_limit: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Node numbers and Lagrange weights of each frequency.

    Parameters
    ----------
    freqs_hz : array_like, shape (F,)
        Frequencies, Hz (>= 0, at most the last node).
    nodes_hz : array_like, shape (K,)
        The solved frequencies, positive and ascending (:func:`grid_nodes`).
    order : int
        Points per stencil (even, >= 2): the ``order / 2`` nodes at or below each
        frequency and the ``order / 2`` above it, moved inwards at the ends.
    static_limit : bool
        ``True``: 0 Hz is a node (``H(0) = 1``) and the nodes mirror to negative
        frequencies (conjugates); ``False``: only the solved nodes, so the stencils of
        the lowest frequencies are one-sided.

    Returns
    -------
    index : ndarray of int, shape (F, order)
        Node numbers: ``j >= 1`` the ``j``-th solved node, ``0`` the static limit,
        ``-j`` the conjugate of node ``j`` at ``-nodes_hz[j - 1]``.
    weight : ndarray, shape (F, order)
        Lagrange weights (summing to 1); a frequency on a node gets weight 1 there
        (exactly), so solved frequencies are reproduced.
    """
    if order < 2 or order % 2:
        raise ValueError(f"interpolation order must be even and >= 2, got {order!r}")
    pos = np.asarray(nodes_hz, dtype=float)
    labels = np.arange(1, pos.size + 1)
    if static_limit:
        pos = np.concatenate([-pos[::-1], [0.0], pos])
        labels = np.concatenate([-labels[::-1], [0], labels])
    if pos.size < order:
        raise ValueError(f"{pos.size} nodes are too few for a {order}-point stencil")
    f = np.asarray(freqs_hz, dtype=float)
    start = np.clip(np.searchsorted(pos, f, side="right") - order // 2, 0, pos.size - order)
    cols = start[:, None] + np.arange(order)[None, :]
    x = pos[cols]                                               # (F, order)
    w = np.ones(x.shape)
    for j in range(order):
        for m in range(order):
            if m != j:
                w[:, j] *= (f - x[:, m]) / (x[:, j] - x[:, m])
    on = x == f[:, None]                                        # on a node: exactly it
    hit = on.any(axis=1)
    w[hit] = on[hit].astype(float)
    return labels[cols], w


def interpolate(freqs_hz, nodes_hz, order: int, at_node, shape: tuple,
                static_limit: bool = True) -> np.ndarray:
    """The transfer at ``freqs_hz`` from its values at the solved nodes.

    Parameters
    ----------
    freqs_hz : array_like, shape (F,)
        Frequencies, Hz (>= 0).
    nodes_hz, order, static_limit
        The nodes and stencil (:func:`stencil`): ``static_limit`` only for plane waves.
    at_node : callable
        ``at_node(f_hz) -> ndarray of shape`` ``shape``: the transfer at one solved
        node (called once per node needed).
    shape : tuple
        The shape of one frequency's values, e.g. (M, N).

    Returns
    -------
    ndarray, complex, shape (F,) + ``shape``
    """
    f = np.asarray(freqs_hz, dtype=float)
    nodes = np.asarray(nodes_hz, dtype=float)
    index, weight = stencil(f, nodes, order, static_limit)
    values = {0: np.ones(shape, dtype=complex)}                 # plane waves: H(0) = 1
    for k in np.unique(np.abs(index[weight != 0])):
        if k > 0:
            values[k] = np.asarray(at_node(float(nodes[k - 1])), dtype=complex)
    out = np.zeros((f.size,) + tuple(shape), dtype=complex)
    for i in range(f.size):
        for k, w in zip(index[i], weight[i]):
            if w != 0.0:
                out[i] += w * (values[k] if k >= 0 else np.conj(values[-k]))
    if not static_limit:        # extrapolated to 0 Hz: a real response's DC is real
        out[f == 0] = out[f == 0].real
    return out
