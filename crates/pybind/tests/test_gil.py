import threading
import time

import numpy as np


def test_batches_release_the_gil_so_other_threads_run(robot):
    """A pure-Python counter thread advances while the main thread is inside a batch.

    Were the GIL held, the counter could not move between the two reads around the call
    (CPython cannot switch threads while native code runs without releasing it).
    """
    tensions = np.random.default_rng(0).uniform(0.0, 3.0, size=(20_000, 3))
    count = 0
    stop = threading.Event()

    def spin():
        nonlocal count
        while not stop.is_set():
            count += 1

    worker = threading.Thread(target=spin)
    worker.start()
    try:
        time.sleep(0.05)
        before = count
        t0 = time.perf_counter()
        batch = robot.forward_batch(tensions)
        elapsed = time.perf_counter() - t0
        after = count
    finally:
        stop.set()
        worker.join()
    assert batch.ok.all()
    assert elapsed > 0.005, f"batch too short ({elapsed:.4f} s) to tell"
    # A Python loop makes millions of steps a second; require a clear share of that.
    assert after - before > 10_000, (after - before, elapsed)
