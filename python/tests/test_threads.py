"""The GIL is released while a batch runs, and Ctrl-C interrupts it."""

import _thread
import signal
import threading
import time

import numpy as np
import pamsnake

LONG = pamsnake.Scenario({"sim.duration_s": 2.0, "sim.settle_s": 0.1})


def test_gil_released_during_a_batch():
    # Batches grow until one lasts long enough to tell (the CPU lanes make
    # a fixed batch too short on fast machines).
    n = 160
    while True:
        designs = {"h1_mm": np.linspace(90.0, 140.0, n)}
        counts = []
        done = threading.Event()

        def count():
            k = 0
            while not done.is_set():
                k += 1
            counts.append(k)

        t0 = time.perf_counter()
        ticker = threading.Thread(target=count)
        ticker.start()
        try:
            pamsnake.evaluate(designs, LONG, backend="cpu")
        finally:
            done.set()
            ticker.join()
        elapsed = time.perf_counter() - t0
        if elapsed > 0.2 or n > 100_000:
            break
        n *= 4
    assert elapsed > 0.2, "the batch is too short to tell"
    # A Python loop that only runs while it holds the GIL made progress
    # all along (tens of millions of iterations per second when free).
    assert counts[0] > 200_000 * elapsed, (counts, elapsed)


def test_ctrl_c_interrupts_a_batch():
    designs = {"h1_mm": np.linspace(90.0, 140.0, 4000)}
    # Python raises KeyboardInterrupt only where it handles SIGINT: a process
    # started with SIGINT ignored (a background job of a non-interactive
    # shell, `cmd &`) keeps ignoring it, and interrupt_main then does nothing.
    # Handle it as an interactive Python does, for this test.
    handler = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.3, _thread.interrupt_main)
    t0 = time.perf_counter()
    timer.start()
    try:
        pamsnake.evaluate(designs, LONG, backend="cpu", chunk=4)
    except KeyboardInterrupt:
        pass
    else:
        raise AssertionError(f"not interrupted: the batch ran {time.perf_counter() - t0:.1f} s")
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, handler)
    assert time.perf_counter() - t0 < 2.0
    # The evaluator still works afterwards.
    out = pamsnake.evaluate({"h1_mm": [100.0]}, LONG, backend="cpu")
    assert out["status"][0] == "ok"
