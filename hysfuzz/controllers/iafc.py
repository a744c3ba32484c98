"""The indirect adaptive fuzzy controller (IAFC) of the paper, (20)-(21) and (26)-(28)."""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np

from .._validate import finite_scalar, finite_vector, nonnegative, positive
from ..design import as_Q, check_hurwitz, check_lyapunov, feedback_gains, lyapunov_P
from ..errors import ParameterError
from ..fuzzy import FuzzyBasis
from .base import Controller

__all__ = ["IAFC", "Projection", "Modification"]

SX = ca.SX

#: ``IAFC(direction_width=None)`` is this fraction of ``direction_band`` (the choice: ``docs/limits.md``)
DEFAULT_WIDTH_RATIO = 1.0


@dataclass(frozen=True)
class Projection:
    r"""Wang's parameter projection for the IAFC (Wang 1994; ``docs/projection.md``).

    Keeps :math:`\theta_g` in :math:`\{|\theta_g| \le M_g,\ \theta_{g,i} \ge \epsilon\}` (so that
    :math:`\hat g = \theta_g^T\eta \ge \epsilon`, the basis being non-negative and summing to one) and, when
    ``M_f`` is given, :math:`|\theta_f| \le M_f`.

    Parameters
    ----------
    eps : float
        Lower bound :math:`\epsilon > 0` on every element of :math:`\theta_g` (so on :math:`\hat g`).
    M_g : float or None
        Bound on :math:`|\theta_g|` (None: no norm bound).
    M_f : float or None
        Bound on :math:`|\theta_f|` (None: no norm bound).

    Notes
    -----
    Element-wise rule: where :math:`\theta_{g,i} \le \epsilon` and the unprojected rate is negative, the
    rate is 0. Norm rule: where :math:`|\theta| \ge M` and the unprojected rate :math:`\rho` points outward
    (:math:`\theta^T\rho > 0`), its radial part is removed: :math:`\rho - \theta\,(\theta^T\rho)/|\theta|^2`.
    In the sampled mode (explicit Euler) a step could overshoot a bound by a whole step's change, which is
    unbounded when the rates are large; :meth:`IAFC.project` therefore maps each step's result back into the
    set (theta_g,i raised to eps, a parameter vector outside its ball scaled back onto it), the discrete-time
    form of the same projection.
    """

    eps: float = 0.05
    M_g: float | None = None
    M_f: float | None = None

    def __post_init__(self) -> None:
        positive("projection eps", self.eps)
        if self.M_g is not None:
            positive("projection M_g", self.M_g)
            if self.eps > self.M_g:
                raise ParameterError(
                    f"projection eps={self.eps:g} > M_g={self.M_g:g}: the set {{theta_g,i >= eps, |theta_g| <= M_g}} "
                    "is empty (it needs eps * sqrt(m) <= M_g for m sets of g-hat's basis); raise M_g or lower eps"
                )
        if self.M_f is not None:
            positive("projection M_f", self.M_f)


@dataclass(frozen=True)
class Modification:
    r"""Robust modifications of the adaptive laws (26)-(27) (Ioannou and Sun, *Robust Adaptive Control*, ch. 8).

    Parameters
    ----------
    sigma : float
        :math:`\sigma`-modification: adds :math:`-\gamma\,\sigma\,\theta` to each law (leakage), ``>= 0``.
    e_mod : float
        e-modification (Narendra-Annaswamy): adds :math:`-\gamma\,\nu\,|e^T P b|\,\theta`, ``>= 0``.
    dead_zone : float
        Adaptation stops while :math:`|e^T P b| <` ``dead_zone`` (units of :math:`e^T P b`), ``>= 0``.
    toward : {"zero", "initial"}
        What the sigma- and e-modification leak towards: ``"zero"`` (the textbook form, :math:`-\gamma\sigma
        \theta`) or ``"initial"`` (:math:`-\gamma\sigma(\theta - \theta(0))`, a prior; Ioannou and Sun's
        leakage with a nominal :math:`\theta_0`). Leaking to zero pulls g-hat towards 0, the direction in which
        the IAFC fails; leaking to theta(0) does not.

    Notes
    -----
    None of these is in the paper; all are off by default. They trade a small bias for bounded parameters
    when the ideal assumption (E small) fails, e.g. under a bounded disturbance.
    """

    sigma: float = 0.0
    e_mod: float = 0.0
    dead_zone: float = 0.0
    toward: str = "zero"

    def __post_init__(self) -> None:
        nonnegative("sigma", self.sigma)
        nonnegative("e_mod", self.e_mod)
        nonnegative("dead_zone", self.dead_zone)
        if self.toward not in ("zero", "initial"):
            raise ParameterError(f"toward must be 'zero' or 'initial' (got {self.toward!r})")


