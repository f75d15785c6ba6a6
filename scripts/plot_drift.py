#!/usr/bin/env python3
"""(i) hands-off drift (config/sensor.md, "Drift"): the zero drift the box
learned (log column drift_f) against the drift the scenario injected
(fault kind sensor_drift, the norm of its force part in S), and the TCP's
creep after the operator takes the robot; prints one line of figures.

usage: plot_drift.py --scenario S.yaml --log L.csv [--out DIR] [--name N]
The take is the first cycle at `center` after the last `released` hands-off
phase of at least 10 s. Figures: injected and learned drift at the take,
the creep in the 2 s after it (largest TCP distance from where it was
taken), the mean residual |f_h| over those 2 s. Writes DIR/N_drift.png and
DIR/N_creep.png.
"""
import argparse
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import yaml  # noqa: E402


def injected(faults, t):
    """Force part of the injected drift in S at t: rate x time in the window, kept after."""
    d = [0.0, 0.0, 0.0]
    for f in faults:
        if f.get("kind") != "sensor_drift" or t < f["t"]:
            continue
        k = min(t - f["t"], f["duration"])
        for i in range(3):
            d[i] += f["rate"][i] * k
    return math.sqrt(sum(v * v for v in d))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--log", required=True)
    ap.add_argument("--out", default=".")
    ap.add_argument("--name", default="i_drift")
    a = ap.parse_args()
    with open(a.scenario) as f:
        sc = yaml.safe_load(f)
    faults = sc.get("faults") or []
    t, learned, enable, tcp, fh = [], [], [], [], []
    with open(a.log) as f:
        r = csv.reader(f)
        h = next(r)
        ix = {n: i for i, n in enumerate(h)}
        if "drift_f" not in ix:
            sys.exit(f"plot_drift.py: {a.log}: no column drift_f")
        it, idr, ien = ix["t"], ix["drift_f"], ix["enable"]
        itc = [ix["tcp_x"], ix["tcp_y"], ix["tcp_z"]]
        ifh = [ix["fh_x"], ix["fh_y"], ix["fh_z"]]
        for row in r:
            t.append(float(row[it]))
            learned.append(float(row[idr]))
            enable.append(row[ien])
            tcp.append([float(row[i]) for i in itc])
            fh.append(math.sqrt(sum(float(row[i]) ** 2 for i in ifh)))
    if not t:
        sys.exit(f"plot_drift.py: {a.log}: no rows")
    # The take: the first center after a released phase of at least 10 s.
    take, since = None, None
    for k, e in enumerate(enable):
        if e == "released":
            since = t[k] if since is None else since
        elif e == "center":
            if since is not None and t[k] - since >= 10.0:
                take = k
                break
            since = None
        else:
            since = None
    if take is None:
        sys.exit(f"plot_drift.py: {a.log}: no take after 10 s hands-off")
    t0 = t[take]
    window = [k for k in range(take, len(t)) if t[k] <= t0 + 2.0 + 1e-9]
    creep = max(math.dist(tcp[k], tcp[take]) for k in window)
    residual = sum(fh[k] for k in window) / len(window)
    inj_take = injected(faults, t0)
    step = max(1, len(t) // 4000)
    ts = t[::step]
    os.makedirs(a.out, exist_ok=True)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(ts, [injected(faults, x) for x in ts], label="injected drift |F| (S)", color="0.5", lw=2)
    ax.plot(ts, learned[::step], label="learned correction drift_f", color="C0")
    ax.axvline(t0, color="C3", ls="--", label=f"taken at {t0:.1f} s")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("N")
    ax.set_title("hands-off drift: learned against injected")
    ax.legend()
    fig.tight_layout()
    p1 = os.path.join(a.out, f"{a.name}_drift.png")
    fig.savefig(p1, dpi=100)
    plt.close(fig)
    k_end = [k for k in range(take, len(t)) if t[k] <= t0 + 10.0]
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot([t[k] - t0 for k in k_end], [1e3 * math.dist(tcp[k], tcp[take]) for k in k_end], label="TCP distance from the take")
    ax.plot([t[k] - t0 for k in k_end], [fh[k] for k in k_end], label="|f_h| (N)", color="C1", alpha=0.6)
    ax.axvspan(0, 2, color="C2", alpha=0.1, label="2 s after the take")
    ax.set_xlabel("t - take (s)")
    ax.set_ylabel("mm / N")
    ax.set_title(f"after the take: creep {creep * 1e3:.2f} mm in 2 s, residual {residual:.3f} N")
    ax.legend()
    fig.tight_layout()
    p2 = os.path.join(a.out, f"{a.name}_creep.png")
    fig.savefig(p2, dpi=100)
    plt.close(fig)
    print(f"{a.name}: hands-off {t0:.0f} s, injected drift {inj_take:.3f} N, learned {learned[take]:.3f} N, "
          f"creep in the 2 s after the take {creep * 1e3:.2f} mm, residual {residual:.3f} N "
          f"(largest learned {max(learned):.3f} N)")
    print(f"  {p1}\n  {p2}")


if __name__ == "__main__":
    main()
