"""One interface to every beamformer design: ``METHODS`` and :func:`design_weights`.

The study, the batch runs and ``python -m beamforming.design`` reach beamformers only
through this module, so a new method is one ``@register`` function plus its tests::

    @register("das", kind="fixed", description="delay-and-sum matched to the head",
              label="Delay-and-sum", colour="tab:green", plane="sphere")
    def _das(head, freqs_hz, look, *, transfer):
        ...
        return weights                         # complex (F, N)

A registered :class:`Method` carries everything a runner needs: its design, its
parameters, its label and colour in reports and figures, the plane it steers in (for
the moving head) and the parameters a study fills per scene. A user's own method is the
same decorator in a plugin file (``plugins:`` in a scenario, :mod:`sim.scenario.plugins`).

Each design function takes ``(head, freqs_hz, look, *, transfer, **params)``; its
keyword defaults are the method's parameters (``wng_db``, ``beamwidth_deg``, ...), read
from its signature so that there is one home for each default.

Where a caller sets parameters for several methods at once (a scenario's ``beamformer``
section, ``--wng`` of ``python -m beamforming.design``), :func:`effective_params` is the
one rule: a method's own entry (``{rlsfi_2d: {wng_db: -10}}``) wins over a value set for
all methods, which wins over the method's own default, and a value set for all applies
only to the methods that have that parameter. Nothing set, a method keeps its own
default (``mvdr_oracle``'s ``wng_db = None``, no bound, stays unbounded). ``transfer`` is a
callable ``(freqs_hz, directions) -> (F, M, N)`` (by default ``head.transfer``) through
which callers share memoised transfer matrices between designs.

A *steerable* (polynomial) method passes ``polynomial=fn`` with
``fn(head, freqs_hz, transfer, **params) -> (PolynomialDesign, Directions)``: its one
design over the whole steering range (and its design grid), which the moving study
steers per sample (``motion.steering: polynomial``). That attribute, not the method's
name, is what makes a method polynomial (:func:`polynomial_method_names`).

``kind`` says what a method needs: ``"fixed"`` methods are designed from the head
model alone; ``"oracle"`` methods need the scene (e.g. the true interference
cross-spectra) and are upper bounds, not fixed designs.
"""

from __future__ import annotations

import inspect
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from beamforming.beamformer import design_grid
from beamforming.desired import desired_response
from beamforming.rlsfi import design_rlsfi
from sim.cache import code_fingerprint
from sim.checks import check_freqs, unique_colour
from sim.geometry import Directions

__all__ = ["METHODS", "Method", "register", "design_weights", "method_params",
           "default_transfer", "method_code_hash", "polynomial_design",
           "polynomial_method_names", "effective_params", "describe_params", "KINDS", "PLANES",
           "INPUT_COLOUR", "SCENE_PARAMS", "MethodError", "check_weights"]

KINDS = ("fixed", "oracle")
#: Where a method's look directions live: anywhere on the sphere, or on the head's
#: horizontal ring (at its ``plane_theta_deg``, 90 deg unless the method has that
#: parameter).
PLANES = ("sphere", "horizontal")
#: The parameters a study can fill per scene (:mod:`sim.evaluate.scene_designs`): the
#: true interference cross-spectra and the interferers' directions. A method may declare
#: only these as ``scene_params``; anything else would never be filled.
SCENE_PARAMS = ("noise_csd", "null_directions_deg")
#: Colours given, in this order, to methods registered without one (the first not taken).
SPARE_COLOURS = ("tab:pink", "gold", "navy", "teal", "magenta", "lime", "maroon",
                 "darkkhaki", "slateblue", "coral", "darkgreen", "deepskyblue")
#: Colour of the input channel (the frontmost microphone), which no method may take.
INPUT_COLOUR = "0.6"


@dataclass(frozen=True)
class Method:
    """A registered beamformer design.

    Attributes
    ----------
    name : str
        Registry name; output columns are ``<name>_db``.
    design : callable
        ``design(head, freqs_hz, look, *, transfer, **params) -> complex (F, N)``.
    kind : {"fixed", "oracle"}
    description : str
        One line for ``--help`` texts and reports.
    defaults : dict
        The method's parameters and their defaults (from ``design``'s signature).
    scene_params : tuple of str
        Parameters a study fills per scene when its scenario does not set them (the
        oracle's ``noise_csd``, the LCMV's ``null_directions_deg``): such a method is
        designed once per scene.
    label : str
        Display name in tables, legends and reports (default: the name).
    colour : str
        Matplotlib colour of the method in every figure (unique among methods).
    plane : {"sphere", "horizontal"}
        Where its looks live: a ``"horizontal"`` design (its grid is the ring at
        ``plane_theta_deg``) can only be steered in azimuth.
    polynomial : callable or None
        A steerable method's one design over its steering range,
        ``polynomial(head, freqs_hz, transfer, **params) -> (PolynomialDesign,
        Directions)`` (every parameter given); None for a method designed per look.
    """

    name: str
    design: Callable
    kind: str
    description: str
    defaults: dict = field(default_factory=dict)
    scene_params: tuple = ()
    label: str = ""
    colour: str = ""
    plane: str = "sphere"
    polynomial: Callable | None = None

    @property
    def is_polynomial(self) -> bool:
        """Whether the method is one design steered per look (``polynomial`` given)."""
        return self.polynomial is not None


