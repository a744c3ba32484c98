"""python-control interop: the closed loop as a ``control.NonlinearIOSystem``, and back.

* :meth:`hysfuzz.Plant.to_nlsys`: the plant with its hysteresis (input u and u', or u through the actuator);
* :func:`closed_loop_nlsys`: the closed loop of the
  ``continuous`` mode of :func:`hysfuzz.simulate` with the reference as input;
* :meth:`hysfuzz.SimulationResult.to_timeresponse`: a run as ``control.TimeResponseData``;
* :meth:`hysfuzz.Plant.linearize`: the linearisation at an operating point as ``control.StateSpace``.

python-control's conventions: signals are arrays ``(n_signals, N)`` (time last), callables are
``f(t, x, u, params)``. hysfuzz's arrays are ``(N, n)``; the conversions here transpose.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from ._validate import label, positive
from .controllers.base import Controller
from .errors import ParameterError
from .scenario import Scenario
from .simulation.continuous import _Continuous
from .simulation.run import _resolve

__all__ = ["closed_loop_nlsys", "closed_loop_initial_state", "reference_inputs"]

if TYPE_CHECKING:  # python-control is imported where used: it takes a second to import
    import control


def _settings(tau: float, tau_s: float | None) -> dict[str, Any]:
    tau = positive("tau", tau)
    tau_s = tau if tau_s is None else positive("tau_s", tau_s)
    # the integrator options are not used here (python-control integrates), only the ODE's shape
    return dict(dt=1e-3, tau=tau, tau_s=tau_s, rtol=1e-8, atol=1e-10, max_num_steps=1,
                max_step=None, chunk=1.0)


def closed_loop_nlsys(
    scenario: Scenario,
    controller: str | Controller = "iafc",
    *,
    tau: float = 1e-3,
    tau_s: float | None = None,
    name: str | None = None,
) -> control.NonlinearIOSystem:
    r"""The closed loop of ``scenario`` with ``controller`` as a python-control ``NonlinearIOSystem``.

    It is the ODE of the ``continuous`` mode of :func:`hysfuzz.simulate` with the same ``tau`` and ``tau_s``
    (the same CasADi expressions: :meth:`_Continuous.closed_loop`), except that the reference is an
    input instead of the scenario's y_m(t).

    Parameters
    ----------
    scenario : Scenario
        Plant (with hysteresis) and controllers; its reference is not used (give it as the input).
    controller : str or Controller
        A name in ``scenario.controllers`` or a Controller for the plant's order.
    tau : float
        As in :func:`hysfuzz.simulate`: the actuator time constant (s).
    tau_s : float, optional
        As in :func:`hysfuzz.simulate`: the direction detector's time constant (s), default ``tau`` (the
        detector's band and boundary layer are the controller's).
    name : str, optional
        System name (default ``<scenario>_<controller>``).

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``y_m, y_m_d1, ..., y_m_dn`` (the reference and its n derivatives: the controller needs them;
        :func:`reference_inputs` evaluates them on a time grid); states the plant's, the hysteresis's
        (``h_<name>``), the actuator ``u_a``, the controller's (``theta_f[0]``, ...) and the direction
        detector's ``p``; outputs ``y``, ``e`` (= y_m - y), ``u`` (the actuator state, the hysteresis input),
        ``u_cmd`` (the controller's command) and ``w``. The initial state of a run is
        :func:`closed_loop_initial_state`.

    Notes
    -----
    With the default ``tau = 1e-3`` s the ODE is stiff: integrate it with an implicit method,
    ``control.input_output_response(sys, t, U, X0, solve_ivp_method="LSODA")`` (or ``"BDF"``/``"Radau"``).
    python-control interpolates the inputs linearly between the given times, so give them on a fine grid
    (the 1-ms grid of hysfuzz's runs).

    Examples
    --------
    >>> import control, hysfuzz
    >>> sc = hysfuzz.examples.example1()
    >>> sys = hysfuzz.interop.closed_loop_nlsys(sc, "abc")
    >>> t = np.linspace(0.0, 1.0, 1001)
    >>> resp = control.input_output_response(sys, t, hysfuzz.interop.reference_inputs(sc, t),
    ...     hysfuzz.interop.closed_loop_initial_state(sc, "abc"), solve_ivp_method="LSODA")  # doctest: +SKIP
    """
    name = label("name", name, optional=True)
    ctrl = _resolve(scenario, controller)
    if scenario.observer is not None:  # the system below is the state-feedback loop: not this scenario's
        raise ParameterError(f"{scenario.name} has a sensor and an observer (output feedback): its loop is sampled "
                             "at the measurements and has no continuous-time NonlinearIOSystem; use simulate()")
    loop = _Continuous(scenario, ctrl, _settings(tau, tau_s))
    n = scenario.plant.n
    t = ca.SX.sym("t")
    r = ca.SX.sym("r", n + 1)
    Xdot, (u_cmd, _s, w, _diag) = loop.closed_loop(loop.X, t, r)
    x, _h, ua, _z, _vf = loop.split(loop.X)
    outs = ca.densify(ca.vertcat(x[0], r[0] - x[0], ua, u_cmd, w))
    fn = ca.Function("closed_loop_nlsys", [t, loop.X, r], [ca.densify(Xdot), outs], {"cse": True})

    def updfcn(tt: float, X: np.ndarray, U: np.ndarray, params: dict) -> np.ndarray:
        return np.asarray(fn(tt, X, U)[0], dtype=float).ravel()

    def outfcn(tt: float, X: np.ndarray, U: np.ndarray, params: dict) -> np.ndarray:
        return np.asarray(fn(tt, X, U)[1], dtype=float).ravel()

    states = (list(scenario.plant.state_names) + [f"h_{nm}" for nm in scenario.plant.hysteresis.state_names]
              + ["u_a"] + [f"{nm}[{j}]" for nm, size in ctrl.blocks.items() for j in range(size)] + ["p"])
    if len(states) != loop.nX:
        raise ParameterError(f"internal: {len(states)} state names for {loop.nX} states")
    import control  # here, not at import: python-control takes a second to import

    return control.nlsys(
        updfcn, outfcn, inputs=["y_m"] + [f"y_m_d{i}" for i in range(1, n + 1)],
        outputs=["y", "e", "u", "u_cmd", "w"], states=states, name=name or f"{scenario.name}_{ctrl.name}",
    )


def closed_loop_initial_state(scenario: Scenario, controller: str | Controller = "iafc") -> np.ndarray:
    """The initial state of :func:`closed_loop_nlsys`: the one :func:`hysfuzz.simulate` starts from
    (the scenario's x0, hysteresis rest at u0, omega0, the actuator at u0, the controller's initial state, the
    direction detector at u0)."""
    ctrl = _resolve(scenario, controller)
    return np.concatenate([scenario.x0, scenario.initial_hysteresis_state(), [scenario.u0], ctrl.initial_state(),
                           _Continuous.initial_aux(scenario.u0)])


def reference_inputs(scenario: Scenario, t: Any) -> np.ndarray:
    """The scenario's reference and its n derivatives on the times ``t``: the inputs of
    :func:`closed_loop_nlsys`, shape ``(n + 1, N)``."""
    return np.atleast_2d(scenario.reference(np.asarray(t, dtype=float), scenario.plant.n))
