#!/usr/bin/python3
"""Summary table of the experiment logs written by scripts/run-experiments.sh.

For each log: max TCP speed (and flange, |v_P|), max penetration, the steady
penetration against F/K while the operator leans on a wall, the error of the
real-time filters against the exact nonlinear model, points taught and the
largest playback miss (distance from each taught TCP to the nearest TCP of
the playback's references).
"""
import argparse
import csv
import math
import os
import sys

try:
    import yaml
except ImportError:
    yaml = None


def read(path):
    with open(path, newline="") as f:
        rd = csv.DictReader(f)
        return [r for r in rd]


def fl(r, k):
    return float(r[k])


def steady_penetration(rows, walls):
    """Mean penetration over rows where the TCP is in contact and nearly at rest
    normal to the wall; returned with the F/K expected from the operator force."""
    best = None
    for w in walls:
        n = [float(x) for x in w["normal"]]
        nn = math.sqrt(sum(x * x for x in n))
        n = [x / nn for x in n]
        K = float(w["stiffness"])
        vals, fk = [], []
        for r in rows:
            mu = fl(r, "wall_mu")
            if mu <= 1e-4 or r["state"] != "guiding":
                continue
            pen = sum((float(w["point"][i]) - fl(r, "tcp_" + "xyz"[i])) * n[i] for i in range(3))
            if pen <= 1e-4:
                continue
            vn = sum(fl(r, "tcp_v" + "xyz"[i]) * n[i] for i in range(3)) if "tcp_vx" in r else 0.0
            if abs(vn) > 1e-3:
                continue
            f_into = -sum(fl(r, "fh_" + "xyz"[i]) * n[i] for i in range(3))
            if f_into <= 1.0:
                continue
            vals.append(pen)
            fk.append(f_into / K)
        if vals:
            m = sum(vals) / len(vals)
            e = sum(fk) / len(fk)
            if best is None or len(vals) > best[2]:
                best = (m, e, len(vals))
    return best


def main(argv):
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", default="build/run")
    ap.add_argument("--config", default="config/cell.yaml")
    a = ap.parse_args(argv)
    cfg = {}
    if yaml and os.path.exists(a.config):
        with open(a.config) as f:
            cfg = yaml.safe_load(f) or {}
    walls = cfg.get("walls") or []
    names = ["a_free_motion", "b_walls", "c_speed_limit", "d_teach", "d_play"]
    print("%-15s %9s %9s %9s %9s %14s %10s %7s %9s" % ("scenario", "tcp_max", "fl_max", "vP_max", "mu_max",
                                                      "mu_steady/F/K", "lin-nl", "points", "miss"))
    print("%-15s %9s %9s %9s %9s %14s %10s %7s %9s" % ("", "(mm/s)", "(mm/s)", "(mm/s)", "(mm)", "(mm)", "(mm)", "", "(mm)"))
    program_tcps = []
    prog = os.path.join(a.dir, "program.yaml")
    if yaml and os.path.exists(prog):
        with open(prog) as f:
            p = yaml.safe_load(f) or {}
        program_tcps = [pt["tcp"] for pt in (p.get("points") or [])]
    for n in names:
        path = os.path.join(a.dir, n + ".csv")
        if not os.path.exists(path):
            print("%-15s (no log)" % n)
            continue
        rows = read(path)
        if not rows:
            print("%-15s (empty log)" % n)
            continue
        tcp = max(fl(r, "tcp_speed") for r in rows)
        flg = max(fl(r, "flange_speed") for r in rows)
        vp = max(math.sqrt(sum(fl(r, "v_" + k) ** 2 for k in "xyz")) for r in rows)
        mu = max(fl(r, "wall_mu") for r in rows)
        st = steady_penetration(rows, walls) if n == "b_walls" else None
        sts = "%.2f/%.2f" % (1000 * st[0], 1000 * st[1]) if st else "-"
        lin = max(fl(r, "exact_err") for r in rows) if "exact_err" in rows[0] else float("nan")
        pts = max(int(r["points"]) for r in rows) if "points" in rows[0] else 0
        miss = "-"
        if n == "d_play" and program_tcps:
            worst = 0.0
            for t in program_tcps:
                d = min(math.sqrt(sum((fl(r, "tcp_" + "xyz"[i]) - t[i]) ** 2 for i in range(3))) for r in rows
                        if r["state"] == "playback") if any(r["state"] == "playback" for r in rows) else float("inf")
                worst = max(worst, d)
            miss = "%.3f" % (1000 * worst)
        print("%-15s %9.1f %9.1f %9.1f %9.2f %14s %10.4f %7d %9s" % (n, 1000 * tcp, 1000 * flg, 1000 * vp, 1000 * mu,
                                                                    sts, 1000 * lin, pts, miss))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
