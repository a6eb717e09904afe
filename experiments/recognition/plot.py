#!/usr/bin/python3
"""Fig. 7-style plots of the recognition measurements and fitted models.

Usage: /usr/bin/python3 experiments/recognition/plot.py DIR

Reads DIR/measurements_*.csv (amloc recognition measure) and DIR/model_*.json
(amloc recognition fit) and writes, per pipeline, DIR/fig7_<pipeline>.png
(a: viewing angle, b: decreasing distance, c: increasing distance; measured
ratios per level, normalised by the identical-view plateau as the fit does,
with the spread over textures/seeds as error bars; fitted model dashed, the
paper's PTAM model dotted) and DIR/real_sequences.png (Oxford graf/boat:
measured ratio vs the fitted model's cos(alpha) p_s(s), unnormalised).
The aggregation mirrors lib/amloc/recognition/fit.h.
"""
import csv
import glob
import json
import math
import os
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

PAPER_S0 = [0.1, 0.2, 1.5, 2.5]
COLOURS = ["tab:blue", "tab:orange", "tab:green", "tab:red"]


def p_scale(s, S):
    if s <= S[0] or s >= S[3]:
        return 0.0
    if s < S[1]:
        return (s - S[0]) / (S[1] - S[0])
    if s <= S[2]:
        return 1.0
    return (S[3] - s) / (S[3] - S[2])


def level_breakpoints(model, level):
    levels = model.get("levels", [])
    if level < len(levels):
        return levels[level]
    return [b * 2 ** level for b in model["s0"]]


def p_angle(alpha_deg, model):
    k = model.get("angle_exponent", 1.0) if model.get("angle_model") == "cos_power" else 1.0
    a = math.radians(abs(alpha_deg))
    return math.cos(a) ** k if a <= math.pi / 2 else 0.0


def read_records(directory):
    rows = []
    for path in sorted(glob.glob(os.path.join(directory, "measurements_*.csv"))):
        with open(path, newline="") as f:
            rows.extend(csv.DictReader(f))
    return rows


def aggregate(rows, pipeline):
    groups = defaultdict(lambda: {"rec": 0, "n": 0, "s": 0.0, "a": 0.0, "an": 0, "reps": []})
    plateau_num = defaultdict(int)
    plateau_den = defaultdict(int)
    for r in rows:
        if r["pipeline"] != pipeline:
            continue
        protocol, level, view = r["protocol"], int(r["level"]), int(r["view"])
        texture = r["texture"] if protocol == "real" else ""
        g = groups[(protocol, texture, level, view)]
        g["nominal"] = float(r["nominal"])
        n, k = int(r["recognisable"]), int(r["recognised"])
        g["rec"] += k
        g["n"] += n
        if n > 0:
            g["s"] += float(r["mean_s"]) * n
            if r["mean_alpha_deg"] != "nan":
                g["a"] += float(r["mean_alpha_deg"]) * n
                g["an"] += n
        if n >= 5:
            g["reps"].append(k / n)
        nominal = float(r["nominal"])
        if (protocol in ("closer", "away") and abs(nominal - 1) < 1e-9) or (
            protocol == "arc" and abs(nominal) < 1e-9
        ):
            plateau_num[level] += k
            plateau_den[level] += n
    plateau = {
        l: (plateau_num[l] / plateau_den[l] if plateau_den[l] and plateau_num[l] else 1.0)
        for l in range(4)
    }
    points = []
    for (protocol, texture, level, view), g in sorted(groups.items()):
        if g["n"] == 0:
            continue
        reps = g["reps"]
        mean = sum(reps) / len(reps) if reps else 0.0
        spread = (
            math.sqrt(sum((x - mean) ** 2 for x in reps) / (len(reps) - 1)) if len(reps) > 1 else 0.0
        )
        ratio = g["rec"] / g["n"]
        norm = ratio if protocol == "real" else ratio / plateau[level]
        points.append(
            dict(protocol=protocol, texture=texture, level=level, view=view, nominal=g["nominal"],
                 s=g["s"] / g["n"], alpha=(g["a"] / g["an"] if g["an"] else float("nan")),
                 ratio=ratio, norm=norm, spread=spread / plateau[level] if protocol != "real" else spread,
                 n=g["n"]))
    return points, plateau


