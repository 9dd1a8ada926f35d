"""Black-box models: uq on a vectorised Python function, fit on data, and the Surrogate
(evaluation, JSON round trip, quantiles and exceedance with standard errors)."""

import math

import numpy as np
import pytest

import gpcsim
from test_pce import closed_form, ishigami
from tolerances import (
    EXACT_RELATIVE,
    ISHIGAMI_LARS_INDEX,
    MC_STANDARD_ERRORS,
    JSON_ROUND_TRIP_ULPS,
    SAME_NODES_RELATIVE,
)

INPUTS = {name: gpcsim.uniform(-math.pi, math.pi) for name in ("x1", "x2", "x3")}


def test_uq_lars_on_ishigami_matches_the_closed_form():
    batches = []

    def f(x):
        batches.append(x.shape)
        return ishigami(x)

    s = gpcsim.uq(INPUTS, f, design="sobol", samples=400, seed=3, batch=150)
    assert batches == [(150, 3), (150, 3), (100, 3)]
    _, _, first, total, _ = closed_form()
    assert np.all(np.abs(s.pce.sobol_first()[0] - first) < ISHIGAMI_LARS_INDEX)
    assert np.all(np.abs(s.pce.sobol_total()[0] - total) < ISHIGAMI_LARS_INDEX)
    assert s.source == "lars" and s.evaluations == 400 and s.outputs == ["y0"]
    assert s.errors["q2"][0] > 0.99 and s.fit_info["degree"] >= 6
    assert "Q2" in repr(s)


def test_uq_projection_equals_pce_project_on_the_same_rule():
    s = gpcsim.uq(INPUTS, ishigami, design="gauss", points=12, method="projection", degree=8)
    rule = gpcsim.TensorRule(["legendre"] * 3, 12)
    direct = gpcsim.Pce.project(gpcsim.Basis(3, 8), rule, ishigami(math.pi * rule.nodes))
    ours = s.pce.coefficients
    assert ours.shape == direct.coefficients.shape
    scale = np.abs(direct.coefficients).max()
    assert np.abs(ours - direct.coefficients).max() <= SAME_NODES_RELATIVE * scale


def test_fit_recovers_a_polynomial_and_round_trips(tmp_path):
    rng = np.random.default_rng(7)
    inputs = [("a", gpcsim.normal(1.0, 0.5)), ("b", gpcsim.gamma(2.0, 1.5))]
    x = np.column_stack([rng.normal(1.0, 0.5, 60), rng.gamma(2.0, 1.5, 60)])
    poly = lambda x: np.column_stack([1 + 2 * x[:, 0] + 3 * x[:, 0] * x[:, 1], x[:, 1] ** 2])  # noqa: E731
    s = gpcsim.fit(inputs, x, poly(x), method="ols", degree=2, outputs=["p", "q"])
    new = np.column_stack([rng.normal(1.0, 0.5, 5), rng.gamma(2.0, 1.5, 5)])
    assert np.allclose(s.eval(new), poly(new), rtol=1e-9, atol=1e-9)
    assert s.outputs == ["p", "q"] and min(s.errors["q2"]) > 1 - 1e-12
    path = tmp_path / "surrogate.json"
    s.save(path)
    loaded = gpcsim.Surrogate.load(path)
    a, b = s.pce.coefficients, loaded.pce.coefficients
    ulp = np.spacing(np.abs(a).max())
    assert np.abs(a - b).max() <= JSON_ROUND_TRIP_ULPS * ulp
    assert np.allclose(loaded(new), s(new), rtol=EXACT_RELATIVE, atol=0)
    assert gpcsim.Surrogate.from_json(s.to_json()).outputs == ["p", "q"]
    assert loaded.fit_info is None and [n for n, _ in loaded.inputs] == ["a", "b"]


