"""Output feedback (issue #24): the sensor, the estimators and the sampled loop that feeds the controller x_hat.

Every expected number comes from an independent computation: the Lehmer generator in Python integers, numpy's
eigenvalues of the discretised error dynamics, the estimators' convergence orders (derived in their
docstrings), and the sampled loop recomposed from its public pieces.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

import hysfuzz
from hysfuzz.errors import ParameterError
from hysfuzz.estimation import (
    HighGainObserver,
    KalmanObserver,
    LevantDifferentiator,
    LuenbergerObserver,
    Sensor,
    chain_of_integrators,
    lehmer_normals,
    make_observer,
)
from hysfuzz.estimation.base import transition
from hysfuzz.simulation.sampled import sampled_plant_step

# ---------------------------------------------------------------------------------------------- the sensor


def _sensor_run(sensor: Sensor, y: np.ndarray) -> np.ndarray:
    import casadi as ca

    ys, q = ca.SX.sym("y"), ca.SX.sym("q", sensor.n_states)
    f = ca.Function("s", [ys, q], list(sensor.expressions(ys, q)))
    qk = sensor.initial_state(float(sensor.quantize(float(y[0]))))
    out = np.empty(y.size)
    for k, yk in enumerate(y):
        m, qk = f(yk, qk)
        out[k] = float(m)
    return out


@pytest.mark.parametrize("kw, word", [
    ({"noise_std": -1e-4}, "noise_std"), ({"quantum": -1.0}, "quantum"), ({"delay": -1}, "delay"),
    ({"delay": 1.5}, "delay"), ({"delay": True}, "delay"), ({"measured": "x2"}, "measured"),
    ({"seed": -3}, "seed"), ({"noise_std": float("nan")}, "noise_std"),
])
def test_sensor_refuses_bad_input_in_one_line(kw, word):
    with pytest.raises(ParameterError, match=word) as exc:
        Sensor(**kw)
    assert "\n" not in str(exc.value)


def test_sensor_noise_is_the_lehmer_box_muller_sequence_and_standard_normal():
    sensor = Sensor(noise_std=1.0, seed=7)
    nu = _sensor_run(sensor, np.zeros(4000))
    ref = lehmer_normals(7, 4000)  # Python integers: an independent computation of the same recursion
    np.testing.assert_allclose(nu, ref, rtol=0, atol=1e-12)
    # standard normal: Kolmogorov-Smirnov against N(0, 1) (a wrong transform, e.g. without the sqrt, fails)
    assert stats.kstest(ref, "norm").pvalue > 1e-3
    assert stats.kstest(np.sqrt(np.abs(ref)) * np.sign(ref), "norm").pvalue < 1e-6
    # reproducible by seed, different for another seed
    np.testing.assert_array_equal(_sensor_run(Sensor(noise_std=1.0, seed=7), np.zeros(50)), nu[:50])
    assert not np.allclose(lehmer_normals(8, 50), ref[:50])


def test_sensor_quantizes_and_delays():
    t = np.linspace(0, 1, 200)
    y = np.sin(5 * t)
    q = 1e-2
    out = _sensor_run(Sensor(quantum=q, delay=3), y)
    expected = q * np.floor(y / q + 0.5)
    np.testing.assert_allclose(out[3:], expected[:-3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(out[:3], expected[0], rtol=0, atol=1e-15)  # the line starts full of y(0)
    assert np.allclose(out / q, np.round(out / q), atol=1e-9)
    np.testing.assert_array_equal(_sensor_run(Sensor(), y), y)  # the ideal sensor passes y


# ---------------------------------------------------------------------------------------------- the scenario


def test_scenario_refuses_inconsistent_output_feedback():
    sc = hysfuzz.examples.example1()
    with pytest.raises(ParameterError, match="observer needs a sensor"):
        sc.replace(observer=HighGainObserver(2))
    with pytest.raises(ParameterError, match="sensor needs an observer"):
        sc.replace(sensor=Sensor())
    with pytest.raises(ParameterError, match="order 3 but the plant has order 2"):
        sc.replace(sensor=Sensor(), observer=HighGainObserver(3))
    with pytest.raises(ParameterError, match="eps must be positive"):
        sc.output_feedback(observer_eps=0.0)
    with pytest.raises(ParameterError, match="eps must be positive"):
        HighGainObserver(2, eps=-1.0)
    with pytest.raises(ParameterError, match="observer must be one of"):
        sc.output_feedback(observer="extended-kalman")
    with pytest.raises(ParameterError, match="levant_L"):
        sc.output_feedback(observer="levant", observer_eps=0.01)


def test_a_scenario_without_sensor_keeps_its_key_and_one_with_a_sensor_changes_it():
    sc = hysfuzz.examples.example1()
    assert sc.replace(sensor=None, observer=None).key == sc.key
    fb = sc.output_feedback(noise=1e-4)
    assert fb.key != sc.key
    assert fb.key == sc.output_feedback(noise=1e-4).key
    assert fb.key != sc.output_feedback(noise=2e-4).key


# ---------------------------------------------------------------------------------------------- the estimators


def _track(ob, Ts: float, t: np.ndarray, y: np.ndarray, q0=None) -> np.ndarray:
    f = ob.step_function(Ts)
    q = ob.initial_state(float(y[0])) if q0 is None else np.asarray(q0, dtype=float)
    out = np.empty((t.size, ob.n))
    for k in range(t.size):
        xh, q = f(q, y[k])
        out[k] = np.asarray(xh).ravel()
    return out


def test_high_gain_poles_and_sampled_error_dynamics():
    ob = HighGainObserver(2, eps=0.02, alpha=[3.0, 2.0])  # s^2 + 3 s + 2: roots -1, -2
    np.testing.assert_allclose(np.sort(ob.poles().real), [-100.0, -50.0], rtol=1e-12)
    Ts = 1e-3
    Phi, _ = ob.matrices(Ts)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(Phi).real), np.sort(1 / (1 + Ts * np.array([50.0, 100.0]))),
                               rtol=1e-12)
    np.testing.assert_allclose(np.sort(ob.discrete_poles(Ts).real), np.sort(np.linalg.eigvals(Phi).real), rtol=1e-12)
    # on a ramp the true state is a fixed point, so the error evolves exactly as e_k = Phi^k e_0
    t = Ts * np.arange(300)
    y = 0.2 + 1.5 * t
    e0 = np.array([0.05, -0.7])
    # the state before the first sample is x(t_-1) + Phi^-1 e0 ... chosen as x(t_-1) + e_-1 with e_-1 = e0
    x_prev = np.array([0.2 - 1.5 * Ts, 1.5])
    est = _track(ob, Ts, t, y, q0=x_prev + e0)
    err = est - np.column_stack([y, np.full_like(t, 1.5)])
    pred = np.array([np.linalg.matrix_power(Phi, k + 1) @ e0 for k in range(t.size)])
    np.testing.assert_allclose(err, pred, rtol=0, atol=1e-12)
    assert np.max(np.abs(err[-1])) < 1e-3 * np.max(np.abs(e0))  # and it has converged


def test_high_gain_error_scales_as_eps_powers_on_a_sinusoid():
    # continuous theory: |x_hat_i - y^(i-1)| = O(eps^(n-i+1)) |y^(n)|: eps halved -> x1 error / 4, x2 error / 2
    Ts = 1e-4
    t = Ts * np.arange(60000)
    y, yd = 0.5 * np.sin(2.3 * t), 0.5 * 2.3 * np.cos(2.3 * t)
    late = t > 3
    errs = []
    for eps in (0.04, 0.02, 0.01):
        est = _track(HighGainObserver(2, eps=eps), Ts, t, y)
        errs.append(np.max(np.abs(est[late] - np.column_stack([y, yd])[late]), axis=0))
    errs = np.array(errs)
    ratios = errs[:-1] / errs[1:]
    np.testing.assert_allclose(ratios[:, 0], 4.0, rtol=0.1)
    np.testing.assert_allclose(ratios[:, 1], 2.0, rtol=0.1)


@pytest.mark.parametrize("poles", [None, [-40.0, -60.0], [-30 + 20j, -30 - 20j]])
def test_luenberger_error_eigenvalues_are_the_placed_poles_mapped_by_exp(poles):
    ob = LuenbergerObserver(2, poles=poles, eps=0.02)
    Ts = 2e-3
    Ad, M = ob.matrices(Ts)
    _, _, C = chain_of_integrators(2)
    E = (np.eye(2) - M @ C) @ Ad
    want = np.sort_complex(np.exp(np.array(ob.poles()) * Ts))
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(E)), want, rtol=0, atol=1e-7)
    # the exact sampling of the chain: e^{A Ts} = [[1, Ts], [0, 1]]
    np.testing.assert_allclose(Ad, [[1.0, Ts], [0.0, 1.0]], rtol=0, atol=0)
    # a wrong placement would fail: the eigenvalues of the continuous-pole matrix differ
    assert not np.allclose(np.sort_complex(np.linalg.eigvals(E)), np.sort_complex(np.array(ob.poles()) * Ts))


def test_luenberger_refuses_unstable_or_unpaired_poles():
    with pytest.raises(ParameterError, match="negative real parts"):
        LuenbergerObserver(2, poles=[-1.0, 2.0])
    with pytest.raises(ParameterError, match="conjugate"):
        LuenbergerObserver(2, poles=[-1 + 1j, -2.0])
    with pytest.raises(ParameterError, match="2 finite numbers"):
        LuenbergerObserver(2, poles=[-1.0])


def _kalman_by_scipy(n, R, q, Ts):
    """A-priori covariance and current-estimate gain from scipy's DARE on the same sampled chain (independent of
    python-control's dlqe): the filter's DARE is the control DARE of the dual pair (A_d^T, C^T)."""
    from scipy.linalg import solve_discrete_are

    _, B, C = chain_of_integrators(n)
    P = solve_discrete_are(transition(n, Ts).T, C.T, q * B @ B.T, np.array([[R]]))
    return P, P @ C.T / ((C @ P @ C.T).item() + R)


@pytest.mark.parametrize("n, R, q", [(2, 1e-8 + 1e-8 / 12, 1e-4), (3, 1e-6, 1e-2)])
def test_kalman_gain_solves_the_discrete_riccati_equation(n, R, q):
    Ts = 1e-3
    ob = KalmanObserver(n, R=R, q=q, sample_time=Ts)
    P, M = _kalman_by_scipy(n, R, q, Ts)
    Ad, M_ob = ob.matrices(Ts)
    np.testing.assert_allclose(M_ob, M, rtol=1e-8)
    np.testing.assert_allclose(ob.covariance()[0], P, rtol=1e-8)
    _, _, C = chain_of_integrators(n)
    np.testing.assert_allclose(ob.covariance()[1], (np.eye(n) - M @ C) @ P, rtol=1e-6, atol=1e-6 * np.abs(P).max())
    # its error dynamics (I - M C) A_d have the reported poles, mapped by exp
    z = np.linalg.eigvals((np.eye(n) - M @ C) @ Ad)
    np.testing.assert_allclose(np.sort_complex(z), ob.discrete_poles(Ts), rtol=1e-8)
    # the check fails on another gain: the Luenberger observer's (default poles), or the Kalman gain of another q
    assert not np.allclose(LuenbergerObserver(n).matrices(Ts)[1], M, rtol=1e-3)
    assert not np.allclose(_kalman_by_scipy(n, R, 2 * q, Ts)[1], M, rtol=1e-3)


def test_kalman_error_covariance_matches_monte_carlo():
    """The a-posteriori error covariance (I - M C) P against 20000 independent runs of the observer on the sampled
    chain driven by the modelled noises; entries within 4 standard errors of a sample covariance of Gaussian
    errors, sqrt((S_ii S_jj + S_ij^2) / N). The runs use the observer's matrices (numpy, for speed); its CasADi
    step is checked against them on one sample."""
    n, R, q, Ts, N, K = 2, 1e-8, 1e-4, 1e-3, 20000, 300
    ob = KalmanObserver(n, R=R, q=q, sample_time=Ts)
    xh, qn = ob.step_function(Ts)([0.3, -0.2], 0.25)
    Ad, M = ob.matrices(Ts)
    want = np.array([0.3, -0.2]) + M.ravel() * (0.25 - 0.3)
    np.testing.assert_allclose(np.asarray(xh).ravel(), want, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(qn).ravel(), Ad @ want, rtol=1e-14)
    gains = {"kalman": M, "luenberger": LuenbergerObserver(n).matrices(Ts)[1]}
    rng = np.random.default_rng(1)
    x = np.zeros((n, N))
    prior_est = {k: np.zeros((n, N)) for k in gains}
    for _ in range(K):  # |z| ~ 0.8: 300 samples are steady state to 1e-29
        y = x[0] + np.sqrt(R) * rng.standard_normal(N)
        est = {k: prior_est[k] + G * (y - prior_est[k][0]) for k, G in gains.items()}
        prior_est = {k: Ad @ v for k, v in est.items()}
        err = {k: v - x for k, v in est.items()}
        x = Ad @ x
        x[-1] += np.sqrt(q) * rng.standard_normal(N)
    S = np.cov(err["kalman"])
    prior, post = ob.covariance()
    se = np.sqrt((np.outer(np.diag(post), np.diag(post)) + post**2) / N)
    assert np.all(np.abs(S - post) < 4 * se), (S, post, se)
    # the comparison discriminates: the a-priori covariance is far outside, and the Luenberger observer's error
    # (same measurements) is larger than the optimal one
    assert np.any(np.abs(S - prior) > 10 * se)
    assert np.cov(err["luenberger"])[1, 1] > post[1, 1] + 3 * se[1, 1]


def test_kalman_refusals():
    with pytest.raises(ParameterError, match="noisy or quantized sensor"):
        hysfuzz.examples.example1().output_feedback(observer="kalman")
    with pytest.raises(ParameterError, match="kalman_q must be positive"):
        hysfuzz.examples.example1().output_feedback(noise=1e-4, observer="kalman", kalman_q=0.0)
    with pytest.raises(ParameterError, match="kalman_q applies to the kalman observer"):
        hysfuzz.examples.example1().output_feedback(noise=1e-4, observer="luenberger", kalman_q=1e-4)
    with pytest.raises(ParameterError, match="do not apply to the kalman"):
        make_observer("kalman", 2, R=1e-8, eps=0.01)
    sc = hysfuzz.examples.example1().output_feedback(noise=1e-4, observer="kalman")
    with pytest.raises(ParameterError, match="designed for sample_time=0.001 s and the loop samples at dt=0.002"):
        hysfuzz.simulate(sc, mode="sampled", T=0.1, dt=2e-3)


def test_kalman_measurement_variance_is_the_sensors():
    sc = hysfuzz.examples.example1().output_feedback(noise=1e-4, quantum=1e-3, observer="kalman", kalman_q=1e-3)
    assert isinstance(sc.observer, KalmanObserver)
    assert sc.observer.R == pytest.approx(1e-8 + 1e-6 / 12, rel=1e-15) and sc.observer.q == 1e-3


def test_levant_exact_trajectory_of_a_polynomial_is_a_fixed_point():
    # degree n - 1 = 1 for n = 2: at z = [y, y'] the innovations vanish, v = [z1, 0], and the Euler step is exact
    # (dyadic numbers: every sum is exact, so the sign of a zero innovation is not the sign of a rounding error)
    ob = LevantDifferentiator(2, L=3.0)
    Ts = 2.0**-10
    t = Ts * np.arange(500)
    y = -0.5 + 0.75 * t
    est = _track(ob, Ts, t, y, q0=[-0.5, 0.75])
    np.testing.assert_array_equal(est, np.column_stack([y, np.full_like(t, 0.75)]))
    # from a wrong start it converges into the band O(L tau^(n-i)) of the discrete form
    t = Ts * np.arange(6000)
    y = -0.5 + 0.75 * t
    est = _track(ob, Ts, t, y, q0=[0.0, 0.0])
    assert np.max(np.abs(est[-1000:, 1] - 0.75)) < 5 * 3.0 * Ts


def test_levant_accuracy_orders_on_a_sinusoid():
    """|z_i - y^(i)| = O(tau^(n-i)) exactly sampled and O(eps^((n-i)/n)) with noise of size eps (Levant 2003)."""
    ob = LevantDifferentiator(2, L=5.0)  # |y''| <= 0.5 * 2.3^2 = 2.65 <= L

    def err(Ts, T, noise=0.0):
        t = Ts * np.arange(int(round(T / Ts)))
        y, yd = 0.5 * np.sin(2.3 * t), 0.5 * 2.3 * np.cos(2.3 * t)
        ym = y + noise * np.random.default_rng(0).uniform(-1, 1, t.size)
        est = _track(ob, Ts, t, ym, q0=[0.0, 0.0])
        late = t > 0.6 * T
        return np.max(np.abs(est[late] - np.column_stack([y, yd])[late]), axis=0)

    e = np.array([err(Ts, 6.0) for Ts in (4e-3, 2e-3, 1e-3)])
    slopes = np.log2(e[:-1] / e[1:])  # tau halved: z0 error / 2^2, z1 error / 2^1
    np.testing.assert_allclose(slopes[:, 0], 2.0, atol=0.35)
    np.testing.assert_allclose(slopes[:, 1], 1.0, atol=0.2)
    e = np.array([err(2e-5, 3.0, nz) for nz in (1e-3, 2.5e-4)])
    slopes = np.log(e[0] / e[1]) / np.log(4.0)  # noise / 4: z0 error / 4^1, z1 error / 4^(1/2)
    np.testing.assert_allclose(slopes, [1.0, 0.5], atol=0.15)


def test_the_delay_predictor_and_the_saturation():
    np.testing.assert_allclose(transition(3, 0.5), [[1, 0.5, 0.125], [0, 1, 0.5], [0, 0, 1]], rtol=0, atol=0)
    ob = HighGainObserver(2, eps=0.01, bounds=[1.0, 0.5])
    f = ob.step_function(1e-3, delay=2)
    xh, _ = f([3.0, -2.0], 3.0)
    raw = ob.matrices(1e-3)[0] @ np.array([3.0, -2.0]) + ob.matrices(1e-3)[1].ravel() * 3.0
    pred = transition(2, 2e-3) @ raw
    np.testing.assert_allclose(np.asarray(xh).ravel(), np.clip(pred, [-1.0, -0.5], [1.0, 0.5]), rtol=0, atol=1e-15)


def test_make_observer_by_name():
    assert isinstance(make_observer("high-gain", 2, eps=0.05), HighGainObserver)
    assert isinstance(make_observer("levant", 2, L=4.0), LevantDifferentiator)
    assert isinstance(make_observer("luenberger", 3), LuenbergerObserver)
    assert isinstance(make_observer("kalman", 3, R=1e-8), KalmanObserver)
    assert make_observer("high-gain", 2, eps=0.05).eps == 0.05


# ---------------------------------------------------------------------------------------------- the sampled loop


def test_sampled_loop_with_an_observer_is_its_pieces_composed():
    """The simulator's run equals a loop written here from the public pieces: sensor, observer, controller, plant."""
    sc = hysfuzz.examples.example1().output_feedback(noise=1e-3, quantum=1e-4, delay=1, observer="high-gain",
                                                     observer_eps=0.002, seed=3)
    Ts, N = 1e-3, 400
    res = hysfuzz.simulate(sc, mode="sampled", T=N * Ts, dt=Ts)
    ctrl, sensor, ob = sc.controller("iafc"), sc.sensor, sc.observer
    step = ctrl.step_function(Ts, sc.limits)
    plant = sampled_plant_step(sc, Ts, 4)
    fo = ob.step_function(Ts, delay=sensor.delay)
    nu = lehmer_normals(3, N + 1)
    x = np.array(sc.x0, dtype=float)
    h = sc.initial_hysteresis_state()
    u_prev, z, m = sc.u0, ctrl.initial_state(), ctrl.initial_memory(sc.u0)
    q = ob.initial_state(float(sensor.quantize(x[0])))
    line = [float(sensor.quantize(x[0]))]
    xs, xhs, us = [x], [], []
    for k in range(N + 1):
        yq = sensor.quantize(x[0] + 1e-3 * nu[k])
        line.append(yq)
        xh, q = fo(q, line.pop(0))
        xh = np.asarray(xh).ravel()
        z, u, m = (np.asarray(v).ravel() for v in step(z, xh, sc.reference(k * Ts, 2), m, u_prev))
        xhs.append(xh)
        us.append(float(u[0]))
        xn, h, _ = plant(x, h, u_prev, u, k * Ts)
        x, h, u_prev = np.asarray(xn).ravel(), np.asarray(h).ravel(), float(u[0])
        xs.append(x)
    np.testing.assert_allclose(res.x_hat, np.array(xhs), rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.x, np.array(xs[: N + 1]), rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.u, np.array(us), rtol=0, atol=1e-9)
    rms = np.sqrt(np.mean((np.array(xhs) - np.array(xs[: N + 1])) ** 2, axis=0))
    np.testing.assert_allclose(res.estimation_rms, rms, rtol=1e-9)


