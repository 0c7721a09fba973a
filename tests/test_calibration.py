"""analysis.calibration's two routes on a synthetic material of known truth (η_r(φ; θ) = c e^{kθ}, noisy
evaluations and a biased, noisy derivative standing in for the ensemble sensitivity): both recover θ*, their
errors cover it at the stated rate, the answer does not depend on the start, a biased derivative moves the
gradient route's steps but not its answer. The real runs behind ``evaluate`` are the notebook's
(tests/test_notebooks.py executes calibrate_friction.ipynb at its tiny size)."""

import math

import numpy as np
import pytest

from analysis import calibration as cal
from jaxsusp import Scene

C = np.array([60.0, 200.0, 900.0])
K = np.array([0.8, 1.4, 2.2])
REL = 0.05  # relative error of every steady eta_r (target and model runs)


def _material(theta):
    return C * np.exp(K * theta)


def _install(monkeypatch, rng, bias=0.0, deriv_noise=0.2, noise=1.0, jam=math.inf):
    calls = []

    def evaluate(scene, param, theta, target, *, strain, transient, runs, window=None, windows=8, seeds=None):
        if theta > jam:  # the densest phi shear-jams above this theta, as calibration.steady_runs reports it
            calls.append(theta)
            inf = np.array([1.0, 1.0, math.inf])
            return cal.Evaluation(float(theta), inf, inf, np.full(3, np.nan), np.full(3, np.nan),
                                  cal._chi2(inf, inf, target), 1.0)
        eta = _material(theta)
        err = REL * eta
        obs = eta + noise * err * rng.standard_normal(eta.size)
        d = np.full(eta.size, np.nan)
        de = np.full(eta.size, np.nan)
        if window is not None:
            exact = K * eta
            d = exact * (1 + bias) * (1 + deriv_noise * rng.standard_normal(eta.size))
            de = deriv_noise * np.abs(exact)
        calls.append(theta)
        return cal.Evaluation(float(theta), obs, err, d, de, cal._chi2(obs, err, target), 1.0)

    monkeypatch.setattr(cal, "evaluate", evaluate)
    return calls


def _target(rng, theta_star):
    eta = _material(theta_star)
    return cal.Target(np.array([0.72, 0.75, 0.78]), eta + REL * eta * rng.standard_normal(3), REL * eta)


KW = dict(strain=1.0, transient=0.5, runs="unused")
SCENE = Scene(n=40, phi=0.75)


def test_both_routes_recover_the_hidden_value_and_their_errors_cover_it(monkeypatch):
    rng = np.random.default_rng(3)
    theta_star = 0.4
    pulls = {"gradient": [], "derivative-free": []}
    errs = {"gradient": [], "derivative-free": []}
    for _ in range(120):
        target = _target(rng, theta_star)
        _install(monkeypatch, rng)
        g = cal.gradient_fit(SCENE, "mu", target, 1.0, window=0.02, steps=8, bounds=(0.05, 2.0), **KW)
        d = cal.derivative_free_fit(SCENE, "mu", target, (0.05, 2.0), maxiter=14, **KW)
        for f in (g, d):
            assert math.isfinite(f.theta_err) and f.theta_err > 0
            pulls[f.method].append((f.theta - theta_star) / f.theta_err)
            errs[f.method].append(f.theta_err)
    # the Fisher error at the answer: 1/sqrt(sum J^2 / (2 (REL eta)^2)) with J = K eta
    eta = _material(theta_star)
    fisher = 1 / math.sqrt(np.sum((K * eta) ** 2 / (2 * (REL * eta) ** 2)))
    assert fisher == pytest.approx(1 / math.sqrt(7.44 / 0.005))
    for method, p in pulls.items():
        assert np.median(errs[method]) == pytest.approx(fisher, rel=0.15), method
        p = np.array(p)
        coverage = np.mean(np.abs(p) < 1)
        assert 0.5 < coverage < 0.9, (method, coverage)
        assert abs(np.median(p)) < 0.4, (method, np.median(p))


def test_the_answer_does_not_depend_on_the_start_or_on_a_biased_derivative(monkeypatch):
    answers = []
    for theta0, bias in [(1.0, 0.0), (0.15, 0.0), (1.6, 0.0), (1.0, 0.4), (1.0, -0.3)]:
        rng = np.random.default_rng(11)
        target = _target(rng, 0.4)
        # noise-free model evaluations and a derivative off by a common factor: the fixed point is the exact
        # least-squares answer whatever the start and the bias
        _install(monkeypatch, rng, bias=bias, deriv_noise=0.0, noise=0.0)
        g = cal.gradient_fit(SCENE, "mu", target, theta0, window=0.02, steps=30, tol=0.01, bounds=(0.05, 2.0), **KW)
        answers.append(g.theta)
        assert g.converged
    assert np.ptp(answers) < 1e-3, answers  # the error of the answer is 0.03


