"""The localisers a run can use, by name: ``LOCALIZERS`` and :func:`register_localizer`.

A localiser is a function ``fn(signals, fs, head, n_sources, grid, band_hz) ->
Directions``: the ``n_sources`` strongest directions (head frame, strongest first) in
the microphone signals ``signals`` (N, T) at ``fs`` Hz, searched on ``grid``
(:class:`~sim.geometry.Directions`, head frame) within ``band_hz = (lo, hi)`` Hz.
Registered with::

    @register_localizer("energy_max", description="the loudest grid direction")
    def energy_max(signals, fs, head, n_sources, grid, band_hz):
        ...
        return directions                       # Directions of length n_sources

its name may then be listed wherever a scenario names a localiser
(``localization.methods``, ``study.look_method``, ``motion.follow_method``), and
every runner reaches it through :func:`sim.localize.estimate.estimate_doa` and
:func:`sim.localize.estimate.estimate_doa_frames`: ``python -m sim.localize tasks``
writes its rows beside ``srp_phat``'s, ``study.looks: estimated`` steers from it. A
user's own localiser is the same decorator in a plugin file (``plugins:`` in a
scenario, :mod:`sim.scenario.plugins`).

Framewise estimates (the tasks, the moving study's ``follow_estimate``) call ``fn`` on
every analysis frame (``frame_s`` long, every ``hop_s``); the votes of
``study.look_vote_frame_s`` call it with ``n_sources = 1`` per vote frame and weigh
every vote alike. A localiser that does better passes its own framewise estimator,
``frames(signals, fs, head, n_sources, grid, band_hz, *, frame_s, hop_s, refine, nfft)
-> FrameEstimates``, and ``vote_weight(power) -> weight in [0, 1]`` (the share of a
frame's power its peak explains): the package's own SRP-PHAT and MUSIC do
(:mod:`sim.localize.estimate`, registered there in the order of the reports:
``srp_phat``, ``music``, ``srp_phat_freefield``, ``music_freefield``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from sim.checks import unique_colour

__all__ = ["LOCALIZERS", "Localizer", "register_localizer", "SPARE_COLOURS"]

#: Colours given, in this order, to localisers registered without one (the first not
#: taken).
SPARE_COLOURS = ("darkgreen", "darkorange", "purple", "olive", "teal", "crimson",
                 "slategray", "goldenrod")


@dataclass(frozen=True)
class Localizer:
    """A registered localiser.

    Attributes
    ----------
    name : str
        Registry name (the ``method`` column of every localisation table).
    fn : callable
        ``fn(signals (N, T), fs, head, n_sources, grid, band_hz) -> Directions``.
    description : str
        One line for reports and ``--help`` texts.
    colour : str
        Matplotlib colour of the localiser in every localisation figure.
    frames : callable or None
        Its own framewise estimator (see the module docstring); None: ``fn`` per frame.
    vote_weight : callable or None
        ``vote_weight(power (K,)) -> (K,)`` weights of the framewise peaks' powers in a
        vote; None: every vote weighs 1.
    """

    name: str
    fn: Callable
    description: str
    colour: str
    frames: Callable | None = None
    vote_weight: Callable | None = None


#: Registered localisers by name (iterating gives the names, in registration order).
LOCALIZERS: dict[str, Localizer] = {}


def register_localizer(name: str, *, description: str, colour: str | None = None,
                       frames: Callable | None = None, vote_weight: Callable | None = None):
    """Decorator: register ``fn(signals, fs, head, n_sources, grid, band_hz) ->
    Directions`` as localiser ``name``.

    ``colour`` defaults to the first of :data:`SPARE_COLOURS` no localiser has taken;
    ``frames`` and ``vote_weight``: see :class:`Localizer`.

    Raises
    ------
    ValueError
        For a name that is no identifier or that another localiser has, a colour
        another localiser has, or a ``frames``/``vote_weight`` that is not callable.
    """
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"a localiser name must be an identifier (it names table rows "
                         f"and columns), got {name!r}")
    if not isinstance(description, str) or not description:
        raise ValueError(f"localiser {name!r} needs a description (one line)")
    for what, f in (("frames", frames), ("vote_weight", vote_weight)):
        if f is not None and not callable(f):
            raise ValueError(f"{what} of localiser {name!r} must be a callable, got {f!r}")

    def deco(fn):
        if name in LOCALIZERS:
            raise ValueError(f"localiser {name!r} is registered twice (first in "
                             f"{LOCALIZERS[name].fn.__module__}); give yours another name")
        if not callable(fn):
            raise ValueError(f"localiser {name!r} must be a function (signals, fs, head, "
                             f"n_sources, grid, band_hz) -> Directions, got {fn!r}")
        LOCALIZERS[name] = Localizer(name, fn, description, _colour_for(name, colour),
                                     frames, vote_weight)
        return fn

    return deco


def _colour_for(name: str, colour: str | None) -> str:
    taken = {x.colour.lower(): x.name for x in LOCALIZERS.values()}
    return unique_colour(colour, taken, SPARE_COLOURS, f"localiser {name!r}")
