"""Output feedback: the sensor model and the state estimators the controllers consume (``docs/output-feedback.md``).

- :class:`Sensor` (:mod:`.sensor`): the measured output at the sample instants: noise, quantization, delay;
- :class:`Estimator` (:mod:`.base`): the interface the simulator knows;
- :class:`HighGainObserver` (Khalil), :class:`LevantDifferentiator` (Levant 2003),
  :class:`LuenbergerObserver` (python-control pole placement): each a CasADi step ``(q, y) -> (x_hat, q_next)``.
"""

from __future__ import annotations

from typing import Any

from ..errors import ParameterError
from .base import Estimator, chain_of_integrators
from .high_gain import HighGainObserver
from .levant import LEVANT_LAMBDAS, LevantDifferentiator
from .luenberger import LuenbergerObserver
from .sensor import Sensor, lehmer_normals

__all__ = ["Sensor", "Estimator", "HighGainObserver", "LevantDifferentiator", "LuenbergerObserver",
           "OBSERVERS", "make_observer", "chain_of_integrators", "lehmer_normals", "LEVANT_LAMBDAS"]

#: the estimators by their CLI name
OBSERVERS: dict[str, type[Estimator]] = {"high-gain": HighGainObserver, "levant": LevantDifferentiator,
                                         "luenberger": LuenbergerObserver}


def make_observer(kind: str, n: int, *, eps: float | None = None, L: float | None = None,
                  bounds: Any = None) -> Estimator:
    """The estimator called ``kind`` (a key of :data:`OBSERVERS`) for order ``n``.

    ``eps`` (s) sets the speed of the high-gain and Luenberger observers (their defaults otherwise); ``L`` the
    Levant differentiator's bound of :math:`|y^{(n)}|`. A parameter the chosen estimator does not take is
    refused.
    """
    if kind not in OBSERVERS:
        raise ParameterError(f"observer must be one of {sorted(OBSERVERS)} (got {kind!r})")
    kw: dict[str, Any] = {"bounds": bounds}
    if kind == "levant":
        if eps is not None:
            raise ParameterError("observer_eps applies to the high-gain and luenberger observers, not levant "
                                 "(its parameter is levant_L)")
        if L is not None:
            kw["L"] = L
    else:
        if L is not None:
            raise ParameterError(f"levant_L applies to the levant differentiator, not {kind}")
        if eps is not None:
            kw["eps"] = eps
    return OBSERVERS[kind](n, **kw)
