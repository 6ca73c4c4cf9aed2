"""Head models: the transfer functions from any direction to the microphones.

All models follow the :class:`~sim.head.base.HeadModel` protocol:
``transfer(freqs_hz, directions, distance=None) -> complex (F, M, N)``. The models a
scenario names are registered (:data:`HEAD_MODELS`, :func:`register_head_model`) and
pass :func:`check_head_model`.
"""

from sim.head.base import HeadModel, check_distance
from sim.head.contract import check_head, check_head_model
from sim.head.factory import HEAD_LAYOUTS, default_head, make_head
from sim.head.freefield import FreeFieldArray, free_field_transfer
from sim.head.measured import measured_head
from sim.head.mesh import MeshHead
from sim.head.registry import HEAD_MODELS, register_head_model
from sim.head.sofa import SofaHead, write_sofa
from sim.head.sphere import RigidSphereHead
from sim.head.tabulated import TabulatedHead

__all__ = [
    "HeadModel",
    "HEAD_LAYOUTS",
    "make_head",
    "HEAD_MODELS",
    "register_head_model",
    "check_head",
    "check_head_model",
    "measured_head",
    "check_distance",
    "FreeFieldArray",
    "free_field_transfer",
    "RigidSphereHead",
    "default_head",
    "SofaHead",
    "MeshHead",
    "TabulatedHead",
    "write_sofa",
]
