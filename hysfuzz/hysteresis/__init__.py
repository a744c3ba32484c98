"""Hysteresis models: the input stage ``u -> w`` of the plant (paper (1)-(10))."""

from .backlash import BacklashLike
from .base import HysteresisModel

__all__ = ["BacklashLike", "HysteresisModel"]
