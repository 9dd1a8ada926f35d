"""Expansions: statistics and Sobol' indices against closed forms, with a Python function as
the model (Ishigami through a Gauss-Legendre tensor rule and Pce.project)."""

import math

import numpy as np
import pytest

import gpcsim
from tolerances import EXACT_RELATIVE, ISHIGAMI_INDEX, SAME_NODES_RELATIVE

A, B = 7.0, 0.1


def ishigami(x):
    """The Ishigami function, vectorised over the rows of x (N, 3)."""
    return np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])


def closed_form():
    """Mean, variance, first-order and total indices (Ishigami & Homma 1990; Sudret 2008)."""
    v1 = 0.5 * (1 + B * math.pi**4 / 5) ** 2
    v2 = A**2 / 8
    v13 = B**2 * math.pi**8 * (1 / 18 - 1 / 50)
    var = v1 + v2 + v13
    first = np.array([v1, v2, 0.0]) / var
    total = np.array([v1 + v13, v2, v13]) / var
    return A / 2, var, first, total, v13 / var


@pytest.fixture(scope="module")
def ishigami_pce():
    rule = gpcsim.TensorRule(["legendre"] * 3, 20)
    basis = gpcsim.Basis(3, 12)
    calls = []

    def model(xi):
        calls.append(len(xi))
        return ishigami(math.pi * xi)  # xi ~ U(-1, 1) -> x ~ U(-pi, pi)

    pce = gpcsim.Pce.project(basis, rule, model(rule.nodes))
    assert calls == [8000]
    return pce


def test_ishigami_sobol_indices_match_the_closed_form(ishigami_pce):
    mean, var, first, total, s13 = closed_form()
    # The rounded figures.
    assert abs(first[0] - 0.3139) < 1e-4 and abs(first[1] - 0.4424) < 1e-4
    assert abs(total[2] - 0.2437) < 1e-4
    pce = ishigami_pce
    assert abs(pce.mean[0] - mean) < ISHIGAMI_INDEX
    assert abs(pce.variance[0] / var - 1) < ISHIGAMI_INDEX
    assert pce.sobol_first().shape == (1, 3)
    assert np.all(np.abs(pce.sobol_first()[0] - first) < ISHIGAMI_INDEX)
    assert np.all(np.abs(pce.sobol_total()[0] - total) < ISHIGAMI_INDEX)
    assert abs(pce.sobol([0, 2])[0] - s13) < ISHIGAMI_INDEX
    assert abs(pce.sobol([0, 1, 2], kind="closed")[0] - 1.0) < EXACT_RELATIVE
    assert abs(pce.sobol([2], kind="total")[0] - pce.sobol_total()[0, 2]) < EXACT_RELATIVE


def test_the_same_projection_through_the_model_file(ishigami_pce):
    # Second method: the embedded Ishigami model file, collocated on the same 20^3 rule.
    model = gpcsim.embedded_model("ishigami")
    solution = gpcsim.collocation(model, 12, points=20)
    from_file = solution.pce.at(-1)
    assert from_file.coefficients.shape == ishigami_pce.coefficients.shape
    scale = np.abs(ishigami_pce.coefficients).max()
    diff = np.abs(from_file.coefficients - ishigami_pce.coefficients).max()
    assert diff <= SAME_NODES_RELATIVE * scale
    assert solution.exact is True and solution.error_estimate is not None


def test_evaluate_reproduces_a_polynomial():
    # y = 1 + 2 x0 + 3 x0^2 x1 in Hermite x Legendre, projected exactly on a 4 x 4 rule.
    rule = gpcsim.TensorRule(["hermite", "legendre"], 4)
    f = lambda x: 1 + 2 * x[:, 0] + 3 * x[:, 0] ** 2 * x[:, 1]  # noqa: E731
    y = f(rule.nodes)
    pce = gpcsim.Pce.project(gpcsim.Basis(2, 3), rule, np.column_stack([y, 2 * y]))
    points = np.array([[0.3, -0.2], [-1.5, 0.9], [2.0, 0.5]])
    values = pce(points)
    assert values.shape == (3, 2)
    assert np.allclose(values[:, 0], f(points), rtol=EXACT_RELATIVE, atol=EXACT_RELATIVE)
    assert np.allclose(values[:, 1], 2 * f(points), rtol=EXACT_RELATIVE, atol=EXACT_RELATIVE)
    # E = 1; Var = 4 + 9 E[x0^4] E[x1^2] = 4 + 9 * 3 / 3 = 13.
    assert abs(pce.mean[0] - 1) < EXACT_RELATIVE and abs(pce.variance[0] - 13) < 1e-11
    assert pce.evaluate(points[0]).shape == (2,)


def test_pce_from_coefficients():
    basis = gpcsim.Basis(2, 1)
    pce = gpcsim.Pce(basis, ["hermite", "hermite"], np.array([5.0, 3.0, 4.0]))
    assert pce.mean.tolist() == [5.0] and pce.std.tolist() == [5.0]
    assert pce(np.array([[1.0, -1.0]])).tolist() == [[4.0]]
    assert abs(pce.sobol_first()[0, 0] - 9 / 25) < 1e-15
    assert pce.coefficients.tolist() == [[5.0, 3.0, 4.0]]
    assert "5.000000 ± 5.000000" in repr(pce)
