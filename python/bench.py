#!/usr/bin/env python3
"""The Python package's speed targets, measured (issue 12), printed as the README's table.

    python python/bench.py [--repeat N] [--cli target/release/gpcsim] [--json FILE]

1. `gpcsim.launch(degree=4, mc=0)` in-process against the CLI's `gpcsim launch --no-mc`:
   the offline + online time each reports (the same engine: the ratio should be ~1), and the
   in-process wall time of the whole call (model compilation, stability check, the degree-3
   error estimate and the arrays included). Target: within 1.5x of the CLI's offline + online.
2. A numpy-vectorised Python model of 10^4 evaluations (the truck of peers/truck.py at a
   10^4-node Gauss-Hermite tensor rule, projected onto degree-4 chaos): gpcsim's overhead
   beyond the function's own time, (a) driven from Python (TensorRule, nodes, Pce.project)
   and (b) by `uq`, which calls the function itself (time inside the function measured during
   the call). Target: <= 10 %. The same for a cheap model (Ishigami, 22^3 nodes, degree 8),
   where the projection itself dominates.
3. Import time of `gpcsim` (without numpy, which the module does not import until an array
   is made), and with numpy. Target: <= 100 ms.

Every figure is the best of N runs (the machine is shared: the best run is the one least
disturbed). Run it on the same machine and in the same session as the CLI it compares with.
"""
import argparse
import json
import math
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

# The source folder beside this script holds the package without its compiled module: import
# the installed one.
HERE = pathlib.Path(__file__).resolve().parent
sys.path = [p for p in sys.path if pathlib.Path(p or ".").resolve() != HERE]
import gpcsim  # noqa: E402

ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "peers"))
import truck  # noqa: E402


def best(f, repeat):
    """Best wall time of f() over `repeat` runs, and the last result."""
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = f()
        times.append(time.perf_counter() - start)
    return min(times), result


def launch_target(repeat, cli):
    rows = {}
    wall, sol = best(lambda: gpcsim.launch(degree=4, mc=0).gpc, repeat)
    engine = min(
        gpcsim.launch(degree=4, mc=0).gpc.cost["offline_seconds"]
        + gpcsim.launch(degree=4, mc=0).gpc.cost["online_seconds"]
        for _ in range(repeat)
    )
    bare, _ = best(lambda: gpcsim.launch(degree=4, mc=0, estimate=False, stability=False), repeat)
    rows["python_offline_online_s"] = engine
    rows["python_wall_s"] = wall
    rows["python_wall_no_estimate_no_check_s"] = bare
    cli_costs, cli_walls = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            start = time.perf_counter()
            subprocess.run([str(cli), "launch", "--no-mc", "--out", f"{tmp}/out"], cwd=ROOT,
                           check=True, capture_output=True)
            cli_walls.append(time.perf_counter() - start)
            cost = json.loads(pathlib.Path(f"{tmp}/out/summary.json").read_text())["gpc"]["cost"]
            cli_costs.append(cost["offline_seconds"] + cost["online_seconds"])
    rows["cli_offline_online_s"] = min(cli_costs)
    rows["cli_process_wall_s"] = min(cli_walls)
    rows["ratio_offline_online"] = engine / min(cli_costs)
    rows["ratio_bare_wall_to_cli_offline_online"] = bare / min(cli_costs)
    return rows


def truck_model(xi):
    """The numpy truck at standard-normal germs xi (N, 4): the states at t_end, (N, 4)."""
    params = [m + s * xi[:, j] for j, (m, s) in enumerate(truck.INPUTS.values())]
    return truck.euler(*params).T


def ishigami_model(xi):
    x = math.pi * xi
    return np.sin(x[:, 0]) + 7.0 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])


def model_target(repeat, name, model, families, points, degree):
    """The function's own time, and gpcsim's parts of the pipeline (rule, nodes array,
    basis, projection of the values), each the best of `repeat` runs."""
    rule = gpcsim.TensorRule(families, points)
    nodes = rule.nodes
    values = model(nodes)
    basis = gpcsim.Basis(len(families), degree)
    function, _ = best(lambda: model(nodes), repeat)
    make_rule, _ = best(lambda: gpcsim.TensorRule(families, points), repeat)
    get_nodes, _ = best(lambda: rule.nodes, repeat)
    make_basis, _ = best(lambda: gpcsim.Basis(len(families), degree), repeat)
    project, pce = best(lambda: gpcsim.Pce.project(basis, rule, values), repeat)
    overhead = make_rule + get_nodes + make_basis + project
    return {
        "model": name,
        "evaluations": len(rule),
        "terms": len(pce.basis),
        "function_s": function,
        "rule_s": make_rule,
        "nodes_s": get_nodes,
        "basis_s": make_basis,
        "projection_s": project,
        "overhead_s": overhead,
        "overhead_percent": 100 * overhead / function,
    }


