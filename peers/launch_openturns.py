#!/usr/bin/env python3
"""The truck launch by OpenTURNS, the counterpart of launch_chaospy.py.

The numpy-vectorised forward Euler of truck.py (the model of docs/launch-model.md: same truck,
same inputs, clutch C on for steps k >= round(t_shift/dt)) at the (DEGREE+1)^4 tensor
Gauss-Hermite nodes of OpenTURNS' GaussProductExperiment; OpenTURNS then builds the
degree-DEGREE total-degree Hermite chaos from the node outputs (FunctionalChaosAlgorithm with
IntegrationStrategy: pseudo-spectral projection) and gives the moments and the total-effect
Sobol' indices at t_end.

    python3 peers/launch_openturns.py [DEGREE] [--ls] [--json] [--compare SUMMARY_JSON]
        --ls: least squares on the same nodes instead of the projection
    python3 peers/launch_openturns.py [DEGREE] --trajectory [--json] [--compare SUMMARY_JSON]
        like gpcsim: moments and Sobol' indices at every one of the 2,400 steps (the simulation
        keeps every step; OpenTURNS projects all 9,600 outputs at once; moments and Sobol'
        indices then come from the coefficients with numpy); prints those at t_end

Prints the wall time of the whole pipeline (nodes, simulation, chaos, moments, Sobol'; not the
imports) and its parts, and the mean, std and total-effect Sobol' indices (c, d, u1, lambda_c)
of each state at t_end. --json prints the same as JSON; --compare adds the relative differences
to gpcsim's moments at t_end and its offline + online time.
"""
import argparse
import os
import sys
import time

import numpy as np
import openturns as ot

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import truck  # noqa: E402

ot.Log.Show(ot.Log.NONE)


def experiment(degree):
    dist = ot.JointDistribution([ot.Normal(m, s) for m, s in truck.INPUTS.values()])
    X, w = ot.GaussProductExperiment(dist, [degree + 1] * 4).generateWithWeights()
    basis = ot.OrthogonalProductPolynomialFactory([ot.HermiteFactory()] * 4)
    return dist, X, w, basis


def final_time(degree, least_squares):
    start = time.perf_counter()
    dist, X, w, basis = experiment(degree)
    t_nodes = time.perf_counter()
    Y = truck.euler(*np.array(X).T).T                            # (nodes, 4 states) at t_end
    t_sim = time.perf_counter()
    size = basis.getEnumerateFunction().getStrataCumulatedCardinal(degree)
    if least_squares:
        algo = ot.FunctionalChaosAlgorithm(X, ot.Sample(Y), dist, ot.FixedStrategy(basis, size),
                                           ot.LeastSquaresStrategy())
    else:
        algo = ot.FunctionalChaosAlgorithm(X, w, ot.Sample(Y), dist, ot.FixedStrategy(basis, size),
                                           ot.IntegrationStrategy())
    algo.run()
    result = algo.getResult()
    vec = ot.FunctionalChaosRandomVector(result)
    mean, cov = np.array(vec.getMean()), np.array(vec.getCovariance())
    sobol = ot.FunctionalChaosSobolIndices(result)
    total = [[sobol.getSobolTotalIndex(i, o) for i in range(4)] for o in range(4)]
    end = time.perf_counter()
    header = dict(peer="openturns", method="least squares" if least_squares else "projection",
                  degree=degree, nodes=X.getSize(), terms=size,
                  parts=f"nodes {t_nodes - start:.3f} s, simulation {t_sim - t_nodes:.3f} s, "
                        f"chaos+moments+Sobol' {end - t_sim:.3f} s")
    return header, end - start, mean, np.sqrt(np.diag(cov)), total


def whole_trajectory(degree):
    start = time.perf_counter()
    dist, X, w, basis = experiment(degree)
    Y = truck.euler(*np.array(X).T, trajectory=True)             # (nodes, steps, 4)
    steps = Y.shape[1]
    Y = Y.reshape(len(Y), steps * 4)
    t_sim = time.perf_counter()
    enum = basis.getEnumerateFunction()
    size = enum.getStrataCumulatedCardinal(degree)
    algo = ot.FunctionalChaosAlgorithm(X, w, ot.Sample(Y), dist, ot.FixedStrategy(basis, size),
                                       ot.IntegrationStrategy())
    algo.run()
    result = algo.getResult()
    C = np.array(result.getCoefficients())                       # (terms, steps*4)
    idx = np.array([list(enum(int(i))) for i in result.getIndices()])
    var = (C[1:] ** 2).sum(0)
    safe = np.where(var > 0, var, 1)
    total = np.array([(C[1:] ** 2)[idx[1:, j] > 0].sum(0) for j in range(4)]) / safe
    end = time.perf_counter()
    mean, std = C[0].reshape(steps, 4), np.sqrt(var).reshape(steps, 4)
    total = total.reshape(4, steps, 4)                           # (input, step, state)
    header = dict(peer="openturns", method="projection, whole trajectory", degree=degree,
                  nodes=X.getSize(), terms=size, outputs=steps * 4,
                  parts=f"simulation {t_sim - start:.3f} s, chaos+moments+Sobol' {end - t_sim:.3f} s")
    return header, end - start, mean[-1], std[-1], total[:, -1, :].T.tolist()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("degree", nargs="?", type=int, default=4, help="total degree (default 4)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--ls", action="store_true", help="least squares instead of projection")
    mode.add_argument("--trajectory", action="store_true",
                      help="moments and Sobol' indices at every step, like gpcsim")
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    ap.add_argument("--compare", metavar="SUMMARY_JSON",
                    help="gpcsim's summary.json to compare the moments at t_end with")
    args = ap.parse_args()
    if args.trajectory:
        header, elapsed, mean, std, total = whole_trajectory(args.degree)
    else:
        header, elapsed, mean, std, total = final_time(args.degree, args.ls)
    extra = {name: {"total_sobol": {i: float(v) for i, v in zip(truck.INPUTS, total[o])}}
             for o, name in enumerate(truck.STATES)}
    truck.report(header, elapsed, mean, std, as_json=args.json, extra=extra, compare=args.compare)


if __name__ == "__main__":
    main()
