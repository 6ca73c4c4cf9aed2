"""Head models: the transfer functions from any direction to the microphones."""

from sim.head.base import HeadModel, check_distance, check_freqs
from sim.head.freefield import FreeFieldArray, free_field_transfer

__all__ = ["HeadModel", "check_distance", "check_freqs", "FreeFieldArray", "free_field_transfer"]
