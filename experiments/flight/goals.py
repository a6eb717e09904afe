#!/usr/bin/python3
"""Goal poses for seeded random worlds (experiments/flight, `goals: auto`).

The goal is a deterministic function of the world's geometry, read from
`amloc sim world --world random --seed N --surfaces --json`:

  candidates  centres on a 0.25 m grid over the room's floor plan, at the
              start height (1.2 m);
  kept        if every wall and obstacle rectangle is at least `clearance`
              (0.9 m) away (point-to-rectangle distance; floor and ceiling
              are not counted: the height is fixed), the straight distance
              from the start is at most `max_distance` (4 m), and the point
              is reachable from the start: connected to the start's cell
              through grid cells (4-neighbours) at least `passage` (0.4 m:
              the vehicle's 0.3 m ball, amloc fly's 0.05 m collision margin
              and 0.05 m) from every wall and obstacle rectangle, at the
              start height. A goal behind a wall or a closed ring of
              obstacles, in a pocket whose way out is narrower than the
              vehicle, or inside a large obstacle (its middle can be far
              from all of its faces, but a path in must cross one) is not
              kept. The 100 goals of the session-4 robustness batch all
              pass this check (none changed when it was added);
  chosen      the farthest kept candidate from the start (ties: the grid
              order, x then y ascending); yaw = the direction from the start
              to the goal. With --min-view-landmarks N (default 0: off, the
              experiments' goals), the farthest kept candidate whose view
              holds at least N of the world's landmarks (goal_views.py's
              count; docs/flight-experiments.md, "Session 14").

    /usr/bin/python3 experiments/flight/goals.py --seed 3 [-o goals.csv] [--amloc build/bin/amloc]
"""
import argparse
import json
import math
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))


def rect_distance(p, origin, eu, ev):
    """Distances of the points p (N x 3) to the rectangle origin + a eu + b ev,
    (a, b) in [0, 1]^2."""
    d = np.atleast_2d(p) - origin
    uu, vv = eu @ eu, ev @ ev
    a = np.clip((d @ eu) / uu, 0.0, 1.0) if uu > 0 else np.zeros(len(d))
    b = np.clip((d @ ev) / vv, 0.0, 1.0) if vv > 0 else np.zeros(len(d))
    return np.linalg.norm(d - a[:, None] * eu - b[:, None] * ev, axis=1)


def reachable(free, start_index):
    """Cells of the boolean grid `free` (nx x ny) connected to start_index
    through free 4-neighbours (a flood fill); all False if the start cell is
    not free."""
    seen = np.zeros_like(free, bool)
    if not free[start_index]:
        return seen
    seen[start_index] = True
    queue = [start_index]
    while queue:
        i, j = queue.pop()
        for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
            if 0 <= a < free.shape[0] and 0 <= b < free.shape[1] and free[a, b] and \
                    not seen[a, b]:
                seen[a, b] = True
                queue.append((a, b))
    return seen


def world_geometry(amloc, world, seed):
    out = subprocess.run([amloc, "sim", "world", "--world", world, "--seed", str(seed),
                          "--surfaces", "--json"], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def choose_goal(geometry, clearance=0.9, max_distance=4.0, step=0.25, passage=0.4, accept=None):
    """The goal (position, yaw, distance) of the module's rule, or None. With
    `accept` (a function of (position, yaw) -> bool), the farthest kept
    candidate that it accepts (same tie order), or None if it accepts none."""
    start = np.array(geometry["start_position"], float)
    lo = np.array(geometry["bounds_min"], float)
    hi = np.array(geometry["bounds_max"], float)
    rects = []
    for s in geometry["surfaces"]:
        name = s["name"]
        if name.endswith("/floor") or name.endswith("/ceiling"):
            continue
        rects.append((np.array(s["origin"], float), np.array(s["edge_u"], float),
                      np.array(s["edge_v"], float)))
    xs = np.arange(math.ceil(lo[0] / step) * step, hi[0] + 1e-9, step)
    ys = np.arange(math.ceil(lo[1] / step) * step, hi[1] + 1e-9, step)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")  # x slowest: the grid order
    pts = np.c_[gx.ravel(), gy.ravel(), np.full(gx.size, start[2])]
    dist = np.linalg.norm(pts - start, axis=1)
    wall = np.full(len(pts), np.inf)
    for r in rects:
        wall = np.minimum(wall, rect_distance(pts, *r))
    # The start's cell: the grid point nearest to the start.
    start_index = np.unravel_index(
        int(np.argmin(np.linalg.norm(pts[:, :2] - start[:2], axis=1))), gx.shape)
    connected = reachable((wall >= passage).reshape(gx.shape), start_index).ravel()
    keep = (dist <= max_distance) & (wall >= clearance) & connected
    if not keep.any():
        return None
    idx = np.flatnonzero(keep)
    # Farthest first; a stable sort keeps the grid order among equal distances.
    for i in idx[np.argsort(-dist[idx], kind="stable")]:
        p = pts[i]
        yaw = math.atan2(p[1] - start[1], p[0] - start[0])
        if accept is None or accept(p, yaw):
            return p, yaw, float(dist[i])
    return None


def goal_csv(p, yaw):
    return ("id,tx,ty,tz,qw,qx,qy,qz\n1,%.6f,%.6f,%.6f,%.17g,0,0,%.17g\n" %
            (p[0], p[1], p[2], math.cos(yaw / 2), math.sin(yaw / 2)))


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--world", default="random")
    ap.add_argument("--amloc", default=os.path.join(ROOT, "build/bin/amloc"))
    ap.add_argument("--clearance", type=float, default=0.9)
    ap.add_argument("--max-distance", type=float, default=4.0)
    ap.add_argument("--passage", type=float, default=0.4,
                    help="least clearance (m) of the cells a goal must be connected through")
    ap.add_argument("--min-view-landmarks", type=int, default=0,
                    help="only goals whose view holds at least this many of the world's "
                    "landmarks (goal_views.py's count; 0: any, the experiments' goals)")
    ap.add_argument("-o", "--output", help="goal CSV (default: stdout)")
    args = ap.parse_args()
    if args.min_view_landmarks < 0:
        sys.exit("goals.py: --min-view-landmarks must be >= 0")
    accept = None
    if args.min_view_landmarks > 0:
        import goal_views  # noqa: E402 (the same directory)
        accept = lambda p, yaw: goal_views.view_counts(  # noqa: E731
            args.amloc, args.world, args.seed, p[0], p[1], p[2], yaw)[2] >= args.min_view_landmarks
    g = choose_goal(world_geometry(args.amloc, args.world, args.seed), args.clearance,
                    args.max_distance, passage=args.passage, accept=accept)
    if g is None:
        sys.exit("goals.py: no free goal in world %s seed %d%s" % (
            args.world, args.seed, " with %d landmarks in view" % args.min_view_landmarks
            if args.min_view_landmarks else ""))
    text = goal_csv(g[0], g[1])
    if args.output:
        with open(args.output + ".tmp", "w") as f:
            f.write(text)
        os.replace(args.output + ".tmp", args.output)
    else:
        sys.stdout.write(text)
    print("goal (%.2f, %.2f, %.2f) yaw %.1f deg, %.2f m from the start" %
          (g[0][0], g[0][1], g[0][2], math.degrees(g[1]), g[2]), file=sys.stderr)


if __name__ == "__main__":
    main()
