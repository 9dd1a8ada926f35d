"""On board: prepare the truck's Galerkin system once, then predict 0.5 s ahead from the
current coefficient state, again and again, in place in one numpy array (as a controller
would at each sample), and read the mean and a 2-sigma band of the engine speed."""

import numpy as np

import gpcsim

truck = gpcsim.embedded_model("truck-launch")
gpc = gpcsim.Galerkin(truck, 4)  # offline: bases, tensors, compiled terms
x = gpc.initial()  # (states, M) coefficients; coefficient 0 is the mean
horizon = 500  # steps of dt = 1 ms
ahead = np.empty((horizon, gpc.states, gpc.terms))  # the predicted coefficients, step by step
for start in range(0, gpc.steps - horizon + 1, horizon):
    gpc.predict(start, horizon, x, ahead)  # online: in place, no allocation per step
    mean = ahead[:, 0, 0]
    std = np.sqrt((ahead[:, 0, 1:] ** 2).sum(axis=1))
    t = (start + horizon) * gpc.dt
    print(f"t = {t:.1f} s: omega_e = {mean[-1]:8.3f} ± {2 * std[-1]:7.3f} rad/s (2 sigma)")
assert np.array_equal(x, ahead[-1])
print(gpc)
