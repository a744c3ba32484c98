"""Controller.parametric: the symbolic template evaluated at numbers equals replace(...) at those numbers.

The reference is the construction path (``replace``, which runs the constructor and so derives P, P b, the
feedback gains and the ABC's recursion from numbers); the template derives them from symbols. Each comparison
has a case in which it must fail: a template whose derived quantities were not derived again (``_derive``
skipped) or whose values are substituted wrongly.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import hysfuzz as h
from hysfuzz.controllers import IAFC, AdaptiveBackstepping
from hysfuzz.design import lyapunov_P
from hysfuzz.errors import ImmutableError, ParameterError

TS = 1e-3


def _symbols(ctrl):
    return {nm: ca.SX.sym(nm.replace(".", "_"), int(np.prod(shape)) if shape else 1)
            for nm, shape in ctrl.parametric_shapes().items()}


def _deviation(tpl, syms, vals, ref, seed=0, points=6):
    """Max |template - reference| of the sampled step (z_next, u, m_next) at random states."""
    n, nz = ref.n, ref.n_states
    z, x, r, m = ca.SX.sym("z", nz), ca.SX.sym("x", n), ca.SX.sym("r", n + 1), ca.SX.sym("m", 2)
    p = ca.vertcat(*syms.values())
    f = ca.Function("tpl", [z, x, r, m, p], list(tpl.step_expressions(z, x, r, m, TS)))
    g = ref.step_function(TS)
    pv = np.concatenate([np.atleast_1d(np.asarray(vals[k], dtype=float)) for k in syms])
    rng = np.random.default_rng(seed)
    worst = 0.0
    z0 = ref.initial_state()
    for _ in range(points):
        zz = z0 + rng.uniform(-0.3, 0.3, nz)
        xx, rr = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n + 1)
        mm = np.array([rng.uniform(-1, 1), rng.choice([-1.0, 0.0, 1.0])])
        for a, b in zip(f(zz, xx, rr, mm, pv), g(zz, xx, rr, mm), strict=True):
            a, b = np.asarray(a).ravel(), np.asarray(b).ravel()
            worst = max(worst, float(np.max(np.abs(a - b) / (1 + np.abs(b)))))
    return worst


def _iafc_point(ctrl: IAFC, rng):
    """Random design values (k, a P from (28) for it, the scalars) and the controller replace builds from them."""
    n = ctrl.n
    while True:
        k = ctrl.k * rng.uniform(0.5, 2.0, n)
        try:
            P = lyapunov_P(k, np.eye(n) * rng.uniform(10, 80))
        except Exception:  # not Hurwitz (n > 2): draw again
            continue
        break
    vals = {"k": k, "Pb": P[:, -1], "gamma1": ctrl.gamma1 * rng.uniform(0.5, 2),
            "gamma2": ctrl.gamma2 * rng.uniform(0.5, 2),
            "c": ctrl.c * rng.uniform(0.8, 1.25), "d": ctrl.d * rng.uniform(0.5, 2), "beta": rng.uniform(0.5, 1.5),
            "direction_band": rng.uniform(0.0, 0.3)}
    vals["direction_width"] = vals["direction_band"] * rng.uniform(0.0, 1.0)  # 0 <= width <= band
    ch = {nm: vals[nm] for nm in ("k", "gamma1", "gamma2", "c", "d", "beta", "direction_band", "direction_width")}
    ch.update(P=P, Q=None)
    pr = ctrl.projection
    if pr is not None:
        vals["projection.eps"] = pr.eps * rng.uniform(0.5, 2)
        ch["projection"] = h.Projection(eps=vals["projection.eps"], M_f=pr.M_f, M_g=pr.M_g)
        for b in ("M_f", "M_g"):
            if getattr(pr, b) is not None:
                vals[f"projection.{b}"] = getattr(pr, b)
    return vals, ctrl.replace(**ch)


def _abc_point(ctrl: AdaptiveBackstepping, rng):
    vals = {"c": ctrl.c * rng.uniform(0.5, 2, ctrl.n), "gamma": ctrl.gamma * rng.uniform(0.5, 2),
            "eta": ctrl.eta * rng.uniform(0.5, 2), "Gamma": ctrl.Gamma * rng.uniform(0.5, 2, ctrl.p),
            "rho_hat0": ctrl.rho_hat0, "D_hat0": ctrl.D_hat0, "robust_eps": ctrl.robust_eps * rng.uniform(0.5, 2)}
    return vals, ctrl.replace(**{k: v for k, v in vals.items()})


@pytest.mark.parametrize("example", ["example1", "example3"])
@pytest.mark.parametrize("controller", ["iafc", "abc"])
def test_template_at_numbers_equals_replace(example, controller):
    ctrl = h.examples.get(example).controller(controller)
    syms = _symbols(ctrl)
    tpl = ctrl.parametric(syms)
    point = _iafc_point if controller == "iafc" else _abc_point
    rng = np.random.default_rng(3)
    for i in range(3):
        vals, ref = point(ctrl, rng)
        assert _deviation(tpl, syms, vals, ref, seed=i) < 1e-12, (example, controller, i)
    # the template's law alone too (the C export's <name>_cs_law)
    x, z, r, s = ctrl._symbols()
    law = ca.Function("law", [x, z, r, s, ca.vertcat(*syms.values())], [tpl.law(x, z, r, s)])
    pv = np.concatenate([np.atleast_1d(np.asarray(vals[k], dtype=float)) for k in syms])
    xx, zz, rr = np.full(ctrl.n, 0.1), ref.initial_state() + 0.05, np.linspace(0.2, 0.5, ctrl.n + 1)
    for sv in (-1.0, 1.0):
        assert float(law(xx, zz, rr, sv, pv)) == pytest.approx(float(ref.law_function(xx, zz, rr, sv)), rel=1e-12)


@pytest.mark.parametrize("controller", ["iafc", "abc"])
def test_a_stale_derived_quantity_is_detected(controller, monkeypatch):
    """Must fail: without _derive the feedback gains (IAFC) or the recursion (ABC) keep the original numbers."""
    ctrl = h.examples.example1().controller(controller)
    syms = _symbols(ctrl)
    vals, ref = (_iafc_point if controller == "iafc" else _abc_point)(ctrl, np.random.default_rng(5))
    assert _deviation(ctrl.parametric(syms), syms, vals, ref) < 1e-12
    cls = type(ctrl)
    monkeypatch.setattr(cls, "_derive", lambda self: None if "_template_params" in vars(self) else cls._derive(self))
    stale = ctrl.parametric(syms)
    assert _deviation(stale, syms, vals, ref) > 1e-3


def test_a_wrong_substitution_is_detected():
    """Must fail: P b taken as the first column of P, or k given in reverse order."""
    ctrl = h.examples.example1().controller("iafc")
    syms = _symbols(ctrl)
    tpl = ctrl.parametric(syms)
    vals, ref = _iafc_point(ctrl, np.random.default_rng(7))
    assert _deviation(tpl, syms, vals, ref) < 1e-12
    P = ref.P
    assert _deviation(tpl, syms, {**vals, "Pb": P[:, 0]}, ref) > 1e-3
    assert _deviation(tpl, syms, {**vals, "k": vals["k"][::-1]}, ref) > 1e-3


def test_parametric_refuses_what_it_cannot_take():
    sc = h.examples.example1()
    iafc, abc = sc.controller("iafc"), sc.controller("abc")
    with pytest.raises(ParameterError, match=r"needs a symbolic Pb"):
        iafc.parametric({"k": ca.SX.sym("k", 2)})
    with pytest.raises(ParameterError, match=r"cannot take \['Q'\]"):
        iafc.parametric({"Q": ca.SX.sym("Q")})
    with pytest.raises(ParameterError, match=r"shape \(2, 1\)"):
        abc.parametric({"c": ca.SX.sym("c")})
    with pytest.raises(ParameterError, match="casadi.SX"):
        abc.parametric({"gamma": 2.0})
    with pytest.raises(ParameterError, match="cannot take"):
        abc.replace(robust="sign").parametric({"robust_eps": ca.SX.sym("e")})
    tpl = abc.parametric({"gamma": ca.SX.sym("g")})
    with pytest.raises(ImmutableError, match="no value key"):
        _ = tpl.key
    with pytest.raises(ImmutableError):
        tpl.gamma = 1.0
    assert abc.gamma == sc.controller("abc").gamma and isinstance(abc.gamma, float)  # the original is unchanged
