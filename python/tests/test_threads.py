"""The GIL is released while a batch runs, and Ctrl-C interrupts it."""

import _thread
import threading
import time

import numpy as np
import pamsnake

LONG = pamsnake.Scenario({"sim.duration_s": 2.0, "sim.settle_s": 0.1})


def test_gil_released_during_a_batch():
    designs = {"h1_mm": np.linspace(90.0, 140.0, 160)}
    counts = []
    done = threading.Event()

    def count():
        n = 0
        while not done.is_set():
            n += 1
        counts.append(n)

    t0 = time.perf_counter()
    ticker = threading.Thread(target=count)
    ticker.start()
    try:
        pamsnake.evaluate(designs, LONG, backend="cpu")
    finally:
        done.set()
        ticker.join()
    elapsed = time.perf_counter() - t0
    assert elapsed > 0.2, "the batch is too short to tell"
    # A Python loop that only runs while it holds the GIL made progress
    # all along (tens of millions of iterations per second when free).
    assert counts[0] > 200_000 * elapsed, (counts, elapsed)


def test_ctrl_c_interrupts_a_batch():
    designs = {"h1_mm": np.linspace(90.0, 140.0, 4000)}
    timer = threading.Timer(0.3, _thread.interrupt_main)
    t0 = time.perf_counter()
    timer.start()
    try:
        pamsnake.evaluate(designs, LONG, backend="cpu", chunk=4)
    except KeyboardInterrupt:
        pass
    else:
        raise AssertionError("not interrupted")
    finally:
        timer.cancel()
    assert time.perf_counter() - t0 < 2.0
    # The evaluator still works afterwards.
    out = pamsnake.evaluate({"h1_mm": [100.0]}, LONG, backend="cpu")
    assert out["status"][0] == "ok"
