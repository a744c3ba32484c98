"""The paper's three examples as ready scenarios (Section 4).

Each function returns a :class:`hysfuzz.Scenario`, a plain object that can be copied and changed
(``sc.replace(T=5)``, ``sc.controller("iafc").replace(gamma1=50)``). Choices the paper leaves open are
arguments with documented defaults; ``docs/modelling-choices.md`` lists them and their effect.
"""

from __future__ import annotations

import functools
import inspect

import casadi as ca
import numpy as np

from ._validate import finite_scalar, nonnegative, positive
from .controllers.backstepping import AdaptiveBackstepping
from .controllers.iafc import IAFC, Projection
from .errors import ParameterError
from .fuzzy import FuzzyBasis
from .hysteresis import BacklashLike
from .plant import Plant
from .reference import Reference, sinusoid
from .scenario import Deferred, Scenario

__all__ = ["example1", "example2", "example3", "EXAMPLES", "get", "paper_hysteresis"]

#: the paper's hysteresis parameters of examples 1-3 (Section 4, Example 1)
PAPER_HYSTERESIS = {"alpha": 1.0, "B": 0.345, "c": 3.1635}
#: the error-polynomial gains k = [k1, k2] of all three examples (s^2 + 10 s + 1)
PAPER_K = (10.0, 1.0)
#: the bound of the hysteresis input in all three examples, |u| <= u_s ("(7) and (8) with ... u_s = 10")
PAPER_U_S = 10.0
#: the paper's printed P of example 1: the solution of (28) for k = PAPER_K and Q = 50 I. Example 1 passes it
#: with Q = 50, so it is checked against (28) and a replace of k or Q re-derives P (IAFC Notes)
PAPER_P = ((255.0, 25.0), (25.0, 5.0))
#: Table 3: theta_g(0) of example 2, the same row for every x2 membership, one value per x1 membership
TABLE3_ROW = (0.126, 0.136, 0.146, 0.136, 0.126)


def paper_hysteresis() -> BacklashLike:
    """The backlash-like hysteresis of all three examples: alpha = 1, B = 0.345, c = 3.1635."""
    return BacklashLike(**PAPER_HYSTERESIS)


@functools.lru_cache(maxsize=1)
def _example1_parts() -> tuple[FuzzyBasis, FuzzyBasis, Reference]:
    """Example 1's pieces that no argument changes: the f and g bases and the reference (frozen values, so one
    instance serves every build; a sweep builds example 1 once per run)."""
    cf = [-10.0, -5.0, 0.0, 5.0, 10.0]
    cg = [1.0, 1.5, 3.0]
    return FuzzyBasis([cf, cf], name="xi"), FuzzyBasis([cg, cg], name="eta"), sinusoid(0.5, 2.3)


@functools.lru_cache(maxsize=1)
def _example1_laws() -> tuple[ca.Function, ca.Function]:
    """F(x, a) and g(x) of (31) as CasADi Functions, built once.

    A build calls them on the plant's symbols: one call each gives the same expression (the same serialisation,
    hence the same plant key and compiled loop) as writing the law out, at a fraction of the cost of a dozen
    Python-level CasADi operations (a sweep builds example 1 once per run).
    """
    x, a = ca.SX.sym("x", 2), ca.SX.sym("a")
    F = a * (1 - ca.exp(-x[1])) / (1 + ca.exp(-x[1]))
    g = 2 + ca.sin(x[0] * x[1])
    return ca.Function("example1_F", [x, a], [F]), ca.Function("example1_g", [x], [g])


