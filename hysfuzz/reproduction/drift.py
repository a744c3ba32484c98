"""The set-ups of the parameter-drift study (``docs/failure-modes.md``): example 1 with a bounded disturbance.

The paper's analysis assumes no disturbance; these runs add one to show how the plain laws (26)-(27) drift and
what the robust modifications do. :func:`disturbed` is example 1 with :math:`d(t) = A\\sin(7t)` added to the
plant's last equation (the channel of (37)), either on the paper's tracking task or as a regulation task
(:math:`y_m = 0` from rest); :func:`window_means` averages a signal over consecutive windows, the measure the
study reads the drift of :math:`\\hat g(0)` from. Used by ``scripts/drift.py`` (the page's tables) and
``tests/test_long_run.py`` (the page's claims).
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

from ..examples import example1
from ..plant import Plant
from ..reference import Reference
from ..scenario import Scenario

__all__ = ["disturbed", "window_means"]


def disturbed(amplitude: float, regulation: bool = True, x0: Sequence[float] = (0.0, 0.0)) -> Scenario:
    """Example 1 (paper (31)) with :math:`d(t) = A\\sin(7t)` in the plant's last equation.

    Parameters
    ----------
    amplitude : float
        A, in units of the plant's last state derivative.
    regulation : bool
        True: the set-point :math:`y_m = 0` from ``x0`` (the study's regulation task); False: the paper's
        tracking task :math:`y_m = 0.5\\sin(2.3t)` from the paper's x(0).
    x0 : sequence of float
        Initial state of the regulation task.
    """
    sc = example1()
    p = sc.plant
    plant = Plant(2, F=lambda x, t: p.F(x, t), g=lambda x, t: p.g(x, t), hysteresis=p.hysteresis,
                  disturbance=lambda x, t: amplitude * ca.sin(7.0 * t), name="example1_disturbed")
    if not regulation:
        return sc.replace(plant=plant, name="example1_disturbed")
    return sc.replace(plant=plant, name="example1_regulation", reference=Reference(lambda t: 0 * t, name="0"),
                      x0=list(x0))


def window_means(t: np.ndarray, v: np.ndarray, width: float) -> np.ndarray:
    """Means of ``v`` over the consecutive windows [a, a + width) of the grid ``t`` (s) that fit in the run."""
    edges = np.arange(0.0, t[-1] - width + 1e-9, width)
    return np.array([v[(t >= a) & (t < a + width)].mean() for a in edges])
