r"""The sensor: what reaches the controller from the plant's output at the sample instants.

A :class:`Sensor` measures the output :math:`y = x_1` at each sample instant :math:`t_k = k T_s` and
returns

.. math:: \tilde y_k = q\,\big\lfloor (y(t_{k-d}) + \sigma \nu_{k-d}) / q + 1/2 \big\rfloor

(Gaussian noise of standard deviation :math:`\sigma` = ``noise_std``, then quantization to the step
:math:`q` = ``quantum``, round half up; no quantization for :math:`q = 0`), delayed by :math:`d` = ``delay``
whole samples. Before the first :math:`d` samples have been taken the delay line holds the quantized, noiseless
:math:`y(0)` (the sensor at rest before the start).

The noise :math:`\nu_k` is standard normal, reproducible by ``seed`` and identical in both simulation modes,
the compiled loop and C: it is computed from a state the closed loop carries, by the Lehmer
("minimal standard") generator of Park and Miller (1988), :math:`s_{j+1} = 48271\, s_j \bmod (2^{31} - 1)`,
exact in double precision (:math:`48271\,s_j < 2^{47}`), and the Box-Muller transform of two successive
draws, :math:`\nu_k = \sqrt{-2 \ln u_1}\,\cos(2\pi u_2)` with :math:`u = s / (2^{31} - 1) \in (0, 1)`. The
generator's state is kept as :math:`u` (in (0, 1), so it never trips the simulator's bound on the state).

References: S. K. Park and K. W. Miller, "Random number generators: good ones are hard to find",
Communications of the ACM 31(10), 1988 (the multiplier 48271 from their 1993 remark); G. E. P. Box and M. E.
Muller, "A note on the generation of random normal deviates", Ann. Math. Statist. 29(2), 1958.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import casadi as ca
import numpy as np

from .._frozen import Frozen
from .._validate import nonnegative
from ..errors import ParameterError

__all__ = ["Sensor", "LEHMER_A", "LEHMER_M", "lehmer_normals"]

SX = ca.SX

#: the multiplier and modulus of the Lehmer generator (module docstring)
LEHMER_A = 48271
LEHMER_M = 2**31 - 1


def _integer(name: str, value: Any, rule: str) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or int(value) < 0:
        raise ParameterError(f"{name} must be {rule} (got {name}={value!r})")
    return int(value)


def _seed_state(seed: int) -> int:
    """The generator's first state from a seed: a multiplicative hash, so neighbouring seeds start far apart."""
    return 1 + (seed * 2654435761 + 12345) % (LEHMER_M - 1)


def lehmer_normals(seed: int, count: int) -> np.ndarray:
    """The first ``count`` noise values :math:`\\nu_k` of a :class:`Sensor` with ``seed``, in plain Python.

    The same recursion as :meth:`Sensor.expressions` (module docstring), written with Python integers: an
    independent computation for tests and for checking a C implementation.
    """
    s = _seed_state(_integer("seed", seed, "a non-negative integer"))
    out = np.empty(int(count))
    for k in range(int(count)):
        s1 = LEHMER_A * s % LEHMER_M
        s2 = LEHMER_A * s1 % LEHMER_M
        out[k] = math.sqrt(-2.0 * math.log(s1 / LEHMER_M)) * math.cos(2.0 * math.pi * (s2 / LEHMER_M))
        s = s2
    return out


class Sensor(Frozen):
    """The measurement of the output y at the sample instants: noise, quantization, delay (module docstring).

    Parameters
    ----------
    measured : {"y"}
        What is measured: the output y = x1 (the only choice so far).
    noise_std : float
        Standard deviation :math:`\\sigma \\ge 0` of the additive Gaussian noise (units of y).
    quantum : float
        Quantization step :math:`q \\ge 0` (units of y); 0 for none.
    delay : int
        Delay :math:`d \\ge 0` in whole samples.
    seed : int
        Seed (>= 0) of the noise sequence.
    """

    name = "sensor"

    def __init__(self, measured: str = "y", noise_std: float = 0.0, quantum: float = 0.0, delay: int = 0,
                 seed: int = 0) -> None:
        if measured != "y":
            raise ParameterError(f"measured must be 'y' (the output x1; got measured={measured!r})")
        self.measured = measured
        self.noise_std = nonnegative("noise_std", noise_std)
        self.quantum = nonnegative("quantum", quantum)
        self.delay = _integer("delay", delay, "a non-negative whole number of samples")
        self.seed = _integer("seed", seed, "a non-negative integer")

    @property
    def n_states(self) -> int:
        """The sensor's state: the delay line (``delay`` values) and the generator's state (1)."""
        return self.delay + 1

    def quantize(self, v: Any) -> Any:
        """:math:`q \\lfloor v / q + 1/2 \\rfloor` (CasADi or float); ``v`` itself for ``quantum = 0``."""
        q = self.quantum
        if q == 0:
            return v
        if isinstance(v, SX):
            return q * ca.floor(v / q + 0.5)
        return q * math.floor(float(v) / q + 0.5)

    def initial_state(self, y0: float) -> np.ndarray:
        """The delay line full of the quantized, noiseless ``y0`` and the generator's first state."""
        return np.array([float(self.quantize(float(y0)))] * self.delay + [_seed_state(self.seed) / LEHMER_M])

    def expressions(self, y: SX, q: SX) -> tuple[SX, SX]:
        """One sample: ``(y_meas, q_next)`` from the true output ``y`` and the sensor state ``q`` (CasADi)."""
        g = q[self.delay]
        if self.noise_std > 0:
            s0 = ca.floor(g * LEHMER_M + 0.5)  # the integer state, exactly (|error| < 1/2)
            s1 = ca.fmod(LEHMER_A * s0, LEHMER_M)
            s2 = ca.fmod(LEHMER_A * s1, LEHMER_M)
            nu = ca.sqrt(-2 * ca.log(s1 / LEHMER_M)) * ca.cos(2 * math.pi * (s2 / LEHMER_M))
            y = y + self.noise_std * nu
            g = s2 / LEHMER_M
        yq = self.quantize(y)
        if self.delay == 0:
            return yq, ca.vertcat(g)
        return q[0], ca.vertcat(q[1 : self.delay], yq, g)

    def parameters(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"measured": self.measured, "noise_std": self.noise_std, "quantum": self.quantum,
                "delay": self.delay, "seed": self.seed}

    def __repr__(self) -> str:
        return (f"Sensor(measured={self.measured!r}, noise_std={self.noise_std:g}, quantum={self.quantum:g}, "
                f"delay={self.delay}, seed={self.seed})")
