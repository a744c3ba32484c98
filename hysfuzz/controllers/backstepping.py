r"""The adaptive backstepping controller (ABC) baseline, after Zhou, Wen and Zhang (IEEE TAC 49(10), 2004).

The paper compares its IAFC with "the adaptive backstepping control (ABC) method in [20]" and gives only the
ABC's gains. The law below is a *reconstruction* of reference [20] from its class (backstepping with a
linear-in-the-parameters drift, an unknown constant gain and a bounded hysteresis displacement) and its
notation, derived in ``docs/abc.md``; it is not a transcription of [20]. See ``docs/abc.md``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from .._validate import finite_vector, nonnegative, positive, real_array
from ..errors import ParameterError
from .base import Controller

__all__ = ["AdaptiveBackstepping", "ROBUST_TERMS"]

SX = ca.SX

#: the forms of the robust term: the sign of [20] or its tanh smoothing
ROBUST_TERMS = ("sign", "tanh")


class AdaptiveBackstepping(Controller):
    r"""Adaptive backstepping controller (ABC) of an order-n plant, a reconstruction of Zhou, Wen, Zhang (2004).

    Plant class: :math:`\dot x_i = x_{i+1}` (i < n), :math:`\dot x_n = \theta^T\varphi(x) + b\,w(u)`,
    :math:`w = c\,u + d_1(u)` with :math:`d_1` bounded, :math:`b > 0` and :math:`c > 0` unknown constants;
    :math:`\rho = 1/(b c)`. With the reference :math:`y_r` and its derivatives (``r`` = :math:`[y_r, \dots,
    y_r^{(n)}]`), for i = 1..n:

    .. math::
        z_1 = x_1 - y_r,\quad \alpha_1 = -c_1 z_1,\qquad
        z_i = x_i - y_r^{(i-1)} - \alpha_{i-1},

    .. math::
        \alpha_i = -c_i z_i - z_{i-1} + \sum_{k=1}^{i-1}\left(
            \frac{\partial\alpha_{i-1}}{\partial x_k}\,x_{k+1}
            + \frac{\partial\alpha_{i-1}}{\partial y_r^{(k-1)}}\,y_r^{(k)}\right),

    and the last step, with the estimates :math:`\hat\theta` (of :math:`\theta`), :math:`\hat\rho`
    (of :math:`\rho`) and :math:`\hat D` (of :math:`D = b\,\sup|d_1|`):

    .. math::
        \bar\alpha_n = -c_n z_n - z_{n-1} - \hat\theta^T\varphi(x) + y_r^{(n)}
            + \sum_{k=1}^{n-1}\left(\frac{\partial\alpha_{n-1}}{\partial x_k}\,x_{k+1}
            + \frac{\partial\alpha_{n-1}}{\partial y_r^{(k-1)}}\,y_r^{(k)}\right)
            - \hat D\,\sigma(z_n), \qquad u = \hat\rho\,\bar\alpha_n,

    .. math::
        \dot{\hat\theta} = \Gamma\,\varphi(x)\,z_n, \qquad \dot{\hat\rho} = -\gamma\,\bar\alpha_n z_n,
        \qquad \dot{\hat D} = \eta\,|z_n|,

    where :math:`\sigma(z_n)` is :math:`\mathrm{sgn}(z_n)` (``robust="sign"``, as in [20]) or
    :math:`\tanh(z_n/\epsilon)` (``robust="tanh"``). For n = 1 the terms in :math:`z_0` and the sums vanish.
    The partial derivatives of every :math:`\alpha_i` are formed by :func:`casadi.jacobian` on symbols, so any
    order n works. Units: u in units of the hysteresis input; :math:`z_i` in units of :math:`x_i`.

    With :math:`V = \sum_i z_i^2/2 + \tilde\theta^T\Gamma^{-1}\tilde\theta/2 + b c\,\tilde\rho^2/(2\gamma)
    + \tilde D^2/(2\eta)` (tilde = true minus estimate) the laws give
    :math:`\dot V \le -\sum_i c_i z_i^2` for the sign, and
    :math:`\dot V \le -\sum_i c_i z_i^2 + 0.2785\,\epsilon\,\hat D` for the tanh form
    (:math:`|z| - z\tanh(z/\epsilon) \le 0.2785\,\epsilon`).

    Parameters
    ----------
    n : int
        Order of the plant, ``n >= 1``.
    phi : callable
        The regressor :math:`\varphi`: ``phi(x)`` builds a CasADi column (p x 1) from an SX column ``x``
        (n x 1) with CasADi functions. It is evaluated once on symbols and checked.
    c : float or array_like
        The gains :math:`c_1, \dots, c_n`, each > 0; a scalar sets every :math:`c_i = c_1` (the paper gives
        only :math:`c_1`).
    gamma : float
        Adaptation rate :math:`\gamma > 0` of :math:`\hat\rho`.
    Gamma : float or array_like
        Adaptation gain :math:`\Gamma` of :math:`\hat\theta`: a scalar > 0 (:math:`\Gamma I`) or the p
        positive diagonal entries.
    eta : float
        Adaptation rate :math:`\eta > 0` of :math:`\hat D`.
    theta_hat0 : array_like, optional
        :math:`\hat\theta(0)`, p values (default zeros: no prior knowledge of :math:`\theta`).
    rho_hat0 : float
        :math:`\hat\rho(0) > 0`, the initial estimate of :math:`1/(b c)`. Default 1 (b c = 1); [20] and the
        paper give none. :meth:`for_plant` uses :math:`1/(g(x_0, 0)\,c)` from the plant's nominal gain.
    D_hat0 : float
        :math:`\hat D(0) \ge 0` (default 0).
    robust : {"tanh", "sign"}
        The robust term's form. Default ``"tanh"``: a smooth right-hand side, which CVODES (continuous mode)
        integrates without chattering; ``"sign"`` is [20]'s form, fine in sampled mode.
    robust_eps : float
        Width :math:`\epsilon > 0` of ``tanh(z_n / eps)`` (units of :math:`x_n`); ignored for ``"sign"``.

    Notes
    -----
    The law does not use ``s`` (the estimate of sgn(du/dt)): the ABC treats the whole hysteresis
    displacement as a bounded disturbance instead of compensating it.
    """

    name = "abc"

    def __init__(
        self,
        n: int,
        phi: Callable[[SX], Any],
        c: Any,
        *,
        gamma: float,
        Gamma: Any,
        eta: float,
        theta_hat0: Any = None,
        rho_hat0: float = 1.0,
        D_hat0: float = 0.0,
        robust: str = "tanh",
        robust_eps: float = 1e-2,
    ) -> None:
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
            raise ParameterError(f"n must be a positive integer (got n={n!r})")
        self._n = int(n)
        # the gains c_1..c_n
        c_arr = real_array("c", c)
        if c_arr.ndim > 1:
            raise ParameterError(f"c must be a positive number or {self._n} positive numbers (got {c!r})")
        if c_arr.ndim == 0:
            c_arr = np.full(self._n, positive("c", float(c_arr)))
        if c_arr.size != self._n:
            raise ParameterError(f"c must be a scalar or have length n = {self._n} (got length {c_arr.size})")
        for i, ci in enumerate(c_arr):
            positive(f"c_{i + 1}", ci)
        self.c = c_arr
        self.gamma = positive("gamma", gamma)
        self.eta = positive("eta", eta)
        # the regressor
        if not callable(phi):
            raise ParameterError(f"phi must be a callable phi(x) returning a CasADi column (got {phi!r})")
        self.phi = phi
        self._xs = SX.sym("x", self._n)
        try:
            out = phi(self._xs)
        except Exception as exc:
            raise ParameterError(
                f"phi must build a CasADi column from x ({self._n} x 1) with casadi functions: "
                f"{str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__}"
            ) from None
        if isinstance(out, (list, tuple)):
            raise ParameterError(
                f"phi must return a CasADi column: use casadi.vertcat(...) (it returned a Python "
                f"{type(out).__name__} of {len(out)} entries)"
            )
        try:
            ph = SX(out)
        except Exception:
            raise ParameterError(
                f"phi must return a CasADi column (casadi.vertcat(...)); it returned {type(out).__name__}"
            ) from None
        if ph.shape[1] != 1 or ph.shape[0] < 1:
            raise ParameterError(f"phi must return a column (p x 1), p >= 1 (got shape {ph.shape})")
        try:
            ca.Function("phi", [self._xs], [ph])
        except RuntimeError:
            raise ParameterError("phi must depend on x only (it uses other CasADi symbols)") from None
        self._phi_expr = ph
        p = ph.shape[0]
        self.p = int(p)
        G = real_array("Gamma", Gamma)
        if G.ndim > 1:
            raise ParameterError(f"Gamma must be a positive number or {p} positive numbers (got {Gamma!r})")
        if G.ndim == 0:
            G = np.full(p, positive("Gamma", float(G)))
        if G.size != p:
            raise ParameterError(f"Gamma must be a scalar or have length p = {p} (got length {G.size})")
        for i, gi in enumerate(G):
            positive(f"Gamma[{i}]", gi)
        self.Gamma = G
        self.theta_hat0 = np.zeros(p) if theta_hat0 is None else finite_vector("theta_hat0", theta_hat0, p)
        self.rho_hat0 = positive("rho_hat0", rho_hat0)
        self.D_hat0 = nonnegative("D_hat0", D_hat0)
        if robust not in ROBUST_TERMS:
            raise ParameterError(f"robust must be one of {ROBUST_TERMS} (got {robust!r})")
        self.robust = robust
        self.robust_eps = positive("robust_eps", robust_eps) if robust == "tanh" else nonnegative(
            "robust_eps", robust_eps)
        self._derive()

    def _derive(self) -> None:
        """The backstepping recursion from the gains: from numbers here, from symbols in a template
        (:meth:`~hysfuzz.controllers.Controller.parametric`), whose symbols become the core's last input."""
        params = self.__dict__.get("_template_params")
        core = self._build_core(params)
        self._core = core if params is None else (lambda x, r, th, dh: core(x, r, th, dh, params))

    def parametric_shapes(self) -> dict[str, tuple[int, ...]]:
        """``c`` (n), ``gamma``, ``eta``, ``Gamma`` (p), ``rho_hat0``, ``D_hat0`` and, with the tanh term,
        ``robust_eps``; the recursion is rebuilt from the symbols."""
        out: dict[str, tuple[int, ...]] = {"c": (self._n,), "gamma": (), "eta": (), "Gamma": (self.p,),
                                           "rho_hat0": (), "D_hat0": ()}
        if self.robust == "tanh":
            out["robust_eps"] = ()
        return out

    def _key_fields(self) -> dict[str, Any]:
        # phi is a user callable: keyed by the CasADi expression it built, not by identity
        return {**self._init_args, "phi": self._phi_expr, "c": self.c, "Gamma": self.Gamma,
                "theta_hat0": self.theta_hat0}

    @classmethod
    def for_plant(
        cls, plant: Any, phi: Callable[[SX], Any], c: Any, *, x0: Any = None, **kw: Any
    ) -> AdaptiveBackstepping:
        r"""An ABC for ``plant`` whose :math:`\hat\rho(0)` is :math:`1/(g(x_0, 0)\,c)` unless given.

        :math:`g(x_0, 0)` is the plant's gain at the initial state (a nominal b) and c the hysteresis slope
        (3): the estimate a designer with a nominal model would start from.

        Parameters
        ----------
        plant : Plant
            The plant (its order, gain g and hysteresis slope are used).
        phi, c :
            As in the constructor.
        x0 : array_like, optional
            Where the nominal gain is taken (default the origin).
        **kw :
            The other constructor arguments.
        """
        x0 = np.zeros(plant.n) if x0 is None else plant.check_state(x0, "x0")
        if "rho_hat0" not in kw:
            b_nom = float(plant.g(x0, 0.0))
            if b_nom <= 0:
                raise ParameterError(f"the plant's gain at x0 is {b_nom:g} <= 0: give rho_hat0 explicitly")
            kw["rho_hat0"] = 1.0 / (b_nom * plant.hysteresis.slope)
        return cls(plant.n, phi, c, **kw)

    # -- the recursion, once on symbols --------------------------------------------------------------------
    def _build_core(self, params: SX | None = None) -> ca.Function:
        """CasADi Function ``(x, r, theta_hat, D_hat) -> (z, abar_n, theta_hat^T phi)`` of the recursion.

        ``params``: the symbols the gains are made of when they are symbols (the C export's runtime
        parameters), an extra last input.
        """
        n = self._n
        x = self._xs
        r = SX.sym("r", n + 1)
        th = SX.sym("theta_hat", self.p)
        Dh = SX.sym("D_hat")
        zs: list[SX] = []
        alpha_prev: SX = SX(0)

        def derivative_terms(alpha: SX, i: int) -> SX:
            # sum_{k<i} d alpha/d x_k x_{k+1} + d alpha/d y_r^(k-1) y_r^(k)   (k = 1..i-1, 0-based k-1)
            if i == 1:
                return SX(0)
            dx = ca.jacobian(alpha, x[: i - 1])
            dr = ca.jacobian(alpha, r[: i - 1])
            return ca.mtimes(dx, x[1:i]) + ca.mtimes(dr, r[1:i])

        for i in range(1, n + 1):  # 1-based step index
            zi = x[0] - r[0] if i == 1 else x[i - 1] - r[i - 1] - alpha_prev
            zs.append(zi)
            if i < n:
                a = -self.c[i - 1] * zi + derivative_terms(alpha_prev, i)
                if i > 1:
                    a = a - zs[i - 2]
                alpha_prev = a
        zn = zs[-1]
        th_phi = ca.dot(th, self._phi_expr)
        sigma = ca.sign(zn) if self.robust == "sign" else ca.tanh(zn / self.robust_eps)
        abar = -self.c[n - 1] * zn - th_phi + r[n] + derivative_terms(alpha_prev, n) - Dh * sigma
        if n > 1:
            abar = abar - zs[n - 2]
        return ca.Function(
            "abc_core", [x, r, th, Dh] + ([] if params is None else [params]),
            [ca.vertcat(*zs), abar, th_phi, self._phi_expr],
            ["x", "r", "theta_hat", "D_hat"] + ([] if params is None else ["p"]), ["z", "abar", "theta_phi", "phi"],
        )

    def _pieces(self, x: Any, z: Any, r: Any) -> dict[str, Any]:
        b = self.split(z)
        zs, abar, th_phi, ph = self._core(x, r, b["theta_hat"], b["D_hat"])
        return {"z": zs, "abar": abar, "theta_phi": th_phi, "phi": ph, "rho_hat": b["rho_hat"]}

    # -- interface -------------------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Order n of the plant."""
        return self._n

    @property
    def blocks(self) -> dict[str, int]:
        """The controller state: ``theta_hat`` (p), ``rho_hat`` (1), ``D_hat`` (1)."""
        return {"theta_hat": self.p, "rho_hat": 1, "D_hat": 1}

    @property
    def parameters(self) -> dict[str, Any]:
        """The design parameters (c_i, gamma, Gamma, eta, robust term, initial estimates), JSON-ready."""
        return {
            "n": self._n, "c": self.c.tolist(), "gamma": self.gamma, "Gamma": self.Gamma.tolist(), "eta": self.eta,
            "p": self.p, "phi": str(self._phi_expr), "theta_hat0": self.theta_hat0.tolist(),
            "rho_hat0": self.rho_hat0, "D_hat0": self.D_hat0, "robust": self.robust,
            "robust_eps": self.robust_eps if self.robust == "tanh" else None,
        }

    def initial_state(self) -> np.ndarray:
        """``[theta_hat(0), rho_hat(0), D_hat(0)]``."""
        return np.concatenate([self.theta_hat0, [self.rho_hat0, self.D_hat0]])

    def law(self, x: SX, z: SX, r: SX, s: SX) -> SX:
        r"""u = :math:`\hat\rho\,\bar\alpha_n` (``s`` is not used)."""
        q = self._pieces(x, z, r)
        return q["rho_hat"] * q["abar"]

    def rate(self, x: SX, z: SX, r: SX, s: SX) -> SX:
        r"""The adaptive laws :math:`[\Gamma\varphi z_n;\ -\gamma\bar\alpha_n z_n;\ \eta|z_n|]`."""
        q = self._pieces(x, z, r)
        zn = q["z"][self._n - 1]
        G = self.Gamma if isinstance(self.Gamma, SX) else ca.DM(self.Gamma)  # a symbol in the C export
        return ca.vertcat(G * q["phi"] * zn, -self.gamma * q["abar"] * zn, self.eta * ca.fabs(zn))

    def diagnostics(self, x: SX, z: SX, r: SX, s: SX) -> dict[str, SX]:
        """The errors z_1..z_n, abar_n and theta_hat^T phi."""
        q = self._pieces(x, z, r)
        out = {f"z_{i + 1}": q["z"][i] for i in range(self._n)}
        out["abar_n"] = q["abar"]
        out["theta_phi"] = q["theta_phi"]
        return out
