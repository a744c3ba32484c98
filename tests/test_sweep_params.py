"""Every sweepable name reaches the run: the sweep's metric for a value equals simulate() of the objects built
with that value (examples 1-3, both controllers, a Scenario or a build callable as the source), through the fast
compiled path and through the general path (simulate per run), for a grid value and a random draw.

The reference is built here by hand, through the public API only: the example function, ``Controller.replace``,
``Scenario.replace`` and simulate's ``x0``/``z0``; never through hysfuzz.sweeps.params.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hysfuzz as h
import hysfuzz.sweeps as SW
from hysfuzz.errors import HysfuzzError, ParameterError
from hysfuzz.sweeps.params import _vector_base

T = 0.5
#: builder keywords with numeric values and their defaults (the example functions' signatures)
BUILDER = {"example1": {"seed": 0, "a": 1.0}, "example2": {"seed": 0}, "example3": {"g_v": 9.8, "projection_eps": 0.1}}


_vector = _vector_base  # the sweep's own rule for which arguments are vectors (names "arg[i]")


def names(example: str, controller: str, source: str) -> list[tuple[str, str, object, int | None]]:
    """(name, kind, base value, index) of every numeric sweepable name."""
    sc = h.examples.get(example)
    ctrl = sc.controller(controller)
    out = [(f"x0[{i}]", "x0", sc.x0[i], i) for i in range(sc.plant.n)]
    z = ctrl.initial_state()
    out += [(f"z0[{i}]", "z0", z[i], i) for i in range(0, z.size, max(1, z.size // 6))]
    out += [("u0", "u0", 0.0, None), ("omega0", "omega0", 0.0, None)]
    for arg, v in ctrl._init_args.items():
        if isinstance(v, (float, int)) and not isinstance(v, bool) and arg != "n":
            out.append((f"{controller}.{arg}", "ctrl", float(v), None))
        elif arg == "robust":
            out.append((f"{controller}.{arg}", "ctrl", v, None))
        vec = _vector(ctrl, arg)
        if vec is not None and arg != "P":
            for i in sorted({0, vec.size - 1}):
                out.append((f"{controller}.{arg}[{i}]", "ctrl", float(vec[i]), i))
    if source != "scenario":
        for k, default in BUILDER[example].items():
            out.append((f"plant.{k}" if k == "a" else k, "build", default, None))
    return out


def _value(draw, base, name):
    if isinstance(base, str):
        return draw(st.sampled_from(["tanh", "sign"]))
    if name == "seed":
        return draw(st.integers(0, 3))
    if base == 0:
        return draw(st.floats(0.0, 0.05))
    return base * draw(st.floats(0.8, 1.25))


def ref_scenario_limit(example, name, kind, value):
    """The saturation u_max of the run's scenario (None without one)."""
    bkw = {name.removeprefix("plant."): value} if kind == "build" else {}
    lim = h.examples.get(example, **bkw).limits
    return None if lim is None or not np.isfinite(lim.u_max) else float(lim.u_max)


def direct(example, controller, name, kind, index, value):
    """simulate() of the objects built with ``value``, by hand."""
    bkw = {}
    if kind == "build":
        bkw[name.removeprefix("plant.")] = value
    sc = h.examples.get(example, **bkw)
    ctrl = sc.controller(controller)
    x0, z0 = None, None
    if kind == "ctrl":
        arg = name.split(".", 1)[1].split("[")[0]
        if index is None:
            ctrl = ctrl.replace(**{arg: value})
        else:
            vec = np.array(_vector(ctrl, arg), dtype=float)
            vec[index] = value
            ctrl = ctrl.replace(**{arg: vec})
    elif kind == "x0":
        x0 = np.array(sc.x0, dtype=float)
        x0[index] = value
    elif kind == "z0":
        z0 = np.array(ctrl.initial_state(), dtype=float)
        z0[index] = value
    elif kind in ("u0", "omega0"):
        sc = sc.replace(**{kind: value})
    return h.simulate(sc, ctrl, mode="sampled", T=T, x0=x0, z0=z0)


def _source(example, source):
    if source == "name":
        return example
    if source == "scenario":
        return h.examples.get(example)
    return lambda p: h.examples.get(example, **p)


