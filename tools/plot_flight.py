#!/usr/bin/python3
"""Plots of one `amloc fly` output directory (run with /usr/bin/python3).

  /usr/bin/python3 tools/plot_flight.py DIR

Reads DIR/ticks.csv, DIR/scene.json, DIR/map_points.csv (if any) and
DIR/keyframes.csv (if any); writes
  DIR/top_view.png  trajectory (true and estimated) over the map points and
                    the world's surfaces seen from above, goals marked
  DIR/modes.png     the mode and the tracking state over time
  DIR/quality.png   localization quality, likelihood and collision
                    probability of the current pose over time, with the
                    planner's thresholds q_min = 0.35 and c_max = 0.4
Each PNG is written to a temporary name and renamed.
"""
import csv
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

MODES = ["takeoff", "settle", "init", "goal", "explore", "improve", "avoid", "recover",
         "hover", "hold", "paused", "takeover", "land"]
COLOURS = {"takeoff": "#999999", "settle": "#bbbbbb", "init": "#8c564b", "goal": "#2ca02c",
           "explore": "#1f77b4", "improve": "#ff7f0e", "avoid": "#d62728",
           "recover": "#9467bd", "hover": "#7f7f7f", "hold": "#e377c2", "paused": "#17becf",
           "takeover": "#bcbd22", "land": "#000000"}


def read_csv(path):
    if not os.path.exists(path):
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def num(row, key):
    v = row.get(key, "")
    try:
        return float(v) if v not in ("", "nan") else math.nan
    except ValueError:
        return math.nan


def save(fig, path):
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, path)


def top_view(d, ticks, scene, points, keyframes):
    fig, ax = plt.subplots(figsize=(8, 6.5))
    for s in scene.get("surfaces", []):
        c = s["corners"]
        zs = [p[2] for p in c]
        if max(zs) - min(zs) < 1e-6:
            continue  # horizontal (floor, ceiling, box tops): not a wall from above
        xs = [p[0] for p in c] + [c[0][0]]
        ys = [p[1] for p in c] + [c[0][1]]
        ax.plot(xs, ys, color="#444444", lw=1.5)
    if points:
        ax.scatter([num(p, "x") for p in points], [num(p, "y") for p in points], s=3,
                   color="#1f77b4", alpha=0.5, label="map points (%d)" % len(points))
    tx = [num(t, "true_x") for t in ticks]
    ty = [num(t, "true_y") for t in ticks]
    if any(not math.isnan(v) for v in tx):
        ax.plot(tx, ty, color="black", lw=1.2, label="true trajectory")
    ex = [num(t, "est_x") if t["has_estimate"] == "1" else math.nan for t in ticks]
    ey = [num(t, "est_y") if t["has_estimate"] == "1" else math.nan for t in ticks]
    ax.plot(ex, ey, color="#d62728", lw=1.0, ls="--", label="estimate")
    if keyframes:
        ax.scatter([num(k, "x") for k in keyframes], [num(k, "y") for k in keyframes], s=14,
                   marker="s", color="#ff7f0e", label="keyframes (%d)" % len(keyframes))
    for g in scene.get("goals", []):
        x, y = g["position"][0], g["position"][1]
        ax.plot([x], [y], marker="*", ms=14, color="#2ca02c")
        ax.arrow(x, y, 0.3 * math.cos(g["yaw"]), 0.3 * math.sin(g["yaw"]), width=0.01,
                 color="#2ca02c")
        ax.annotate(str(g["id"]), (x, y), textcoords="offset points", xytext=(6, 6))
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("top view: %s" % scene.get("name", "flight"))
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=8, ncol=4)
    ax.grid(alpha=0.3)
    save(fig, os.path.join(d, "top_view.png"))


def modes(d, ticks):
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(10, 4.5), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    t = [num(r, "time") for r in ticks]
    present = [m for m in MODES if any(r["mode"] == m for r in ticks)]
    present += sorted({r["mode"] for r in ticks} - set(present))
    idx = {m: i for i, m in enumerate(present)}
    # Horizontal bars per mode interval.
    start = 0
    for i in range(1, len(ticks) + 1):
        if i == len(ticks) or ticks[i]["mode"] != ticks[start]["mode"]:
            m = ticks[start]["mode"]
            t1 = t[i] if i < len(ticks) else t[-1]
            ax.barh(idx[m], t1 - t[start], left=t[start], height=0.6,
                    color=COLOURS.get(m, "#333333"))
            start = i
    ax.set_yticks(range(len(present)))
    ax.set_yticklabels(present)
    ax.set_title("mode timeline")
    states = ["not_initialised", "lost", "poor", "good"]
    ax2.step(t, [states.index(r["tracking"]) if r["tracking"] in states else 0 for r in ticks],
             where="post", color="black", lw=1)
    ax2.set_yticks(range(len(states)))
    ax2.set_yticklabels(states, fontsize=7)
    ax2.set_xlabel("time (s)")
    save(fig, os.path.join(d, "modes.png"))


def quality(d, ticks):
    fig, ax = plt.subplots(figsize=(10, 4))
    t = [num(r, "time") for r in ticks]

    def series(key):
        return [num(r, key) if num(r, key) >= 0 else math.nan for r in ticks]

    ax.plot(t, series("quality"), label="quality Q", color="#2ca02c")
    ax.plot(t, series("collision"), label="collision C", color="#d62728", alpha=0.7)
    ax.axhline(0.35, color="#2ca02c", ls=":", lw=1, label="q_min 0.35")
    ax.axhline(0.4, color="#d62728", ls=":", lw=1, label="c_max 0.4")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("Q, C")
    # The point generation likelihood is an expected count, not in [0, 1].
    ax2 = ax.twinx()
    ax2.plot(t, series("likelihood"), label="likelihood L (right axis)", color="#1f77b4",
             alpha=0.6)
    ax2.set_ylabel("L")
    ax2.set_ylim(bottom=0)
    ax.set_title("current pose: quality, collision probability, likelihood")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper center", bbox_to_anchor=(0.5, -0.15), fontsize=8,
              ncol=5)
    ax.grid(alpha=0.3)
    save(fig, os.path.join(d, "quality.png"))


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: plot_flight.py DIR")
    d = sys.argv[1]
    ticks = read_csv(os.path.join(d, "ticks.csv"))
    if not ticks:
        sys.exit("plot_flight.py: %s has no ticks.csv rows" % d)
    scene = {}
    if os.path.exists(os.path.join(d, "scene.json")):
        with open(os.path.join(d, "scene.json")) as f:
            scene = json.load(f)
    points = read_csv(os.path.join(d, "map_points.csv"))
    keyframes = read_csv(os.path.join(d, "keyframes.csv"))
    top_view(d, ticks, scene, points, keyframes)
    modes(d, ticks)
    quality(d, ticks)


if __name__ == "__main__":
    main()
