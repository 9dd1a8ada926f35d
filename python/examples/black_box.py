"""A black-box Python function: the Ishigami function on 200 scrambled Sobol' points, a sparse
PCE by LARS (degree chosen by leave-one-out error), its Sobol' indices against the closed
form, a 99 % quantile and an exceedance probability with their standard errors, and a saved
surrogate read back."""

import math
import pathlib
import tempfile

import numpy as np

import gpcsim


def ishigami(x):  # vectorised: (n, 3) points -> (n,) values
    return np.sin(x[:, 0]) + 7 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])


inputs = {name: gpcsim.uniform(-math.pi, math.pi) for name in ("x1", "x2", "x3")}
s = gpcsim.uq(inputs, ishigami, design="sobol", samples=200, method="lars", outputs=["y"])
print(s)
print("fit:", {k: s.fit_info[k] for k in ("degree", "condition_number")}, "Q2 =", s.errors["q2"])
print("S1..S3 ", np.round(s.pce.sobol_first()[0], 4), " (closed form 0.3139 0.4424 0)")
print("ST1..ST3", np.round(s.pce.sobol_total()[0], 4), " (closed form 0.5576 0.4424 0.2437)")
q, se = s.quantiles([0.99])
p, p_se = s.exceedance("y > 10")
print(f"99 % quantile {q[0, 0]:.4f} ± {se[0, 0]:.4f};  P(y > 10) = {p:.5f} ± {p_se:.5f}")
with tempfile.TemporaryDirectory() as tmp:
    path = pathlib.Path(tmp) / "ishigami.json"
    s.save(path)
    again = gpcsim.Surrogate.load(path)
    x = np.array([[0.5, 1.0, -2.0]])
    print("saved and loaded:", again(x)[0, 0], "vs the function:", ishigami(x)[0])
