"""Models and methods: the truck launch identical to the CLI's summary.json, every method
against closed forms, and the results' error estimates."""

import json
import math
import subprocess

import numpy as np
import pytest

import gpcsim
from tolerances import EXACT_RELATIVE, MC_STANDARD_ERRORS


def run_cli(cli, root, tmp_path, *args):
    out = tmp_path / "launch"
    subprocess.run(
        [str(cli), "launch", "--out", str(out), *args],
        cwd=root,
        check=True,
        capture_output=True,
    )
    return json.loads((out / "summary.json").read_text())


def test_launch_moments_are_identical_to_the_cli_summary(cli, root, tmp_path):
    summary = run_cli(cli, root, tmp_path, "--no-mc")
    launch = gpcsim.launch(degree=4, mc=0)
    assert launch.mc is None
    # Bit for bit: the same engine on the same problem.
    for state, entry in summary["at_t_end"].items():
        assert launch.at_t_end[state]["gpc"] == entry["gpc"], state
    ours = launch.gpc.summary
    assert ours["final_mean_std"] == summary["gpc"]["final_mean_std"]
    assert ours["method"] == summary["gpc"]["method"]
    assert ours["error_estimate"] == summary["gpc"]["error_estimate"]
    assert ours["cost"]["flops_per_step"] == summary["gpc"]["cost"]["flops_per_step"]
    mean, std = launch.gpc.at_end()
    assert mean.tolist() == [s[0] for s in summary["gpc"]["final_mean_std"]]


def test_launch_with_overrides_and_monte_carlo_matches_the_cli(cli, root, tmp_path):
    params = tmp_path / "params.toml"
    params.write_text("I_e = 0.32\n[u1]\nstd = 30.0\n")
    summary = run_cli(
        cli, root, tmp_path, "--params", str(params), "--mc", "2000", "--seed", "3",
        "--degree", "3",
    )
    launch = gpcsim.launch(degree=3, mc=2000, seed=3, I_e=0.32, u1={"std": 30.0})
    assert launch.at_t_end == {
        state: {k: entry[k] for k in ("gpc", "mc")}
        for state, entry in summary["at_t_end"].items()
    }
    applied = {o["name"]: o["new"] for o in launch.model.overrides}
    assert applied == {"I_e": 0.32, "u1.std": 30.0}


def test_solution_arrays_and_trust():
    launch = gpcsim.launch(degree=4)
    sol = launch.gpc
    steps, states, inputs = 2401, 4, 4
    assert sol.times.shape == (steps,) and sol.mean.shape == sol.std.shape == (steps, states)
    assert sol.states == ["omega_e", "omega_s", "omega_r", "tau_s"]
    assert sol.inputs == ["c", "d", "u1", "lambda_c"]
    coefficients = sol.pce.coefficients
    assert coefficients.shape == (steps, states, 70)
    # mean and std are the coefficients' moments.
    assert np.array_equal(sol.mean, coefficients[:, :, 0])
    std = np.sqrt((coefficients[:, :, 1:] ** 2).sum(axis=2))
    assert np.allclose(sol.std, std, rtol=EXACT_RELATIVE, atol=0)
    first, total = sol.sobol_first, sol.sobol_total
    assert first.shape == total.shape == (steps, states, inputs)
    assert np.all(first <= total + 1e-15) and np.all(total[1:] <= 1 + 1e-12)
    last = sol.pce.at(-1)
    assert np.allclose(last.sobol_total(), total[-1], rtol=0, atol=1e-15)
    assert sol.exact and sol.approximations == []
    estimate = sol.error_estimate
    assert estimate["estimator"].startswith("change from Galerkin degree 3 to 4")
    assert max(estimate["relative_max"]) < 1e-5 and not estimate["exceeds_tolerance"]
    cost = sol.cost
    assert cost["offline_seconds"] > 0 and cost["online_seconds"] > 0
    assert "galerkin" in repr(sol) and sol.method == "galerkin"


DECAY = """
name = "decay"
[time]
t_end = 1.0
dt = 1e-3
method = "euler"
[[input]]
name = "k"
distribution = "uniform"
low = 0.0
high = 1.0
[[state]]
name = "y"
initial = 1.0
rate = "-k*y"
"""


def decay_truth():
    """Mean and std of the Euler solution (1 - k dt)^1000 at t = 1, k ~ U(0, 1), exactly:
    E[(1 - k/1000)^n] = (1000/(n+1)) (1 - (1 - 1/1000)^(n+1))."""
    m = lambda n: 1000 / (n + 1) * (1 - (1 - 1e-3) ** (n + 1))  # noqa: E731
    mean = m(1000)
    return mean, math.sqrt(m(2000) - mean**2)


def test_every_method_on_a_model_from_text():
    model = gpcsim.load_model(DECAY)
    assert model.states == ["y"] and model.steps == 1000
    mean, std = decay_truth()
    for solution in (
        gpcsim.galerkin(model, 8),
        gpcsim.collocation(model, 8, points=12),
        gpcsim.collocation(model, 8, smolyak=8),
    ):
        m, s = solution.at_end()
        assert abs(m[0] - mean) < 1e-9 and abs(s[0] - std) < 1e-8, solution
    mc = gpcsim.monte_carlo(model, 20_000, seed=5)
    m, s = mc.at_end()
    e = mc.error_estimate
    assert abs(m[0] - mean) < MC_STANDARD_ERRORS * e["mean_at_end"][0]
    assert abs(s[0] - std) < MC_STANDARD_ERRORS * e["std_at_end"][0]
    assert mc.pce is None and mc.sobol_first is None and not mc.exact
    # The same seed gives the same numbers; QMC is another stream.
    again = gpcsim.monte_carlo(model, 20_000, seed=5)
    assert np.array_equal(again.mean, mc.mean)
    qmc = gpcsim.monte_carlo(model, 4096, seed=5, qmc=True)
    assert qmc.info["sampling"] == "qmc"
    assert abs(qmc.at_end()[0][0] - mean) < MC_STANDARD_ERRORS * qmc.error_estimate["mean_at_end"][0]


def test_model_from_a_file_and_record_every(root):
    model = gpcsim.load_model(root / "models" / "decay-uniform.toml", t_end=0.5)
    assert model.t_end == 0.5 and model.steps == 500
    sol = gpcsim.galerkin(model, 3, record_every=100, integrator="rk4")
    assert sol.times.tolist() == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4, 0.5], abs=1e-12)
    # RK4 at dt = 1e-3 is the exact solution to 1e-12: E[exp(-k t)] over U(0.5, 1.5).
    t = 0.5
    exact = (math.exp(-0.5 * t) - math.exp(-1.5 * t)) / t
    assert abs(sol.at_end()[0][0] - exact) < 1e-6  # degree-3 truncation dominates
    assert "decay-uniform" in repr(model)
