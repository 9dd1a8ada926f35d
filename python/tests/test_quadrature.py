"""Gauss rules against numpy's, and bases against their counts."""

import math

import numpy as np
import pytest
from numpy.polynomial import hermite_e, legendre

import gpcsim
from tolerances import GAUSS_NODES, GAUSS_WEIGHTS, LEGENDRE_WEIGHTS


@pytest.mark.parametrize("n", [1, 2, 3, 5, 10, 20, 50, 100])
def test_hermite_rule_matches_numpy_hermegauss(n):
    nodes, weights = gpcsim.gauss("hermite", n)
    x, w = hermite_e.hermegauss(n)
    w = w / math.sqrt(2.0 * math.pi)  # numpy's weight exp(-x^2/2) -> the N(0, 1) measure
    assert nodes.shape == weights.shape == (n,)
    assert np.all(np.abs(nodes - x) <= GAUSS_NODES * np.maximum(1.0, np.abs(x)))
    assert np.all(np.abs(weights - w) <= GAUSS_WEIGHTS * w)
    assert abs(weights.sum() - 1.0) <= GAUSS_WEIGHTS


@pytest.mark.parametrize("n", [1, 4, 17, 64])
def test_legendre_rule_matches_numpy_leggauss(n):
    nodes, weights = gpcsim.gauss(gpcsim.Family("legendre"), n)
    x, w = legendre.leggauss(n)
    assert np.all(np.abs(nodes - x) <= GAUSS_NODES)
    assert np.all(np.abs(weights - w / 2.0) <= LEGENDRE_WEIGHTS * w / 2.0)


def test_laguerre_rule_integrates_gamma_moments_exactly():
    # Laguerre(alpha) is Gamma(alpha + 1, 1): E[x^k] = Gamma(alpha + 1 + k) / Gamma(alpha + 1).
    alpha, n = 1.5, 6
    nodes, weights = gpcsim.gauss("laguerre", n, alpha=alpha)
    for k in range(2 * n):
        exact = math.gamma(alpha + 1 + k) / math.gamma(alpha + 1)
        assert abs(weights @ nodes**k - exact) <= GAUSS_WEIGHTS * 10 * exact


def test_basis_multi_indices_and_size():
    basis = gpcsim.Basis(4, 4)
    assert len(basis) == math.comb(8, 4) == 70
    mi = basis.multi_indices
    assert mi.shape == (70, 4) and mi.dtype == np.uint16
    assert mi[0].tolist() == [0, 0, 0, 0] and mi.sum(axis=1).max() == 4
    assert np.all(np.diff(mi.sum(axis=1)) >= 0)  # graded order
    assert len({tuple(r) for r in mi.tolist()}) == 70
    assert basis.index_of([0, 2, 1, 0]) == 26
    hyperbolic = gpcsim.Basis(2, 4, q=0.5)
    assert len(hyperbolic) == 10
    assert "70 terms" in repr(basis)


def test_tensor_rule_nodes_and_weights():
    rule = gpcsim.TensorRule(["hermite", "legendre"], [3, 2])
    assert len(rule) == 6 and rule.nodes.shape == (6, 2)
    h, wh = gpcsim.gauss("hermite", 3)
    l, wl = gpcsim.gauss("legendre", 2)
    # Last dimension fastest.
    assert rule.nodes[:, 0].tolist() == np.repeat(h, 2).tolist()
    assert rule.nodes[:, 1].tolist() == np.tile(l, 3).tolist()
    assert np.allclose(rule.weights, np.outer(wh, wl).ravel(), rtol=1e-15, atol=0)
    smolyak = gpcsim.TensorRule.smolyak(["hermite"] * 3, 2)
    # Exact for total degree 5: E[x0^2 x1^2] = 1, E[x2^4] = 3.
    x = smolyak.nodes
    assert abs(smolyak.weights @ (x[:, 0] ** 2 * x[:, 1] ** 2) - 1.0) < 1e-12
    assert abs(smolyak.weights @ x[:, 2] ** 4 - 3.0) < 1e-12
