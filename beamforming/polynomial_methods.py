"""``rlsfip_1d`` and ``rlsfip_2d`` in the beamformer interface: one design, many looks.

The study calls :func:`beamforming.design_weights` once per target azimuth. A
polynomial beamformer is designed once for its whole steering range and then only
*steered*: the design is memoised on the head's identity, the frequencies and the
parameters, and every call evaluates ``w(D(look))``. A look outside the steering range
is refused with the range in the message.

Defaults, chosen from the measures between the prototypes
(:mod:`beamforming.polynomial_measures`; default head, 1-D ring, -20 dB, looks every
1 deg over 0..180 deg, worst case over 300..8000 Hz on 129 frequencies,
a sweep of order and prototype spacing):

=====================  =====  =====================  ==========  =====================
prototype spacing       order  distortionless error   WNG drop    median pattern error
=====================  =====  =====================  ==========  =====================
15 deg (13)             6      3.28 dB                0.66 dB     -6.7 dB
15 deg (13)             8      7.02 dB                4.87 dB     -12.4 dB
10 deg (19)             6      1.50 dB                0.95 dB     -6.2 dB
9 deg (21)              6      1.28 dB                0.77 dB     -5.8 dB
7.5 deg (25)            6      0.19 dB                0.48 dB     -5.3 dB
6 deg (31)              6      0.006 dB               0.25 dB     -5.0 dB
=====================  =====  =====================  ==========  =====================

(higher orders at 7.5 deg lost distortionlessness between the prototypes: 0.53 dB at
order 8, 1.2 dB at order 10, while following the fixed patterns more closely, -8.7 and
-14.5 dB). Hence:

* steering range azimuth 0..180 deg, the front half of the ring where the study's
  targets are (0, 30, ..., 180 deg); 2-D: polar angle 70..110 deg (+-20 deg);
* prototypes every 7.5 deg in azimuth (25), the widest spacing that keeps the
  distortionless error below 0.5 dB and the WNG within 1 dB of the bound everywhere
  (6 deg is better still but designs 20x slower: its 31 constraints are numerically
  dependent at low frequencies, :mod:`beamforming.polynomial_solver`); 2-D: on rings
  every 10 deg of polar angle, 70..110 deg (125 prototypes). Measured over a 5-deg
  grid of looks in the 2-D range (33 frequencies, 300..8000 Hz): rings every 20 deg
  leave up to 19.3 dB of distortion between them (at theta = 100 deg), every 10 deg
  1.58 dB (tensor degree (6, 2)) or 1.69 dB ((6, 4)); on the theta = 90 deg ring, a
  prototype ring, 0.13 dB;
* order 6 in azimuth, 2-D tensor degree (6, 2).
"""

from __future__ import annotations

import weakref
from collections import OrderedDict

import numpy as np

from beamforming.beamformer import design_grid
from beamforming.polynomial import SteeringRange, design_rlsfip
from beamforming.registry import method_params, register
from sim.blas import blas_threads
from sim.geometry import Directions

__all__ = ["prototype_looks", "steered_design", "design_of", "clear_memo", "POLYNOMIAL_METHODS"]

#: The registered polynomial methods and their dimension.
POLYNOMIAL_METHODS = {"rlsfip_1d": "1d", "rlsfip_2d": "2d"}

_RLSFI_1D = method_params("rlsfi_1d")
_RLSFI_2D = method_params("rlsfi_2d")
_MEMO: "OrderedDict[tuple, tuple]" = OrderedDict()
_MEMO_SIZE = 4


def prototype_looks(azimuth_deg, azimuth_step_deg, theta_deg, theta_step_deg=None):
    """Prototype grid over ``azimuth_deg = (lo, hi)`` and ``theta_deg = (lo, hi)``.

    Steps must divide the spans into whole numbers (both ends are prototypes).
    """
    def axis(lo, hi, step, name):
        if hi == lo:
            return np.array([float(lo)])
        n = (hi - lo) / step
        if step <= 0 or abs(n - round(n)) > 1e-9:
            raise ValueError(f"{name} step {step:g} deg must divide the range "
                             f"{lo:g}..{hi:g} deg into whole steps")
        return np.linspace(lo, hi, int(round(n)) + 1)

    az = axis(*azimuth_deg, azimuth_step_deg, "prototype azimuth")
    th = axis(*theta_deg, theta_step_deg or 1.0, "prototype polar-angle")
    aa, tt = np.meshgrid(az, th, indexing="ij")
    return Directions.from_degrees(aa.ravel(), tt.ravel())


