"""A Python function as the model: the truck launch written in numpy (peers/truck.py, one
vectorised forward Euler over all points), projected onto degree-4 Hermite chaos on a tensor
Gauss-Hermite rule built by gpcsim, and checked against gpcsim's own intrusive Galerkin
solution of the same discrete model."""

import pathlib
import sys
import time

import numpy as np

import gpcsim

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "peers"))
import truck  # noqa: E402

DEGREE, POINTS = 4, 5  # 5 points per input integrate degree-4 products exactly (2*5 - 1 >= 8)

start = time.perf_counter()
rule = gpcsim.TensorRule(["hermite"] * 4, POINTS)  # standard normal germs, 625 nodes
xi = rule.nodes
params = [m + s * xi[:, j] for j, (m, s) in enumerate(truck.INPUTS.values())]
final = truck.euler(*params).T  # (nodes, 4 states): the model, evaluated once per node
pce = gpcsim.Pce.project(gpcsim.Basis(4, DEGREE), rule, final)
elapsed = time.perf_counter() - start

galerkin = gpcsim.launch(degree=DEGREE, estimate=False).gpc
mean, std = galerkin.at_end()
print(f"projection of the numpy truck at {len(rule)} nodes: {elapsed * 1e3:.0f} ms")
print(f"{'state':8s} {'projection':>24s} {'Galerkin':>24s}")
for s, name in enumerate(galerkin.states):
    print(f"{name:8s} {pce.mean[s]:12.6f} ± {pce.std[s]:9.6f} {mean[s]:12.6f} ± {std[s]:9.6f}")
# The same discrete model by two methods: the means agree to ~1e-9, the stds to ~1e-7
# (peers/README.md), far below the degree-4 truncation error.
assert np.allclose(pce.mean, mean, rtol=1e-7, atol=0), (pce.mean, mean)
assert np.allclose(pce.std, std, rtol=1e-5, atol=0), (pce.std, std)
print("Sobol' total indices at t_end (rows: states; columns: c, d, u1, lambda_c):")
print(np.array2string(pce.sobol_total(), precision=4, suppress_small=True))
