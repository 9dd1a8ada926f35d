"""Bad input is a Python exception with the library's message; no panic reaches Python."""

import numpy as np
import pytest

import gpcsim

BLOW_UP = """
name = "blow-up"
[time]
t_end = 2.0
dt = 1e-2
method = "euler"
[[input]]
name = "a"
distribution = "normal"
mean = 1.0
std = 0.1
[[state]]
name = "y"
initial = 1.0
rate = "a*y^2"
"""


@pytest.mark.parametrize(
    "call, exception, message",
    [
        (lambda: gpcsim.gauss("hermite", 0), ValueError, "n must be at least 1"),
        (lambda: gpcsim.gauss("chebyshev", 3), ValueError, "unknown family"),
        (lambda: gpcsim.gauss("hermite", 3, alpha=1.0), ValueError, "alpha does not apply"),
        (lambda: gpcsim.gauss("laguerre", 3, alpha=-2.0), ValueError, "alpha"),
        (lambda: gpcsim.gauss("hermite", 10**7), ValueError, "points"),
        (lambda: gpcsim.Family("jacobi", alpha=-5.0), ValueError, ""),
        (lambda: gpcsim.Basis(0, 2), ValueError, "dims must be at least 1"),
        (lambda: gpcsim.Basis(2, 2, q=1.5), ValueError, "q"),
        (lambda: gpcsim.Basis(40, 40), ValueError, ""),
        (lambda: gpcsim.TensorRule(["hermite"] * 8, 100), ValueError, "limit"),
        (lambda: gpcsim.TensorRule("hermite", 3), TypeError, "sequence"),
        (
            lambda: gpcsim.Pce(gpcsim.Basis(2, 2), ["hermite"] * 2, np.zeros(5)),
            ValueError,
            "coefficients must have shape",
        ),
        (
            lambda: gpcsim.Pce(gpcsim.Basis(2, 2), ["hermite"], np.zeros(6)),
            ValueError,
            "1 families given for a basis of 2 dimensions",
        ),
        (lambda: gpcsim.load_model("/nonexistent/model.toml"), OSError, "cannot read file"),
        (
            lambda: gpcsim.load_model(BLOW_UP.replace("a*y^2", "a*yy")),
            ValueError,
            'unknown name "yy"',
        ),
        (
            lambda: gpcsim.embedded_model("truck-launch", no_such_constant=1.0),
            ValueError,
            "no_such_constant",
        ),
        (lambda: gpcsim.embedded_model("no-such-model"), ValueError, "truck-launch"),
        (lambda: gpcsim.launch(degree=0), ValueError, "degree must be at least 1, got 0"),
        (lambda: gpcsim.launch(mc=1), ValueError, "mc must be at least 2"),
        (lambda: gpcsim.launch(dt=0.0007), ValueError, "dt"),
        (lambda: gpcsim.launch(integrator="leapfrog"), ValueError, "unknown integrator"),
        (lambda: gpcsim.launch(u1={"sdt": 3.0}), ValueError, "sdt"),
    ],
)
def test_bad_input_raises_with_the_library_message(call, exception, message):
    with pytest.raises(exception) as info:
        call()
    assert message in str(info.value)
    assert "\n" not in str(info.value).strip()  # one line, as the CLI prints it


def test_method_refusals_and_failures():
    decay = gpcsim.embedded_model("decay-uniform")
    with pytest.raises(ValueError, match="not both"):
        gpcsim.collocation(decay, 4, points=5, smolyak=4)
    with pytest.raises(ValueError, match="points"):
        gpcsim.collocation(decay, 4, points=3)  # cannot project degree 4 exactly
    forced = gpcsim.collocation(decay, 4, points=3, force=True)
    assert not forced.exact and len(forced.approximations) == 1
    with pytest.raises(ValueError, match="samples must be at least 2"):
        gpcsim.monte_carlo(decay, 1)
    with pytest.raises(ValueError, match="tolerance"):
        gpcsim.galerkin(decay, 2, tolerance=-1.0)
    blow_up = gpcsim.load_model(BLOW_UP)
    for run in (
        lambda: gpcsim.galerkin(blow_up, 2, stability=False),
        lambda: gpcsim.monte_carlo(blow_up, 64, stability=False),
    ):
        with pytest.raises(RuntimeError, match="diverged"):
            run()


def test_a_panic_becomes_a_runtime_error_not_a_crash():
    from gpcsim import _native

    with pytest.raises(RuntimeError, match="internal error in gpcsim.*test panic"):
        _native._panic_for_test("test panic")
    # The interpreter and the module still work.
    assert len(gpcsim.gauss("hermite", 2)[0]) == 2
