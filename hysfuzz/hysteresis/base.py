"""The interface every hysteresis model offers to a plant's input stage.

A model has internal states ``h`` (for the backlash-like model of the paper, one state: w itself), an output map
``w = output(u, h)``, a rate ``dh/dt = state_rate(u, du/dt, h)`` for continuous-time simulation, and an exact update
``h_next = exact_step(u_prev, u_next, h)`` for a piece of input that moves monotonically from ``u_prev`` to
``u_next`` (what a zero-order hold gives). Every method accepts CasADi symbols and numpy arrays alike, so one
formula serves the simulator, the checks and the code generator.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np


class HysteresisModel(ABC):
    """Abstract base of hysteresis models (input stage ``u -> w`` of the plant (1))."""

    #: number of internal states
    n_states: int = 1
    #: names of the internal states
    state_names: tuple[str, ...] = ("omega",)

    @abstractmethod
    def output(self, u: Any, h: Any) -> Any:
        """Hysteresis output w for input ``u`` and internal state ``h``."""

    @abstractmethod
    def state_rate(self, u: Any, udot: Any, h: Any) -> Any:
        """Time derivative of the internal state for input ``u`` moving at ``udot``."""

    @abstractmethod
    def exact_step(self, u_prev: Any, u_next: Any, h: Any) -> Any:
        """Internal state after the input moves monotonically from ``u_prev`` to ``u_next``."""

    @abstractmethod
    def initial_state(self, u0: float = 0.0, omega0: float | None = None) -> np.ndarray:
        """Internal state at rest with input ``u0`` and output ``omega0``."""

    @property
    @abstractmethod
    def parameters(self) -> dict[str, float]:
        """The model's parameters by name."""

    @property
    def slope(self) -> float:
        """Slope c of the linear part ``w = c u + d(u)`` the controllers assume (paper (3))."""
        raise NotImplementedError

    @property
    def displacement_bound(self) -> float:
        """A bound on |d(u)| = |w - c u| once the loop is established (paper Lemma 1)."""
        raise NotImplementedError

    def response(self, u: Any, omega0: float = 0.0) -> np.ndarray:
        """Output w along a sampled input path ``u`` (1-D array), starting with state at rest.

        The default applies :meth:`exact_step` sample by sample; models override it with a vectorised form.
        """
        u = np.asarray(u, dtype=float)
        h = self.initial_state(float(u[0]) if u.size else 0.0, omega0)
        out = np.empty_like(u)
        for i in range(u.size):
            if i:
                h = np.asarray(self.exact_step(u[i - 1], u[i], h), dtype=float).reshape(-1)
            out[i] = float(np.asarray(self.output(u[i], h)).reshape(-1)[0])
        return out

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v:g}" for k, v in self.parameters.items())
        return f"{type(self).__name__}({params})"
