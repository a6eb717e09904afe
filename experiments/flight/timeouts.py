#!/usr/bin/python3
"""Why random-world flights did not reach their goal: one cause per flight
from its logs (docs/flight-experiments.md, "Timeouts in the random worlds").

Reads OUT/runs/<id>/{report.json,ticks.csv,plans.csv,run.json} of the
`robustness` runs (run.py) and the goal CSV each run was flown with, and
prints a markdown table cause -> seeds. Rules, first match wins:

  reached                 report.json success;
  initialisation failed   no tick in phase fly;
  dead end                mode hover (no safe pose) for >= 1/3 of the flight;
  at the goal             the true body within `near` (0.3 m) of the goal's
                          position at some tick;
  goal behind             the goal more than 90 deg off the start's view and
                          the camera's yaw within 45 deg of the direction to
                          the goal only after 1/3 of the flight, or never;
  other                   slow progress (the closest distance is printed).

Distances and angles come from the ticks' true poses (true_x, true_y,
true_z, true_yaw), the start pose from the first tick.

    /usr/bin/python3 experiments/flight/timeouts.py [-o OUT] [--variant paper] [--per-flight]
"""
import argparse
import csv
import glob
import json
import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))

CAUSES = [
    ("reached", "reached"),
    ("init", "initialisation failed"),
    ("dead_end", "dead end: hovering (no safe pose) >= 1/3 of the flight"),
    ("at_goal", "at the goal's position, never accepted (its yaw or the last centimetres)"),
    ("behind", "goal behind (> 90 deg off the start's view), faced late or never"),
    ("other", "slow progress (mode oscillation)"),
]


def read_goal(path):
    with open(path) as f:
        row = next(csv.DictReader(f))
    yaw = 2.0 * math.atan2(float(row["qz"]), float(row["qw"]))
    return (float(row["tx"]), float(row["ty"]), float(row["tz"])), yaw


def goal_path(run_dir, out_dir):
    with open(os.path.join(run_dir, "run.json")) as f:
        cmd = json.load(f)["command"]
    g = cmd[cmd.index("--goals") + 1]
    for base in (ROOT, out_dir, os.path.dirname(os.path.dirname(out_dir))):
        p = g if os.path.isabs(g) else os.path.join(base, g)
        if os.path.exists(p):
            return p
    raise FileNotFoundError("%s: goal file %s not found" % (run_dir, g))


def angle_deg(a):
    return abs(math.degrees(math.remainder(a, 2.0 * math.pi)))


def classify(run_dir, out_dir, near=0.3):
    """(cause key, details dict) of one run folder."""
    with open(os.path.join(run_dir, "report.json")) as f:
        report = json.load(f)
    with open(os.path.join(run_dir, "ticks.csv")) as f:
        ticks = list(csv.DictReader(f))
    details = dict(losses=report.get("localization_losses"))
    if report.get("success"):
        return "reached", details
    if not any(t["phase"] == "fly" for t in ticks):
        return "init", details
    (gx, gy, gz), _ = read_goal(goal_path(run_dir, out_dir))
    duration = float(ticks[-1]["time"])
    tick_s = duration / max(1, len(ticks))
    hover_s = tick_s * sum(t["mode"] == "hover" for t in ticks)
    x0, y0, yaw0 = (float(ticks[0][k]) for k in ("true_x", "true_y", "true_yaw"))
    bearing = angle_deg(math.atan2(gy - y0, gx - x0) - yaw0)
    closest = float("inf")
    faced_at = None
    for t in ticks:
        x, y, z, yaw = (float(t[k]) for k in ("true_x", "true_y", "true_z", "true_yaw"))
        closest = min(closest, math.dist((x, y, z), (gx, gy, gz)))
        if faced_at is None and angle_deg(math.atan2(gy - y, gx - x) - yaw) < 45.0:
            faced_at = float(t["time"])
    details.update(hover_s=round(hover_s), bearing_deg=round(bearing),
                   closest_m=round(closest, 2),
                   faced_at_s=None if faced_at is None else round(faced_at))
    if hover_s >= duration / 3.0:
        return "dead_end", details
    if closest <= near:
        return "at_goal", details
    if bearing > 90.0 and (faced_at is None or faced_at > duration / 3.0):
        return "behind", details
    return "other", details


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-o", "--out", default=os.path.join(ROOT, "notebooks-data/flight"))
    ap.add_argument("--experiment", default="robustness")
    ap.add_argument("--variant", default="paper")
    ap.add_argument("--near", type=float, default=0.3, help="'at the goal' distance (m)")
    ap.add_argument("--per-flight", action="store_true", help="also one line per flight")
    args = ap.parse_args()
    out_dir = os.path.abspath(args.out)
    pattern = os.path.join(out_dir, "runs", "%s__%s__*" % (args.experiment, args.variant))
    dirs = sorted(d for d in glob.glob(pattern) if not d.endswith(".tmp"))
    if not dirs:
        raise SystemExit("timeouts.py: no run folder matches %s" % pattern)
    seeds = {k: [] for k, _ in CAUSES}
    rows = []
    for d in dirs:
        with open(os.path.join(d, "run.json")) as f:
            seed = json.load(f)["seed"]
        cause, details = classify(d, out_dir, args.near)
        seeds[cause].append(seed)
        rows.append((seed, cause, details))
    print("| cause | flights | seeds |\n|---|---|---|")
    for key, text in CAUSES:
        print("| %s | %d | %s |" % (text, len(seeds[key]), ", ".join(map(str, seeds[key]))))
    if args.per_flight:
        for seed, cause, details in rows:
            print(seed, cause, " ".join("%s=%s" % kv for kv in details.items()))


if __name__ == "__main__":
    main()
