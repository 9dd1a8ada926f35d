#!/usr/bin/env python3
"""The truck launch by chaospy: what a user would write instead of gpcsim.

Pseudo-spectral projection of the degree-DEGREE total-degree Hermite chaos (M = 70 terms at
degree 4) on chaospy's tensor Gauss-Hermite rule of (DEGREE+1)^4 nodes, over the
numpy-vectorised forward Euler of truck.py (the model of docs/launch-model.md: same truck,
same inputs, clutch C on for steps k >= round(t_shift/dt)).

    python3 peers/launch_chaospy.py [DEGREE] [--json] [--compare gpcsim-out/launch/summary.json]

Prints the wall time of the whole pipeline (distribution, nodes, expansion, simulation,
projection; not the imports) and the mean and std of each state at t_end. --json prints the
same as JSON; --compare adds the relative differences to gpcsim's moments at t_end and its
offline + online time. For timing comparisons, run it on the same machine and in the same
session as the gpcsim command it is compared with.
"""
import argparse
import os
import sys
import time

import numpy as np
import chaospy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import truck  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("degree", nargs="?", type=int, default=4, help="total degree (default 4)")
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    ap.add_argument("--compare", metavar="SUMMARY_JSON",
                    help="gpcsim's summary.json to compare the moments at t_end with")
    args = ap.parse_args()

    start = time.perf_counter()
    joint = chaospy.J(*(chaospy.Normal(m, s) for m, s in truck.INPUTS.values()))
    nodes, weights = chaospy.generate_quadrature(args.degree, joint, rule="gaussian")
    expansion = chaospy.generate_expansion(args.degree, joint, normed=True)
    final = truck.euler(*nodes)                                  # (4 states, nodes)
    coefficients = (expansion(*nodes) * weights) @ final.T       # (terms, 4 states)
    mean = coefficients[0]
    std = np.sqrt((coefficients[1:] ** 2).sum(axis=0))
    elapsed = time.perf_counter() - start

    header = dict(peer="chaospy", method="pseudo-spectral projection", degree=args.degree,
                  nodes=int(nodes.shape[1]), terms=len(expansion))
    truck.report(header, elapsed, mean, std, as_json=args.json, compare=args.compare)


if __name__ == "__main__":
    main()