def test_without_a_sensor_the_sampled_loop_reads_the_state():
    sc = hysfuzz.examples.example1()
    res = hysfuzz.simulate(sc, mode="sampled", T=0.2)
    assert res.x_hat is None and res.estimation_rms is None
    ctrl = sc.controller("iafc")
    step = ctrl.step_function(1e-3, sc.limits)
    plant = sampled_plant_step(sc, 1e-3, 4)
    x, h, u_prev = np.array(sc.x0, dtype=float), sc.initial_hysteresis_state(), sc.u0
    z, m = ctrl.initial_state(), ctrl.initial_memory(sc.u0)
    for k in range(res.t.size - 1):
        z, u, m = (np.asarray(v).ravel() for v in step(z, x, sc.reference(k * 1e-3, 2), m, u_prev))
        xn, h, _ = plant(x, h, u_prev, u, k * 1e-3)
        x, h, u_prev = np.asarray(xn).ravel(), np.asarray(h).ravel(), float(u[0])
    np.testing.assert_allclose(res.x[-1], x, rtol=0, atol=1e-12)


def test_a_fast_noiseless_observer_tracks_almost_like_full_state():
    sc = hysfuzz.examples.example1()
    full = hysfuzz.simulate(sc, mode="sampled", T=5.0)
    fb = hysfuzz.simulate(sc.output_feedback(observer="high-gain", observer_eps=0.001), mode="sampled", T=5.0)
    assert fb.status == "ok"
    assert fb.mse(after=1) < 2.0 * full.mse(after=1)
    assert fb.estimation_rms[0] < 1e-5 and fb.estimation_rms[1] < 1e-2


