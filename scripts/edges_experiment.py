#!/usr/bin/env python3
"""Experiment (h), the edges of guiding (board/robot.md "Edges").

  edges_experiment.py config CELL.yaml MODES.yaml OUT.yaml
      writes the configuration of the pushes: CELL.yaml without its walls
      (the edges, not the walls, are what the arm meets) and with the guidance
      block of MODES.yaml (config/h_edges_modes.yaml: `free`, then j1..j6 in
      joint space with one joint free each).

  edges_experiment.py report --logs DIR --out DIR [--config OUT.yaml]
      reads DIR/h_*.csv (one `wtp sim` run of config/scenarios/h_*.yaml each) and
      prints one table row per push: the edge met and when, the speed of P 1 s
      after meeting it (rest), the peak joint acceleration over its limit, the
      distance P was pulled back in the 2 s after the pull began, any fault
      (speeds and distances in the metric of L = 0.1 m: a turn of 1 rad counts
      as 0.1 m, so the twists of the wrist and of J4..J6 are measured too);
      then draws the resisting force against the depth into the zone (every push)
      and P's distance from its start against time. Exit 1 when a push misses a
      target: no fault, at rest (< 5 mm/s) within 1 s of meeting the edge, joint
      accelerations within their limits, pulled back at least 40 mm in 2 s.
"""
import argparse
import csv
import glob
import math
import os
import sys

# The push holds to T_PULL, the pull back lasts 2 s from there (config/scenarios/h_*.yaml).
T_PULL = 3.7
REST_AFTER_S = 1.0
REST_MPS = 0.005
PULL_M = 0.04
# A rotation of 1 rad counts as L = 0.1 m (board/robot.md "Edges": the metric of the edges).
L_M = 0.1
# Joint acceleration limits of the Smart SiX, rad/s^2 (board/robot.md).
DDQ_MAX = [20.0, 20.0, 20.0, 35.0, 45.0, 45.0]

def drop_block(lines, head):
    """The lines without the top-level block that starts with `head` (up to the next top-level key)."""
    out, skipping = [], False
    for line in lines:
        top = line[:1] not in (" ", "#", "\n", "") and not line.startswith("  ")
        if top:
            skipping = line.startswith(head)
        if not skipping:
            out.append(line)
    return out


def write_config(cell, modes, out):
    with open(cell) as f:
        lines = f.readlines()
    with open(modes) as f:
        guidance = f.read()
    lines = drop_block(drop_block(lines, "walls:"), "guidance:")
    text = "".join(lines).rstrip("\n") + "\n\n" + guidance
    tmp = out + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, out)
    print(f"  {out}: {cell} without its walls, the guidance modes of {modes}")


def read_log(path):
    with open(path, newline="") as f:
        r = csv.DictReader(f)
        return [row for row in r]


