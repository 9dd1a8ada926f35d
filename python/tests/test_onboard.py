"""The on-board Galerkin: predict in place (no copy, no reallocation), equal to the method's
trajectory; the GIL released and Ctrl-C honoured in long calls."""

import _thread
import threading
import time
import tracemalloc

import numpy as np
import pytest

import gpcsim
from tolerances import INTERRUPT_SECONDS


@pytest.fixture(scope="module")
def truck():
    return gpcsim.embedded_model("truck-launch")


@pytest.fixture(scope="module")
def onboard(truck):
    return gpcsim.Galerkin(truck, 4)


def address(a):
    return a.__array_interface__["data"][0]


def test_predict_advances_in_place_without_reallocating(truck, onboard):
    x = onboard.initial()
    assert x.shape == (4, 70) and x.flags.c_contiguous
    before = address(x)
    tracemalloc.start()
    result = onboard.predict(0, 500, x)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert result is None
    assert address(x) == before  # the caller's buffer moved, not a copy
    assert peak < x.nbytes  # no array of the state's size was allocated
    # Equal to the method interface's trajectory at step 500, and on from there.
    reference = gpcsim.galerkin(truck, 4, estimate=False).pce.coefficients
    assert np.array_equal(x, reference[500])
    trajectory = np.empty((300, 4, 70))
    onboard.predict(500, 300, x, trajectory)
    assert np.array_equal(trajectory, reference[501:801])
    assert np.array_equal(x, reference[800]) and address(x) == before


def test_predict_refuses_arrays_it_would_have_to_copy(onboard):
    x = onboard.initial()
    with pytest.raises(TypeError):
        onboard.predict(0, 10, x.astype(np.float32))
    with pytest.raises(ValueError, match="C-contiguous"):
        onboard.predict(0, 10, np.asfortranarray(x))
    with pytest.raises(ValueError, match="expected 280"):
        onboard.predict(0, 10, x[:3].copy())
    with pytest.raises(ValueError, match="past the last step 2400"):
        onboard.predict(2000, 401, x)
    with pytest.raises(ValueError, match="trajectory has"):
        onboard.predict(0, 10, x, np.empty((9, 4, 70)))
    assert np.array_equal(x, onboard.initial())  # nothing ran


def test_set_deterministic(onboard):
    x = onboard.initial()
    onboard.set_deterministic([1.0, 2.0, 3.0, 4.0], x)
    assert x[:, 0].tolist() == [1.0, 2.0, 3.0, 4.0] and not x[:, 1:].any()
    assert "degree 4" in repr(onboard) and onboard.terms == 70 and onboard.exact


def test_long_calls_release_the_gil(truck):
    done = threading.Event()
    result = {}

    def work():
        result["mc"] = gpcsim.monte_carlo(truck, 50_000, seed=2)
        done.set()

    thread = threading.Thread(target=work)
    ticks = 0
    thread.start()
    while not done.is_set():
        ticks += 1  # runs only while the worker does not hold the GIL
        time.sleep(0.001)
    thread.join()
    assert ticks > 50, ticks
    assert result["mc"].cost["model_evaluations"] == 50_000


def test_ctrl_c_stops_a_long_monte_carlo_run(truck):
    timer = threading.Timer(0.3, _thread.interrupt_main)
    started = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        gpcsim.monte_carlo(truck, 1_000_000, seed=1)
    elapsed = time.perf_counter() - started
    timer.join()
    assert elapsed < 0.3 + INTERRUPT_SECONDS, elapsed
