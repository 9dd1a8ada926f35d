#!/usr/bin/env python3
"""Ishigami (a = 7, b = 0.1) by OpenTURNS' sparse regression, the peer of gpcsim's
`regression::fit` with LARS and degree auto (crates/gpcsim/benches/regression.rs).

OpenTURNS fits a Legendre chaos by hybrid LARS with the corrected leave-one-out error
(LeastSquaresMetaModelSelectionFactory(LARS(), CorrectedLeaveOneOut()) inside
FunctionalChaosAlgorithm with a FixedStrategy of the total-degree-p candidates). The degree is
searched as gpcsim does: p = 1, 2, ... up to --max-degree, the score of a degree being the
smallest corrected LOO error along its LARS path (FunctionalChaosResult.getErrorHistory()),
stopping after two degrees in a row scored worse than the best.

    python3 peers/ishigami_lars_openturns.py --data ishigami-200-seed1.csv [--max-degree 12] [--repeat 5] [--json]
    python3 peers/ishigami_lars_openturns.py --samples 200 [--seed 1] [--max-degree 12] [--repeat 5] [--json]

--data reads a CSV with columns x1, x2, x3, y (the points gpcsim's bench times: run the bench with
GPCSIM_WRITE_ISHIGAMI=DIR); --samples makes OpenTURNS' own randomised Sobol' design
(LowDiscrepancyExperiment with a random shift, RandomGenerator seed --seed). Prints the wall time of the fit with its
degree search (median of --repeat runs; the design and the model evaluations are not timed), the
chosen degree and number of terms, and the errors of S1..S3 and ST1..ST3 against the closed forms.
"""
import argparse
import csv
import json
import math
import statistics
import time

import openturns as ot

ot.Log.Show(ot.Log.NONE)

A, B = 7.0, 0.1


def closed_form():
    """S1, S2, S3, ST1, ST2, ST3 of Ishigami (Ishigami & Homma 1990; Sudret 2008)."""
    p4, p8 = math.pi ** 4, math.pi ** 8
    v = A * A / 8 + B * p4 / 5 + B * B * p8 / 18 + 0.5
    v1 = 0.5 * (1 + B * p4 / 5) ** 2
    v2 = A * A / 8
    v13 = B * B * p8 * (1 / 18 - 1 / 50)
    return [v1 / v, v2 / v, 0.0, (v1 + v13) / v, v2 / v, v13 / v]


def design(args):
    dist = ot.JointDistribution([ot.Uniform(-math.pi, math.pi)] * 3)
    if args.data:
        with open(args.data, newline="") as f:
            rows = [[float(r[k]) for k in ("x1", "x2", "x3", "y")] for r in csv.DictReader(f)]
        X = ot.Sample([r[:3] for r in rows])
        Y = ot.Sample([[r[3]] for r in rows])
    else:
        ot.RandomGenerator.SetSeed(args.seed)
        experiment = ot.LowDiscrepancyExperiment(ot.SobolSequence(3), dist, args.samples, False)
        experiment.setRandomize(True)  # a random shift (Cranley-Patterson) drawn from the seed
        X = experiment.generate()
        f = ot.SymbolicFunction(["x1", "x2", "x3"], ["sin(x1) + 7*sin(x2)^2 + 0.1*x3^4*sin(x1)"])
        Y = f(X)
    return dist, X, Y


def fit(dist, X, Y, max_degree):
    """The degree search; returns (degree, result, [(degree, score)])."""
    basis = ot.OrthogonalProductPolynomialFactory([ot.LegendreFactory()] * 3)
    enum = basis.getEnumerateFunction()
    best, tried, worse = None, [], 0
    for p in range(1, max_degree + 1):
        selection = ot.LeastSquaresMetaModelSelectionFactory(ot.LARS(), ot.CorrectedLeaveOneOut())
        algo = ot.FunctionalChaosAlgorithm(
            X, Y, dist, ot.FixedStrategy(basis, enum.getStrataCumulatedCardinal(p)),
            ot.LeastSquaresStrategy(selection))
        algo.run()
        result = algo.getResult()
        score = min(result.getErrorHistory())
        tried.append((p, score))
        if best is None or score < best[2]:
            best, worse = (p, result, score), 0
        else:
            worse += 1
            if worse >= 2:
                break
    return best[0], best[1], tried


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", help="CSV with columns x1, x2, x3, y")
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--max-degree", type=int, default=12)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    dist, X, Y = design(args)
    times = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        degree, result, tried = fit(dist, X, Y, args.max_degree)
        times.append(time.perf_counter() - start)
    sobol = ot.FunctionalChaosSobolIndices(result)
    got = [sobol.getSobolIndex(i) for i in range(3)] + [sobol.getSobolTotalIndex(i) for i in range(3)]
    errors = [abs(g - t) for g, t in zip(got, closed_form())]
    out = {
        "tool": "openturns " + ot.__version__,
        "points": X.getSize(),
        "data": args.data or f"openturns sobol seed {args.seed}",
        "wall_time_s": statistics.median(times),
        "degree": degree,
        "terms": len(result.getIndices()),
        "degrees_tried": tried,
        "indices": dict(zip(["S1", "S2", "S3", "ST1", "ST2", "ST3"], got)),
        "max_abs_error": max(errors),
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"OpenTURNS {ot.__version__} LARS + corrected LOO, degree search up to {args.max_degree}, "
          f"{out['points']} points: wall time {out['wall_time_s']:.3f} s (median of {args.repeat})")
    print(f"degree {degree}, {out['terms']} terms; max abs error of S1..S3, ST1..ST3: {max(errors):.2e}")
    for (k, v), e in zip(out["indices"].items(), errors):
        print(f"  {k:4} {v:.6f}  error {e:.1e}")


if __name__ == "__main__":
    main()
