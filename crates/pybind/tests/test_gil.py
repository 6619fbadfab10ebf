import threading
import time

import numpy as np

BIN_S = 0.040  # the window inside the batch call is cut into bins of 40 ms
EDGE_S = 0.030  # ignore the first and last 30 ms: CPython may hand the GIL over around the call


def rows_for(robot, seconds):
    """Enough FK rows to keep forward_batch busy for about `seconds`."""
    probe = np.random.default_rng(1).uniform(0.0, 3.0, size=(2_000, 3))
    t0 = time.perf_counter()
    robot.forward_batch(probe)
    per_row = (time.perf_counter() - t0) / len(probe)
    n = int(seconds / per_row)
    return np.random.default_rng(0).uniform(0.0, 3.0, size=(n, 3))


def test_batches_release_the_gil_so_other_threads_run(robot):
    """A pure-Python thread keeps running all through a long batch.

    It stamps the time at every step. While native code holds the GIL no Python thread can
    run, so the stamps would stop at the start of the call and resume at its end; with the
    GIL released they fill the whole call.
    """
    tensions = rows_for(robot, 0.6)
    stamps = []
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            stamps.append(time.perf_counter())

    worker = threading.Thread(target=spin)
    worker.start()
    try:
        time.sleep(0.02)
        t0 = time.perf_counter()
        batch = robot.forward_batch(tensions)
        t1 = time.perf_counter()
    finally:
        stop.set()
        worker.join()
    assert batch.ok.all()
    start, end = t0 + EDGE_S, t1 - EDGE_S
    assert end - start > 5 * BIN_S, f"batch of {len(tensions)} rows took only {t1 - t0:.3f} s"
    s = np.asarray(stamps)
    inside = s[(s > start) & (s < end)]
    bins = int((end - start) / BIN_S)
    filled = np.unique(((inside - start) / BIN_S).astype(int).clip(0, bins - 1)).size
    assert filled >= 0.3 * bins, f"the other thread ran in {filled} of {bins} bins of {BIN_S * 1e3:.0f} ms"