def example1(seed: int = 0, *, a: float = 1.0, u_max: float = PAPER_U_S) -> Scenario:
    r"""Example 1, paper (31): :math:`\dot x_2 = a\,\frac{1 - e^{-x_2}}{1 + e^{-x_2}} + (2 + \sin(x_1 x_2))\,w(u)`.

    :math:`x(0) = [0.3, 0]`, :math:`y_m = 0.5\sin(2.3 t)`, hysteresis alpha = 1, B = 0.345, c = 3.1635.
    IAFC: f-basis centres [-10, -5, 0, 5, 10] on both inputs (25 rules), g-basis [1, 1.5, 3] (9 rules),
    width 1; gamma1 = 35, gamma2 = 1, k = [10, 1], P = [[255, 25], [25, 5]] (Q = 50 I; the printed P is given with
    Q = 50 and checked against (28), so ``controller("iafc").replace(k=...)`` solves (28) again for the new k);
    :math:`\theta_f(0)`, :math:`\theta_g(0)` uniform in [0, 1].

    Parameters
    ----------
    seed : int
        Seed of ``numpy.random.default_rng`` drawing theta_f(0) (25 values) then theta_g(0) (9 values); the
        paper's draw is unknown.
    a : float
        The plant parameter a (the paper: 1).
    u_max : float
        Actuator saturation (units of u): the paper's u_s = 10 of (5)-(8) by default; ``inf`` for none
        (see :mod:`hysfuzz.controllers.limits`).
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed must be a non-negative integer (got {seed!r})")
    if not isinstance(a, (ca.SX, ca.MX)):  # a CasADi symbol is a parametric build (hysfuzz.sweep)
        a = finite_scalar("a", a)
    hyst = paper_hysteresis()
    F1, g1 = _example1_laws()  # a (1 - e^{-x2}) / (1 + e^{-x2}) and 2 + sin(x1 x2)
    plant = Plant(2, F=lambda x, t: F1(x, a), g=lambda x, t: g1(x), hysteresis=hyst, name="example1")
    rng = np.random.default_rng(seed)
    theta_f0 = rng.uniform(0.0, 1.0, 25)
    theta_g0 = rng.uniform(0.0, 1.0, 9)
    basis_f, basis_g, reference = _example1_parts()
    iafc = IAFC.for_plant(
        plant, basis_f, basis_g, PAPER_K,
        gamma1=35.0, gamma2=1.0, Q=50.0, P=PAPER_P, theta_f0=theta_f0, theta_g0=theta_g0,
    )
    return Scenario(  # the ABC is built when it is first read (a run or sweep of the IAFC does not build it)
        name="example1", u_max=u_max, plant=plant, reference=reference, x0=[0.3, 0.0],
        controllers={"iafc": iafc, "abc": Deferred(_abc_example1, plant)}, T=20.0,
        paper={"mse": {"iafc": 3.4384e-4, "abc": 7.5602e-4}, "table": "Table 1", "figures": "Figs 5-7"},
        description=(
            "Paper (31): a = 1, g = 2 + sin(x1 x2), x(0) = [0.3, 0], y_m = 0.5 sin(2.3 t). "
            f"theta_f(0), theta_g(0) uniform in [0, 1] from default_rng({seed}) (the paper's draw is unknown)."
        ),
    )


@functools.lru_cache(maxsize=1)
def _pendulum_laws() -> ca.Function:
    """``x -> (F, g)`` of (35) as one CasADi Function, built once (as :func:`_example1_laws`)."""
    x = ca.SX.sym("x", 2)
    return ca.Function("example2_Fg", [x], list(_pendulum_terms(x)))


def _pendulum_terms(x, g0=9.8, mc=1.0, m=0.1, l=0.5):
    den = l * (4.0 / 3.0 - m * ca.cos(x[0]) ** 2 / (mc + m))
    F = (g0 * ca.sin(x[0]) - m * x[1] ** 2 * ca.cos(x[0]) * ca.sin(x[0]) / (mc + m)) / den
    G = (ca.cos(x[0]) / (mc + m)) / den
    return F, G


def example2(theta_f0: str | np.ndarray = "zeros", seed: int = 0, *, u_max: float = PAPER_U_S) -> Scenario:
    r"""Example 2, paper (35): the inverted pendulum with backlash-like hysteresis.

    g = 9.8 m/s^2, m_c = 1 kg, m = 0.1 kg, l = 0.5 m; :math:`x(0) = [\pi/12, 0]`,
    :math:`y_m = (\pi/30)\sin t`. IAFC: centres [-pi/6, -pi/12, 0, pi/12, pi/6] on both inputs for both bases
    (25 rules each), gamma1 = 50, gamma2 = 0.1, k = [10, 1], Q = 50 I; theta_g(0) from Table 3.

    Parameters
    ----------
    theta_f0 : {"zeros", "uniform"} or array_like
        Table 2 (theta_f(0)) is missing from the paper's text. Default ``"zeros"``: no prior knowledge of F,
        the neutral choice; ``"uniform"``: uniform in [0, 1] from ``default_rng(seed)`` like example 1; or 25
        values.
    seed : int
        Seed for ``theta_f0="uniform"``.
    u_max : float
        Actuator saturation (units of u): the paper's u_s = 10 of (5)-(8) by default; ``inf`` for none
        (see :mod:`hysfuzz.controllers.limits`).
    """
    hyst = paper_hysteresis()
    plant = Plant(
        2,
        F=lambda x, t: _pendulum_laws()(x)[0],
        g=lambda x, t: _pendulum_laws()(x)[1],
        hysteresis=hyst,
        name="example2",
        state_names=("angle", "angular_velocity"),
    )
    cs = [-np.pi / 6, -np.pi / 12, 0.0, np.pi / 12, np.pi / 6]
    if isinstance(theta_f0, str):
        if theta_f0 == "zeros":
            tf0 = np.zeros(25)
        elif theta_f0 == "uniform":
            tf0 = np.random.default_rng(seed).uniform(0.0, 1.0, 25)
        else:
            raise ParameterError(f"theta_f0 must be 'zeros', 'uniform' or 25 values (got {theta_f0!r})")
    else:
        tf0 = np.asarray(theta_f0, dtype=float)
    # Table 3: rows are x2's memberships, columns x1's; every row is TABLE3_ROW. C order (x1 slow, x2 fast):
    theta_g0 = np.repeat(np.asarray(TABLE3_ROW), 5)
    iafc = IAFC.for_plant(
        plant, FuzzyBasis([cs, cs], name="xi"), FuzzyBasis([cs, cs], name="eta"), PAPER_K,
        gamma1=50.0, gamma2=0.1, Q=50.0, theta_f0=tf0, theta_g0=theta_g0,
    )
    return Scenario(
        name="example2", u_max=u_max, plant=plant, reference=sinusoid(np.pi / 30, 1.0), x0=[np.pi / 12, 0.0],
        controllers={"iafc": iafc, "abc": Deferred(_abc_example2, plant)}, T=20.0,
        paper={"mse": {"iafc": 8.5397e-5, "abc": 1.697e-4}, "table": "Table 4", "figures": "Figs 8-9"},
        description=(
            "Paper (35): inverted pendulum, g = 9.8, m_c = 1, m = 0.1, l = 0.5, x(0) = [pi/12, 0], "
            "y_m = (pi/30) sin t. theta_g(0) from Table 3; Table 2 (theta_f(0)) is missing from the paper: "
            f"theta_f0 = {theta_f0 if isinstance(theta_f0, str) else 'given'}."
        ),
    )


def example3(projection_eps: float = 0.1, friction_eps: float = 1e-3, g_v: float = 9.8, *,
             u_max: float = PAPER_U_S) -> Scenario:
    r"""Example 3, paper (36)-(37): a single-link manipulator with Coulomb and viscous friction.

    :math:`J\ddot q = -d_r\dot q - m_r g_v l_r\cos q + w - (\mathrm{sgn}(\dot q) c_r + v_r\dot q)`,
    :math:`m_r = 5 + 4\sin t`, :math:`l_r = 0.25`, :math:`d_r = 2`, :math:`v_r = 0.3`, :math:`c_r = 1.5`,
    :math:`J = 1.33\,m_r l_r^2`, :math:`x(0) = [\pi/6, 0]`, :math:`y_m = \sin t`. IAFC: centres as in example
    2, gamma1 = 50, gamma2 = 1 (the paper prints "gamma1 = 1", a typo), theta_f(0) = theta_g(0) = 0.

    Parameters
    ----------
    projection_eps : float
        theta_g(0) = 0 makes g-hat = 0 and (20) divide by zero: Wang's projection keeps every theta_g,i
        >= projection_eps (so g-hat >= projection_eps) and theta_g starts there. The paper does not say which
        safeguard it used.
    friction_eps : float
        sgn(x2) in (37) is smoothed to tanh(x2 / friction_eps) (rad/s) so that CVODES can integrate it;
        0 keeps the exact sign (fine for the sampled mode, hard for the variable-step solver).
    g_v : float
        Gravity in (36) (m/s^2); the paper does not print its value.
    u_max : float
        Actuator saturation (units of u): the paper's u_s = 10 of (5)-(8) by default; ``inf`` for none
        (see :mod:`hysfuzz.controllers.limits`).
    """
    projection_eps = positive("projection_eps", projection_eps)
    friction_eps = nonnegative("friction_eps", friction_eps)
    if not isinstance(g_v, (ca.SX, ca.MX)):  # a CasADi symbol is a parametric build (hysfuzz.sweep)
        g_v = finite_scalar("g_v", g_v)
    hyst = paper_hysteresis()
    l_r, d_r, v_r, c_r = 0.25, 2.0, 0.3, 1.5

    def m_r(t):
        return 5.0 + 4.0 * ca.sin(t)

    def J(t):
        return 1.33 * m_r(t) * l_r**2

    def sgn(v):
        return ca.sign(v) if friction_eps == 0 else ca.tanh(v / friction_eps)

    plant = Plant(
        2,
        F=lambda x, t: -(d_r * x[1] + m_r(t) * g_v * l_r * ca.cos(x[0])) / J(t),
        g=lambda x, t: 1.0 / J(t),
        disturbance=lambda x, t: -(sgn(x[1]) * c_r + v_r * x[1]) / J(t),
        hysteresis=hyst,
        name="example3",
        state_names=("angle", "angular_velocity"),
    )
    cs = [-np.pi / 6, -np.pi / 12, 0.0, np.pi / 12, np.pi / 6]
    iafc = IAFC.for_plant(
        plant, FuzzyBasis([cs, cs], name="xi"), FuzzyBasis([cs, cs], name="eta"), PAPER_K,
        gamma1=50.0, gamma2=1.0, Q=50.0, theta_f0=np.zeros(25), theta_g0=np.zeros(25),
        projection=Projection(eps=projection_eps),
    )
    return Scenario(
        name="example3", u_max=u_max, plant=plant, reference=sinusoid(1.0, 1.0), x0=[np.pi / 6, 0.0],
        controllers={"iafc": iafc, "abc": Deferred(_abc_example3, plant, sgn)}, T=20.0,
        paper={"mse": {"iafc": None, "abc": None}, "table": "Table 5 (no numbers in the text)",
               "figures": "Figs 10-11"},
        description=(
            "Paper (36)-(37): single-link manipulator, m_r = 5 + 4 sin t, l_r = 0.25, d_r = 2, v_r = 0.3, "
            "c_r = 1.5, J = 1.33 m_r l_r^2, x(0) = [pi/6, 0], y_m = sin t. theta_f(0) = theta_g(0) = 0 with "
            f"projection eps = {projection_eps:g}; sgn(x2) smoothed by tanh(x2/{friction_eps:g})."
        ),
    )


# -- the adaptive backstepping baseline (ABC) of each example: the paper's gains, a documented regressor -----
# The paper gives only c_1 and gamma = Gamma = eta for the ABC of [20]; every c_i is c_1, theta_hat(0) = 0,
# D_hat(0) = 0 and rho_hat(0) = 1/(g(x0, 0) c) (the plant's gain at the initial state as a nominal b).
# See docs/abc.md for why each regressor is what it is.


def _abc_example1(plant: Plant) -> AdaptiveBackstepping:
    """ABC of example 1: phi = (1 - e^-x2)/(1 + e^-x2), the drift of (31) exactly (theta = a = 1)."""
    return AdaptiveBackstepping.for_plant(
        plant, lambda x: (1 - ca.exp(-x[1])) / (1 + ca.exp(-x[1])), 15.0, x0=[0.3, 0.0],
        gamma=0.5, Gamma=0.5, eta=0.5,
    )


def _abc_example2(plant: Plant) -> AdaptiveBackstepping:
    """ABC of example 2: phi = [sin x1, x2^2 cos x1 sin x1 / (m_c + m)], the numerator terms of F in (35).

    The denominator l (4/3 - m cos^2 x1 / (m_c + m)) varies by about 7 % over all x1 and is absorbed into theta;
    the gain b = cos x1 / ((m_c + m) l (4/3 - ...)) is not constant, so [20]'s constant-b assumption holds
    only approximately (b varies by < 4 % for |x1| <= pi/12).
    """
    return AdaptiveBackstepping.for_plant(
        plant, lambda x: ca.vertcat(ca.sin(x[0]), x[1] ** 2 * ca.cos(x[0]) * ca.sin(x[0]) / 1.1), 35.0,
        x0=[np.pi / 12, 0.0], gamma=0.6, Gamma=0.6, eta=0.6,
    )


def _abc_example3(plant: Plant, sgn) -> AdaptiveBackstepping:
    """ABC of example 3: phi = [x2, cos x1, sgn(x2)] (sgn smoothed as in the plant), the structure of (36)-(37).

    The gravity term's coefficient g_v / (1.33 l_r) is constant (m_r cancels); the viscous and Coulomb terms'
    coefficients and the gain b = 1/J carry 1/m_r(t), m_r = 5 + 4 sin t, so they vary by a factor 9 in time:
    [20]'s constant-parameter assumption does not hold and the adaptation has to track them.
    """
    return AdaptiveBackstepping.for_plant(
        plant, lambda x: ca.vertcat(x[1], ca.cos(x[0]), sgn(x[1])), 35.0, x0=[np.pi / 6, 0.0],
        gamma=0.7, Gamma=0.7, eta=0.7,
    )


EXAMPLES = {"example1": example1, "example2": example2, "example3": example3}


@functools.cache
def _parameters(fn) -> tuple[str, ...]:
    return tuple(inspect.signature(fn).parameters)


def get(name: str, **kwargs) -> Scenario:
    """The example called ``name`` (``example1``, ``example2``, ``example3``)."""
    try:
        fn = EXAMPLES[name]
    except KeyError:
        raise ParameterError(f"example must be one of {sorted(EXAMPLES)} (got {name!r})") from None
    known = list(_parameters(fn))
    unknown = sorted(set(kwargs) - set(known))
    if unknown:
        raise ParameterError(f"{name} has no parameter {', '.join(map(repr, unknown))} (its parameters: {known})")
    return fn(**kwargs)
