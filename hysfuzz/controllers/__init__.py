"""Controllers: the IAFC of the paper and the adaptive backstepping baseline, behind one interface."""

from .backstepping import AdaptiveBackstepping
from .base import Controller, smooth_sign
from .iafc import IAFC, Modification, Projection

__all__ = ["AdaptiveBackstepping", "Controller", "IAFC", "Modification", "Projection", "smooth_sign"]