#: Registered methods by name (iterating gives the names, in registration order).
METHODS: dict[str, Method] = {}


def register(name: str, *, kind: str = "fixed", description: str = "",
             scene_params: tuple = (), label: str | None = None, colour: str | None = None,
             plane: str = "sphere", polynomial: Callable | None = None):
    """Decorator: register ``fn`` as the design of method ``name``.

    ``fn(head, freqs_hz, look, *, transfer, **params) -> complex (F, N)``; the other
    arguments are the :class:`Method` attributes (``label`` defaults to ``name``,
    ``colour`` to the first of :data:`SPARE_COLOURS` no method has taken).

    Raises
    ------
    ValueError
        For a name, or a colour, that another method already has, a bad ``kind`` or
        ``plane``, a scene parameter that no study fills (not in :data:`SCENE_PARAMS`)
        or that is not a keyword parameter of ``fn``, or a ``polynomial`` that is not
        callable.
    """
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"a method name must be an identifier (it names output "
                         f"columns), got {name!r}")
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    if plane not in PLANES:
        raise ValueError(f"plane must be one of {PLANES}, got {plane!r}")
    if isinstance(scene_params, str):
        raise ValueError(f"scene_params of method {name!r} must be a tuple of parameter "
                         f"names, got the string {scene_params!r}")
    unfilled = [p for p in scene_params if p not in SCENE_PARAMS]
    if unfilled:
        raise ValueError(f"method {name!r}: scene parameter {unfilled[0]!r} is filled by no "
                         f"study; scene_params may list only {', '.join(SCENE_PARAMS)}")
    if polynomial is not None and not callable(polynomial):
        raise ValueError(f"polynomial of method {name!r} must be a callable (head, "
                         f"freqs_hz, transfer, **params) -> (design, grid), got "
                         f"{polynomial!r}")

    def deco(fn):
        if name in METHODS:
            raise ValueError(f"beamformer method {name!r} is registered twice (first in "
                             f"{METHODS[name].design.__module__}); give yours another name")
        sig = inspect.signature(fn)
        defaults = {p.name: p.default for p in sig.parameters.values()
                    if p.kind is p.KEYWORD_ONLY and p.name != "transfer"
                    and p.default is not p.empty}
        unknown = sorted(set(scene_params) - set(defaults))
        if unknown:
            raise ValueError(f"method {name!r}: scene parameter {unknown[0]!r} is not one of "
                             f"its keyword parameters ({', '.join(defaults) or 'none'}); "
                             f"give the design function a keyword {unknown[0]}=...")
        METHODS[name] = Method(name, fn, kind, description, defaults, tuple(scene_params),
                               label or name, _colour_for(name, colour), plane, polynomial)
        return fn

    return deco


def _colour_for(name: str, colour: str | None) -> str:
    """``colour`` if no channel has it yet, else a ValueError; without one, a spare."""
    taken = {m.colour.lower(): m.name for m in METHODS.values()}
    taken[INPUT_COLOUR] = "input"
    return unique_colour(colour, taken, SPARE_COLOURS, f"method {name!r}")


def method_code_hash(name: str) -> str:
    """SHA-256 of the source of the module that defines method ``name``'s design.

    Enter it in the cache key of anything computed from the design (with the shared
    solver modules), so that a change of the method's own code, a built-in's or a
    plugin's, recomputes its cached designs.
    """
    return code_fingerprint(inspect.getmodule(_method(name).design))


def method_params(method: str) -> dict:
    """The parameters of ``method`` with their defaults (a copy)."""
    return dict(_method(method).defaults)