def _sweep_params(name, value, random, draw):
    if not random:
        return {name: [value]}, {}
    if isinstance(value, str):
        return {name: SW.choice(["tanh", "sign"])}, {"runs": 1, "seed": draw(st.integers(0, 100))}
    if name == "seed":
        return {name: SW.integers(0, 4)}, {"runs": 1, "seed": draw(st.integers(0, 100))}
    lo, hi = sorted((value, value * 1.1 + 1e-3))
    return {name: SW.uniform(lo, hi)}, {"runs": 1, "seed": draw(st.integers(0, 100))}


CASES = [(e, c) for e in ("example1", "example2", "example3") for c in ("iafc", "abc")]


@pytest.mark.parametrize("example, controller", CASES)
@settings(max_examples=8, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_every_name_reaches_the_run(example, controller, data):
    source = data.draw(st.sampled_from(["name", "scenario", "build"]), label="source")
    name, kind, base, index = data.draw(st.sampled_from(names(example, controller, source)), label="name")
    value = _value(data.draw, base, name)
    random = data.draw(st.booleans(), label="random")
    params, kw = _sweep_params(name, value, random, data.draw)
    got = {}
    for fast in (True, False):
        try:
            res = SW.sweep(_source(example, source), params, controller=controller, mode="sampled", T=T,
                           progress=False, fast=fast, **kw)
        except HysfuzzError as exc:
            got[fast] = exc
            continue
        row = res.table.iloc[0]
        got[fast] = row
    v = got[True][name] if not isinstance(got[True], Exception) else value
    v = v.item() if hasattr(v, "item") else v
    if name == "seed":
        v = int(v)
    try:
        ref = direct(example, controller, name, kind, index, v)
    except HysfuzzError as exc:  # the value is refused or the run fails: so must the sweep's run be
        for g in got.values():
            assert isinstance(g, Exception) or g["status"] == "failed", (name, v, exc)
        return
    # A loop that rides the actuator bound (example 2's ABC sits on |u| = u_max most of the time) turns a rounding
    # difference between the compiled parametric loop and the numeric build into flips of u across the bound:
    # measured 4.7e-7 and 2.0e-6 relative on the MSE there (abc.eta), while the same runs without the bound agree to
    # 1e-15. Elsewhere the two agree to 1e-9. A value that does not reach the run moves the MSE far more
    # (test_a_value_that_changes_the_run_changes_the_metric).
    lim = ref_scenario_limit(example, name, kind, v)
    on_bound = lim is not None and float(np.max(np.abs(ref.u_cmd))) >= lim * (1 - 1e-12)
    rel = 1e-4 if on_bound else 1e-9
    for fast, g in got.items():
        assert not isinstance(g, Exception), (name, v, fast, g)
        assert g["status"] == "ok", (name, v, fast, g["error"])
        assert g["mse"] == pytest.approx(ref.mse(), rel=rel, abs=0), (name, v, fast)
        assert g["max_abs_u"] == pytest.approx(float(np.max(np.abs(ref.u_cmd))), rel=1e-9), (name, v, fast)


def test_a_value_that_changes_the_run_changes_the_metric():
    """The comparison above can fail: a swept value that did not reach the run gives the base metric."""
    sc = h.examples.example1()
    base = h.simulate(sc, "abc", mode="sampled", T=T).mse()
    cases = [("abc.c", 30.0), ("abc.gamma", 0.9), ("iafc.k[0]", 12.0), ("u0", 0.3), ("omega0", 0.2), ("z0[1]", 0.7)]
    for name, value in cases:
        ctrl = "abc" if name.startswith(("abc", "z0")) else "iafc"
        kind = "ctrl" if "." in name else name.split("[")[0]
        index = int(name[-2]) if name.endswith("]") else None
        ref = direct("example1", ctrl, name, kind, index, value)
        other = base if ctrl == "abc" else h.simulate(sc, "iafc", mode="sampled", T=T).mse()
        assert abs(ref.mse() - other) > 1e-8 * other, name  # far above the 1e-10 of the comparison
        res = SW.sweep("example1", {name: [value]}, controller=ctrl, mode="sampled", T=T, progress=False)
        assert res.table["mse"].iloc[0] == pytest.approx(ref.mse(), rel=1e-10)


@pytest.mark.parametrize("controller", ["iafc", "abc"])
def test_every_scalar_controller_argument_fast_path_equals_general_path(controller):
    """Deterministic complement of the property test: each scalar constructor argument of example 1's
    controllers, one value each, through the fast path (loop inputs where proven equal) and simulate()."""
    from hysfuzz.sweeps import runner

    sc = h.examples.example1()
    ctrl = sc.controller(controller)
    args = [k for k, v in ctrl._init_args.items() if isinstance(v, float) and not (controller == "iafc" and k == "Q")]
    assert len(args) >= 6
    for arg in args:
        value = ctrl._init_args[arg] * 1.2 + 0.01
        ref = h.simulate(sc, ctrl.replace(**{arg: value}), mode="sampled", T=T).mse()
        for fast in (True, False):
            res = SW.sweep("example1", {f"{controller}.{arg}": [value]}, controller=controller, mode="sampled", T=T,
                           progress=False, fast=fast)
            assert res.table["mse"].iloc[0] == pytest.approx(ref, rel=1e-9), (arg, fast)
    # which of them became loop inputs (the rest: one loop per value); the direction band is one too since the
    # direction detector takes a symbolic band (Controller.direction), checked equal to the numeric build above
    spec = runner._Spec(source="example1", controller=controller, mode="sampled", sim={"T": T}, after=1.0,
                        threads=1, trajectories=False, key=f"test-{controller}")
    s = h.sweeps.params.setup("example1", controller, {f"{controller}.{a}": ctrl._init_args[a] for a in args})
    tpl, _ = runner._template_for(spec, s.build_kw, s.changes)
    expected = {"iafc": {"c", "d", "gamma1", "gamma2", "beta", "direction_band"},
                "abc": {"gamma", "eta", "robust_eps", "rho_hat0", "D_hat0"}}[controller]
    assert set(tpl.names) == expected


#: every argument of an output-feedback scenario's sensor and observer a sweep names, and a value that changes
#: the run: (observer kind, name, value)
FEEDBACK_NAMES = [
    ("high-gain", "sensor.noise_std", 2e-4), ("high-gain", "sensor.quantum", 1e-4), ("high-gain", "sensor.delay", 1),
    ("high-gain", "sensor.seed", 3), ("high-gain", "observer.eps", 0.004), ("high-gain", "observer.alpha[0]", 2.5),
    ("high-gain", "observer.bounds[1]", 0.5), ("luenberger", "observer.eps", 0.002), ("levant", "observer.L", 30.0),
]


def _feedback_direct(observer: str, name: str, value):
    """simulate() of example 1 measuring y (noise 1e-4) with the sensor or observer built with ``value`` by hand."""
    sc = h.examples.example1().output_feedback(noise=1e-4, observer=observer)
    head, arg = name.split(".")
    if head == "sensor":
        sc = sc.replace(sensor=h.Sensor(**{**sc.sensor.parameters(), arg: value}))
    else:
        obs = sc.observer
        kw = {k: v for k, v in obs._init_args.items()}
        if arg.endswith("]"):
            arg, i = arg[:-1].split("[")
            vec = np.array(_vector(obs, arg), dtype=float)
            vec[int(i)] = value
            value = vec
        kw[arg] = value
        sc = sc.replace(observer=type(obs)(**kw))
    return sc, h.simulate(sc, "iafc", mode="sampled", T=T)


@pytest.mark.parametrize("observer, name, value", FEEDBACK_NAMES)
def test_every_sensor_and_observer_name_reaches_the_run(observer, name, value):
    """A sweep of an output-feedback scenario (example 1, y only, noise 1e-4): each sensor and observer argument,
    as a grid value and as a draw, gives the metrics of simulate() of the scenario built with that value by hand;
    the value changes the run, so a name that did not reach it would fail the comparison."""
    base_sc = h.examples.example1().output_feedback(noise=1e-4, observer=observer)
    base = h.simulate(base_sc, "iafc", mode="sampled", T=T).mse()
    sc, ref = _feedback_direct(observer, name, value)
    assert ref.mse() != pytest.approx(base, rel=1e-9), name  # the value changes the run
    lo, hi = (value, value + 1) if isinstance(value, int) else (value, value * (1 + 1e-12))
    dist = SW.integers(lo, hi) if isinstance(value, int) else SW.uniform(lo, hi)
    for params, kw in (({name: [value]}, {}), ({name: dist}, {"runs": 1})):
        res = SW.sweep(base_sc, params, controller="iafc", mode="sampled", T=T, progress=False, **kw)
        row = res.table.iloc[0]
        assert row["status"] == "ok", row["error"]
        v = row[name]
        _, want = (sc, ref) if v == value else _feedback_direct(observer, name, v)
        assert row["mse"] == pytest.approx(want.mse(), rel=1e-12, abs=0), (name, v)
        assert row["max_abs_u"] == pytest.approx(float(np.max(np.abs(want.u_cmd))), rel=1e-12), (name, v)
        resolved = json.loads(row["resolved"])
        head, arg = name.split(".")
        got = resolved[head][arg.split("[")[0]]
        assert (got[int(arg[-2])] if arg.endswith("]") else got) == pytest.approx(v), resolved[head]


def test_sensor_and_observer_names_are_refused_where_they_cannot_be_applied():
    """No sensor: sensor.* is refused naming why; an argument the observer does not take (levant has no eps) and
    the observer's order are refused, listing the names that can be swept; all before any run."""
    with pytest.raises(ParameterError, match=r"'sensor.noise_std \(example1 has no sensor"):
        SW.sweep("example1", {"sensor.noise_std": [1e-4]}, mode="sampled", T=T, progress=False)
    sc = h.examples.example1().output_feedback(observer="levant")
    for bad in ("observer.eps", "observer.n", "sensor.measured", "observer.lambdas[2]"):
        with pytest.raises(ParameterError, match=rf"cannot sweep '{re.escape(bad)}'.* observer\.L, observer\.lambdas"):
            SW.sweep(sc, {bad: [1.0]}, mode="sampled", T=T, progress=False)
    with pytest.raises(ParameterError, match=r"observer\.alpha and observer\.alpha\[i\] cannot be swept together"):
        SW.sweep(h.examples.example1().output_feedback(), {"observer.alpha": [[2.0, 1.0]], "observer.alpha[0]": [2.5]},
                 mode="sampled", T=T, progress=False)
    with pytest.raises(ParameterError, match="noise_std"):  # the constructor's own check, before any run
        SW.sweep(h.examples.example1().output_feedback(), {"sensor.noise_std": [-1.0]}, mode="sampled", T=T,
                 progress=False)


@pytest.mark.parametrize("u_max", [10.0, float("inf")])  # the limited and the unlimited controller step
@pytest.mark.parametrize("name, values", [("plant.a", [0.8, 1.2]), ("iafc.gamma1", [30.0, 40.0]),
                                          ("iafc.k[0]", [9.0, 11.0]), ("x0[0]", [0.2, 0.35]), ("seed", [1, 2])])
def test_an_output_feedback_sweep_takes_the_fast_path_and_equals_simulate(monkeypatch, name, values, u_max):
    """Example 1 measuring y (noise 1e-4, quantum 1e-4, one sample late, high-gain observer): a builder keyword
    (a loop input), a controller argument (a loop input, one loop per value), an initial state (the observer's
    y(0) too) and the builder's seed, two values in one batch, on the compiled fast path (simulate() is never
    called), each equal to simulate() of the scenario built by hand."""
    from hysfuzz.sweeps import runner
    from hysfuzz.sweeps.params import OutputFeedback

    fb = dict(noise=1e-4, quantum=1e-4, delay=1, observer="high-gain")
    source = OutputFeedback("example1", tuple(sorted({"measure": "y", **fb}.items())))
    monkeypatch.setattr(runner, "_slow_run", lambda *a: pytest.fail("the general path ran"))
    tab = SW.sweep(source, {name: values, "u_max": [u_max]}, mode="sampled", T=T, progress=False).table
    monkeypatch.undo()
    for v, mse, umax in zip(values, tab["mse"], tab["max_abs_u"], strict=True):
        bkw = {"u_max": u_max, **({name.removeprefix("plant."): v} if name in ("plant.a", "seed") else {})}
        sc = h.examples.example1(**bkw).output_feedback(**fb)
        ctrl, x0 = sc.controller("iafc"), None
        if name == "iafc.gamma1":
            ctrl = ctrl.replace(gamma1=v)
        elif name == "iafc.k[0]":
            ctrl = ctrl.replace(k=[v, float(ctrl.k[1])])
        elif name == "x0[0]":
            x0 = [v, 0.0]
        ref = h.simulate(sc, ctrl, mode="sampled", T=T, x0=x0)
        assert mse == pytest.approx(ref.mse(), rel=1e-9), (name, v)
        assert umax == pytest.approx(float(np.max(np.abs(ref.u_cmd))), rel=1e-9), (name, v)
    assert tab["mse"].iloc[0] != pytest.approx(tab["mse"].iloc[1], rel=1e-6)  # the lanes differ
