"""smarod (native, from Python) against a straightforward SciPy shooting solver.

The same forward (FK) and inverse (IK) kinematics cases are solved by `smarod` and by
bench/scipy_reference.py (`fsolve` + `solve_ivp`, the way the paper's MATLAB `fsolve` +
`ode45` is written), in one run. It prints per-solve medians, their ratio, the largest
difference between the two answers, and the FK throughput of `Robot.forward_batch`.

Run it on a release build (scripts/test-python builds one into .venv):

    .venv/bin/python crates/pybind/bench/python_vs_scipy.py

Goals (issue 7): >= 1,000x per single solve from Python, >= 200,000 FK solves per second
in a batch on the 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scipy_reference as ref  # noqa: E402

import smarod  # noqa: E402

FK_CASES_N = [(0.5, 0.0, 0.0), (2.0, 0.0, 0.0), (3.0, 1.0, 0.0), (0.0, 2.0, 2.0), (1.0, 4.0, 0.5)]
IK_CASES_MM = [(20.0, 0.0), (-30.0, 25.0), (10.0, -45.0), (55.0, 5.0)]


def median_seconds(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def rod_of(robot: "smarod.Robot") -> ref.Rod:
    """The SciPy model with exactly the parameters of the native robot."""
    p = robot.params()
    return ref.Rod(
        length_m=p["length_m"],
        radius_m=p["radius_m"],
        youngs_modulus_pa=p["youngs_modulus_pa"],
        poisson_ratio=p["poisson_ratio"],
        density_kg_per_m3=p["density_kg_per_m3"],
        tendon_offset_m=p["tendon_offset_m"],
        tendon_angles_rad=tuple(np.radians(p["tendon_angles_deg"])),
        tip_mass_offset_kg=p["tip_mass_offset_kg"],
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--native-repeat", type=int, default=2000, help="timed calls per native case")
    ap.add_argument("--scipy-repeat", type=int, default=5, help="timed calls per SciPy case")
    ap.add_argument("--batch-rows", type=int, default=200_000, help="rows of the FK batch")
    args = ap.parse_args()

    robot = smarod.Robot.paper()
    rod = rod_of(robot)
    print(f"smarod {smarod.__version__}, numpy {np.__version__}, {os.cpu_count()} cores")
    print(f"{'case':<26} {'smarod':>11} {'scipy':>11} {'ratio':>9} {'max |Δtip|':>11}")

    ratios = []
    for t in FK_CASES_N:
        native = median_seconds(lambda: robot.forward(t), args.native_repeat)
        scipy_s = median_seconds(lambda: ref.forward(rod, t), args.scipy_repeat)
        d_mm = np.max(np.abs(robot.forward(t).tip_mm - ref.forward(rod, t).tip_m * 1e3))
        ratios.append(scipy_s / native)
        label = "FK T=" + ",".join(f"{x:g}" for x in t) + " N"
        print(f"{label:<26} {native * 1e6:>8.1f} µs {scipy_s * 1e3:>8.1f} ms {scipy_s / native:>8.0f}x {d_mm:>8.4f} mm")
    for xy in IK_CASES_MM:
        native = median_seconds(lambda: robot.inverse(xy), args.native_repeat)
        scipy_s = median_seconds(lambda: ref.inverse(rod, np.asarray(xy) * 1e-3), args.scipy_repeat)
        ours, theirs = robot.inverse(xy), ref.inverse(rod, np.asarray(xy) * 1e-3)
        d_mm = np.max(np.abs(ours.tip_mm - theirs.shape.tip_m * 1e3))
        d_n = np.max(np.abs(ours.tensions_n - theirs.tensions_n))
        ratios.append(scipy_s / native)
        label = "IK XY=" + ",".join(f"{x:g}" for x in xy) + " mm"
        print(
            f"{label:<26} {native * 1e6:>8.1f} µs {scipy_s * 1e3:>8.1f} ms {scipy_s / native:>8.0f}x "
            f"{d_mm:>8.4f} mm  (|ΔT| {d_n:.4f} N)"
        )
    print(f"smallest ratio {min(ratios):.0f}x, median {statistics.median(ratios):.0f}x (goal >= 1000x)")

    rng = np.random.default_rng(0)
    tensions = rng.uniform(0.0, 3.0, size=(args.batch_rows, 3))
    robot.forward_batch(tensions[:1000])  # warm up the thread pool
    runs = []
    for _ in range(5):
        t0 = time.perf_counter()
        batch = robot.forward_batch(tensions)
        runs.append(time.perf_counter() - t0)
    best = statistics.median(runs)
    ok = int(np.count_nonzero(batch.ok))
    print(
        f"FK batch: {args.batch_rows} rows in {best * 1e3:.0f} ms (median of 5) = "
        f"{args.batch_rows / best:,.0f} solves/s, {ok} converged (goal >= 200,000/s)"
    )


if __name__ == "__main__":
    main()
