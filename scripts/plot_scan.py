#!/usr/bin/env python3
"""(i) scan to program (config/program.md, "Significant points"): the recorded
path of a program file against the TCP the box played (the log of a playback
of that file), with the tolerance band, and the figures: samples, path length,
points, mm of path per point, the worst sample's distance from the played path.

usage: plot_scan.py --program P.yaml --log L.csv [--tolerance M] [--out DIR] [--name N]
                    [--touched Q.yaml --touch-log T.csv]
Writes DIR/N_path.png (top view: samples, points, played path) and
DIR/N_deviation.png (each sample's distance from the played path, the band
[0, tolerance]); prints one line of figures. With --touched (the program
after a touch-up, config/program.md "Touch-up and delete") and the log of
that session: which points differ between P and Q and by how much, whether
their other fields stayed, and how close the robot stopped to the new pose
in that session's last playback.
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


def seg_dist(x, a, b):
    ab = [b[i] - a[i] for i in range(3)]
    l2 = sum(v * v for v in ab)
    u = 0.0 if l2 == 0 else max(0.0, min(1.0, sum((x[i] - a[i]) * ab[i] for i in range(3)) / l2))
    return math.dist(x, [a[i] + u * ab[i] for i in range(3)])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--program", required=True)
    ap.add_argument("--log", required=True)
    ap.add_argument("--tolerance", type=float, default=0.002)
    ap.add_argument("--out", default=".")
    ap.add_argument("--name", default="i_scan")
    ap.add_argument("--touched")
    ap.add_argument("--touch-log")
    a = ap.parse_args()
    with open(a.program) as f:
        prog = yaml.safe_load(f)
    path = [s["tcp"] for s in prog.get("path") or []]
    pts = [p["tcp"] for p in prog.get("points") or []]
    if len(path) < 2 or not pts:
        sys.exit("plot_scan: %s: no path or no points" % a.program)
    with open(a.log) as f:
        played = [(float(r["tcp_x"]), float(r["tcp_y"]), float(r["tcp_z"]))
                  for r in csv.DictReader(f) if r["state"] == "playback"]
    if len(played) < 2:
        sys.exit("plot_scan: %s: no playback" % a.log)
    dev = [min(seg_dist(x, played[i], played[i + 1]) for i in range(len(played) - 1)) for x in path]
    length = sum(math.dist(path[i], path[i + 1]) for i in range(len(path) - 1))
    worst = max(dev)
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot([p[0] for p in path], [p[1] for p in path], ".", ms=3, label="recorded samples (%d)" % len(path))
    ax.plot([p[0] for p in played], [p[1] for p in played], "-", lw=1, label="played TCP")
    ax.plot([p[0] for p in pts], [p[1] for p in pts], "o", mfc="none", ms=7, label="points (%d)" % len(pts))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    ax.legend()
    ax.set_title("scan to program: %.3f m recorded, %d points" % (length, len(pts)))
    fig.savefig(os.path.join(a.out, a.name + "_path.png"), dpi=110)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.axhspan(0, 1e3 * a.tolerance, color="tab:green", alpha=0.15, label="tolerance band")
    ax.axhline(1e3 * (a.tolerance + 0.0005), color="tab:red", lw=0.8, ls="--", label="tolerance + 0.5 mm")
    ax.plot(range(len(dev)), [1e3 * d for d in dev], "-", label="sample to played path")
    ax.set_xlabel("recorded sample")
    ax.set_ylabel("distance (mm)")
    ax.legend(loc="upper right")
    ax.set_title("every sample within %.3f mm of the playback" % (1e3 * worst))
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, a.name + "_deviation.png"), dpi=110)
    print("scan to program: %d samples, %.3f m, %d points (%.1f mm of path per point), worst sample %.3f mm "
          "from the playback (tolerance %.1f mm)" % (len(path), length, len(pts), 1e3 * length / len(pts),
                                                      1e3 * worst, 1e3 * a.tolerance))
    if a.touched:
        touch_figures(prog, a.touched, a.touch_log)


def touch_figures(prog, touched_path, log_path):
    """One line on a touch-up: the points that changed, by how much, what stayed."""
    with open(touched_path) as f:
        after = yaml.safe_load(f)
    before, now = prog.get("points") or [], after.get("points") or []
    if len(before) != len(now):
        sys.exit("plot_scan: %s: %d points, %d before the touch-up" % (touched_path, len(now), len(before)))
    changed = [i for i in range(len(now)) if now[i] != before[i]]
    if len(changed) != 1:
        sys.exit("plot_scan: %s: %d points changed (%s), a touch-up changes one" % (touched_path, len(changed), changed))
    i = changed[0]
    kept = all(now[i].get(k) == before[i].get(k) for k in ("t", "move", "speed", "blend", "dwell"))
    moved = math.dist(now[i]["tcp"], before[i]["tcp"])
    rest = float("nan")
    if log_path:
        with open(log_path) as f:
            rows = list(csv.DictReader(f))
        runs, prev = [], "none"
        for r in rows:  # the last row of each stay in playback
            if r["state"] != "playback" and prev == "playback":
                runs.append(last)
            prev, last = r["state"], r
        if runs:
            q = [float(runs[-1]["q%d" % k]) for k in range(1, 7)]
            rest = max(abs(q[k] - now[i]["joints"][k]) for k in range(6))
    print("touch-up: point %d of %d moved %.1f mm, its t/move/speed/blend/dwell %s, the other %d points identical; "
          "the last step stopped %.2g rad from its new joints" % (i, len(now), 1e3 * moved,
                                                                  "kept" if kept else "CHANGED", len(now) - 1, rest))


if __name__ == "__main__":
    main()
