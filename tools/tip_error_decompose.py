#!/usr/bin/env python3
"""Where a tracking run's tip error comes from, from its MCAP log (`smarod track --log f.mcap`).

    python tools/tip_error_decompose.py f.mcap [g.mcap ...]

Needs numpy and the `mcap` package (the project's venv has both). For the drawing's cycles (the
lead-in left out), in % of the rod length L = 120 mm unless --length-mm says otherwise:

- true / estimated: mean |tip − reference| of the tracked (true) and the estimated tip;
- sensing: mean |true − estimated|;
- tension error: mean |measured − desired| per spring, N;
- estimated after J·dT: what is left of the estimated tip's error once a linear map of the
  three tension errors (fitted per 10 s window) is taken out: the model's error at a point and
  the estimator's filter, with the tension loop's part removed;
- lag: the estimated and true tip's error against the reference shifted later by 0, 0.1, 0.2,
  0.3 s (a pure delay would show a clear minimum away from 0), and the along-track component
  of the error (negative: behind).
"""

import argparse
import json

import numpy as np
from mcap.reader import make_reader

TOPICS = [
    "/tensions/measured",
    "/tensions/desired",
    "/tip/reference",
    "/tip/estimated",
    "/tip/true",
]


def load(path):
    out = {t: [] for t in TOPICS}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=TOPICS):
            out[channel.topic].append(json.loads(message.data))
    ref = out["/tip/reference"]
    return {
        "t": np.array([d["time_s"] for d in ref]),
        "scored": ~np.array([d.get("lead_in", False) for d in ref]),
        "ref": np.array([d["position_m"] for d in ref]),
        "est": np.array([d["position_m"] for d in out["/tip/estimated"]]),
        "true": np.array([d["position_m"] for d in out["/tip/true"]]),
        "desired": np.array([d["tension_n"] for d in out["/tensions/desired"]]),
        "measured": np.array([d["tension_n"] for d in out["/tensions/measured"]]),
    }


def report(path, length_m):
    d = load(path)
    pct = 100.0 / length_m
    sc = d["scored"]
    idx = np.where(sc)[0]
    err = {k: d[k] - d["ref"] for k in ("est", "true")}
    mean = {k: np.linalg.norm(e[sc], axis=1).mean() * pct for k, e in err.items()}
    sensing = np.linalg.norm((d["true"] - d["est"])[sc], axis=1).mean() * pct
    dt_n = d["measured"] - d["desired"]
    # The estimated tip's error against a linear map of the tension errors, per 10 s window.
    e_xy = err["est"][:, :2]
    left = np.zeros_like(e_xy)
    step = 500
    for a in range(idx[0], idx[-1] + 1, step):
        w = np.arange(a, min(a + step, idx[-1] + 1))
        x = np.column_stack([dt_n[w], np.ones(len(w))])
        c, *_ = np.linalg.lstsq(x, e_xy[w], rcond=None)
        left[w] = e_xy[w] - x[:, :3] @ c[:3]
    after_j = np.linalg.norm(left[sc], axis=1).mean() * pct
    rate = np.median(np.diff(d["t"]))

    def shifted(name, lag_s):
        s = int(round(lag_s / rate))
        i = idx[idx - s >= 0]
        return np.linalg.norm(d[name][i] - d["ref"][i - s], axis=1).mean() * pct

    v = np.gradient(d["ref"], d["t"], axis=0)
    speed = np.linalg.norm(v, axis=1)
    moving = sc & (speed > 1e-5)
    u = v[moving] / speed[moving, None]
    print(path)
    print(f"  true {mean['true']:.3f} %  estimated {mean['est']:.3f} %  sensing |true - est| {sensing:.3f} %")
    print("  tension error |measured - desired| N: " + " ".join(f"{x:.4f}" for x in np.abs(dt_n[sc]).mean(0)))
    print(f"  estimated after J*dT: {after_j:.3f} %")
    for name in ("est", "true"):
        shifts = " ".join(f"{s:.1f} s: {shifted(name, s):.3f}" for s in (0.0, 0.1, 0.2, 0.3))
        along = (err[name][moving] * u).sum(1).mean() * pct
        print(f"  {name:4} against the reference delayed by {shifts}; along-track mean {along:+.3f} %")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("logs", nargs="+")
    p.add_argument("--length-mm", type=float, default=120.0)
    a = p.parse_args()
    for path in a.logs:
        report(path, a.length_mm / 1e3)


if __name__ == "__main__":
    main()
