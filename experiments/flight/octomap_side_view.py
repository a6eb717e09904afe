#!/usr/bin/python3
"""Side view (x-z) of the final OctoMaps of two flights, side by side.

A column cell is drawn free where every OctoMap cell across the goal ball's
width (y in [-0.4, 0.4] m around the first goal's y) is free, occupied where
one is occupied, unknown otherwise; the true trajectory and the first goal's
ball (radius 0.35 m) on top. The world's surfaces that cross that y band
are outlined (their x-z extent). Needs the Python module (build/python).

    /usr/bin/python3 experiments/flight/octomap_side_view.py RUN_A RUN_B -o side.png \
        [--labels "without" "with"]

RUN_A, RUN_B: `amloc fly -o` directories (map.amap, octomap.bt, ticks.csv,
report.json, scene.json).
"""
import argparse
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "build", "python"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs=2, help="two amloc fly output directories")
    ap.add_argument("-o", "--output", required=True, help="PNG to write")
    ap.add_argument("--labels", nargs=2, default=None, help="panel titles")
    ap.add_argument("--resolution", type=float, default=0.1, help="cell size of the OctoMaps (m)")
    a = ap.parse_args()

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch
    import amloc

    labels = a.labels or [os.path.basename(os.path.normpath(r)) for r in a.runs]
    scenes = []
    for r in a.runs:
        for f in ("map.amap", "octomap.bt", "ticks.csv", "report.json", "scene.json"):
            if not os.path.exists(os.path.join(r, f)):
                sys.exit(f"error: {r}: no {f} (an amloc fly output directory?)")
        scenes.append(json.load(open(os.path.join(r, "scene.json"))))
    corners = np.concatenate([np.array(s["corners"]) for s in scenes[0]["surfaces"]])
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    goal = scenes[0]["goals"][0]["position"] if scenes[0]["goals"] else [0.0, 0.0, 1.2]
    res = a.resolution
    xs = np.arange(np.floor(lo[0] / res), np.ceil(hi[0] / res)) * res + res / 2
    zs = np.arange(np.floor(lo[2] / res), np.ceil(hi[2] / res)) * res + res / 2
    ys = goal[1] + np.arange(-0.35, 0.4, res)
    X, Z = np.meshgrid(xs, zs)
    fig, axes = plt.subplots(2, 1, figsize=(10, 8.2), sharex=True)
    for ax, run, label, scene in zip(axes, a.runs, labels, scenes):
        m = amloc.read_map(os.path.join(run, "map.amap"))
        pl = amloc.Planner(m, octomap=os.path.join(run, "octomap.bt"), radius=0.0)
        ps = [pl.collision(np.stack([X.ravel(), np.full(X.size, y), Z.ravel()], 1)).reshape(X.shape)
              for y in ys]
        occupied = np.any([p > 0.5 for p in ps], axis=0)
        unknown = np.any([p == 0.5 for p in ps], axis=0)
        cls = np.where(occupied, 2, np.where(unknown, 1, 0))
        ax.imshow(cls, origin="lower", extent=[xs[0] - res / 2, xs[-1] + res / 2, zs[0] - res / 2,
                                               zs[-1] + res / 2],
                  cmap=ListedColormap(["#bfe3bf", "#d9d9d9", "#404040"]), vmin=0, vmax=2,
                  interpolation="nearest")
        for s in scene["surfaces"]:
            c = np.array(s["corners"])
            if c[:, 1].min() > goal[1] + 0.4 or c[:, 1].max() < goal[1] - 0.4:
                continue
            x0, x1, z0, z1 = c[:, 0].min(), c[:, 0].max(), c[:, 2].min(), c[:, 2].max()
            ax.plot([x0, x1, x1, x0, x0], [z0, z0, z1, z1, z0], color="#8b4513", lw=0.8)
        report = json.load(open(os.path.join(run, "report.json")))
        ticks = np.genfromtxt(os.path.join(run, "ticks.csv"), delimiter=",", names=True,
                              dtype=None, encoding=None)
        ax.plot(ticks["true_x"], ticks["true_z"], color="#1f4e9c", lw=1)
        ax.add_patch(plt.Circle((goal[0], goal[2]), 0.35, fill=False, color="red", lw=1.5))
        outcome = ("every goal reached at %.1f s" % report["goal_times_s"][-1] if report["success"]
                   else "%d of %d goals in %.0f s" % (report["goals_reached"], report["goals_total"],
                                                       report["duration_s"]))
        ax.set_title(f"{label}: {outcome}, {report['map_keyframes']} keyframes, "
                     f"{report['map_points']} points")
        ax.set_ylabel("z (m)")
        ax.set_aspect("equal")
        ax.set_xlim(xs[0] - res / 2, xs[-1] + res / 2)
        ax.set_ylim(zs[0] - res / 2, zs[-1] + res / 2)
    axes[1].set_xlabel("x (m)")
    axes[0].legend(handles=[Patch(color="#bfe3bf", label="free"),
                            Patch(color="#d9d9d9", label="unknown"),
                            Patch(color="#404040", label="occupied"),
                            plt.Line2D([], [], color="#8b4513", label="world surfaces"),
                            plt.Line2D([], [], color="#1f4e9c", label="true trajectory"),
                            plt.Line2D([], [], color="red", label="first goal's ball")],
                   loc="upper left", fontsize=8)
    fig.suptitle(f"{scenes[0]['name']}: the final OctoMaps from the side (free where every cell "
                 f"over y in\n[{goal[1] - 0.4:.1f}, {goal[1] + 0.4:.1f}] m, the goal ball's width, "
                 "is free); the trajectory ends with the landing")
    fig.tight_layout()
    tmp = a.output + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, a.output)
    print("wrote", a.output)


if __name__ == "__main__":
    main()