def clear_memo():
    """Forget the memoised designs."""
    _MEMO.clear()


def steered_design(head, freqs_hz, transfer, dim: str, **params):
    """The memoised :class:`~beamforming.polynomial.PolynomialDesign` of one method."""
    freqs = np.asarray(freqs_hz, float)
    key = (dim, id(head), freqs.size, freqs.tobytes(), tuple(sorted(params.items())))
    hit = _MEMO.get(key)
    if hit is not None and hit[0]() is head:
        _MEMO.move_to_end(key)
        return hit[1]
    p = dict(params)
    az = (p.pop("azimuth_min_deg"), p.pop("azimuth_max_deg"))
    if dim == "1d":
        th = (p["plane_theta_deg"],) * 2
        looks = prototype_looks(az, p["prototype_step_deg"], th)
        order = int(p["order"])
        grid = design_grid("1d", head, p["grid_step_deg"], p["plane_theta_deg"])
    else:
        th = (p.pop("theta_min_deg"), p.pop("theta_max_deg"))
        looks = prototype_looks(az, p["prototype_step_deg"], th, p["prototype_theta_step_deg"])
        order = (int(p["order"]), int(p["order_theta"]))
        grid = design_grid("2d", head, p["grid_step_deg"])
    # one BLAS thread: the solver's batched small factorisations ran 20..180x slower
    # with OpenBLAS's default threads on the 2-core machine (README, polynomial beamformers)
    G = transfer(freqs, grid)
    with blas_threads(1):
        design = design_rlsfip(head, freqs, grid, looks, order, p["wng_db"],
                               p["beamwidth_deg"], G=G, transfer=transfer,
                               steering=SteeringRange(az, th), infeasible="max_wng")
    _MEMO[key] = (weakref.ref(head), design)
    while len(_MEMO) > _MEMO_SIZE:
        _MEMO.popitem(last=False)
    return design


def design_of(method: str, head, freqs_hz, transfer, **params):
    """The (memoised) design behind ``method`` with ``params`` (defaults filled in) and
    its design grid: ``(PolynomialDesign, Directions)``."""
    dim = POLYNOMIAL_METHODS[method]
    p = dict(method_params(method), **params)
    grid = (design_grid("1d", head, p["grid_step_deg"], p["plane_theta_deg"]) if dim == "1d"
            else design_grid("2d", head, p["grid_step_deg"]))
    return steered_design(head, freqs_hz, transfer, dim, **p), grid


@register("rlsfip_1d", description="polynomial RLSFI on the horizontal ring, steered over "
          "0..180 deg from one design (Barfuss et al., RLSFIP)", label="RLSFIP 1-D",
          colour="tab:cyan", plane="horizontal")
def _rlsfip_1d(head, freqs_hz, look, *, transfer, wng_db: float = _RLSFI_1D["wng_db"],
               beamwidth_deg: float = _RLSFI_1D["beamwidth_deg"],
               grid_step_deg: float = _RLSFI_1D["grid_step_deg"],
               plane_theta_deg: float = _RLSFI_1D["plane_theta_deg"], order: int = 6,
               prototype_step_deg: float = 7.5, azimuth_min_deg: float = 0.0,
               azimuth_max_deg: float = 180.0):
    return steered_design(head, freqs_hz, transfer, "1d", **{
        k: v for k, v in locals().items() if k not in ("head", "freqs_hz", "look",
                                                       "transfer")}).weights(look)


@register("rlsfip_2d", description="polynomial RLSFI on the sphere, steered in azimuth "
          "0..180 deg and polar angle 70..110 deg from one design (WASPAA 2017)",
          label="RLSFIP 2-D", colour="tab:olive")
def _rlsfip_2d(head, freqs_hz, look, *, transfer, wng_db: float = _RLSFI_2D["wng_db"],
               beamwidth_deg: float = _RLSFI_2D["beamwidth_deg"],
               grid_step_deg: float = _RLSFI_2D["grid_step_deg"], order: int = 6,
               order_theta: int = 2, prototype_step_deg: float = 7.5,
               prototype_theta_step_deg: float = 10.0, azimuth_min_deg: float = 0.0,
               azimuth_max_deg: float = 180.0, theta_min_deg: float = 70.0,
               theta_max_deg: float = 110.0):
    return steered_design(head, freqs_hz, transfer, "2d", **{
        k: v for k, v in locals().items() if k not in ("head", "freqs_hz", "look",
                                                       "transfer")}).weights(look)