def test_result_with_an_estimate_saves_and_loads(tmp_path):
    sc = hysfuzz.examples.example1().output_feedback(noise=1e-4, observer="luenberger", observer_eps=0.002)
    res = hysfuzz.simulate(sc, mode="sampled", T=0.1)
    back = hysfuzz.SimulationResult.load(res.save(tmp_path / "r.npz"))
    np.testing.assert_array_equal(back.x_hat, res.x_hat)
    assert back.settings["sensor"]["noise_std"] == 1e-4
    assert back.settings["observer"]["name"] == "luenberger"
    res.to_csv(tmp_path / "r.csv")
    assert "x2_hat" in (tmp_path / "r.csv").read_text().splitlines()[0]


def test_what_does_not_carry_the_observer_yet_refuses_it(tmp_path):
    """The C export and the python-control system are state feedback: they refuse a scenario with an observer
    instead of silently dropping it. Sweeps run it: each run's metric is simulate()'s of the scenario to rounding
    (the compiled fast path accumulates the MSE in C; the swept x0[0] is also the sensor's and observer's y(0))."""
    sc = hysfuzz.examples.example1().output_feedback()
    with pytest.raises(ParameterError, match="C export"):
        hysfuzz.codegen.export(sc.controller("iafc"), tmp_path / "c", scenario=sc)
    assert not (tmp_path / "c").exists()  # refused before anything is written
    with pytest.raises(ParameterError, match="NonlinearIOSystem"):
        hysfuzz.interop.closed_loop_nlsys(sc, "iafc")
    tab = hysfuzz.sweep(sc, {"x0[0]": [0.1, 0.2]}, T=0.1, progress=False).table
    for x10, mse in zip(tab["x0[0]"], tab["mse"], strict=True):
        assert mse == pytest.approx(hysfuzz.simulate(sc, mode="sampled", T=0.1, x0=[x10, 0.0]).mse(), rel=1e-12)


