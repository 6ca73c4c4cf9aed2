"""The head models a scenario can name, by name: ``HEAD_MODELS`` and
:func:`register_head_model`.

A head model is a builder ``build(*, <options>, fs, <own parameters>) -> HeadModel``
(:class:`sim.head.base.HeadModel`: ``transfer(freqs_hz, directions, distance=None)``
of shape (F, D, N), ``mic_positions_m`` (N, 3), ``n_mics``, ``describe()``). Its
keyword parameters say what it reads:

* the options of the head section it uses, among :data:`OPTION_KEYS` (a scenario's
  ``head.layout``, ``positions_file``, ``placement``, ``radius_m``, ``mic_directions_deg``
  as ``mic_directions`` (:class:`~sim.geometry.Directions`), ``design_distance_m``,
  ``sofa_path``, ``sofa_interpolation``, ``mesh_path``); each is None where the scenario
  does not give it (``placement`` and ``sofa_interpolation`` have their defaults), so
  the builder keeps its own default;
* ``fs``: the scenario's sampling rate in Hz (only if the builder takes it);
* any other keyword parameter with a default is the model's own parameter, given in a
  scenario's ``head.params`` mapping (a name the builder does not take is refused at
  load).

Registered with::

    @register_head_model("ring", description="microphones on a ring in free field")
    def ring(*, radius_m=None, design_distance_m=None, n_ring: int = 8):
        ...
        return FreeFieldArray(positions, source_distance=design_distance_m)

its name may then be given as a scenario's ``head.model`` (or ``make_head("ring",
...)``); a user's own head model is the same decorator in a plugin file (``plugins:``
in a scenario, :mod:`sim.scenario.plugins`). A scenario refuses, at load, an option
the model does not read and a ``required`` one it lacks; the model's microphone count
and radius (for ``head.n_mics`` and the position checks) come from ``probe`` where the
model has one, else from the head built once at load (so a model whose construction is
expensive passes a cheap ``probe``). Every registered model passes
:func:`sim.head.contract.check_head_model`.

The package's own, registered in :mod:`sim.head.factory`: ``sphere``, ``sofa``,
``freefield``, ``mesh``.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Callable

__all__ = ["HEAD_MODELS", "HeadModelEntry", "HeadFacts", "HeadOptionError", "OPTION_KEYS",
           "register_head_model", "head_model"]

#: The head-section options a builder may read (keyword names of :func:`make_head`;
#: a scenario's ``mic_directions_deg`` arrives as ``mic_directions``).
OPTION_KEYS = ("layout", "positions_file", "placement", "radius_m", "mic_directions",
               "design_distance_m", "sofa_path", "sofa_interpolation", "mesh_path")


class HeadOptionError(ValueError):
    """A head that cannot be built because of one option: ``key`` (an
    :data:`OPTION_KEYS` name or ``params``) names it, the message says why."""

    def __init__(self, key: str, message: str):
        super().__init__(message)
        self.key = key


@dataclass(frozen=True)
class HeadFacts:
    """What a scenario checks of a head before any transfer function is computed.

    Attributes
    ----------
    n_mics : int or None
        Its microphone count (None: not known without building it).
    radius_m : float or None
        Its radius about the head centre, m (the position checks' head size; None: the
        section's ``radius_m``).
    source : str
        Where the microphones come from, for messages ("the SOFA file").
    """

    n_mics: int | None
    radius_m: float | None = None
    source: str = "the head"


def _no_options(folder) -> dict:
    return {}


@dataclass(frozen=True)
class HeadModelEntry:
    """A registered head model (see the module docstring).

    Attributes
    ----------
    name : str
        Registry name (a scenario's ``head.model``).
    build : callable
        ``build(*, <keys>, [fs], <params>) -> HeadModel``.
    description : str
        One line for reports and ``--list``.
    keys : tuple of str
        The :data:`OPTION_KEYS` it reads, in signature order.
    params : dict
        Its own parameters -> their defaults (a scenario's ``head.params``).
    takes_fs : bool
        Whether ``build`` takes the sampling rate ``fs``.
    required : dict
        Keys that must be given -> a hint for the message ("" for none).
    probe : callable or None
        Called like ``build``, returns :class:`HeadFacts` without the expensive part
        (None: the head is built once at load and its facts read).
    example : callable
        ``example(folder: Path) -> options``: a small instance for
        :func:`sim.head.contract.check_head_model` (it may write files into ``folder``).
    """

    name: str
    build: Callable
    description: str
    keys: tuple[str, ...]
    params: dict = field(default_factory=dict)
    takes_fs: bool = False
    required: dict = field(default_factory=dict)
    probe: Callable | None = None
    example: Callable = _no_options

    def call(self, fn: Callable, options: Mapping, fs: float | None, params: Mapping | None):
        """``fn`` (``build`` or ``probe``) on the options it reads, ``fs`` and ``params``.

        Raises HeadOptionError (key ``params``) for a parameter the model does not take."""
        params = dict(params or {})
        unknown = sorted(set(params) - set(self.params))
        if unknown:
            known = ", ".join(self.params) or "none"
            raise HeadOptionError("params", f"head model {self.name!r} takes no parameter "
                                  f"{', '.join(unknown)} (its parameters: {known})")
        kwargs = {k: options.get(k) for k in self.keys}
        if self.takes_fs:
            kwargs["fs"] = 16000 if fs is None else fs
        return fn(**kwargs, **params)


#: Registered head models by name (iterating gives the names, in registration order).
HEAD_MODELS: dict[str, HeadModelEntry] = {}


def _signature(name: str, fn) -> tuple[tuple, dict, bool]:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        raise ValueError(f"head model {name!r}: cannot read the parameters of {fn!r}") from None
    keys, params, takes_fs = [], {}, False
    for p in sig.parameters.values():
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD, p.POSITIONAL_ONLY):
            raise ValueError(f"head model {name!r}: its builder takes keyword parameters "
                             f"only (options, fs, its own parameters), not {p}")
        if p.name in OPTION_KEYS:
            keys.append(p.name)
        elif p.name == "fs":
            takes_fs = True
        elif p.default is p.empty:
            raise ValueError(f"head model {name!r}: parameter {p.name!r} is no head "
                             f"option ({', '.join(OPTION_KEYS)}) and has no default")
        else:
            params[p.name] = p.default
    return tuple(keys), params, takes_fs


def register_head_model(name: str, *, description: str,
                        required: Sequence[str] | Mapping[str, str] = (),
                        probe: Callable | None = None, example: Callable | None = None):
    """Decorator: register ``build(*, <options>, fs, <params>) -> HeadModel`` as head model
    ``name`` (the other arguments: :class:`HeadModelEntry`).

    Raises
    ------
    ValueError
        For a name that is no identifier or that another head model has, no description,
        a builder with positional or ``**`` parameters or a non-option parameter without
        default, a ``required`` key the builder does not read, or a ``probe`` or
        ``example`` that is not callable.
    """
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"a head model name must be an identifier, got {name!r}")
    if not isinstance(description, str) or not description:
        raise ValueError(f"head model {name!r} needs a description (one line)")
    for what, f in (("probe", probe), ("example", example)):
        if f is not None and not callable(f):
            raise ValueError(f"{what} of head model {name!r} must be a callable, got {f!r}")
    hints = dict(required) if isinstance(required, Mapping) else dict.fromkeys(required, "")

    def deco(fn):
        if name in HEAD_MODELS:
            raise ValueError(f"head model {name!r} is registered twice (first in "
                             f"{HEAD_MODELS[name].build.__module__}); give yours another name")
        if not callable(fn):
            raise ValueError(f"head model {name!r} must be a function (options) -> "
                             f"HeadModel, got {fn!r}")
        keys, params, takes_fs = _signature(name, fn)
        stray = sorted(set(hints) - set(keys))
        if stray:
            raise ValueError(f"head model {name!r}: required {', '.join(stray)} but its "
                             f"builder does not read it")
        HEAD_MODELS[name] = HeadModelEntry(name, fn, description, keys, params, takes_fs,
                                           hints, probe,
                                           example if example is not None else _no_options)
        return fn

    return deco


def head_model(name) -> HeadModelEntry:
    """The :class:`HeadModelEntry` named ``name``; a ValueError naming the registered
    head models otherwise."""
    if not isinstance(name, str) or name not in HEAD_MODELS:
        raise ValueError(f"head model must be one of {', '.join(HEAD_MODELS)} (got {name!r})")
    return HEAD_MODELS[name]
