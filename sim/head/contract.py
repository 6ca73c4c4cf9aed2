"""The checks every head model passes: :func:`check_head` (one head) and
:func:`check_head_model` (a registered model, built from its ``example``).

The contract (:mod:`sim.head.base`): ``mic_positions_m`` real, finite, shape (N, 3);
``n_mics == N``; ``describe()`` one non-empty line; ``transfer(freqs_hz, directions,
distance=None)`` complex, finite, shape (F, D, N), each (frequency, direction) its own
(a subset of frequencies and directions gives the same entries), the same shape for a
given source ``distance``, and a negative frequency refused with a ValueError. A plugin's
head model is checked the same way (``tests/test_head_registry.py`` runs it over every
registered model).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from sim.geometry import Directions
from sim.head.base import HeadModel
from sim.head.factory import make_head
from sim.head.registry import head_model

__all__ = ["HeadContractError", "check_head", "check_head_model", "CHECK_FREQS_HZ"]

#: Frequencies of the check, Hz (low enough for a coarse BEM mesh to answer quickly).
CHECK_FREQS_HZ = (125.0, 500.0, 1000.0)
#: Directions of the check: front, left, back, right on the horizon, above, below-front.
_CHECK_DIRECTIONS = Directions.from_degrees([90, 180, 270, 0, 0, 90],
                                            [90, 90, 90, 90, 0, 135])


class HeadContractError(AssertionError):
    """A head model that breaks the contract (one line naming the model and the rule)."""


def _fail(what: str, rule: str):
    raise HeadContractError(f"head {what}: {rule}")


def check_head(head, what: str | None = None) -> None:
    """Check ``head`` against the :class:`~sim.head.base.HeadModel` contract.

    Parameters
    ----------
    head : HeadModel
        The head to check (its transfer functions are computed at
        :data:`CHECK_FREQS_HZ` for six directions).
    what : str, optional
        Its name in the messages (default: its class name).

    Raises
    ------
    HeadContractError
        One line naming the head and the first rule it breaks.
    """
    what = what or type(head).__name__
    if not isinstance(head, HeadModel):
        _fail(what, "has not mic_positions_m, n_mics, describe() and transfer() of "
              "sim.head.base.HeadModel")
    pos = np.asarray(head.mic_positions_m)
    if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 1:
        _fail(what, f"mic_positions_m must have shape (N, 3), got {pos.shape}")
    if not np.isrealobj(pos) or not np.all(np.isfinite(pos)):
        _fail(what, "mic_positions_m must be real and finite (metres)")
    n = pos.shape[0]
    if head.n_mics != n:
        _fail(what, f"n_mics is {head.n_mics} but mic_positions_m has {n} rows")
    text = head.describe()
    if not isinstance(text, str) or not text.strip() or "\n" in text:
        _fail(what, f"describe() must return one non-empty line, got {text!r}")
    f = np.asarray(CHECK_FREQS_HZ)
    d = _CHECK_DIRECTIONS
    h = np.asarray(head.transfer(f, d))
    if h.shape != (f.size, d.n, n):
        _fail(what, f"transfer(freqs (F={f.size}), directions (D={d.n})) must have shape "
              f"(F, D, N) = {(f.size, d.n, n)}, got {h.shape}")
    if not np.iscomplexobj(h) or not np.all(np.isfinite(h)):
        _fail(what, "transfer() must be complex and finite")
    sub = np.asarray(head.transfer(f[1:], d[2:5]))
    scale = np.max(np.abs(h))
    if sub.shape != (f.size - 1, 3, n) or not np.allclose(sub, h[1:, 2:5], rtol=1e-6,
                                                          atol=1e-9 * scale):
        _fail(what, "transfer() of a subset of frequencies and directions must equal the "
              "same entries of the full call (each frequency and direction its own)")
    far = np.asarray(head.transfer(f, d, distance=2.0))
    if far.shape != h.shape or not np.all(np.isfinite(far)):
        _fail(what, f"transfer(..., distance=2.0) must be finite of shape {h.shape}, got "
              f"{far.shape}")
    try:
        head.transfer(np.array([-100.0]), d[:1])
    except ValueError:
        pass
    else:
        _fail(what, "transfer() must refuse a negative frequency with a ValueError")


def check_head_model(name: str, folder: str | Path | None = None, *,
                     fs: float = 16000) -> HeadModel:
    """Build the registered head model ``name`` from its ``example`` options (written into
    ``folder``, default a temporary folder) and :func:`check_head` it; also check that its
    ``probe`` (where it has one) agrees with the head on the microphone count.

    Returns the head built. Raises :class:`HeadContractError` (one line) otherwise."""
    entry = head_model(name)
    with tempfile.TemporaryDirectory() as tmp:
        options = dict(entry.example(Path(folder) if folder is not None else Path(tmp)))
        params = options.pop("params", None)
        head = make_head(name, **options, fs=fs, params=params)
        check_head(head, f"model {name!r}")
        if entry.probe is not None:
            full = dict(options)
            facts = entry.call(entry.probe, full, fs, params)
            if facts.n_mics is not None and facts.n_mics != head.n_mics:
                _fail(f"model {name!r}", f"its probe counts {facts.n_mics} microphones but "
                      f"the head has {head.n_mics}")
    return head