def test_lehmer_generator_is_exact_in_double():
    # 48271 * (2^31 - 2) < 2^53: every product is exact, so fmod gives the integer recursion
    assert 48271 * (2**31 - 2) < 2**53
    assert math.isclose(lehmer_normals(0, 1)[0], lehmer_normals(0, 2)[0])


# ---------------------------------------------------------------------------------------------- the continuous mode


def test_continuous_mode_holds_the_command_between_samples_and_integrates_the_plant():
    """The continuous mode with an observer: the plant between samples (scipy here) and the estimator (its step
    here, on the recorded y) recompute the run."""
    from scipy.integrate import solve_ivp

    sc = hysfuzz.examples.example1().output_feedback(noise=1e-3, quantum=1e-4, delay=1, observer="luenberger",
                                                     observer_eps=0.002, seed=5)
    Ts, tau = 1e-3, 1e-3
    res = hysfuzz.simulate(sc, mode="continuous", T=0.3, dt=Ts, tau=tau, rtol=1e-10, atol=1e-12)
    pl, hy = sc.plant, sc.plant.hysteresis
    import casadi as ca

    xs, hs, us = ca.SX.sym("x", 2), ca.SX.sym("h", hy.n_states), ca.SX.sym("u")
    ucmd, ts = ca.SX.sym("uc"), ca.SX.sym("t")
    target = ca.fmin(ca.fmax(ucmd, -sc.u_max), sc.u_max)
    uad = (target - us) / tau
    f = ca.Function("f", [ts, ca.vertcat(xs, hs, us), ucmd],
                    [ca.vertcat(pl.rhs(xs, hy.output(us, hs), ts), hy.state_rate(us, uad, hs), uad)])
    n_h = hy.n_states
    for k in (0, 57, 123, 250):
        X0 = np.concatenate([res.x[k], _h_state(res, sc, k, n_h), [res.u[k]]])
        sol = solve_ivp(lambda t, X, uk=res.u_cmd[k]: np.asarray(f(t, X, uk)).ravel(), (k * Ts, (k + 1) * Ts), X0,
                        method="LSODA", rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(sol.y[:2, -1], res.x[k + 1], rtol=0, atol=1e-8)
        np.testing.assert_allclose(sol.y[-1, -1], res.u[k + 1], rtol=0, atol=1e-8)
    # the estimate is the sensor and the observer run on the recorded output
    sensor, ob = sc.sensor, sc.observer
    fo = ob.step_function(Ts, delay=1)
    nu = lehmer_normals(5, res.t.size)
    q = ob.initial_state(float(sensor.quantize(res.x[0, 0])))
    line = [float(sensor.quantize(res.x[0, 0]))]
    for k in range(res.t.size):
        line.append(sensor.quantize(res.x[k, 0] + 1e-3 * nu[k]))
        xh, q = fo(q, line.pop(0))
        np.testing.assert_allclose(res.x_hat[k], np.asarray(xh).ravel(), rtol=0, atol=1e-12)


def _h_state(res, sc, k, n_h):
    """The hysteresis state at sample k: the recorded omega (the backlash-like model's state is its output)."""
    assert n_h == 1
    return [res.omega[k]]


def test_continuous_mode_with_a_fast_noiseless_observer_tracks_like_full_state():
    sc = hysfuzz.examples.example1()
    full = hysfuzz.simulate(sc, mode="continuous", T=5.0)
    fb = hysfuzz.simulate(sc.output_feedback(observer_eps=0.001), mode="continuous", T=5.0)
    assert fb.mode == "continuous" and fb.x_hat is not None
    assert fb.mse(after=1) < 2.0 * full.mse(after=1)