def uq_target(repeat, name, model, inputs, points, degree):
    """`uq` calling the Python function itself (design, batches, arrays, projection): the
    wall time of the call against the time spent inside the function during that call."""
    runs = []
    for _ in range(repeat):
        inside = [0.0]

        def timed(x):
            start = time.perf_counter()
            y = model(x)
            inside[0] += time.perf_counter() - start
            return y

        start = time.perf_counter()
        s = gpcsim.uq(inputs, timed, design="gauss", points=points, method="projection",
                      degree=degree)
        total = time.perf_counter() - start
        fit = s.fit_info["seconds"]["fit"]
        runs.append((total - inside[0], inside[0], total, fit, s.evaluations))
    overhead, function, total, fit, evaluations = min(runs)
    return {
        "model": name,
        "evaluations": evaluations,
        "function_s": function,
        "total_s": total,
        "overhead_s": overhead,
        "overhead_percent": 100 * overhead / function,
        "fit_s": fit,
        "calling_s": overhead - fit,
        "calling_percent": 100 * (overhead - fit) / function,
    }


def truck_physical(x):
    """The numpy truck at physical inputs x (N, 4): the states at t_end, (N, 4)."""
    return truck.euler(*x.T).T


def ishigami_physical(x):
    return np.sin(x[:, 0]) + 7.0 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])


def import_time(code, module):
    """Cumulative import time of `module` (microseconds, -X importtime) when `code` runs."""
    out = subprocess.run([sys.executable, "-X", "importtime", "-c", code], check=True,
                         capture_output=True, text=True).stderr
    for line in out.splitlines():
        parts = [p.strip() for p in line.split("|")]
        if len(parts) == 3 and parts[2] == module:
            return int(parts[1]) * 1e-6
    raise RuntimeError(f"no import line for {module}")


def import_target(repeat):
    alone = min(import_time("import gpcsim, sys; assert 'numpy' not in sys.modules", "gpcsim")
                for _ in range(repeat))
    after = min(import_time("import numpy, gpcsim", "gpcsim") for _ in range(repeat))
    numpy_itself = min(import_time("import numpy", "numpy") for _ in range(repeat))
    return {
        "import_gpcsim_s": alone,
        "import_gpcsim_after_numpy_s": after,
        "import_numpy_s": numpy_itself,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cli", default=str(ROOT / "target" / "release" / "gpcsim"))
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()

    launch = launch_target(args.repeat, args.cli)
    models = [
        model_target(max(2, args.repeat // 2), "truck (numpy Euler, 2400 steps)", truck_model,
                     ["hermite"] * 4, 10, 4),
        model_target(args.repeat, "Ishigami (numpy, one expression)", ishigami_model,
                     ["legendre"] * 3, 22, 8),
    ]
    truck_inputs = [(n, gpcsim.normal(m, sd)) for n, (m, sd) in truck.INPUTS.items()]
    uqs = [
        uq_target(max(2, args.repeat // 2), "truck (numpy Euler, 2400 steps)", truck_physical,
                  truck_inputs, 10, 4),
        uq_target(args.repeat, "Ishigami (numpy, one expression)", ishigami_physical,
                  {n: gpcsim.uniform(-math.pi, math.pi) for n in ("x1", "x2", "x3")}, 22, 8),
    ]
    imports = import_target(args.repeat)

    ms = lambda s: f"{s * 1e3:.1f} ms"  # noqa: E731
    print("| target | measured | goal |")
    print("|---|---|---|")
    print(f"| `launch(degree=4, mc=0)` offline + online, in-process / CLI | "
          f"{ms(launch['python_offline_online_s'])} / {ms(launch['cli_offline_online_s'])} = "
          f"{launch['ratio_offline_online']:.2f}x | <= 1.5x |")
    print(f"| the same call's wall time, no estimate, no stability check / CLI offline + online | "
          f"{ms(launch['python_wall_no_estimate_no_check_s'])} = "
          f"{launch['ratio_bare_wall_to_cli_offline_online']:.2f}x | |")
    print(f"| the same call's wall time with the degree-3 estimate and the stability check | "
          f"{ms(launch['python_wall_s'])} (the CLI process: {ms(launch['cli_process_wall_s'])}, "
          f"figures included) | |")
    for m in models:
        print(f"| {m['model']}: {m['evaluations']} evaluations, {m['terms']} terms | function "
              f"{ms(m['function_s'])}; gpcsim {ms(m['overhead_s'])} = "
              f"{m['overhead_percent']:.1f} % (rule {ms(m['rule_s'])}, nodes "
              f"{ms(m['nodes_s'])}, projection {ms(m['projection_s'])}) | <= 10 % |")
    for m in uqs:
        print(f"| `uq(..., design=\"gauss\", method=\"projection\")`, {m['model']}: "
              f"{m['evaluations']} evaluations | function {ms(m['function_s'])}; gpcsim "
              f"{ms(m['overhead_s'])} = {m['overhead_percent']:.1f} % (design, batches and "
              f"arrays {ms(m['calling_s'])} = {m['calling_percent']:.1f} %; the fit with its "
              f"LOO error {ms(m['fit_s'])}) | <= 10 % |")
    print(f"| `import gpcsim` | {ms(imports['import_gpcsim_s'])} (after numpy: "
          f"{ms(imports['import_gpcsim_after_numpy_s'])}; numpy itself "
          f"{ms(imports['import_numpy_s'])}) | <= 100 ms |")
    if args.json:
        pathlib.Path(args.json).write_text(
            json.dumps({"launch": launch, "models": models, "uq": uqs, "imports": imports},
                       indent=2))


if __name__ == "__main__":
    main()
