"""Controllers: the IAFC of the paper and the adaptive backstepping baseline, behind one interface."""

from .backstepping import AdaptiveBackstepping
from .base import Controller, smooth_sign
from .feedforward import FeedForwardCompensated
from .iafc import IAFC, Modification, Projection

__all__ = ["AdaptiveBackstepping", "Controller", "FeedForwardCompensated", "IAFC", "Modification", "Projection",
           "smooth_sign"]
