"""The truck launch model of docs/launch-model.md, for the peer scripts of this folder.

The same default truck as models/truck-launch.toml (same names, same numbers), the same four
Gaussian inputs, and the same forward Euler on the grid t_k = k*dt with the same clutch rule:
clutch C's ramp r_C*(t - t_shift) + lambda_c is on for the step indices k >= round(t_shift/dt).
The simulation is vectorised over the sample points with numpy: one Python loop over the
2,400 steps, each a handful of array operations on all points at once.

Also the output both scripts share: a table (or JSON) of the wall time and the mean and std of
each state at t_end, and an optional comparison with gpcsim's summary.json.
"""
import json
import math

import numpy as np

# Default truck, SI units (names as in models/truck-launch.toml).
TRUCK = dict(
    I_e=0.30, I_t=0.09, I_out=1.0,                       # inertias, kg m^2
    R_1=4.696, R_2=2.985, R_fd=3.55,                     # first, second gear; final drive
    a0=4.367e-3, a1=-0.903e-3, a2=-2.085e-3,             # converter impeller, N m s^2
    b0=8.769e-3, b1=-7.670e-3, b2=-0.183e-3,             # converter turbine, N m s^2
    m=2700.0, r_t=0.39, I_w=6.0,                         # vehicle mass, tire radius, wheels
    rho=1.2, C_d=0.43, A_f=3.54, mu=0.012, g=9.81, theta=0.0,
    alpha_e=0.0, u2=60.0,                                # torque reduction, initial demand
    t_shift=2.0, r_C=700.0,                              # shift start, clutch C ramp
    omega_e0=75.0,                                       # idle; the other states start at 0
    t_end=2.4, dt=1e-3,
)
# The uncertain inputs, independent Gaussians: name -> (mean, std), in this order.
INPUTS = dict(c=(20000.0, 2000.0), d=(150.0, 15.0), u1=(120.0, 24.0), lambda_c=(0.0, 20.0))
STATES = ["omega_e", "omega_s", "omega_r", "tau_s"]


def euler(c, d, u1, lambda_c, p=TRUCK, trajectory=False):
    """Forward Euler of the four states at every point (c[i], d[i], u1[i], lambda_c[i]).

    Returns the states at t_end as an array (4, points), or with trajectory=True the states
    after every step as an array (points, steps, 4).
    """
    c, d, u1, lam = (np.asarray(v, dtype=float) for v in (c, d, u1, lambda_c))
    G = p["R_1"] * p["R_fd"]                             # turbine speed = G * omega_s
    GC = (p["R_1"] - p["R_2"]) * p["R_fd"]               # clutch C's lever on the output
    I_eq = p["I_t"] * G**2 + p["I_out"]
    I_v = p["m"] * p["r_t"] ** 2 + p["I_w"]
    aero = 0.5 * p["rho"] * p["C_d"] * p["A_f"] * p["r_t"] ** 3
    roll = p["m"] * p["g"] * p["r_t"] * (math.sin(p["theta"]) + p["mu"] * math.cos(p["theta"]))
    dt = p["dt"]
    n = int(round(p["t_end"] / dt))
    k_shift = int(round(p["t_shift"] / dt))              # the clutch rule: on for k >= k_shift
    we = np.full_like(c, p["omega_e0"])
    ws, wr, tau = np.zeros_like(c), np.zeros_like(c), np.zeros_like(c)
    out = np.empty((c.size, n, 4)) if trajectory else None
    for k in range(n):
        t = k * dt
        wt = G * ws
        t_im = p["a0"] * we**2 + p["a1"] * we * wt + p["a2"] * wt**2
        t_t = p["b0"] * we**2 + p["b1"] * we * wt + p["b2"] * wt**2
        t_e = u1 * t + p["u2"]
        t_c = p["r_C"] * (t - p["t_shift"]) + lam if k >= k_shift else 0.0
        dwe = ((1 - p["alpha_e"]) * t_e - t_im) / p["I_e"]
        dws = (G * t_t - GC * t_c - tau) / I_eq
        dwr = (tau - aero * wr**2 - roll) / I_v
        dtau = c * (ws - wr) + d * (dws - dwr)
        we, ws, wr, tau = we + dt * dwe, ws + dt * dws, wr + dt * dwr, tau + dt * dtau
        if trajectory:
            out[:, k, 0], out[:, k, 1], out[:, k, 2], out[:, k, 3] = we, ws, wr, tau
    return out if trajectory else np.array([we, ws, wr, tau])


def _fmt(value):
    if isinstance(value, dict):
        value = list(value.values())
    if isinstance(value, (list, tuple)):
        return " ".join(f"{v:.4f}" for v in value)
    return f"{value:.4f}" if isinstance(value, float) else str(value)


def report(header, wall_seconds, mean, std, as_json=False, extra=None, compare=None):
    """Prints the wall time and the moments at t_end, as a table or as JSON.

    header: dict with at least "peer" and "method"; extra: per-state dict of more columns
    (e.g. Sobol' indices); compare: path of a gpcsim summary.json to compare the moments with.
    """
    states = {}
    for i, name in enumerate(STATES):
        states[name] = {"mean": float(mean[i]), "std": float(std[i])}
        if extra and name in extra:
            states[name].update(extra[name])
    result = dict(header, t_end=TRUCK["t_end"], wall_seconds=wall_seconds, at_t_end=states)
    if compare:
        with open(compare) as f:
            summary = json.load(f)
        diff = {}
        for name in STATES:
            ref = summary["at_t_end"][name]["gpc"]
            diff[name] = {k: abs(states[name][k] - ref[k]) / abs(ref[k]) for k in ("mean", "std")}
        result["relative_difference_to_gpcsim"] = diff
        gpc = summary.get("gpc", {})
        if "offline_seconds" in gpc and "online_seconds" in gpc:
            result["gpcsim_wall_seconds"] = gpc["offline_seconds"] + gpc["online_seconds"]
    if as_json:
        print(json.dumps(result, indent=2))
        return
    info = ", ".join(f"{k} {v}" for k, v in header.items() if k not in ("peer", "method", "parts"))
    parts = f" ({header['parts']})" if "parts" in header else ""
    print(f"{header['peer']} {header['method']}, {info}: wall time {wall_seconds:.3f} s{parts}")
    print(f"at t_end = {TRUCK['t_end']} s:")
    extra_keys = [k for k in states[STATES[0]] if k not in ("mean", "std")]
    labels = [f"{k}({','.join(v)})" if isinstance(v, dict) else k
              for k, v in ((k, states[STATES[0]][k]) for k in extra_keys)]
    print(f"{'state':8s} {'mean':>18s} {'std':>18s}" + "".join(f"  {k}" for k in labels)
          + ("  rel.diff mean / std vs gpcsim" if compare else ""))
    for name in STATES:
        s = states[name]
        line = f"{name:8s} {s['mean']:18.10g} {s['std']:18.10g}"
        line += "".join(f"  {_fmt(s[k])}" for k in extra_keys)
        if compare:
            r = result["relative_difference_to_gpcsim"][name]
            line += f"  {r['mean']:.2e} / {r['std']:.2e}"
        print(line)
    if compare and "gpcsim_wall_seconds" in result:
        g = result["gpcsim_wall_seconds"]
        print(f"gpcsim (offline + online, whole trajectory): {g:.4f} s; "
              f"this script / gpcsim = {wall_seconds / g:.1f}")