def fig7(points, plateau, model, pipeline, out_path, min_n=20):
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    titles = ["(a) viewing angle (arc, r = 2 m)", "(b) decreasing distance", "(c) increasing distance"]
    for ax, protocol, title in zip(axes, ["arc", "closer", "away"], titles):
        for level in range(4):
            pts = [p for p in points if p["protocol"] == protocol and p["level"] == level and p["n"] >= min_n]
            if not pts:
                continue
            x = [p["nominal"] if protocol == "arc" else p["s"] for p in pts]
            ax.errorbar(x, [p["norm"] for p in pts], yerr=[p["spread"] for p in pts], fmt="o-",
                        ms=3, lw=1, capsize=2, color=COLOURS[level],
                        label=f"level {level} (plateau {plateau[level]:.2f})")
            if protocol != "arc":
                lo, hi = (0.09, 1.0) if protocol == "closer" else (1.0, 4.2)
                xs = [lo * (hi / lo) ** (i / 200) for i in range(201)]
                ax.plot(xs, [p_scale(v, level_breakpoints(model, level)) for v in xs], "--",
                        color=COLOURS[level], lw=1.5)
                ax.plot(xs, [p_scale(v, [b * 2 ** level for b in PAPER_S0]) for v in xs], ":",
                        color=COLOURS[level], lw=1.2)
        if protocol == "arc":
            xs = list(range(-85, 86))
            ax.plot(xs, [p_angle(a, model) for a in xs], "k--", lw=1.5,
                    label=f"model: {model['angle_model']}"
                    + (f" k={model['angle_exponent']:.2f}" if model["angle_model"] == "cos_power" else ""))
            ax.plot(xs, [math.cos(math.radians(a)) for a in xs], "k:", lw=1.2, label="cos(alpha) (paper)")
            ax.set_xlabel("viewing angle (deg)")
        else:
            ax.set_xscale("log")
            ax.set_xlabel("relative scale s = |X - c_q| / |X - c_s|")
            if protocol == "closer":
                ax.invert_xaxis()
        ax.set_ylim(-0.05, 1.25)
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("recognised / recognisable (normalised)")
    axes[0].legend(fontsize=7, loc="lower center")
    s0 = ", ".join(f"{v:.3g}" for v in model["s0"])
    fig.suptitle(f"{pipeline}: measured (dots, +-1 sd over textures/seeds), fitted Eq. 6 "
                 f"S0 = [{s0}] (dashed), paper PTAM S0 = [0.1, 0.2, 1.5, 2.5] (dotted)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out_path, dpi=90)
    plt.close(fig)


def real_figure(all_points, models, out_path, min_n=20):
    pipelines = [p for p in ["ptam", "orb", "sift"] if p in all_points]
    fig, axes = plt.subplots(len(pipelines), 2, figsize=(11, 3.2 * len(pipelines)), squeeze=False)
    for row, pipeline in enumerate(pipelines):
        model = models[pipeline]
        for col, (seq, xkey, xlabel) in enumerate(
            [("graf", "alpha", "nominal viewpoint angle (deg)"), ("boat", "s", "relative scale s from H")]
        ):
            ax = axes[row][col]
            for level in range(4):
                pts = [p for p in all_points[pipeline] if p["protocol"] == "real" and p["texture"] == seq
                       and p["level"] == level and p["n"] >= min_n]
                if not pts:
                    continue
                x = [p[xkey] for p in pts]
                ax.plot(x, [p["ratio"] for p in pts], "o-", color=COLOURS[level], ms=4, label=f"level {level}")
                pred = [p_angle(p["alpha"] if not math.isnan(p["alpha"]) else 0.0, model)
                        * p_scale(p["s"], level_breakpoints(model, level)) for p in pts]
                ax.plot(x, pred, "x--", color=COLOURS[level], ms=5)
            ax.set_title(f"{pipeline}: Oxford {seq} (dots measured, x model)", fontsize=9)
            ax.set_xlabel(xlabel)
            if xkey == "s":
                ax.set_xscale("log")
            ax.set_ylim(-0.05, 1.05)
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel("recognised / recognisable")
                ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_path, dpi=90)
    plt.close(fig)


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    directory = sys.argv[1]
    rows = read_records(directory)
    if not rows:
        sys.exit(f"no measurements_*.csv in {directory}")
    models, all_points = {}, {}
    for pipeline in ["ptam", "orb", "sift"]:
        path = os.path.join(directory, f"model_{pipeline}.json")
        if not os.path.exists(path):
            continue
        with open(path) as f:
            models[pipeline] = json.load(f)
        points, plateau = aggregate(rows, pipeline)
        all_points[pipeline] = points
        fig7(points, plateau, models[pipeline], pipeline, os.path.join(directory, f"fig7_{pipeline}.png"))
    if any(p["protocol"] == "real" for pts in all_points.values() for p in pts):
        real_figure(all_points, models, os.path.join(directory, "real_sequences.png"))


if __name__ == "__main__":
    main()