def test_quantiles_and_exceedance_carry_standard_errors():
    # y = x exactly, x ~ N(2, 3): quantiles 2 + 3 z_p, P(y > 2 + 3 * 1.96) = 0.025.
    x = np.linspace(-4.0, 8.0, 20)[:, None]
    s = gpcsim.fit({"x": gpcsim.normal(2.0, 3.0)}, x, x[:, 0], method="ols", degree=1)
    values, errors = s.quantiles([0.5, 0.975], samples=200_000, seed=1)
    assert values.shape == errors.shape == (1, 2) and np.all(errors > 0)
    truth = np.array([2.0, 2.0 + 3.0 * 1.959963984540054])
    assert np.all(np.abs(values[0] - truth) < MC_STANDARD_ERRORS * errors[0])
    p, se = s.exceedance("y0 > 7.879891953620162", samples=200_000, seed=1)
    assert 0 < se < 1e-3 and abs(p - 0.025) < MC_STANDARD_ERRORS * se
    stats = s.statistics(quantiles=[0.5], conditions=["y0 < 2"])
    moments = stats["outputs"][0]["moments"]
    assert moments["exact"] and abs(moments["mean"] - 2.0) < EXACT_RELATIVE * 10
    assert abs(moments["std"] - 3.0) < EXACT_RELATIVE * 10


def test_black_box_errors():
    with pytest.raises(ValueError, match="standard deviation must be > 0"):
        gpcsim.normal(0.0, -1.0)
    with pytest.raises(ValueError, match="unknown design"):
        gpcsim.uq(INPUTS, ishigami, design="grid", samples=10)
    with pytest.raises(ValueError, match="needs points"):
        gpcsim.uq(INPUTS, ishigami, design="gauss", samples=10)
    with pytest.raises(ValueError, match=r"returned shape \[5, 2, 1\]"):
        gpcsim.uq(INPUTS, lambda x: np.zeros((len(x), 2, 1)), samples=5)
    with pytest.raises(ValueError, match="returned NaN for output 0 at point 0"):
        gpcsim.uq(INPUTS, lambda x: np.full(len(x), np.nan), samples=5)
    with pytest.raises(ZeroDivisionError):
        gpcsim.uq(INPUTS, lambda x: 1 / 0, samples=5)
    with pytest.raises(ValueError, match="points cannot determine"):
        gpcsim.fit(INPUTS, np.zeros((3, 3)), np.zeros(3), method="ols", degree=3)
    with pytest.raises(ValueError, match="outside the support"):
        gpcsim.fit(INPUTS, np.full((30, 3), 4.0), np.zeros(30), method="ols", degree=1)
    with pytest.raises(OSError):
        gpcsim.Surrogate.load("/nonexistent/surrogate.json")
    with pytest.raises(ValueError, match="line 1"):
        gpcsim.Surrogate.from_json("{")


def test_distributions_against_closed_forms():
    g = gpcsim.gamma(2.0, 1.5)  # mean k theta, std sqrt(k) theta
    assert abs(g.mean - 3.0) < EXACT_RELATIVE and abs(g.std - math.sqrt(2) * 1.5) < 1e-12
    b = gpcsim.beta(2.0, 3.0, -1.0, 3.0)  # mean low + (high - low) a / (a + b)
    assert abs(b.mean - (-1.0 + 4.0 * 0.4)) < EXACT_RELATIVE
    n = gpcsim.normal(2.0, 3.0)
    assert abs(n.inverse_cdf(0.975) - (2.0 + 3.0 * 1.959963984540054)) < 1e-9
    assert abs(n.cdf(2.0) - 0.5) < EXACT_RELATIVE
    assert n.family == gpcsim.Family("hermite") and g.family.name == "laguerre"
    u = gpcsim.uniform(2.0, 6.0)
    assert u.to_standard(3.0) == -0.5 and u.from_standard(0.5) == 5.0
    assert repr(u) == "uniform(low=2, high=6)"


def test_ctrl_c_stops_uq_between_batches():
    import _thread

    calls = []

    def f(x):
        calls.append(len(x))
        if len(calls) == 1:
            _thread.interrupt_main()  # as if Ctrl-C arrived during the first batch
        return ishigami(x)

    with pytest.raises(KeyboardInterrupt):
        gpcsim.uq(INPUTS, f, samples=1000, batch=100)
    assert len(calls) <= 2, calls
