"""Closed-loop simulation of the paper's examples with the IAFC: modes, convergence, tracking, Lyapunov (29)."""

import numpy as np
import pytest

import hysfuzz
from hysfuzz import ParameterError, simulate
from hysfuzz.errors import DesignError

PAPER_TABLE1_IAFC = 3.4384e-4


@pytest.fixture(scope="module")
def ex1():
    return hysfuzz.examples.example1()


@pytest.fixture(scope="module")
def runs(ex1):
    return {mode: simulate(ex1, "iafc", mode=mode) for mode in ("continuous", "sampled")}


def test_result_object(runs):
    r = runs["continuous"]
    assert r.t.shape == (20001,) and r.t[-1] == pytest.approx(20.0)
    assert r.x.shape == (20001, 2) and r.z.shape == (20001, 34)
    assert r.theta_f.shape == (20001, 25) and r.params["theta_g"].shape == (20001, 9)
    np.testing.assert_allclose(r.y_ref, 0.5 * np.sin(2.3 * r.t), atol=1e-12)
    np.testing.assert_allclose(r.e, r.y_ref - r.y)
    np.testing.assert_allclose(r.x[0], [0.3, 0.0])
    assert r.mse() == pytest.approx(np.mean(r.e**2))
    assert r.mse(after=1.0) == pytest.approx(np.mean(r.e[r.t >= 1.0] ** 2))
    assert set(r.diagnostics) == {"f_hat", "g_hat", "ePb", "u_iafc"}


def test_example1_tracks_with_an_mse_of_the_papers_order(runs):
    for mode, r in runs.items():
        mse = r.mse()
        print(f"example1 IAFC {mode}: MSE {mse:.4e} (paper Table 1: {PAPER_TABLE1_IAFC:.4e}), after 1 s "
              f"{r.mse(after=1.0):.3e}")
        assert PAPER_TABLE1_IAFC / 5 < mse < PAPER_TABLE1_IAFC * 5
        assert np.max(np.abs(r.e[r.t >= 1.0])) < 0.02  # "steady state at about 1 s" (Fig. 7)
        assert np.max(np.abs(r.e[r.t >= 5.0])) < 0.005


def test_continuous_and_sampled_modes_agree(runs):
    c, s = runs["continuous"], runs["sampled"]
    assert s.mse() == pytest.approx(c.mse(), rel=0.2)
    after = c.t >= 1.0
    assert np.max(np.abs(c.y[after] - s.y[after])) < 5e-3
    # the adaptive parameters follow the same course
    assert np.max(np.abs(c.theta_f[-1] - s.theta_f[-1])) < 0.05 * np.max(np.abs(c.theta_f[-1]))


def test_continuous_mode_converges_as_tau_shrinks(ex1):
    kw = dict(T=4.0)
    ref = simulate(ex1, "iafc", tau=2.5e-4, **kw)
    diffs = [np.max(np.abs(simulate(ex1, "iafc", tau=tau, **kw).y - ref.y)) for tau in (1e-2, 3e-3, 1e-3)]
    print("max |y(tau) - y(2.5e-4)| for tau = 1e-2, 3e-3, 1e-3:", diffs)
    assert diffs[0] > diffs[1] > diffs[2]
    assert diffs[2] < 1e-3


@pytest.mark.parametrize("name", ["example2", "example3"])
@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_examples_2_and_3_track(name, mode):
    sc = hysfuzz.examples.get(name)
    r = simulate(sc, "iafc", mode=mode)
    print(f"{name} IAFC {mode}: MSE {r.mse():.4e}, after 1 s {r.mse(after=1.0):.4e}, after 5 s "
          f"{r.mse(after=5.0):.4e}; paper: {sc.paper_mse['iafc']}")
    assert np.isfinite(r.mse())
    assert r.mse(after=5.0) < 0.2 * r.mse()  # the error shrinks
    assert np.max(np.abs(r.e[r.t >= 10.0])) < 0.06


