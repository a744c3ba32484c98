"""Output feedback: the sensor model and the state estimators the controllers consume (``docs/output-feedback.md``).

- :class:`Sensor` (:mod:`.sensor`): the measured output at the sample instants: noise, quantization, delay;
- :class:`Estimator` (:mod:`.base`): the interface the simulator knows;
- :class:`HighGainObserver` (Khalil), :class:`LevantDifferentiator` (Levant 2003),
  :class:`LuenbergerObserver` (python-control pole placement), :class:`KalmanObserver` (its gain from
  ``dlqe``): each a CasADi step ``(q, y) -> (x_hat, q_next)``.
"""

from __future__ import annotations

from typing import Any

from ..errors import ParameterError
from .base import Estimator, chain_of_integrators
from .high_gain import HighGainObserver
from .levant import LEVANT_LAMBDAS, LevantDifferentiator
from .luenberger import KalmanObserver, LuenbergerObserver
from .sensor import Sensor, lehmer_normals

__all__ = ["Sensor", "Estimator", "HighGainObserver", "LevantDifferentiator", "LuenbergerObserver", "KalmanObserver",
           "OBSERVERS", "make_observer", "chain_of_integrators", "lehmer_normals", "LEVANT_LAMBDAS"]

#: the estimators by their CLI name
OBSERVERS: dict[str, type[Estimator]] = {"high-gain": HighGainObserver, "levant": LevantDifferentiator,
                                         "luenberger": LuenbergerObserver, "kalman": KalmanObserver}


def make_observer(kind: str, n: int, *, eps: float | None = None, L: float | None = None,
                  bounds: Any = None, R: float | None = None, q: float | None = None,
                  sample_time: float | None = None) -> Estimator:
    """The estimator called ``kind`` (a key of :data:`OBSERVERS`) for order ``n``.

    ``eps`` (s) sets the speed of the high-gain and Luenberger observers (their defaults otherwise); ``L`` the
    Levant differentiator's bound of :math:`|y^{(n)}|`; ``R`` (the sensor's measurement variance), ``q`` (the
    process noise, ``kalman_q``) and ``sample_time`` (s) the Kalman observer's. A parameter the chosen estimator
    does not take is refused.
    """
    if kind not in OBSERVERS:
        raise ParameterError(f"observer must be one of {sorted(OBSERVERS)} (got {kind!r})")
    kw: dict[str, Any] = {"bounds": bounds}
    if kind != "kalman" and q is not None:
        raise ParameterError(f"kalman_q applies to the kalman observer, not {kind}")
    if kind == "kalman":
        if eps is not None or L is not None:
            raise ParameterError("observer_eps and levant_L do not apply to the kalman observer (its parameter is "
                                 "kalman_q)")
        if R is None:
            raise ParameterError("the kalman observer needs the sensor's measurement variance R")
        kw.update(R=R, **({"q": q} if q is not None else {}),
                  **({"sample_time": sample_time} if sample_time is not None else {}))
        return OBSERVERS[kind](n, **kw)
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
