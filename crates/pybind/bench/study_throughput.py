"""Runs per second of a small study: 1 and 2 local workers, and a 2-worker Dask LocalCluster.

A benchmark, not a test: `python crates/pybind/bench/study_throughput.py [RUNS]` prints one
line per engine. Each run tracks the circle at 6 mm/s without calibration.
"""

import sys
import time

import distributed

from smarod import study


def spec(n):
    return study.Study(trajectory="circle", seeds=list(range(n)),
                       options={"max_speed_mm_s": 6.0, "calibrate": False})


def timed(label, n, **kw):
    t0 = time.perf_counter()
    df = study.run(spec(n), progress=False, **kw)
    dt = time.perf_counter() - t0
    assert len(df) == n and (df["status"] == "completed").all()
    print(f"{label:<28} {n} runs in {dt:6.1f} s: {n / dt:5.2f} runs/s")


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 16
    timed("local, 1 worker", n, workers=1)
    timed("local, 2 workers", n, workers=2)
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    with distributed.Client(cluster) as client:
        client.submit(sum, [1]).result()  # workers up before the clock starts
        timed("dask LocalCluster, 2 workers", n, client=client)
    cluster.close()


if __name__ == "__main__":
    main()