def effective_params(method: str, *, shared: dict | None = None,
                     entry: dict | None = None) -> dict[str, tuple[object, str]]:
    """Every parameter of ``method`` with the value a design gets and where it is from.

    The precedence, lowest first: the method's own default (``"default"``), a value set
    for all methods (``shared``: a scenario's ``beamformer.wng_db``, ``--wng``;
    ``"shared"``) for the parameters the method has, the method's own entry (``entry``;
    ``"entry"``). A shared value never reaches a method without that parameter.

    Parameters
    ----------
    method : str
        One of :data:`METHODS`.
    shared : dict, optional
        Values set for every method (only those actually given).
    entry : dict, optional
        The method's own values; a name it does not have is refused.

    Returns
    -------
    dict
        ``{param: (value, source)}`` in the order of the method's parameters.

    Raises
    ------
    ValueError
        For an unknown method, or an entry naming a parameter the method lacks.
    """
    own = method_params(method)
    entry = dict(entry or {})
    unknown = sorted(set(entry) - set(own))
    if unknown:
        raise ValueError(f"beamformer {method!r} has no parameter {unknown[0]!r}; its "
                         f"parameters are {', '.join(own) or 'none'}")
    out = {k: (v, "default") for k, v in own.items()}
    out.update({k: (v, "shared") for k, v in (shared or {}).items() if k in own})
    out.update({k: (v, "entry") for k, v in entry.items()})
    return out


def describe_params(method: str, *, shared: dict | None = None, entry: dict | None = None,
                    shared_name: str = "shared") -> str:
    """``wng_db=-20.0, ...``: each effective value (:func:`effective_params`), and, where
    it is not the method's own default, where it is from and the default it replaces
    (``wng_db=-20.0 (<shared_name>; own default None)``)."""
    own = method_params(method)
    cells = []
    for k, (v, src) in effective_params(method, shared=shared, entry=entry).items():
        where = {"shared": shared_name, "entry": "own entry"}.get(src)
        cells.append(f"{k}={v!r}" if where is None or v == own[k]
                     else f"{k}={v!r} ({where}; own default {own[k]!r})")
    return ", ".join(cells) or "no parameters"


def _method(method: str) -> Method:
    if method not in METHODS:
        raise ValueError(f"unknown beamformer method {method!r}; pass one of "
                         f"{', '.join(METHODS)}")
    return METHODS[method]


def polynomial_method_names() -> tuple[str, ...]:
    """The registered steerable (polynomial) methods, in registration order."""
    return tuple(n for n, m in METHODS.items() if m.is_polynomial)


def polynomial_design(method: str, head, freqs_hz, transfer: Callable, **params):
    """The one design of a steerable ``method`` with ``params`` (its defaults filled in)
    and its design grid: ``(PolynomialDesign, Directions)``.

    Raises
    ------
    ValueError
        For an unknown method, or one that is not polynomial.
    """
    m = _method(method)
    if not m.is_polynomial:
        raise ValueError(f"method {method!r} is not polynomial; pass one of "
                         f"{', '.join(polynomial_method_names()) or '(none)'}")
    return m.polynomial(head, freqs_hz, transfer, **dict(m.defaults, **params))


def default_transfer(head) -> Callable:
    """``head.transfer`` without coverage warnings (designs check coverage themselves)."""

    def transfer(freqs_hz, directions):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return np.asarray(head.transfer(freqs_hz, directions))

    return transfer


def design_weights(method: str, head, freqs_hz, look: Directions, *,
                   transfer: Callable | None = None, **params) -> np.ndarray:
    """Weights of beamformer ``method`` for ``head`` at ``freqs_hz``.

    Parameters
    ----------
    method : str
        One of :data:`METHODS`.
    head : HeadModel
        Any object with ``transfer(freqs_hz, directions) -> (F, M, N)``.
    freqs_hz : array_like, shape (F,)
        Design frequencies, Hz.
    look : Directions
        Look direction (length 1).
    transfer : callable, optional
        ``(freqs_hz, directions) -> (F, M, N)`` used instead of ``head.transfer``
        (e.g. a memo shared between designs).
    **params
        The method's own parameters (see :func:`method_params`); unknown names are
        refused.

    Returns
    -------
    ndarray, complex, shape (F, N)
        Output ``Y(f) = sum_n w_n(f) X_n(f)``.

    Raises
    ------
    ValueError
        For an unknown method or parameter, or a parameter the method refuses.
    """
    m = _method(method)
    unknown = sorted(set(params) - set(m.defaults))
    if unknown:
        raise ValueError(f"beamformer {method!r} has no parameter {unknown[0]!r}; its "
                         f"parameters are {', '.join(m.defaults) or 'none'}")
    freqs = check_freqs(freqs_hz)
    if not isinstance(look, Directions) or look.n != 1:
        raise ValueError("look must be a Directions of length 1")
    transfer = default_transfer(head) if transfer is None else transfer
    own = str(getattr(m.design, "__module__", "")).startswith(("beamforming.", "sim."))
    origin = function_origin(m.design)
    try:
        w = m.design(head, freqs, look, transfer=transfer, **params)
    except (KeyboardInterrupt, MemoryError):
        raise
    except Exception as exc:
        if own:
            raise
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise MethodError(f"beamformer {method!r} ({origin}) raised {type(exc).__name__}: "
                          f"{msg}; fix the method or remove it from beamformer.methods") from None
    return check_weights(method, origin, w, (freqs.size, head.n_mics), freqs)


