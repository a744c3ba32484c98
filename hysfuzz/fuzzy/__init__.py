"""Fuzzy logic systems of the IAFC: Gaussian memberships and grid fuzzy basis functions.

The paper (section 3.2) uses a singleton fuzzifier, product inference and a centre-average
defuzzifier, (16)-(19)::

    y(x) = sum_l ybar^l prod_i mu_i^{l_i}(x_i) / sum_l prod_i mu_i^{l_i}(x_i) = theta^T xi(x)

with Gaussian memberships (32) ``mu(x) = exp(-(x - c)^2 / 2)``. Equation (33) of the paper lost the
minus sign in the exponent (a typo, see ``docs/differences.md``): Gaussians are used everywhere.

The rule base is the full grid of the per-input centre lists, so the denominator of (17)
factorises and ``xi^l(x) = prod_i mu_i^{l_i}(x_i) / sum_j mu_i^j(x_i)``. Each factor is computed
stably, by shifting the exponents of one input by their maximum (log-sum-exp style), so that a
point far outside the centres (``1e3``, ``1e150``) still gives a finite basis that sums to 1
instead of ``0/0``.

Every function here works on numpy arrays; :meth:`FuzzyBasis.symbolic`,
:meth:`FuzzyApproximator.symbolic` and :func:`gaussian` also accept CasADi ``SX``/``MX`` expressions
(for code generation and derivatives).

Inside the package: :mod:`hysfuzz.fuzzy.memberships` (:func:`gaussian`), :mod:`hysfuzz.fuzzy.basis`
(:class:`FuzzyBasis`) and :mod:`hysfuzz.fuzzy.approximator` (:class:`FuzzyApproximator`); every name is reachable
from here (``from hysfuzz.fuzzy import FuzzyBasis``).
"""

from __future__ import annotations

from .approximator import FuzzyApproximator
from .basis import FuzzyBasis
from .memberships import gaussian

__all__ = ["gaussian", "FuzzyBasis", "FuzzyApproximator"]
