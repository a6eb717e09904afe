#!/usr/bin/python3
"""How much of the world the goal pose of each random-world flight can see
(experiments/flight, `goals: auto`; docs/flight-experiments.md, "Session 14").

For every goal file OUT/goals/<world>-<seed>.csv (run.py writes them, one
goal per file), asks the simulator for the world's landmarks in the forward
camera's view at the goal's body pose:

    amloc sim features --world <world> --seed <seed> --body x,y,z,yaw_deg \
        --no-recognition --json

(the camera 0.2 m ahead of the body, as on the flying vehicle; in the
image, in front of the camera, not occluded; the recognition model
is off, so this is what any map could hold there, not what one flight's
SLAM detects). A goal whose view holds few landmarks cannot be localised at
whatever the planner does: the paper's goal striving needs Q >= q_min at the
goal pose, and Q is built from the map points in that view.

Writes OUT/goal_views.csv (world, seed, goal_x, goal_y, goal_z, goal_yaw_deg,
in_image, occluded, in_view), sorted by world and seed, through a temporary
file. collect.py then adds the table "success by landmarks in the goal's
view" to the robustness section of summary.md.

    /usr/bin/python3 experiments/flight/goal_views.py [-o notebooks-data/flight] [--amloc build/bin/amloc]
        [--world FILE.yaml]   # one world for every goal file (default: the file name's)
"""
import argparse
import csv
import glob
import json
import math
import os
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))

COLUMNS = ["world", "seed", "goal_x", "goal_y", "goal_z", "goal_yaw_deg", "in_image",
           "occluded", "in_view"]


def read_goal(path):
    """(x, y, z, yaw in rad) of the single goal of a goal CSV
    (id,tx,ty,tz,qw,qx,qy,qz; the body's yaw from the quaternion about z)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if len(rows) != 1:
        raise ValueError("%s: expected one goal, found %d" % (path, len(rows)))
    r = rows[0]
    try:
        x, y, z = float(r["tx"]), float(r["ty"]), float(r["tz"])
        qw, qz = float(r["qw"]), float(r["qz"])
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError("%s: record 1: bad pose field (%s)" % (path, e))
    if not all(math.isfinite(v) for v in (x, y, z, qw, qz)):
        raise ValueError("%s: record 1: pose field not finite" % path)
    return x, y, z, 2.0 * math.atan2(qz, qw)


def view_counts(amloc, world, seed, x, y, z, yaw):
    """The simulator's landmark counts at the body pose: (in_image, occluded,
    in_view)."""
    out = subprocess.run([amloc, "sim", "features", "--world", world, "--seed", str(seed),
                          "--body", "%.6f,%.6f,%.6f,%.6f" % (x, y, z, math.degrees(yaw)),
                          "--no-recognition", "--json"],
                         check=True, capture_output=True, text=True)
    pose = json.loads(out.stdout)["poses"][0]
    return pose["in_image"], pose["occluded"], pose["detected"]


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-o", "--out", default=os.path.join(ROOT, "notebooks-data", "flight"),
                    help="the runner's output folder (its goals/ are read)")
    ap.add_argument("--amloc", default=os.path.join(ROOT, "build", "bin", "amloc"))
    ap.add_argument("--world", help="the world of every goal file (a built-in name or a world "
                    "YAML) instead of the <world> of its name")
    args = ap.parse_args()
    files = sorted(glob.glob(os.path.join(args.out, "goals", "*.csv")))
    rows = []
    for path in files:
        m = re.fullmatch(r"(.+)-(\d+)\.csv", os.path.basename(path))
        if not m:
            continue
        world, seed = args.world or m.group(1), int(m.group(2))
        try:
            x, y, z, yaw = read_goal(path)
        except ValueError as e:
            sys.exit("goal_views.py: %s" % e)
        in_image, occluded, in_view = view_counts(args.amloc, world, seed, x, y, z, yaw)
        rows.append(dict(world=world, seed=seed, goal_x=x, goal_y=y, goal_z=z,
                         goal_yaw_deg=round(math.degrees(yaw), 6), in_image=in_image,
                         occluded=occluded, in_view=in_view))
    if not rows:
        sys.exit("goal_views.py: no goal files <world>-<seed>.csv in %s" %
                 os.path.join(args.out, "goals"))
    rows.sort(key=lambda r: (r["world"], r["seed"]))
    target = os.path.join(args.out, "goal_views.csv")
    with open(target + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    os.replace(target + ".tmp", target)
    print("goal_views.py: %d goals -> %s" % (len(rows), target), file=sys.stderr)


if __name__ == "__main__":
    main()