def angle(a, b):
    """The angle (rad) between two unit quaternions (w, x, y, z)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    # b a^-1: its vector part's norm and its scalar part give the angle without acos's loss near 0.
    w = bw * aw + bx * ax + by * ay + bz * az
    x = -bw * ax + bx * aw - by * az + bz * ay
    y = -bw * ay + by * aw - bz * ax + bx * az
    z = -bw * az + bz * aw - bx * ay + by * ax
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


def analyse(rows, name):
    want = name.split("_")[0]  # reach, shoulder, wrist, joint1..joint6
    t = [float(r["t"]) for r in rows]
    P = [(float(r["p_x"]), float(r["p_y"]), float(r["p_z"])) for r in rows]
    Q = [(float(r["q_w"]), float(r["q_x"]), float(r["q_y"]), float(r["q_z"])) for r in rows]
    dq = [[float(r[f"dq{i}"]) for i in range(1, 7)] for r in rows]
    faults = sorted({r["fault"] for r in rows if r["fault"] not in ("none", "")})
    t_meet = next((t[i] for i, r in enumerate(rows) if r["edge"] == want), None)
    acc = 0.0
    for i in range(1, len(rows)):
        if rows[i]["state"] != "guiding" or rows[i - 1]["state"] != "guiding":
            continue
        h = t[i] - t[i - 1]
        if h <= 0:
            continue
        acc = max(acc, max(abs(dq[i][k] - dq[i - 1][k]) / h / DDQ_MAX[k] for k in range(6)))

    def at(ts):
        return min(range(len(t)), key=lambda i: abs(t[i] - ts))

    def moved(i, j):  # P's displacement in the metric of L: a turn of 1 rad counts as L metres
        return math.hypot(math.dist(P[i], P[j]), L_M * angle(Q[i], Q[j]))

    def speed(i):
        j = max(i - 5, 0)
        return moved(i, j) / max(t[i] - t[j], 1e-9)

    rest = None
    if t_meet is not None:
        i0, i1 = at(min(t_meet + REST_AFTER_S, T_PULL)), at(T_PULL)
        rest = max(speed(i) for i in range(i0, i1 + 1))
    pulled = moved(at(T_PULL + 2.0), at(T_PULL))
    # The zone's force against its depth while the push holds (the log's edge_depth, edge_force).
    curve = [(float(r["edge_depth"]), float(r["edge_force"])) for r in rows
             if r["edge"] == want and float(r["t"]) <= T_PULL]
    ok = not faults and t_meet is not None and rest is not None and rest < REST_MPS and acc <= 1.0 + 1e-6 \
        and pulled >= PULL_M
    return dict(name=name, edge=want, t_meet=t_meet, rest=rest, acc=acc, pulled=pulled, faults=faults, ok=ok,
                curve=curve, t=t, P=P)


def stiffness_of(config):
    """safety.edges.stiffness of the configuration (N/m), its default 2000 without one."""
    if not config:
        return 2000.0
    import yaml
    with open(config) as f:
        c = yaml.safe_load(f) or {}
    return float(((c.get("safety") or {}).get("edges") or {}).get("stiffness", 2000.0))


def save(fig, ax, path):
    """A plot's legend, grid and layout, written to path."""
    ax.legend(fontsize=6, ncol=2)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def plot(results, out, stiffness):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("  (no matplotlib: plots left out)")
        return
    fig, ax = plt.subplots(figsize=(7, 4.5))
    dmax = 0.0
    for r in results:
        if r["curve"]:
            d, f = zip(*r["curve"])
            line = ax.plot([1e3 * x for x in d], f, ".", ms=2, label=r["name"])
            ax.plot([1e3 * d[-1]], [f[-1]], "o", ms=6, mfc="none", color=line[0].get_color())
            dmax = max(dmax, max(d))
    # The zone's spring: where every push comes to rest (circles), the damper's share gone.
    ax.plot([0, 1e3 * dmax], [0, stiffness * dmax], "k--", lw=1, label=f"K depth, K = {stiffness:g} N/m")
    ax.set_xlabel("depth into the edge zone (mm, metric of L = 0.1 m)")
    ax.set_ylabel("resisting force (N)")
    ax.set_title("(h) edges: resisting force against depth (spring + damper; o = at rest)")
    save(fig, ax, os.path.join(out, "h_edge_force.png"))
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for r in results:
        p0 = r["P"][0]
        ax.plot(r["t"], [1e3 * math.dist(p, p0) for p in r["P"]], lw=1, label=r["name"])
    ax.axvline(T_PULL, color="k", lw=0.5)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("distance of P from its start (mm)")
    ax.set_title("(h) edges: push to the edge, rest, pull back from 3.7 s")
    save(fig, ax, os.path.join(out, "h_edge_paths.png"))
    print(f"  {out}/h_edge_force.png, {out}/h_edge_paths.png")


def report(logs, out, config):
    paths = sorted(glob.glob(os.path.join(logs, "h_*.csv")))
    if not paths:
        print(f"edges_experiment.py: no h_*.csv in {logs}", file=sys.stderr)
        return 2
    results = [analyse(read_log(p), os.path.basename(p)[2:-4]) for p in paths]
    print(f"{'push':<16} {'edge':<9} {'met at':>7} {'rest':>10} {'accel':>6} {'pulled back':>12}  faults")
    for r in results:
        met = f"{r['t_meet']:.2f} s" if r["t_meet"] is not None else "never"
        rest = f"{1e3 * r['rest']:.2f} mm/s" if r["rest"] is not None else "-"
        print(f"{r['name']:<16} {r['edge']:<9} {met:>7} {rest:>10} {r['acc']:>6.2f} {1e3 * r['pulled']:>9.1f} mm  "
              f"{','.join(r['faults']) or 'none'}{'' if r['ok'] else '   MISSED'}")
    bad = [r["name"] for r in results if not r["ok"]]
    print(f"  {len(results) - len(bad)} of {len(results)} pushes meet every target"
          f" (no fault, rest < 5 mm/s 1 s after the edge, accel <= 1, pulled back >= 40 mm in 2 s)")
    plot(results, out, stiffness_of(config))
    return 1 if bad else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("config")
    c.add_argument("cell")
    c.add_argument("modes")
    c.add_argument("out")
    r = sub.add_parser("report")
    r.add_argument("--logs", required=True)
    r.add_argument("--out", required=True)
    r.add_argument("--config", help="the configuration of the runs (its safety.edges.stiffness is drawn)")
    a = ap.parse_args()
    if a.cmd == "config":
        write_config(a.cell, a.modes, a.out)
        return 0
    return report(a.logs, a.out, a.config)


if __name__ == "__main__":
    sys.exit(main())