def function_origin(fn) -> str:
    """Where a registered function is defined: ``name in /path/file.py`` (a plugin
    file's module name is a hash, its path is what a user recognises)."""
    code = getattr(fn, "__code__", None)
    where = code.co_filename if code is not None else getattr(fn, "__module__", "?")
    return f"{getattr(fn, '__qualname__', repr(fn))} in {where}"


class MethodError(ValueError):
    """A beamformer method that raised or returned unusable weights (names the method)."""


def check_weights(method: str, origin: str, w, shape: tuple, freqs) -> np.ndarray:
    """A method's weights as a complex (F, N) array; :class:`MethodError` naming the
    method for anything else: no array, the wrong shape, NaN or inf, all zero."""
    head = f"beamformer {method!r} ({origin}) returned"
    try:
        a = np.asarray(w)
    except (TypeError, ValueError):
        a = np.asarray(None)
    if a.dtype.kind not in "biufc":
        raise MethodError(f"{head} {type(w).__name__}, not complex weights (F, N) = "
                          f"{shape}")
    if a.shape != shape:
        raise MethodError(f"{head} weights of shape {a.shape}, expected (F, N) = {shape} "
                          "(one row per design frequency, one column per microphone)")
    bad = ~np.isfinite(a)
    if bad.any():
        f = int(np.argwhere(bad)[0][0])
        raise MethodError(f"{head} {int(bad.sum())} NaN or inf weights (first at "
                          f"{float(freqs[f]):g} Hz); weights must be finite")
    if not np.any(a):
        raise MethodError(f"{head} all-zero weights: its output would be silent; "
                          "return the weights of Y = sum_n w_n X_n")
    return a


# --- the study's own designs ------------------------------------------------------------

def _rlsfi(dim, head, freqs_hz, look, transfer, wng_db, beamwidth_deg, grid_step_deg,
           plane_theta_deg=90.0):
    grid = design_grid(dim, head, grid_step_deg, plane_theta_deg)
    b = desired_response(grid, look, beamwidth_deg)
    # A measured head's transfer vanishes towards DC, where even delay-and-sum misses
    # the WNG bound: there the design takes the maximum-WNG weights. A bound that no
    # frequency can meet is a wrong setting, not a measured head's DC: refused.
    des = design_rlsfi(head, freqs_hz, grid, b, look, wng_db, G=transfer(freqs_hz, grid),
                       infeasible="max_wng")
    if des.wng_feasible is not None and not des.wng_feasible.any():
        d = np.asarray(transfer(freqs_hz, look))[:, 0, :]
        best = 10 * np.log10(np.max(np.sum(np.abs(d) ** 2, axis=1)))
        raise ValueError(f"wng_db = {wng_db:g} dB is above the largest white-noise gain the "
                         f"head reaches at any design frequency ({best:.2f} dB, delay-and-sum); "
                         f"pass wng_db <= {np.floor(best * 100) / 100:.2f}")
    return des.weights


@register("rlsfi_1d", description="RLSFI on the horizontal ring (Barfuss et al. 2017, 1-D)",
          label="RLSFI 1-D", colour="tab:blue", plane="horizontal")
def _rlsfi_1d(head, freqs_hz, look, *, transfer, wng_db: float = -20.0,
              beamwidth_deg: float = 20.0, grid_step_deg: float = 5.0,
              plane_theta_deg: float = 90.0):
    return _rlsfi("1d", head, freqs_hz, look, transfer, wng_db, beamwidth_deg,
                  grid_step_deg, plane_theta_deg)


@register("rlsfi_2d", description="RLSFI on the whole sphere (Barfuss et al. 2017, 2-D)",
          label="RLSFI 2-D", colour="tab:red")
def _rlsfi_2d(head, freqs_hz, look, *, transfer, wng_db: float = -20.0,
              beamwidth_deg: float = 20.0, grid_step_deg: float = 5.0):
    return _rlsfi("2d", head, freqs_hz, look, transfer, wng_db, beamwidth_deg,
                  grid_step_deg)