def test_a_sensitivity_biased_high_does_not_shrink_the_error(monkeypatch):
    # J three times too large (the short-window k_n case): the sensitivity's Fisher error is a third of the
    # truth; the secant through the iterates is not biased, and the larger of the two is quoted
    rng = np.random.default_rng(21)
    target = _target(rng, 0.4)
    _install(monkeypatch, rng, bias=2.0, deriv_noise=0.0)
    g = cal.gradient_fit(SCENE, "mu", target, 1.0, window=0.02, steps=12, bounds=(0.05, 2.0), **KW)
    assert g.err_sensitivity < 0.5 * g.err_secant and g.theta_err == g.err_secant
    eta = _material(g.theta)
    truth = 1 / math.sqrt(np.sum((K * eta) ** 2 / (2 * (REL * eta) ** 2)))
    assert g.theta_err == pytest.approx(truth, rel=0.5)


def test_steps_are_clipped_and_bounded(monkeypatch):
    rng = np.random.default_rng(5)
    target = _target(rng, 0.4)
    calls = _install(monkeypatch, rng)
    cal.gradient_fit(SCENE, "mu", target, 1.6, window=0.02, steps=4, max_step=0.1, bounds=(0.05, 2.0), **KW)
    assert np.all(np.abs(np.diff(calls)) <= 0.1 + 1e-12)


def test_jams_start_raises_and_later_jams_are_backtracked(monkeypatch):
    rng = np.random.default_rng(7)
    target = _target(rng, 0.4)
    _install(monkeypatch, rng, jam=1.1)
    with pytest.raises(RuntimeError, match="jams at some phi of the target from the start"):
        cal.gradient_fit(SCENE, "mu", target, 1.3, window=0.02, steps=3, bounds=(0.05, 2.0), **KW)
    # from below the jam with a step rule that overshoots into it (lr = -1 climbs χ²): halved back each time
    calls = _install(monkeypatch, rng, jam=1.1)
    g = cal.gradient_fit(SCENE, "mu", target, 1.0, window=0.02, steps=4, lr=-1.0, max_step=0.3, bounds=(0.05, 2.0),
                         **KW)
    assert calls[0] == 1.0 and calls[1] > 1.1 and 1.0 < calls[2] < calls[1]
    assert math.isfinite(g.theta_err) and g.theta <= 1.1
    d = cal.derivative_free_fit(SCENE, "mu", target, (0.05, 2.0), maxiter=14, **KW)
    assert abs(d.theta - 0.4) < 4 * d.theta_err and any(not math.isfinite(h.chi2) for h in d.history)


@pytest.mark.parametrize("kwargs, match", [
    (dict(param="colour"), "param must name a numeric Scene field"),
    (dict(param="sizes"), "param must name a numeric Scene field"),
    (dict(theta0=-1.0), "theta0 must be a positive finite number"),
    (dict(theta0=float("nan")), "theta0 must be a positive finite number"),
])
def test_gradient_fit_refuses_bad_input(kwargs, match):
    target = cal.Target(np.array([0.75]), np.array([100.0]), np.array([5.0]))
    args = dict(param="mu", theta0=0.5) | kwargs
    with pytest.raises(ValueError, match=match):
        cal.gradient_fit(SCENE, args["param"], target, args["theta0"], window=0.02, **KW)


def test_pooling_over_seeds_takes_the_larger_of_the_errors_and_the_scatter():
    from analysis.correlated import pool_runs

    v = np.array([[100.0, 50.0], [110.0, 50.0], [90.0, 50.0]])  # seeds x phi
    e = np.array([[1.0, 6.0], [1.0, 6.0], [1.0, 6.0]])
    m, err = pool_runs(v, e)
    np.testing.assert_allclose(m, [100.0, 50.0])
    np.testing.assert_allclose(err, [10.0 / math.sqrt(3), 6.0 / math.sqrt(3)])  # scatter wins; then the errors
    m1, e1 = pool_runs(v[:1], e[:1])
    np.testing.assert_allclose(m1, v[0]) and np.testing.assert_allclose(e1, e[0])
    _, einf = pool_runs(np.array([[1.0], [math.inf]]), np.array([[0.1], [math.inf]]))
    assert einf[0] == math.inf
    with pytest.raises(ValueError, match="seeds must name at least one"):
        cal.steady_runs(SCENE, "mu", 0.5, [0.75], seeds=(), **KW)


def test_derivative_free_fit_refuses_bad_bounds():
    target = cal.Target(np.array([0.75]), np.array([100.0]), np.array([5.0]))
    with pytest.raises(ValueError, match="bounds must be"):
        cal.derivative_free_fit(SCENE, "mu", target, (1.0, 0.5), **KW)