def _column(v: Any) -> Any:
    """A constant vector as a CasADi DM; a CasADi symbol (the C export's runtime parameters) as it is."""
    return v if isinstance(v, (ca.SX, ca.MX)) else ca.DM(v)


class IAFC(Controller):
    r"""Indirect adaptive fuzzy controller, paper (20)-(21), (26)-(28).

    Control law (20) with feed-forward (21):

    .. math::
        u_{IAFC} = \frac{1}{c\,\hat g(x|\theta_g)}\left[-\hat f(x|\theta_f) + y_m^{(n)} + k^T e\right]
                   + \frac{\mathrm{sgn}(\dot u)\,d}{c}, \qquad u = u_{IAFC} + \beta\,y_m,

    where :math:`-d(u)/c` of (20) is written with Assumption 2, :math:`d(u) = -\mathrm{sgn}(\dot u)\,d`;
    :math:`\hat f = \theta_f^T\xi(x)` (18), :math:`\hat g = \theta_g^T\eta(x)` (19), :math:`e = y_m - y`
    (the vector of the error and its n - 1 derivatives) and :math:`k^T e = k_n e + \dots + k_1 e^{(n-1)}`
    (the error polynomial :math:`s^n + k_1 s^{n-1} + \dots + k_n`, paper (15)). Adaptive laws:

    .. math::
        \dot\theta_f = -\gamma_1\,e^T P b\,\xi(x) \quad (26), \qquad
        \dot\theta_g = -\gamma_2\,e^T P b\,\eta(x)\,(c\,u_{IAFC} + c\,\beta\,y_m - \mathrm{sgn}(\dot u)\,d)
        \quad (27),

    with P from :math:`\Lambda^T P + P\Lambda = -Q` (28).

    Parameters
    ----------
    basis_f : FuzzyBasis
        The basis :math:`\xi(x)` of :math:`\hat f` (n inputs).
    basis_g : FuzzyBasis
        The basis :math:`\eta(x)` of :math:`\hat g` (n inputs).
    k : array_like
        ``[k1, ..., kn]``, Hurwitz (the error polynomial above).
    c : float
        Slope of the hysteresis (3), > 0.
    d : float
        The constant of Assumption 2, ``>= 0`` (units of w); the natural value is the Lemma 1 bound
        :math:`(c - B)/\alpha` (see :meth:`for_plant`).
    gamma1, gamma2 : float
        Learning rates of (26) and (27), > 0.
    theta_f0, theta_g0 : array_like
        Initial parameters, of lengths ``basis_f.size`` and ``basis_g.size``.
    Q : float or array_like, optional
        The Q of (28) (a scalar means Q I); default 50 I (which gives the paper's P for k = [10, 1]).
    P : array_like, optional
        A P given explicitly, checked against (28) for this k (see Notes); None (default): P is solved from
        (28) for k and Q.

    beta : float
        Feed-forward gain of (21) (the paper: 1).
    projection : Projection, optional
        Wang's projection (off by default: the paper as printed). Needed when :math:`\theta_g(0) = 0`
        (example 3), where (20) divides by zero.
    modification : Modification, optional
        Robust modifications of the adaptive laws (off by default).
    direction_band : float
        Half-width (units of u) of the play operator p on the uncompensated command v of the detector of
        sgn(du/dt) (:meth:`Controller.direction`): the compensation's direction changes side when v retreats
        by about this from its last extreme. The paper says nothing of how sgn(du/dt) is obtained; without a
        band the compensation +-d/c follows every wiggle of v the loop's own reaction causes. Default 0.1.
    direction_width : float, optional
        Boundary layer (units of u, ``0 <= direction_width <= direction_band``) of the detector's sign,
        ``s = sat((v - p) / width)`` (:meth:`Controller.direction`): s = +-1 while the command moves on in one
        direction, the paper's sgn(du/dt), and passes linearly through the layer at a reversal; 0 for the exact
        sign. It is what keeps the sampled loop (and the exported C) from chattering: a hard flip of the
        compensation in a sampled loop is a relay that the loop's own reaction flips back. The same value
        serves both simulation modes and the C code. Default ``direction_band`` (0.1), the widest layer that
        keeps s = +-1 in steady motion: of the width/band ratios 0, 0.2, ..., 1 measured on examples 1-3, with
        and without the input bound, the only one whose sampled loops reverse u at most twice as often as the
        least-reversing continuous loop, with a sampled MSE within 5 % of the exact sign's
        (:mod:`hysfuzz.reproduction.detector`, ``docs/limits.md``).
    direction_source : {"command", "reference"}
        What the detector follows (:meth:`Controller.direction_signal`): the uncompensated command at the
        measured state, or the same law on the reference (no feedback through the plant: the loop's reaction
        to a flip cannot flip it back).

    Notes
    -----
    **P, Q and replace.** Every derived quantity (Lambda, P, P b, the feedback gains) is computed here, from
    the arguments, and the object is frozen; :meth:`replace` runs this constructor again. A P given explicitly
    is checked against (28) for k: with Q given too, :math:`\|\Lambda^T P + P\Lambda + Q\| / \|Q\| \le`
    :data:`hysfuzz.design.P_RTOL` (1e-6, Frobenius norms); without Q, :math:`\Lambda^T P + P\Lambda` must be
    negative definite. Otherwise a :class:`hysfuzz.errors.DesignError` names the condition that fails.
    The rule of :meth:`replace`: a P given *with* Q (as the examples give the paper's printed P with
    Q = 50) is only a checked copy of (28)'s solution, so ``replace(k=...)`` or ``replace(Q=...)`` without a new
    P drops it and P is solved again from (28) for the new k and Q (a k or Q equal in value to the current one
    keeps it); a P given *without* Q is the user's choice,
    and ``replace(k=...)`` without a new P or Q is refused (it cannot know which P is meant). A stale P is never
    kept.

    The paper writes :math:`\mathrm{sgn}(\dot u_{IAFC})` in (27) and :math:`\mathrm{sgn}(\dot u_{ideal})` in
    (13); the displacement of Assumption 2 is driven by the hysteresis input, so hysfuzz uses the sign of
    :math:`\dot u`, the motion of the total input (21), resolved as described in
    :mod:`hysfuzz.controllers.base`.
    """

    name = "iafc"
    symbolic_parameters = ("gamma1", "gamma2", "c", "d", "beta")  # those with_symbols takes

    def __init__(
        self,
        basis_f: FuzzyBasis,
        basis_g: FuzzyBasis,
        k: Any,
        *,
        c: float,
        d: float,
        gamma1: float,
        gamma2: float,
        theta_f0: Any,
        theta_g0: Any,
        Q: Any = None,
        P: Any = None,
        beta: float = 1.0,
        projection: Projection | None = None,
        modification: Modification | None = None,
        direction_band: float = 0.1,
        direction_width: float | None = None,
        direction_source: str = "command",
    ) -> None:
        for nm, b in (("basis_f", basis_f), ("basis_g", basis_g)):
            if not isinstance(b, FuzzyBasis):
                raise ParameterError(f"{nm} must be a FuzzyBasis (got {type(b).__name__})")
        self.k = check_hurwitz(k)
        n = self.k.size
        for nm, b in (("basis_f", basis_f), ("basis_g", basis_g)):
            if b.n_inputs != n:
                raise ParameterError(
                    f"{nm} must have {n} inputs, one per plant state (got {b.n_inputs}); k has {n} gains"
                )
        self.basis_f = basis_f
        self.basis_g = basis_g
        self.c = positive("c", c)
        self.d = nonnegative("d", d)
        self.gamma1 = positive("gamma1", gamma1)
        self.gamma2 = positive("gamma2", gamma2)
        self.beta = finite_scalar("beta", beta)
        self.theta_f0 = finite_vector("theta_f0", theta_f0, basis_f.size)
        self.theta_g0 = finite_vector("theta_g0", theta_g0, basis_g.size)
        if P is not None:
            try:
                Pa = np.asarray(P, dtype=float)
            except (TypeError, ValueError):
                raise ParameterError(f"P must be a {n} x {n} matrix of real numbers (got {P!r})") from None
            if Pa.shape != (n, n):
                raise ParameterError(f"P must be {n} x {n} (got shape {Pa.shape})")
            self.Q = None if Q is None else as_Q(Q, n)
            self.P = check_lyapunov(self.k, Pa, self.Q)
        else:
            self.Q = as_Q(50.0 if Q is None else Q, n)
            self.P = lyapunov_P(self.k, self.Q)
        if projection is not None and not isinstance(projection, Projection):
            raise ParameterError(f"projection must be a Projection or None (got {projection!r})")
        if modification is not None and not isinstance(modification, Modification):
            raise ParameterError(f"modification must be a Modification or None (got {modification!r})")
        if projection is not None and projection.M_g is not None:
            m = basis_g.size
            if projection.eps * np.sqrt(m) > projection.M_g * (1 + 1e-12):
                raise ParameterError(
                    f"projection eps={projection.eps:g} and M_g={projection.M_g:g} are infeasible for g-hat's "
                    f"{m} sets: theta_g,i >= eps for all i gives |theta_g| >= eps * sqrt({m}) = "
                    f"{projection.eps * np.sqrt(m):.4g} > M_g; raise M_g or lower eps"
                )
        self.projection = projection
        self.modification = modification
        self.direction_band = nonnegative("direction_band", direction_band)
        self._width_from_band = direction_width is None  # then derived from the band by _derive
        if direction_width is not None:
            self.direction_width = nonnegative("direction_width", direction_width)
            if self.direction_width > self.direction_band:
                raise ParameterError(
                    f"direction_width must not exceed direction_band (got direction_width={direction_width!r} > "
                    f"direction_band={direction_band!r}): s = sat((v - p) / width) reaches +-1 only when "
                    "width <= band"
                )
        if direction_source not in ("command", "reference"):
            raise ParameterError(f"direction_source must be 'command' or 'reference' (got {direction_source!r})")
        self.direction_source = direction_source
        if projection is not None and np.any(self.theta_g0 < projection.eps):
            # Projection needs a feasible start: raise theta_g0 to eps (documented; (20) would divide by 0)
            self.theta_g0 = np.maximum(self.theta_g0, projection.eps)
        if projection is None and float(self.basis_g.at_origin @ self.theta_g0) <= 0:
            raise ParameterError(
                "theta_g0 gives g-hat <= 0 at x = 0, where the law (20) divides by c*g-hat; "
                "use projection=Projection(eps=...) (example 3 starts from theta_g(0) = 0)"
            )
        self._derive()

    def _derive(self) -> None:
        """The feedback gains ``[kn..k1]`` of k (15) and P b of (28): from numbers here, from symbols in a
        template (:meth:`~hysfuzz.controllers.Controller.parametric`)."""
        if self._width_from_band and not self.__dict__.get("_width_symbol"):
            # the default layer follows the band, also when a template makes the band a symbol (a sweep of
            # iafc.direction_band); a width given (or substituted) stays
            self.direction_width = DEFAULT_WIDTH_RATIO * self.direction_band
        k = self.k
        self._Kfb = feedback_gains(k) if isinstance(k, np.ndarray) else ca.vertcat(
            *[k[j] for j in reversed(range(k.numel()))])  # design.feedback_gains: [kn..k1]
        pb = self.__dict__.get("_Pb_symbol")
        self._Pb = self.P[:, -1].copy() if pb is None else pb  # P b with b = e_n

    def parametric_shapes(self) -> dict[str, tuple[int, ...]]:
        """``gamma1``, ``gamma2``, ``c``, ``d``, ``beta``, ``direction_band``, ``direction_width``; ``k`` (n);
        ``Pb`` (n, P b of (28), the last column of P); with a projection ``projection.eps`` and its set bounds
        ``projection.M_f``, ``projection.M_g``.

        P is not solved from (28) symbolically: a template with a symbolic ``k`` needs a symbolic ``Pb`` too
        (whoever sets the values keeps them consistent, as the C export's ``set_params`` caller does).
        """
        n = self.n
        names = ("gamma1", "gamma2", "c", "d", "beta", "direction_band", "direction_width")
        out: dict[str, tuple[int, ...]] = {nm: () for nm in names}
        out.update(k=(n,), Pb=(n,))
        pr = self.projection
        if pr is not None:
            out["projection.eps"] = ()
            if pr.M_f is not None:
                out["projection.M_f"] = ()
            if pr.M_g is not None:
                out["projection.M_g"] = ()
        return out

    def _substitute(self, symbols: dict[str, SX]) -> None:
        if "k" in symbols and "Pb" not in symbols:
            raise ParameterError("a symbolic k needs a symbolic Pb: P of (28) depends on k (parametric(k=..., Pb=...))")
        sym = dict(symbols)
        if "direction_width" in sym:
            self.__dict__["_width_symbol"] = True
        if "Pb" in sym:
            self.__dict__["_Pb_symbol"] = sym.pop("Pb")
            self.__dict__["P"] = None  # only its last column is known (a symbol): no stale P is kept
        proj = {nm.split(".", 1)[1]: sym.pop(nm) for nm in list(sym) if nm.startswith("projection.")}
        if proj:
            pr = self.projection
            self.__dict__["projection"] = SimpleNamespace(
                **{f: proj.get(f, getattr(pr, f)) for f in ("eps", "M_g", "M_f")})
        super()._substitute(sym)

    def replace(self, **changes: Any) -> IAFC:
        """A copy with some constructor arguments changed, built by the constructor again.

        A changed k or Q without a new P re-derives P from (28) when the current P was given together with Q
        (it was then only a checked copy of (28)'s solution); when it was given without Q, the change is refused
        (class Notes). A k or Q equal in value to the current one changes nothing (the P is kept).
        ``ctrl.replace(k=[1, 10])`` on example 1's IAFC therefore solves (28) for the new k.
        """
        a = self._init_args
        moved = "k" in changes or changes.get("Q") is not None  # replace(Q=None) alone keeps P, checked alone
        if moved and self._same_design(changes):
            moved = False  # k and Q unchanged in value (e.g. replace(k=[10, 1]) on example 1): P stays valid
        if a.get("P") is not None and "P" not in changes and moved:
            if changes.get("Q", a.get("Q")) is not None:
                changes = {**changes, "P": None}
            else:
                raise ParameterError(
                    "this IAFC was built with an explicit P and no Q, so replace(k=...) cannot re-derive P: "
                    "give P=... (a P for the new k) or Q=... (P is then solved from (28))"
                )
        return super().replace(**changes)

    def _same_design(self, changes: dict[str, Any]) -> bool:
        """True when ``changes`` give k and Q equal in value to this controller's (so P need not change)."""
        try:
            k = np.asarray(changes.get("k", self.k), dtype=float)
            if k.shape != self.k.shape or not np.array_equal(k, self.k):
                return False
            if "Q" not in changes:
                return True
            if changes["Q"] is None or self.Q is None:
                return False
            return bool(np.array_equal(as_Q(changes["Q"], self.n), self.Q))
        except (TypeError, ValueError):
            return False

    def _key_fields(self) -> dict[str, Any]:
        # every constructor argument (so none can be left out of the key), with the derived values where the
        # constructor completes them (P solved from (28), theta_g0 raised to the projection's floor, the width)
        return {
            **self._init_args, "k": self.k, "c": self.c, "d": self.d, "gamma1": self.gamma1, "gamma2": self.gamma2,
            "theta_f0": self.theta_f0, "theta_g0": self.theta_g0, "Q": self.Q, "P": self.P, "beta": self.beta,
            "direction_band": self.direction_band, "direction_width": self.direction_width,
        }

    @classmethod
    def for_plant(cls, plant: Any, basis_f: FuzzyBasis, basis_g: FuzzyBasis, k: Any, **kw: Any) -> IAFC:
        """An IAFC whose c and d come from the plant's hysteresis: c its slope, d its Lemma 1 bound (c - B)/alpha."""
        kw.setdefault("c", plant.hysteresis.slope)
        kw.setdefault("d", plant.hysteresis.displacement_bound)
        return cls(basis_f, basis_g, k, **kw)

    # -- interface -------------------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Order n of the plant: the number of gains in k."""
        return int(self.k.size) if isinstance(self.k, np.ndarray) else int(self.k.numel())

    @property
    def blocks(self) -> dict[str, int]:
        """The controller state: ``theta_f`` (basis_f.size) then ``theta_g`` (basis_g.size), (26)-(27)."""
        return {"theta_f": self.basis_f.size, "theta_g": self.basis_g.size}

    @property
    def parameters(self) -> dict[str, Any]:
        """The design parameters (k, c, d, gamma1, gamma2, beta, P, Q, bases, options), JSON-ready."""
        return {
            "k": self.k.tolist(), "c": self.c, "d": self.d, "gamma1": self.gamma1, "gamma2": self.gamma2,
            "beta": self.beta, "P": self.P.tolist(), "Q": None if self.Q is None else self.Q.tolist(),
            "basis_f": [c.tolist() for c in self.basis_f.centres],
            "basis_g": [c.tolist() for c in self.basis_g.centres],
            "projection": None if self.projection is None else vars(self.projection),
            "modification": None if self.modification is None else vars(self.modification),
            "direction_band": self.direction_band, "direction_width": self.direction_width,
            "direction_source": self.direction_source,
        }

    def initial_state(self) -> np.ndarray:
        """``[theta_f(0), theta_g(0)]``."""
        return np.concatenate([self.theta_f0, self.theta_g0])

    def _pieces(self, x: SX, z: SX, r: SX) -> dict[str, SX]:
        n = self.n
        th = self.split(z)
        xi = self.basis_f.symbolic(x)
        eta = self.basis_g.symbolic(x)
        e = r[:n] - x  # e = y_m - y and its derivatives (y = x1, y^(i) = x_{i+1})
        return {
            "xi": xi, "eta": eta, "theta_f": th["theta_f"], "theta_g": th["theta_g"], "e": e,
            "f_hat": ca.dot(th["theta_f"], xi), "g_hat": ca.dot(th["theta_g"], eta),
            "p": ca.dot(e, _column(self._Pb)),  # e^T P b
        }

    def u_iafc(self, x: SX, z: SX, r: SX, s: SX) -> SX:
        """The feedback part (20) alone (units of u)."""
        q = self._pieces(x, z, r)
        n = self.n
        kte = ca.dot(_column(self._Kfb), q["e"])
        return (-q["f_hat"] + r[n] + kte) / (self.c * q["g_hat"]) + s * self.d / self.c

    def law(self, x: SX, z: SX, r: SX, s: SX) -> SX:
        """u = u_IAFC + beta y_m, (20)-(21)."""
        return self.u_iafc(x, z, r, s) + self.beta * r[0]

    def rate(self, x: SX, z: SX, r: SX, s: SX) -> SX:
        """[theta_f'; theta_g'] of (26)-(27), with the optional projection and modifications."""
        ui = self.u_iafc(x, z, r, s)
        mult = self.c * ui + self.c * self.beta * r[0] - s * self.d  # (27): c u_IAFC + c beta y_m - sgn d
        return self._rate(x, z, r, mult)

    def rate_with_input(self, x: SX, z: SX, r: SX, s: SX, u: SX) -> SX:
        """(26)-(27) with the input the plant receives: (27)'s factor :math:`c\\,u - \\mathrm{sgn}(\\dot u)\\,d`
        with ``u`` the clamped input (:mod:`hysfuzz.controllers.limits`); equal to :meth:`rate` when
        ``u = law(x, z, r, s)``."""
        return self._rate(x, z, r, self.c * u - s * self.d)

    def _rate(self, x: SX, z: SX, r: SX, mult: SX) -> SX:
        q = self._pieces(x, z, r)
        p = q["p"]
        rf = -self.gamma1 * p * q["xi"]
        rg = -self.gamma2 * p * q["eta"] * mult
        mod = self.modification
        if mod is not None:
            if mod.dead_zone > 0:
                active = ca.fabs(p) >= mod.dead_zone
                rf = ca.if_else(active, rf, ca.DM.zeros(rf.shape))
                rg = ca.if_else(active, rg, ca.DM.zeros(rg.shape))
            leak = mod.sigma + mod.e_mod * ca.fabs(p)
            if mod.sigma > 0 or mod.e_mod > 0:
                prior_f = self.theta_f0 if mod.toward == "initial" else 0.0
                prior_g = self.theta_g0 if mod.toward == "initial" else 0.0
                rf = rf - self.gamma1 * leak * (q["theta_f"] - prior_f)
                rg = rg - self.gamma2 * leak * (q["theta_g"] - prior_g)
        proj = self.projection
        if proj is not None:
            th_g = q["theta_g"]
            if proj.M_g is not None:
                rg = _norm_projection(th_g, rg, proj.M_g)
            # element-wise floor: theta_g,i <= eps with a decreasing rate -> 0
            rg = ca.if_else(ca.logic_and(th_g <= proj.eps, rg < 0), 0, rg)
            if proj.M_f is not None:
                rf = _norm_projection(q["theta_f"], rf, proj.M_f)
        return ca.vertcat(rf, rg)

    def project(self, z: SX) -> SX:
        """Discrete-time projection after a sampled step (see :class:`Projection`); the identity without it."""
        proj = self.projection
        if proj is None:
            return z
        th = self.split(z)
        tf, tg = th["theta_f"], th["theta_g"]
        if proj.M_f is not None:
            tf = tf * ca.fmin(1, proj.M_f / ca.fmax(ca.norm_2(tf), 1e-300))
        if proj.M_g is not None:
            tg = tg * ca.fmin(1, proj.M_g / ca.fmax(ca.norm_2(tg), 1e-300))
        tg = ca.if_else(tg < proj.eps, proj.eps, tg)  # the floor; keeps a NaN (fmax would make it eps)
        return ca.vertcat(tf, tg)

    def diagnostics(self, x: SX, z: SX, r: SX, s: SX) -> dict[str, SX]:
        """f-hat (18), g-hat (19), e^T P b of (26)-(27) and u_IAFC (20)."""
        q = self._pieces(x, z, r)
        return {"f_hat": q["f_hat"], "g_hat": q["g_hat"], "ePb": q["p"], "u_iafc": self.u_iafc(x, z, r, s)}

    def failure(self, diag: dict[str, np.ndarray]) -> tuple[np.ndarray, str] | None:
        """Samples where g-hat <= 1e-6: (20) divides by c g-hat; the hint names projection."""
        g = diag.get("g_hat")
        if g is None:
            return None
        limit = 1e-6
        return (
            g <= limit,
            f"g-hat fell to {limit:g} or below: the IAFC law (20) divides by c*g-hat; "
            "enable parameter projection (projection=Projection(eps=...)) or start from a larger theta_g0; if the "
            "plant's g is negative (Assumption 1 broken, e.g. a scenario built with check_gain_sign=False), g-hat "
            "follows its sign and no projection helps",
        )

    def lyapunov_error_part(self, e: np.ndarray) -> np.ndarray:
        """The tracking part 1/2 e^T P e of the Lyapunov function (29), for error vectors e of shape (N, n)."""
        e = np.atleast_2d(e)
        return 0.5 * np.einsum("ti,ij,tj->t", e, self.P, e)


def _norm_projection(theta: SX, rate: SX, M: float) -> SX:
    """Remove the outward radial part of ``rate`` on and outside the ball |theta| = M (Wang's norm rule)."""
    nrm2 = ca.dot(theta, theta)
    radial = ca.dot(theta, rate)
    projected = rate - theta * radial / ca.fmax(nrm2, 1e-300)
    return ca.if_else(ca.logic_and(nrm2 >= M * M, radial > 0), projected, rate)


