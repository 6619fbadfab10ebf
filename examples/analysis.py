"""Run the paper's heart on the simulated robot, read its MCAP log with smarod.read_log and
plot the reference, true and estimated tip and the tensions with matplotlib.

    .venv/bin/python examples/analysis.py [--out heart.png] [--seed 0]

Needs the `smarod` CLI (cargo build --release -p smarod-cli, or set SMAROD_CLI).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import shutil
import subprocess
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import smarod  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def cli() -> str:
    if os.environ.get("SMAROD_CLI"):
        return os.environ["SMAROD_CLI"]
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "smarod"
        if p.exists():
            return str(p)
    found = shutil.which("smarod")
    if found:
        return found
    raise SystemExit("no smarod binary: cargo build --release -p smarod-cli, or set SMAROD_CLI")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="heart.png", help="PNG to write")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--log", help="keep the MCAP log here (default: a temporary file)")
    # Colours as `smarod plot` draws them: reference dark grey, true tip red, estimated blue.
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        log_path = args.log or os.path.join(tmp, "heart.mcap")
        subprocess.run(
            [cli(), "track", "--trajectory", "heart", "--seed", str(args.seed), "--log", log_path, "--json"],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        log = smarod.read_log(log_path)
        meta = smarod.read_log_metadata(log_path)

    ref, est = log["/tip/reference"], log["/tip/estimated"]
    true = log.get("/tip/true")
    keep = ~np.asarray(ref.get("lead_in", np.zeros(len(ref["time_s"]), bool)), dtype=bool)
    length_mm = 120.0
    fig, (ax_xy, ax_err, ax_t) = plt.subplots(1, 3, figsize=(16, 5))
    ax_xy.plot(ref["position_m"][keep, 0] * 1e3, ref["position_m"][keep, 1] * 1e3, "k-", lw=2, label="reference")
    if true is not None:
        ax_xy.plot(true["position_m"][keep, 0] * 1e3, true["position_m"][keep, 1] * 1e3, "C3-", lw=1, label="true tip")
    ax_xy.plot(est["position_m"][keep, 0] * 1e3, est["position_m"][keep, 1] * 1e3, "C0--", lw=1, label="estimated tip")
    ax_xy.set(xlabel="x / mm", ylabel="y / mm", title="heart on the workspace (XY)", aspect="equal")
    ax_xy.legend()

    t = ref["time_s"]
    if true is not None:
        e_true = np.linalg.norm(true["position_m"] - ref["position_m"], axis=1) * 1e3 / length_mm * 100
        ax_err.plot(t[keep], e_true[keep], "C3-", lw=1, label=f"true (max {e_true[keep].max():.2f} %)")
    e_est = np.linalg.norm(est["position_m"] - ref["position_m"], axis=1) * 1e3 / length_mm * 100
    ax_err.plot(t[keep], e_est[keep], "C0-", lw=1, label=f"estimated (max {e_est[keep].max():.2f} %)")
    ax_err.set(xlabel="time / s", ylabel="tip error / % of L", title="tip error (paper: max 3.1 %, mean 0.72 %)")
    ax_err.legend()

    des, mea = log["/tensions/desired"], log["/tensions/measured"]
    for i in range(3):
        ax_t.plot(des["time_s"], des["tension_n"][:, i], f"C{i}--", lw=1, label=f"desired {i + 1}")
        ax_t.plot(mea["time_s"], mea["tension_n"][:, i], f"C{i}-", lw=0.8, label=f"measured {i + 1}")
    ax_t.set(xlabel="time / s", ylabel="tension / N", title="tendon tensions")
    ax_t.legend(ncol=2, fontsize=8)
    status = meta.get("outcome", {}).get("status", "?")
    fig.suptitle(f"smarod: simulated heart, seed {args.seed}, outcome {status}")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}: {len(t)} cycles, max true error "
          f"{(e_true[keep].max() if true is not None else float('nan')):.2f} %, max estimated {e_est[keep].max():.2f} %")


if __name__ == "__main__":
    main()
