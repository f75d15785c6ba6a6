#!/usr/bin/env python3
"""(j) finishing pass (config/playback.md, "Force points"): the force the box
measured along tool z (log column f_contact) against time, the path of the
TCP on the table, and, for a stiffness sweep, the settling time and the
ripple of each run; prints one line per log.

usage: plot_finishing.py --force F --log L.csv [--log ...] [--label K ...] [--out DIR] [--name N]
Per log: the touch is the first cycle with f_contact above 5 % of F; settled
is from the last cycle of the force moves (log column `segment` at a force
point: 1 and 2 in j_program.yaml) whose force lies outside F +- 1 N; the
ripple is the RMS of f_contact about its mean over the pass once settled
(segment 2, after 0.3 s of it and before its last 0.3 s). Writes
DIR/N_force.png (every log) and DIR/N_path.png (the first log: the TCP of
the references, log columns tcp_x, tcp_y, tcp_z).
"""
import argparse
import csv
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    out = []
    for r in rows:
        out.append({"t": float(r["t"]), "seg": int(r["segment"]), "f": float(r["f_contact"]),
                    "x": float(r["tcp_x"]), "y": float(r["tcp_y"]), "z": float(r["tcp_z"]),
                    "fault": r["fault"]})
    return out


def figures(rows, force):
    touch = next((r["t"] for r in rows if r["f"] > 0.05 * force), None)
    if touch is None:
        return None
    pressing = [r for r in rows if r["seg"] in (1, 2) and r["t"] >= touch]
    out_of_band = [r["t"] for r in pressing if abs(r["f"] - force) > 1.0]
    settled = (out_of_band[-1] if out_of_band else touch) - touch
    pas = [r for r in rows if r["seg"] == 2]
    t0, t1 = (pas[0]["t"], pas[-1]["t"]) if pas else (0.0, 0.0)
    win = [r["f"] for r in pas if r["t"] > max(t0 + 0.3, touch + settled) and r["t"] < t1 - 0.3]
    mean = sum(win) / len(win) if win else float("nan")
    rms = math.sqrt(sum((v - mean) ** 2 for v in win) / len(win)) if win else float("nan")
    peak = max(r["f"] for r in rows)
    faults = sorted({r["fault"] for r in rows if r["fault"] not in ("none", "")})
    return {"touch": touch, "settled": settled, "mean": mean, "rms": rms, "peak": peak, "faults": faults}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--force", type=float, required=True)
    ap.add_argument("--log", action="append", required=True)
    ap.add_argument("--label", action="append", default=[])
    ap.add_argument("--out", default=".")
    ap.add_argument("--name", default="j_finishing")
    a = ap.parse_args()
    labels = a.label + [os.path.basename(p) for p in a.log[len(a.label):]]
    runs = []
    for path, label in zip(a.log, labels):
        rows = read(path)
        f = figures(rows, a.force)
        if f is None:
            print(f"{label}: no contact (f_contact never above {0.05 * a.force:.2f} N)")
            runs.append((label, rows, None))
            continue
        print(f"{label}: touch {f['touch']:.3f} s, settled within +-1 N after {f['settled']:.3f} s, "
              f"mean {f['mean']:.2f} N, ripple {f['rms']:.3f} N RMS, peak {f['peak']:.2f} N"
              + (f", faults {', '.join(f['faults'])}" if f["faults"] else ""))
        runs.append((label, rows, f))

    fig, ax = plt.subplots(figsize=(9, 4.5))
    for label, rows, _ in runs:
        ax.plot([r["t"] for r in rows], [r["f"] for r in rows], lw=0.8, label=label)
    ax.axhline(a.force, color="k", lw=0.5, ls="--")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("f_contact (N), pressing positive")
    ax.set_title("(j) finishing pass: force along tool z")
    ax.legend(fontsize=8)
    fig.tight_layout()
    p1 = os.path.join(a.out, a.name + "_force.png")
    fig.savefig(p1, dpi=110)
    plt.close(fig)

    label, rows, _ = runs[0]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    pas = [r for r in rows if r["seg"] == 2]
    x0 = pas[0]["x"] if pas else 0.0
    ax1.plot([r["y"] for r in pas], [1000.0 * (r["x"] - x0) for r in pas], lw=0.8)
    ax1.set_xlabel("tcp_y (m)")
    ax1.set_ylabel("tcp_x - x at the pass's start (mm)")
    ax1.set_title("the pass in the table's plane (across the line)")
    ax2.plot([r["y"] for r in rows], [1000.0 * r["z"] for r in rows], lw=0.8)
    ax2.set_xlabel("tcp_y (m)")
    ax2.set_ylabel("tcp_z (mm)")
    ax2.set_title("height: the pass presses into the table")
    fig.suptitle(label)
    fig.tight_layout()
    p2 = os.path.join(a.out, a.name + "_path.png")
    fig.savefig(p2, dpi=110)
    plt.close(fig)
    print(f"{p1}\n{p2}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
