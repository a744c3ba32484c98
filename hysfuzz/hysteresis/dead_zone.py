r"""Dead zone: the memoryless non-smooth input nonlinearity of the paper's introduction (Tao and Kokotović,
*IEEE Trans. Autom. Control* 39 (1994) 59-68)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._symbolic import ops
from .._validate import finite_scalar
from ..errors import ParameterError
from .base import HysteresisModel

__all__ = ["DeadZone"]


class DeadZone(HysteresisModel):
    r"""Dead zone:

    .. math:: w = \begin{cases} m_r (u - b_r), & u \ge b_r \\ 0, & b_l < u < b_r \\
              m_l (u - b_l), & u \le b_l \end{cases}
              \;=\; m_r \max(u - b_r, 0) + m_l \min(u - b_l, 0).

    Parameters
    ----------
    m_r : float
        Slope right of the band (units of w per unit of u), ``> 0``.
    b_r : float
        Right break point (units of u), ``>= 0``.
    m_l : float, optional
        Slope left of the band, ``> 0`` (default ``m_r``).
    b_l : float, optional
        Left break point, ``<= 0`` (default ``-b_r``). The band contains u = 0, so that w = 0 at rest.

    Notes
    -----
    Memoryless: ``n_states = 0``, the state is an empty column, :meth:`state_rate` and :meth:`exact_step`
    return empty columns, and the simulator carries no hysteresis state (it handles ``n_states = 0`` as is).

    **For the IAFC.** With equal slopes :math:`m_r = m_l = m`, c = m and :math:`d(u) = w - m u` is
    :math:`-m b_r` right of the band, :math:`-m u` inside, :math:`-m b_l` left of it: bounded by
    :math:`m \max(b_r, -b_l)`, but a function of **u**, not of :math:`\mathrm{sgn}(\dot u)` as Assumption 2
    supposes: for u > b_r it is :math:`-m b_r` whichever way u moves. With unequal slopes, c is taken as
    :math:`(m_r + m_l)/2` and d grows like :math:`|m_r - m_l|\,|u|/2`: :attr:`displacement_bound` is infinite.
    """

    n_states = 0
    state_names: tuple[str, ...] = ()

    def __init__(self, m_r: float, b_r: float, m_l: float | None = None, b_l: float | None = None) -> None:
        m_r, b_r = finite_scalar("m_r", m_r), finite_scalar("b_r", b_r)
        m_l = m_r if m_l is None else finite_scalar("m_l", m_l)
        b_l = -b_r if b_l is None else finite_scalar("b_l", b_l)
        for nm, v in (("m_r", m_r), ("m_l", m_l)):
            if v <= 0:
                raise ParameterError(f"{nm} must be positive (got {nm}={v:g}): the slope outside the dead band")
        if b_r < 0:
            raise ParameterError(f"b_r must be non-negative (got b_r={b_r:g}): the band must contain u = 0")
        if b_l > 0:
            raise ParameterError(f"b_l must be non-positive (got b_l={b_l:g}): the band must contain u = 0")
        self.m_r, self.b_r, self.m_l, self.b_l = m_r, b_r, m_l, b_l

    @property
    def parameters(self) -> dict[str, float]:
        """``{'m_r', 'b_r', 'm_l', 'b_l'}``."""
        return {"m_r": self.m_r, "b_r": self.b_r, "m_l": self.m_l, "b_l": self.b_l}

    @property
    def slope(self) -> float:
        """c = (m_r + m_l) / 2 (= m for equal slopes)."""
        return 0.5 * (self.m_r + self.m_l)

    @property
    def displacement_bound(self) -> float:
        """m max(b_r, -b_l) for equal slopes; infinite otherwise (see Notes)."""
        if self.m_r != self.m_l:
            return math.inf
        return self.m_r * max(self.b_r, -self.b_l)

    def output(self, u: Any, h: Any) -> Any:
        """``w = m_r max(u - b_r, 0) + m_l min(u - b_l, 0)`` (``h`` is ignored: there is no state)."""
        m = ops(u)
        return self.m_r * m.fmax(u - self.b_r, 0) + self.m_l * m.fmin(u - self.b_l, 0)

    def state_rate(self, u: Any, udot: Any, h: Any) -> Any:
        """An empty column (no state)."""
        return self._empty_state(u, udot, h)

    def exact_step(self, u_prev: Any, u_next: Any, h: Any) -> Any:
        """An empty column (no state)."""
        return self._empty_state(u_prev, u_next, h)

    def initial_state(self, u0: float = 0.0, omega0: float | None = None) -> np.ndarray:
        """An empty state; ``omega0``, if given, must equal the output at ``u0``."""
        u0 = finite_scalar("u0", u0)
        if omega0 is not None:
            w0 = float(self.output(u0, None))
            if abs(finite_scalar("omega0", omega0) - w0) > 1e-12 * max(1.0, abs(w0)):
                raise ParameterError(f"omega0={omega0:g} is not the dead zone's output at u0={u0:g} (w={w0:g}): "
                                     "a memoryless model has no other rest state")
        return np.zeros(0)
