"""Linear design of the IAFC error dynamics: k, Lambda and P, paper (14)-(15), (22), (28).

Reading of ``k`` (see ``docs/differences.md``): ``k = [k1, ..., kn]`` and the error polynomial (15) is
``s^n + k1 s^(n-1) + ... + kn``. The matrix Lambda of (22) is its companion matrix, ones on the
superdiagonal and last row ``[-kn, ..., -k1]``; ``b = e_n = [0, ..., 0, 1]^T``. The feedback term
``k^T e`` of (13)/(20), with ``e = [e, e', ..., e^(n-1)]``, is ``feedback_gains(k) @ e`` with
``feedback_gains(k) = [kn, ..., k1]`` (minus the last row of Lambda), so that the ideal error
dynamics are ``e' = Lambda e``.

With the paper's ``k = [10, 1]`` and ``Q = 50 I`` the solution of (28),
``Lambda^T P + P Lambda = -Q``, is exactly the paper's ``P = [[255, 25], [25, 5]]``. (The swapped
reading, last row ``[-k1, -k2]``, is also Hurwitz but gives ``P = [[277.5, 2.5], [2.5, 27.5]]``.)

The package is the noun, as in python-control: every name is reachable from here (``hysfuzz.design.design``,
``hysfuzz.design.lyapunov_P``, ...). Inside it:

- :mod:`hysfuzz.design.poles`: the error polynomial (15), Lambda (22), the poles, the Hurwitz check, pole
  placement;
- :mod:`hysfuzz.design.lyapunov`: the checks of Q and P and the Lyapunov equation (28), with its numerics
  (conditioning, residual; issue #13);
- :mod:`hysfuzz.design.core`: :class:`Design` and :func:`design`, the linear part of the IAFC in one call;
- :mod:`hysfuzz.design.analysis`: :func:`linear_analysis` of a python-control LTI system.
"""

from __future__ import annotations

from .analysis import linear_analysis
from .core import Design, design
from .lyapunov import (
    LYAPUNOV_COND_MAX,
    P_RTOL,
    RESIDUAL_RTOL,
    SYMMETRY_RTOL,
    as_Q,
    check_lyapunov,
    check_positive_definite,
    lyapunov_condition,
    lyapunov_P,
)
from .poles import (
    check_hurwitz,
    companion,
    error_poles,
    error_polynomial,
    feedback_gains,
    format_polynomial,
    gains_from_poles,
    is_hurwitz,
)

__all__ = [
    "companion",
    "feedback_gains",
    "error_polynomial",
    "error_poles",
    "is_hurwitz",
    "check_hurwitz",
    "as_Q",
    "check_positive_definite",
    "lyapunov_P",
    "check_lyapunov",
    "lyapunov_condition",
    "gains_from_poles",
    "Design",
    "design",
    "linear_analysis",
    "format_polynomial",
    "SYMMETRY_RTOL",
    "RESIDUAL_RTOL",
    "LYAPUNOV_COND_MAX",
    "P_RTOL",
]
