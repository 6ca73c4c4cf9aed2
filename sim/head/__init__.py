"""Head models: the transfer functions from any direction to the microphones.

All models follow the :class:`~sim.head.base.HeadModel` protocol:
``transfer(freqs_hz, directions, distance=None) -> complex (F, M, N)``.
"""

from sim.head.base import HeadModel, check_distance
from sim.head.factory import HEAD_LAYOUTS, default_head, make_head
from sim.head.freefield import FreeFieldArray, free_field_transfer
from sim.head.measured import measured_head
from sim.head.mesh import MeshHead
from sim.head.sofa import SofaHead, write_sofa
from sim.head.sphere import RigidSphereHead
from sim.head.tabulated import TabulatedHead

__all__ = [
    "HeadModel",
    "HEAD_LAYOUTS",
    "make_head",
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
