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


def median_seconds(fn, repeat: int, per_sample: int = 1) -> tuple[float, float]:
    """Median wall and CPU seconds per call, over `repeat` samples of `per_sample` calls.

    The CPU time (this process, all threads) is what the solve costs when the machine is
    shared; the wall time is what a user waits. Both are printed.
    """
    wall, cpu = [], []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(per_sample):
            fn()
        wall.append((time.perf_counter() - t0) / per_sample)
        cpu.append((time.process_time() - c0) / per_sample)
    return statistics.median(wall), statistics.median(cpu)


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
    print(f"load average {os.getloadavg()[0]:.1f} (per-solve medians; wall time, and CPU time in brackets)")
    print(f"{'case':<24} {'smarod':>20} {'scipy':>20} {'ratio wall (cpu)':>18} {'max |Δ|':>10}")

    def row(label, native, scipy_s, diff):
        ratio = (scipy_s[0] / native[0], scipy_s[1] / native[1])
        print(
            f"{label:<24} {native[0] * 1e6:>7.1f} µs ({native[1] * 1e6:>5.1f}) "
            f"{scipy_s[0] * 1e3:>7.1f} ms ({scipy_s[1] * 1e3:>5.1f}) "
            f"{ratio[0]:>7.0f}x ({ratio[1]:>5.0f}x) {diff}"
        )
        return ratio

    ratios = []
    for t in FK_CASES_N:
        native = median_seconds(lambda: robot.forward(t), args.native_repeat // 20, per_sample=20)
        scipy_s = median_seconds(lambda: ref.forward(rod, t), args.scipy_repeat)
        d_mm = np.max(np.abs(robot.forward(t).tip_mm - ref.forward(rod, t).tip_m * 1e3))
        label = "FK T=" + ",".join(f"{x:g}" for x in t) + " N"
        ratios.append(row(label, native, scipy_s, f"{d_mm:.4f} mm"))
    for xy in IK_CASES_MM:
        native = median_seconds(lambda: robot.inverse(xy), args.native_repeat // 20, per_sample=20)
        scipy_s = median_seconds(lambda: ref.inverse(rod, np.asarray(xy) * 1e-3), args.scipy_repeat)
        ours, theirs = robot.inverse(xy), ref.inverse(rod, np.asarray(xy) * 1e-3)
        d_mm = np.max(np.abs(ours.tip_mm - theirs.shape.tip_m * 1e3))
        d_n = np.max(np.abs(ours.tensions_n - theirs.tensions_n))
        label = "IK XY=" + ",".join(f"{x:g}" for x in xy) + " mm"
        ratios.append(row(label, native, scipy_s, f"{d_mm:.4f} mm {d_n:.4f} N"))
    wall_r = [r[0] for r in ratios]
    cpu_r = [r[1] for r in ratios]
    print(
        f"ratio: smallest {min(wall_r):.0f}x wall ({min(cpu_r):.0f}x cpu), "
        f"median {statistics.median(wall_r):.0f}x wall ({statistics.median(cpu_r):.0f}x cpu); goal >= 1000x"
    )

    cores = os.cpu_count() or 1

    def throughput(label, rows, **kw):
        robot.forward_batch(rows[:1000], **kw)  # warm up the thread pool
        wall, cpu = [], []
        for _ in range(5):
            c0, t0 = time.process_time(), time.perf_counter()
            batch = robot.forward_batch(rows, **kw)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        w, c = statistics.median(wall), statistics.median(cpu)
        n = len(rows)
        print(
            f"FK batch, {label}: {n / w:,.0f} solves/s wall ({w * 1e3:.0f} ms, median of 5); "
            f"{c / n * 1e6:.2f} CPU-µs per solve = {cores * n / c:,.0f} solves/s on {cores} idle cores; "
            f"{int(np.count_nonzero(batch.ok))}/{n} converged"
        )

    n = args.batch_rows
    throughput(f"{n} random rows 0-3 N, cold", np.random.default_rng(0).uniform(0.0, 3.0, size=(n, 3)))
    # A trajectory: tensions along a closed path, about 0.2 mm of tip motion per row.
    a = np.linspace(0.0, 2 * np.pi * (n // 1000), n, endpoint=False)
    path = np.stack([1.5 + np.sin(a), 1.0 + 0.8 * np.cos(a), 0.3 + 0.3 * np.sin(2 * a)], axis=1)
    throughput(f"{n} rows along a path, cold", path)
    throughput(f"{n} rows along a path, warm_start=True", path, warm_start=True)
    print("goal: >= 200,000 FK solves/s in a batch")


if __name__ == "__main__":
    main()
