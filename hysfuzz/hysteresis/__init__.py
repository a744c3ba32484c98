"""Hysteresis models: the input stage ``u -> w`` of the plant (paper (1)-(10)), and others beyond the paper.

- :class:`BacklashLike`: the paper's model (2);
- :class:`BoucWen`: Bouc-Wen;
- :class:`GeneralizedDuhem`: generalised Duhem with user-given slopes f, g (the backlash-like model is one);
- :class:`PrandtlIshlinskii`: a weighted sum of play operators, with an analytic inverse;
- :class:`Backlash`: a plain backlash (play) operator; :class:`DeadZone`: a dead zone (memoryless).
"""

from .backlash import BacklashLike
from .base import HysteresisModel, rk4_in_u
from .bouc_wen import BoucWen
from .dead_zone import DeadZone
from .duhem import GeneralizedDuhem
from .play import Backlash, PrandtlIshlinskii, play_rate, play_step

__all__ = [
    "Backlash", "BacklashLike", "BoucWen", "DeadZone", "GeneralizedDuhem", "HysteresisModel", "PrandtlIshlinskii",
    "play_rate", "play_step", "rk4_in_u",
]
