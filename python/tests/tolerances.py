"""The tests' tolerances, in one place, each with the reason for its size."""

# Gauss nodes agree with numpy's (eigenvalues + a Newton step) to a few ulps of max(1, |x|):
# both are accurate to rounding; measured 2e-16 up to n = 150.
GAUSS_NODES = 1e-14

# Gauss weights agree relatively to a few hundred ulps for n <= 100: numpy's small tail weights
# lose relative accuracy as n grows (measured 3.5e-14 at n = 100).
GAUSS_WEIGHTS = 1e-12

# numpy's leggauss weights (from the derivative at its Newton-polished nodes) carry more
# rounding than its hermegauss ones: measured 1.2e-12 relative at n = 64.
LEGENDRE_WEIGHTS = 5e-12

# An exact computation in floating point with sums of O(100) terms (the library's EXACT_RELATIVE).
EXACT_RELATIVE = 1e-12

# Ishigami at degree 12 on a 20-point Gauss-Legendre tensor rule: the truncation error of the
# indices is below 1e-3 (the library's own Ishigami test, Sudret 2008 table 1).
ISHIGAMI_INDEX = 1e-3

# Two projections on the same nodes that map xi to x differently (pi*xi against
# low + (high - low)(xi + 1)/2) differ by rounding of the nodes, a few ulps of each value,
# amplified by sums over 8000 nodes.
SAME_NODES_RELATIVE = 1e-10

# Monte Carlo estimates agree with the truth within this many standard errors.
MC_STANDARD_ERRORS = 4.0

# The Ctrl-C test: an interrupted Monte Carlo run of 10^6 truck samples (7 s on two cores)
# stops within this many seconds of the interrupt (one wave of samples is well under it).
INTERRUPT_SECONDS = 3.0

# Ishigami by LARS (degree auto) on 400 scrambled Sobol' points: the regression crate's target
# is a median max error of 3e-4 over S and ST at 200 points (5 designs); one design at twice
# the points stays within a few times that.
ISHIGAMI_LARS_INDEX = 5e-3

# surrogate.json is written with the shortest round-trip digits, but read back by serde_json
# without its float_roundtrip feature, which may land one ulp off (measured: 1 coefficient of
# 12, by 1 ulp). Two ulps of the largest coefficient bound it.
JSON_ROUND_TRIP_ULPS = 2
