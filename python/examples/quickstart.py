"""The README's example: the truck launch study in-process, its moments with their estimated
error, and which input drives each state's variance at t_end."""

import gpcsim

truck = gpcsim.launch(degree=4, u1={"std": 30.0})  # the built-in truck, one input overridden
sol = truck.gpc
mean, std = sol.at_end()
err = sol.error_estimate["relative_max"]  # change from degree 3, relative to each state's scale
for s, name in enumerate(sol.states):
    top = sol.inputs[sol.sobol_total[-1, s].argmax()]
    print(f"{name:8s} {mean[s]:12.6f} ± {std[s]:11.6f}  (est. rel. error {err[s]:.1e}; mostly {top})")
print(f"offline {sol.cost['offline_seconds'] * 1e3:.1f} ms, online {sol.cost['online_seconds'] * 1e3:.1f} ms")