def test_lyapunov_function_29_along_example1(runs, ex1):
    """V of (29) with theta* := theta(T): dV/dt = -e'Qe/2 + e'Pb E, E the approximation-error term (proof of Thm 2).

    E is computed from the true plant, independently of the controller: the error equation (22) gives
    e'' = -k2 e - k1 e' + Delta with Delta = (y_m'' - x2') + k^T e, and (25) splits Delta into the parameter
    errors and E. The test checks the integrated identity (so the adaptive laws are the gradient laws the proof
    needs) and reports by how much V is not monotone.
    """
    r = runs["continuous"]
    c = ex1.controller("iafc")
    plant = ex1.plant
    E = r.error_vector
    Fx = np.asarray(plant.F_function.map(r.t.size)(r.x.T, r.t.reshape(1, -1))).ravel()
    gx = np.asarray(plant.g_function.map(r.t.size)(r.x.T, r.t.reshape(1, -1))).ravel()
    x2dot = Fx + gx * r.omega
    kte = 1.0 * E[:, 0] + 10.0 * E[:, 1]
    delta = (r.r[:, 2] - x2dot) + kte
    xi = c.basis_f(r.x)
    eta = c.basis_g(r.x)
    tf_star, tg_star = r.theta_f[-1], r.theta_g[-1]
    w_hat = c.c * r.diagnostics["u_iafc"] + c.c * c.beta * r.y_ref - r.s * c.d
    E_approx = delta - np.sum((r.theta_f - tf_star) * xi, 1) - np.sum((r.theta_g - tg_star) * eta, 1) * w_hat
    ePb = E @ c.P[:, 1]
    Q = -(c.P @ hysfuzz.companion([10, 1]) + hysfuzz.companion([10, 1]).T @ c.P)
    Vdot_bound = -0.5 * np.einsum("ti,ij,tj->t", E, Q, E) + ePb * E_approx
    V = (0.5 * np.einsum("ti,ij,tj->t", E, c.P, E) + np.sum((r.theta_f - tf_star) ** 2, 1) / (2 * c.gamma1)
         + np.sum((r.theta_g - tg_star) ** 2, 1) / (2 * c.gamma2))
    dt = np.diff(r.t)
    integral = np.concatenate([[0], np.cumsum(0.5 * (Vdot_bound[1:] + Vdot_bound[:-1]) * dt)])
    # the identity V(t) - V(0) = int (-e'Qe/2 + e'Pb E) holds to discretisation error
    assert np.max(np.abs((V - V[0]) - integral)) < 2e-3 * V[0]
    increases = np.diff(V)[np.diff(V) > 0].sum()
    approx_part = np.sum(np.clip(ePb * E_approx, 0, None)[1:] * dt)
    print(f"V(0) = {V[0]:.4g}, V(1 s) = {V[1000]:.4g}, V(T) = {V[-1]:.3g}; V rose by {increases:.3g} in all, "
          f"the approximation-error term e'Pb E contributed up to {approx_part:.3g}")
    assert V[-1] < 1e-3 * V[0]
    assert increases <= approx_part + 1e-3 * V[0]  # every rise of V is paid for by the E term


def test_bad_inputs_fail_before_integration(ex1):
    with pytest.raises(ParameterError, match="T must be positive"):
        simulate(ex1, T=0.0)
    with pytest.raises(ParameterError, match="dt must not exceed T"):
        simulate(ex1, T=1.0, dt=2.0)
    with pytest.raises(ParameterError, match="dt must be positive"):
        simulate(ex1, dt=-1e-3)
    with pytest.raises(ParameterError, match="x0 must be finite"):
        simulate(ex1, x0=[np.nan, 0.0])
    with pytest.raises(ParameterError, match="x0 must have length 2"):
        simulate(ex1, x0=[0.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match="z0 must have length 34"):
        simulate(ex1, z0=np.zeros(33))
    with pytest.raises(ParameterError, match="mode must be one of"):
        simulate(ex1, mode="euler")
    with pytest.raises(ParameterError, match="controller must be one of"):
        simulate(ex1, "pid")
    with pytest.raises(DesignError, match="not Hurwitz"):
        ex1.controller("iafc").replace(k=[1.0, -1.0])
    with pytest.raises(ParameterError, match="theta_f0 must have length 25"):
        ex1.controller("iafc").replace(theta_f0=np.zeros(3))


def test_constant_reference_compiled_loop_equals_the_virtual_machine(ex1):
    """A constant reference has structurally zero derivatives; the compiled loop must still read r densely."""
    import hysfuzz.simulation as sim

    sc = ex1.replace(reference=hysfuzz.Reference(lambda t: 0 * t + 0.1, name="0.1"), x0=[0.0, 0.0])
    runs = []
    for compiled in (True, False):
        sim.clear_cache()
        try:
            with sim.use_compiled_loop(compiled):
                runs.append(simulate(sc, "iafc", mode="sampled", T=2.0))
        finally:
            sim.clear_cache()
    a, b = runs
    np.testing.assert_array_equal(a.y_ref, 0.1)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)
    for nm in a.diagnostics:
        np.testing.assert_allclose(a.diagnostics[nm], b.diagnostics[nm], rtol=0, atol=1e-10)


def test_the_simulation_package_is_not_shadowed_by_the_function():
    import hysfuzz.simulation as s
    import hysfuzz.sweeps as w

    s.clear_cache()
    assert callable(hysfuzz.simulate) and hysfuzz.simulate is s.simulate
    assert callable(hysfuzz.sweep) and hysfuzz.sweep is w.sweep
    assert hysfuzz.simulation is s and hysfuzz.sweeps is w


def test_the_runner_cache_keys_on_values_not_identities():
    """#12: the cache cannot serve a stale runner. Objects are frozen (mutation raises), equal values share a runner,
    and a changed parameter (through replace) gives the result of a freshly built object."""
    import hysfuzz.simulation as sim
    import hysfuzz.simulation.run as run
    from hysfuzz import examples
    from hysfuzz.errors import ImmutableError

    sim.clear_cache()
    sc = examples.example1()
    ctrl = sc.controller("iafc")
    a = sim.simulate(sc, ctrl, mode="sampled", T=0.5)
    with pytest.raises(ImmutableError):
        ctrl.gamma1 = 1.0
    assert len(run._RUNNER_CACHE) == 1
    again = examples.example1().controller("iafc")  # built anew, equal in value: same runner, same numbers
    b = sim.simulate(sc, again, mode="sampled", T=0.5)
    assert len(run._RUNNER_CACHE) == 1 and b.mse() == a.mse()
    changed = sim.simulate(sc, ctrl.replace(gamma1=5.0), mode="sampled", T=0.5)
    assert len(run._RUNNER_CACHE) == 2 and changed.mse() != a.mse()
    sim.clear_cache()
    fresh = sim.simulate(sc, ctrl.replace(gamma1=5.0), mode="sampled", T=0.5)
    assert fresh.mse() == changed.mse()
