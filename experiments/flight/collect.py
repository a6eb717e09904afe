#!/usr/bin/python3
"""Collects the flight runs of run.py into tables, a summary and plots.

Reads OUT/runs/*/run.json and report.json (the `amloc fly` flight report) and
writes into OUT:

  rows.csv            one row per run (the report's fields used below)
  summary.json        every table below as JSON, plus what ran
  summary.md          the tables as Markdown, next to the paper's numbers
  baselines.csv/.md   world x planner: success rate, collisions, losses, time
  stairs.csv, lab360.csv, robustness.csv   per-run rows of those experiments
                      (robustness: with OUT/goal_views.csv from goal_views.py,
                      also success by landmarks in the goal's view)
  baselines.png, stairs.png, robustness.png

Only runs that exist are counted: nothing is extrapolated. A run without a
report (amloc fly failed) counts as an unsuccessful flight and is listed.

    /usr/bin/python3 experiments/flight/collect.py [-o notebooks-data/flight]
"""
import argparse
import csv
import filecmp
import glob
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))

PAPER = {
    "lab360": {"completed": True, "exploration_entries": 5, "localization_losses": 0},
    "stairs": {"n": 6, "time_to_goal_mean_s": 187.3, "time_to_goal_std_s": 68.7,
               "exploration_entries_mean": 1.33, "exploration_entries_std": 1.03,
               "collisions": 0, "localization_losses": 0},
}
VARIANT_ORDER = ["paper", "paper-rules", "paper-q", "paper-q-fa", "paper-q-fa-gs", "paper-q-fa-subn",
                 "paper-q-fa-subn-sc", "paper-q-fa-subn-scr", "paper-q-fa-subn-hdzc",
                 "paper-q-fa-subn-aw", "paper-q-fa-subn-all", "paper-q-m05", "naive", "d-opt", "e-opt",
                 "t-opt"]


def first(report, *names):
    for n in names:
        if n in report and report[n] is not None:
            return report[n]
    return None


def time_to_goal(report):
    """Simulated time until the last goal was reached (None if not all were).

    `goal_times_s` holds the time to reach each goal since the previous one
    (the first since the end of the initialisation manoeuvre, flight_loop.cc),
    so their sum: the time from the initialised map to the last goal."""
    if not report.get("success"):
        return None
    t = report.get("goal_times_s")
    if isinstance(t, list) and t:
        return float(sum(t))
    return None


def plan_ms(run_dir):
    """Median and number of the planning cycles' wall-clock ms (plans.csv)."""
    path = os.path.join(run_dir, "plans.csv")
    if not os.path.exists(path):
        return None, 0
    with open(path) as f:
        ms = [float(r["ms"]) for r in csv.DictReader(f) if r.get("ms")]
    return median(ms), len(ms)


def last_goal_position(run_dir, rec):
    """The last goal's position: from the run's scene.json (amloc fly writes
    the goals it flew there), else from the goal file of the command (which
    may have been a temporary file since removed: then None)."""
    scene = os.path.join(run_dir, "scene.json")
    if os.path.exists(scene):
        with open(scene) as f:
            goals = json.load(f).get("goals") or []
        if goals:
            return tuple(float(x) for x in goals[-1]["position"])
    cmd = rec.get("command", [])
    if "--goals" not in cmd:
        return None
    g = cmd[cmd.index("--goals") + 1]
    g = g if os.path.isabs(g) else os.path.join(ROOT, g)
    if not os.path.exists(g):
        return None
    with open(g) as f:
        goals = list(csv.DictReader(f))
    if not goals:
        return None
    return tuple(float(goals[-1][k]) for k in ("tx", "ty", "tz"))


def goal_true_error(run_dir, report):
    """The largest true distance (m) of the body from a goal at the tick the
    flight declared it reached (it decides on the estimate): report.json's
    goal_true_errors_m, or for reports before it the truth of the first tick
    of ticks.csv with the next goal index, against scene.json's goals. None
    when no goal was reached or neither source is there."""
    if "goal_true_errors_m" in report:
        e = report["goal_true_errors_m"]
        return max(e) if e else None
    scene, ticks = os.path.join(run_dir, "scene.json"), os.path.join(run_dir, "ticks.csv")
    if not report.get("goals_reached") or not (os.path.exists(scene) and os.path.exists(ticks)):
        return None
    with open(scene) as f:
        goals = json.load(f).get("goals") or []
    worst, last = None, None
    with open(ticks) as f:
        for r in csv.DictReader(f):
            try:
                gi = int(r["goal_index"])
                p = [float(r[k]) for k in ("true_x", "true_y", "true_z")]
            except (KeyError, ValueError):
                continue
            if last is not None and gi > last and last < len(goals):
                d = math.dist(p, [float(x) for x in goals[last]["position"]])
                worst = d if worst is None else max(worst, d)
            last = gi
    return worst


def closest_approach(run_dir, rec):
    """Smallest true distance (m) of the vehicle to the last goal over the
    flight (ticks.csv true_x/y/z against the last goal's position); None
    when the goal lies within 1 m of the start."""
    if not os.path.exists(os.path.join(run_dir, "ticks.csv")):
        return None
    goal = last_goal_position(run_dir, rec)
    if goal is None:
        return None
    gx, gy, gz = goal
    best = None
    with open(os.path.join(run_dir, "ticks.csv")) as f:
        for r in csv.DictReader(f):
            try:
                d = math.sqrt((float(r["true_x"]) - gx) ** 2 + (float(r["true_y"]) - gy) ** 2 +
                              (float(r["true_z"]) - gz) ** 2)
            except (KeyError, ValueError):
                continue
            if best is None and d < 1.0:
                return None  # the goal is at the start (lab360): no approach to measure
            best = d if best is None else min(best, d)
    return best


def median(values):
    v = sorted(float(x) for x in values if x is not None)
    if not v:
        return None
    n = len(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])


def mean_std(values):
    v = [float(x) for x in values if x is not None and not
         (isinstance(x, float) and math.isnan(x))]
    if not v:
        return None, None, 0
    m = sum(v) / len(v)
    s = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else None
    return m, s, len(v)


def load(out):
    rows = []
    for path in sorted(glob.glob(os.path.join(out, "runs", "*", "run.json"))):
        d = os.path.dirname(path)
        with open(path) as f:
            rec = json.load(f)
        report = {}
        rp = os.path.join(d, "report.json")
        if os.path.exists(rp):
            with open(rp) as f:
                report = json.load(f)
        snaps = rec.get("snapshots")
        row = dict(
            id=rec["id"], experiment=rec["experiment"], variant=rec["variant"],
            world=rec["world"], seed=rec["seed"], repetition=rec["repetition"],
            exit_code=rec["exit_code"], wall_s=rec["wall_s"], has_report=bool(report),
            success=bool(report.get("success", False)),
            goals_reached=first(report, "goals_reached"),
            goals_total=first(report, "goals_total", "num_goals"),
            collisions=first(report, "collisions"),
            localization_losses=first(report, "localization_losses"),
            recoveries=first(report, "recoveries", "localization_recoveries"),
            recoveries_successful=first(report, "recoveries_successful"),
            end_reason=first(report, "end_reason"),
            exploration_entries=first(report, "exploration_entries"),
            duration_s=first(report, "duration_s"),
            time_to_goal_s=time_to_goal(report) if report else None,
            map_wall_rms_m=first(report, "map_wall_rms_m"),
            map_wall_median_m=first(report, "map_wall_median_m"),
            map_wall_far_share=first(report, "map_wall_far_share"),
            map_points=first(report, "map_points", "num_points"),
            snapshots=len(snaps) if snaps is not None else None,
            snapshots_readable=(sum(1 for s in snaps if s["exit_code"] == 0)
                                if snaps is not None else None),
            _dir=d)
        row["plan_ms_median"], row["plan_cycles"] = plan_ms(d)
        row["closest_goal_distance_m"] = closest_approach(d, rec)
        row["goal_true_error_m"] = goal_true_error(d, report)
        mt = report.get("mode_time_s") or {}
        row["hover_share"] = (mt.get("hover", 0.0) / report["duration_s"]
                              if report.get("duration_s") else None)
        if isinstance(row["map_points"], dict):
            row["map_points"] = None
        rows.append(row)
    return rows


def fmt(v, digits=3):
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return ("%." + str(digits) + "g") % v
    return str(v)


def pm(m, s, digits=3):
    if m is None:
        return "–"
    return fmt(m, digits) + (" ± " + fmt(s, digits) if s is not None else "")


def total(rows, key):
    vals = [r[key] for r in rows if r[key] is not None]
    return sum(vals) if vals else None


def display_path(path):
    """`path` relative to the repository when inside it, else as given."""
    rel = os.path.relpath(os.path.abspath(path), ROOT)
    return path if rel.startswith("..") else rel


def group_stats(rows):
    n = len(rows)
    ok = [r for r in rows if r["success"]]
    ttg = mean_std([r["time_to_goal_s"] for r in ok])
    ee = mean_std([r["exploration_entries"] for r in rows])
    return dict(
        flights=n, reports=sum(r["has_report"] for r in rows),
        successes=len(ok), success_rate=len(ok) / n if n else None,
        collisions_total=total(rows, "collisions"),
        flights_with_collision=sum(1 for r in rows if (r["collisions"] or 0) > 0),
        localization_losses_total=total(rows, "localization_losses"),
        localization_losses_mean=mean_std([r["localization_losses"] for r in rows])[0],
        recoveries_total=total(rows, "recoveries"),
        exploration_entries_mean=ee[0], exploration_entries_std=ee[1],
        time_to_goal_mean_s=ttg[0], time_to_goal_std_s=ttg[1], time_to_goal_n=ttg[2],
        map_wall_rms_mean_m=mean_std([r["map_wall_rms_m"] for r in rows])[0],
        plan_ms_median_mean=mean_std([r["plan_ms_median"] for r in rows])[0],
        closest_goal_distance_mean_m=mean_std([r["closest_goal_distance_m"] for r in rows])[0],
        hover_share_mean=mean_std([r["hover_share"] for r in rows])[0],
        goal_true_error_median_m=median([r["goal_true_error_m"] for r in rows]),
        goal_true_error_max_m=max([r["goal_true_error_m"] for r in rows
                                   if r["goal_true_error_m"] is not None], default=None),
        seeds=sorted(set(r["seed"] for r in rows)))


def write_csv(path, rows, keys):
    with open(path + ".tmp", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys)
        for r in rows:
            w.writerow(["" if r.get(k) is None else r.get(k) for k in keys])
    os.replace(path + ".tmp", path)


def write_text(path, text):
    with open(path + ".tmp", "w") as f:
        f.write(text)
    os.replace(path + ".tmp", path)


ROW_KEYS = ["id", "experiment", "variant", "world", "seed", "repetition", "exit_code", "wall_s",
            "has_report", "success", "goals_reached", "goals_total", "collisions",
            "localization_losses", "recoveries", "recoveries_successful", "end_reason",
            "exploration_entries", "duration_s",
            "time_to_goal_s", "map_wall_rms_m", "map_wall_median_m", "map_wall_far_share", "map_points", "snapshots", "snapshots_readable",
            "plan_cycles", "plan_ms_median", "closest_goal_distance_m", "hover_share",
            "goal_true_error_m"]


def is_timing_key(k):
    """Wall-clock measurements, which a seed cannot reproduce."""
    k = str(k)
    return (k == "ms" or k.endswith("_ms") or k.startswith("ms_") or k.startswith("wall") or
            "cpu" in k)


def strip_timing(v, dropped):
    if isinstance(v, dict):
        out = {}
        for k, x in v.items():
            if is_timing_key(k):
                dropped.add(k)
            else:
                out[k] = strip_timing(x, dropped)
        return out
    if isinstance(v, list):
        return [strip_timing(x, dropped) for x in v]
    return v


def same_except_timing(pa, pb, dropped):
    """Equal after removing wall-clock keys (JSON) or columns (CSV)."""
    try:
        if pa.endswith(".json"):
            with open(pa) as fa, open(pb) as fb:
                return strip_timing(json.load(fa), dropped) == strip_timing(json.load(fb), dropped)
        if pa.endswith(".csv"):
            with open(pa) as fa, open(pb) as fb:
                ra, rb = list(csv.reader(fa)), list(csv.reader(fb))
            if not ra or not rb or ra[0] != rb[0]:
                return False
            keep = [i for i, k in enumerate(ra[0]) if not is_timing_key(k)]
            dropped.update(k for k in ra[0] if is_timing_key(k))
            return [[r[i] for i in keep if i < len(r)] for r in ra] == \
                [[r[i] for i in keep if i < len(r)] for r in rb]
    except (OSError, ValueError):
        return False
    return False


def determinism(rows):
    """Compares every file of the repetitions of a determinism run."""
    reps = {}
    for r in rows:
        if r["experiment"] == "determinism":
            reps.setdefault((r["variant"], r["world"], r["seed"]), []).append(r)
    out = []
    for (variant, world, seed), rs in sorted(reps.items()):
        if len(rs) < 2:
            continue
        a, b = rs[0]["_dir"], rs[1]["_dir"]

        def listing(d):
            return set(os.path.relpath(p, d) for p in glob.glob(os.path.join(d, "**", "*"),
                                                                recursive=True)
                       if os.path.isfile(p))
        files = sorted((listing(a) | listing(b)) - {"run.json"})
        byte_equal, timing_only, differ, dropped = [], [], [], set()
        for f in files:
            pa, pb = os.path.join(a, f), os.path.join(b, f)
            if not (os.path.exists(pa) and os.path.exists(pb)):
                differ.append(f + " (only in one run)")
            elif filecmp.cmp(pa, pb, shallow=False):
                byte_equal.append(f)
            elif same_except_timing(pa, pb, dropped):
                timing_only.append(f)
            else:
                differ.append(f)
        out.append(dict(variant=variant, world=world, seed=seed, files_compared=len(files),
                        files_byte_identical=len(byte_equal),
                        files_identical_except_timing=timing_only,
                        timing_keys_ignored=sorted(dropped), files_differing=differ,
                        identical=not differ and bool(files),
                        report_reproduced="report.json" in files and
                        "report.json" not in differ))
    return out


def plots(out, summary, rows):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("collect.py: matplotlib missing, no plots", file=sys.stderr)
        return []
    made = []
    base = summary["baselines"]
    worlds = sorted(set(b["experiment"] for b in base))
    # The variants of experiments.yaml in their order, then any other
    # (ablations.yaml's).
    order = VARIANT_ORDER + sorted(set(b["variant"] for b in base) - set(VARIANT_ORDER))
    if base:
        fig, axes = plt.subplots(1, 4, figsize=(16, 3.8))
        width = 0.8 / max(1, len(worlds))
        for k, w in enumerate(worlds):
            bs = [b for b in base if b["experiment"] == w]
            bs.sort(key=lambda b: order.index(b["variant"]))
            x = [order.index(b["variant"]) + (k - (len(worlds) - 1) / 2) * width for b in bs]
            axes[0].bar(x, [b["success_rate"] or 0 for b in bs], width, label=w)
            for xi, b in zip(x, bs):
                axes[0].text(xi, (b["success_rate"] or 0) + 0.02,
                             "%d/%d" % (b["successes"], b["flights"]), ha="center", fontsize=7)
            axes[3].bar(x, [b["closest_goal_distance_mean_m"] or 0 for b in bs], width, label=w)
            axes[1].bar(x, [b["localization_losses_mean"] or 0 for b in bs], width, label=w)
            axes[2].bar(x, [b["time_to_goal_mean_s"] or 0 for b in bs], width,
                        yerr=[b["time_to_goal_std_s"] or 0 for b in bs], label=w, capsize=3)
        for ax, title in zip(axes, ["success rate", "localization losses / flight",
                                    "time to goal (s, successful flights)",
                                    "closest approach to the goal (m, mean)"]):
            ax.set_xticks(range(len(order)))
            ax.set_xticklabels(order, rotation=30 if len(order) > len(VARIANT_ORDER) else 0,
                               fontsize=8 if len(order) > len(VARIANT_ORDER) else None)
            ax.set_title(title)
            ax.grid(axis="y", alpha=0.3)
        axes[0].set_ylim(0, 1.05)
        axes[0].legend()
        fig.suptitle("Baseline planners (n flights per bar in baselines.md)")
        fig.tight_layout()
        fig.savefig(os.path.join(out, "baselines.png"), dpi=110)
        plt.close(fig)
        made.append("baselines.png")
    # Time to goal per seed of the stairs flights with the paper's planner:
    # one bar group per (experiment, variant) that ran.
    series = [(e, v) for e in ("stairs", "stairs_low") for v in ("paper", "paper-q")
              if any(r["experiment"] == e and r["variant"] == v for r in rows)]
    if series:
        fig, ax = plt.subplots(figsize=(7.5, 3.8))
        width = 0.8 / len(series)
        for k, (e, v) in enumerate(series):
            st = [r for r in rows if r["experiment"] == e and r["variant"] == v]
            dx = (k - (len(series) - 1) / 2) * width
            ok = [r for r in st if r["success"] and r["time_to_goal_s"] is not None]
            fail = [r for r in st if not r["success"]]
            if ok:
                ax.bar([r["seed"] + dx for r in ok], [r["time_to_goal_s"] for r in ok], width,
                       color="C%d" % k, label="%s, %s: reached" % (e, v))
            if fail:
                ax.bar([r["seed"] + dx for r in fail], [r["duration_s"] or 0 for r in fail], width,
                       color="C%d" % k, alpha=0.25, hatch="//",
                       label="%s, %s: not reached (flight duration)" % (e, v))
        p = PAPER["stairs"]
        ax.axhspan(p["time_to_goal_mean_s"] - p["time_to_goal_std_s"],
                   p["time_to_goal_mean_s"] + p["time_to_goal_std_s"], color="0.5", alpha=0.35,
                   zorder=3, label="paper: 187.3 ± 68.7 s")
        ax.axhline(p["time_to_goal_mean_s"], color="0.2", zorder=4)
        ax.set_xlabel("seed")
        ax.set_ylabel("simulated time to goal (s)")
        ax.set_title("stairs: time to goal")
        ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        fig.tight_layout()
        fig.savefig(os.path.join(out, "stairs.png"), dpi=110)
        plt.close(fig)
        made.append("stairs.png")
    rb = [r for r in rows if r["experiment"] == "robustness"]
    if rb:
        variants = sorted(set(r["variant"] for r in rb),
                          key=lambda v: VARIANT_ORDER.index(v) if v in VARIANT_ORDER else 99)
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
        labels = ["reached", "not reached", "no report"]
        width = 0.8 / len(variants)
        for k, v in enumerate(variants):
            rv = [r for r in rb if r["variant"] == v]
            counts = [sum(r["success"] for r in rv),
                      sum(1 for r in rv if r["has_report"] and not r["success"]),
                      sum(1 for r in rv if not r["has_report"])]
            axes[0].bar([i + (k - (len(variants) - 1) / 2) * width for i in range(3)], counts,
                        width=width, label=v)
        axes[0].set_xticks(range(3))
        axes[0].set_xticklabels(labels)
        axes[0].legend(fontsize=8)
        axes[0].set_title("robustness: %d random worlds, faults on" %
                          len(set(r["seed"] for r in rb)))
        for k, v in enumerate(variants):
            rbs = sorted([r for r in rb if r["variant"] == v], key=lambda r: r["seed"])
            axes[1].plot([r["seed"] for r in rbs], [r["localization_losses"] or 0 for r in rbs],
                         "o", ms=3, color="C%d" % k, label="%s: losses" % v)
            axes[1].plot([r["seed"] for r in rbs], [r["collisions"] or 0 for r in rbs], "s",
                         ms=4, mfc="none", color="C%d" % k, label="%s: collisions" % v)
        axes[1].set_yscale("symlog")
        axes[1].set_xlabel("world seed")
        axes[1].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(out, "robustness.png"), dpi=110)
        plt.close(fig)
        made.append("robustness.png")
    return made


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-o", "--out", default=os.path.join(ROOT, "notebooks-data/flight"))
    ap.add_argument("--no-plots", action="store_true")
    args = ap.parse_args()
    rows = load(args.out)
    if not rows:
        sys.exit("collect.py: no runs under %s/runs" % args.out)
    write_csv(os.path.join(args.out, "rows.csv"), rows, ROW_KEYS)
    summary = {"runs": len(rows), "paper": PAPER, "experiments": {}, "baselines": []}
    md = ["# Flight experiments: summary", "",
          "%d runs (`%s`); simulated times (`duration_s`)." %
          (len(rows), display_path(os.path.join(args.out, "rows.csv"))), ""]
    by_exp = {}
    for r in rows:
        by_exp.setdefault(r["experiment"], []).append(r)
    for name, rs in sorted(by_exp.items()):
        summary["experiments"][name] = {
            "flights": len(rs), "variants": sorted(set(r["variant"] for r in rs)),
            "seeds": sorted(set(r["seed"] for r in rs)),
            "exit_codes": sorted(set(str(r["exit_code"]) for r in rs))}

    # Lab 360 and stairs: the paper planner's per-flight rows.
    for name in ("lab360", "stairs"):
        rs = [r for r in by_exp.get(name, []) if r["variant"] == "paper"]
        if not rs:
            continue
        write_csv(os.path.join(args.out, name + ".csv"), rs, ROW_KEYS)
        g = group_stats(rs)
        summary["experiments"][name]["paper_planner"] = g
        md += ["## %s (paper planner)" % name, "",
               "| seed | success | goals reached | exploration entries | losses | recoveries "
               "| collisions | time to goal (s) | duration (s) | closest to the last goal (m) "
               "| hovering (share of the flight) | map points | map-to-walls RMS (m) |",
               "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in sorted(rs, key=lambda r: r["seed"]):
            md.append("| %d | %s | %s%s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
                r["seed"], fmt(r["success"]), fmt(r["goals_reached"]),
                "/" + fmt(r["goals_total"]) if r["goals_total"] is not None else "",
                fmt(r["exploration_entries"]), fmt(r["localization_losses"]),
                fmt(r["recoveries"]), fmt(r["collisions"]), fmt(r["time_to_goal_s"], 4),
                fmt(r["duration_s"], 4), fmt(r["closest_goal_distance_m"]),
                fmt(r["hover_share"], 2), fmt(r["map_points"]), fmt(r["map_wall_rms_m"])))
        p = PAPER[name]
        md += ["", "| | amloc | paper |", "|---|---|---|",
               "| flights reaching every goal | %d / %d | %s |" % (
                   g["successes"], g["flights"],
                   "completed" if name == "lab360" else "6 / 6"),
               "| exploration entries | %s | %s |" % (
                   pm(g["exploration_entries_mean"], g["exploration_entries_std"]),
                   "5" if name == "lab360" else "1.33 ± 1.03"),
               "| localization losses (total) | %s | 0 (none reported) |" %
               fmt(g["localization_losses_total"]),
               "| collisions (total) | %s | %s |" % (
                   fmt(g["collisions_total"]), "–" if name == "lab360" else "0"),
               "| time to goal (s), successful flights | %s (n = %d) | %s |" % (
                   pm(g["time_to_goal_mean_s"], g["time_to_goal_std_s"], 4),
                   g["time_to_goal_n"], "–" if name == "lab360" else "187.3 ± 68.7")]
        if name == "lab360":
            md.append("| map-to-walls RMS (m), mean | %s | (Fig. 10, no number) |" %
                      fmt(g["map_wall_rms_mean_m"]))
        md.append("")

    # Baselines: every experiment but robustness and determinism (those of
    # experiments.yaml first, in this order, then any other, e.g. of
    # ablations.yaml) x variant.
    base_rows = []
    known = ["lab360", "lab360_rich", "stairs", "stairs_low", "stairs_rich"]
    others = sorted(e for e in by_exp if e not in known and e not in ("robustness", "determinism"))
    for name in known + others:
        rs = by_exp.get(name, [])
        for v in sorted(set(r["variant"] for r in rs),
                        key=lambda v: VARIANT_ORDER.index(v) if v in VARIANT_ORDER else 99):
            g = group_stats([r for r in rs if r["variant"] == v])
            g.update(experiment=name, variant=v)
            base_rows.append(g)
    summary["baselines"] = base_rows
    if base_rows:
        keys = ["experiment", "variant", "flights", "successes", "success_rate",
                "collisions_total", "flights_with_collision", "localization_losses_total",
                "localization_losses_mean", "recoveries_total", "exploration_entries_mean",
                "time_to_goal_mean_s", "time_to_goal_std_s", "time_to_goal_n",
                "plan_ms_median_mean", "closest_goal_distance_mean_m", "hover_share_mean"]
        write_csv(os.path.join(args.out, "baselines.csv"), base_rows, keys)
        t = ["| world | planner | flights | success rate | collisions (flights) | losses "
             "(mean / flight) | exploration entries (mean) | time to goal (s) | closest to the "
             "last goal (m, mean) | hovering (share, mean) | planning cycle (ms, wall, median) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
        for b in base_rows:
            t.append("| %s | %s | %d | %s (%d/%d) | %s (%d) | %s | %s | %s | %s | %s | %s |" % (
                b["experiment"], b["variant"], b["flights"], fmt(b["success_rate"]),
                b["successes"], b["flights"], fmt(b["collisions_total"]),
                b["flights_with_collision"], fmt(b["localization_losses_mean"]),
                fmt(b["exploration_entries_mean"]),
                pm(b["time_to_goal_mean_s"], b["time_to_goal_std_s"], 4),
                fmt(b["closest_goal_distance_mean_m"]), fmt(b["hover_share_mean"], 2),
                fmt(b["plan_ms_median_mean"])))
        write_text(os.path.join(args.out, "baselines.md"),
                   "# Baseline planners\n\nSame worlds and seeds for every planner; time to "
                   "goal over the successful flights (mean ± std, n - 1).\n\n" +
                   "\n".join(t) + "\n")
        md += ["## Baselines", ""] + t + [""]

    rb = by_exp.get("robustness", [])
    if rb:
        write_csv(os.path.join(args.out, "robustness.csv"), rb, ROW_KEYS)
        variants = sorted(set(r["variant"] for r in rb),
                          key=lambda v: VARIANT_ORDER.index(v) if v in VARIANT_ORDER else 99)
        groups = {}
        for v in variants:
            rv = [r for r in rb if r["variant"] == v]
            g = group_stats(rv)
            snaps = [r for r in rv if r["snapshots"] is not None]
            g["snapshots_total"] = sum(r["snapshots"] for r in snaps)
            g["snapshots_readable"] = sum(r["snapshots_readable"] for r in snaps)
            g["flights_without_report"] = sum(1 for r in rv if not r["has_report"])
            g["recoveries_successful_total"] = total(rv, "recoveries_successful")
            reasons = {}
            for r in rv:
                k = r["end_reason"] or "(no report)"
                reasons[k] = reasons.get(k, 0) + 1
            g["end_reasons"] = reasons
            groups[v] = g
        summary["experiments"]["robustness"]["by_variant"] = groups
        if "paper" in groups:
            summary["experiments"]["robustness"]["paper_planner"] = groups["paper"]
        row = lambda label, f: "| %s | %s |" % (label, " | ".join(f(groups[v]) for v in variants))
        md += ["## Robustness (random worlds, faults on)", "",
               "| | " + " | ".join("`%s`" % v for v in variants) + " |",
               "|---|" + "---|" * len(variants),
               row("worlds flown", lambda g: "%d (seeds %s)" % (g["flights"],
                                                                seed_ranges(g["seeds"]))),
               row("success rate", lambda g: "%s (%d/%d)" % (fmt(g["success_rate"]),
                                                             g["successes"], g["flights"])),
               row("time to goal (s), successful flights", lambda g: "%s (n = %d)" % (
                   pm(g["time_to_goal_mean_s"], g["time_to_goal_std_s"], 4),
                   g["time_to_goal_n"])),
               row("collisions (total / flights with one; goal: 0)", lambda g: "%s / %d" % (
                   fmt(g["collisions_total"]), g["flights_with_collision"])),
               row("localization losses (total)", lambda g: fmt(g["localization_losses_total"])),
               row("recoveries (total / relocalised within the recovery)",
                   lambda g: "%s / %s" % (fmt(g["recoveries_total"]),
                                          fmt(g["recoveries_successful_total"]))),
               row("snapshots readable by `amloc map info`",
                   lambda g: "%d / %d" % (g["snapshots_readable"], g["snapshots_total"])
                   if g["snapshots_total"] else "not checked"),
               row("flights where amloc fly failed (no report)",
                   lambda g: "%d" % g["flights_without_report"]),
               row("hovering (share, mean)", lambda g: fmt(g["hover_share_mean"], 2)),
               row("true distance from the goal when declared reached (m; the flight decides "
                   "on the estimate; median / max over flights)",
                   lambda g: "%s / %s" % (fmt(g["goal_true_error_median_m"], 2),
                                          fmt(g["goal_true_error_max_m"], 2))), ""]
        all_reasons = sorted({k for g in groups.values() for k in g["end_reasons"]})
        md += ["| how the flights ended | " + " | ".join("`%s`" % v for v in variants) + " |",
               "|---|" + "---|" * len(variants)] + [
            "| %s | %s |" % (k, " | ".join(str(groups[v]["end_reasons"].get(k, 0))
                                           for v in variants)) for k in all_reasons] + [""]
        views = goal_views(args.out)
        if views:
            table = by_goal_view(rb, variants, views)
            summary["experiments"]["robustness"]["by_goal_view"] = table
            md += ["Success by the world's landmarks in the goal pose's view (`goal_views.csv`, "
                   "goal_views.py: in the image and not occluded, without the recognition "
                   "model; the flights whose goal has no row are left out):", "",
                   "| landmarks in the goal's view | goals | " +
                   " | ".join("`%s`" % v for v in variants) + " |",
                   "|---|---|" + "---|" * len(variants)]
            for b in table:
                md.append("| %s | %d | %s |" % (b["bin"], b["goals"], " | ".join(
                    "%d / %d" % (b["by_variant"][v]["successes"], b["by_variant"][v]["flights"])
                    for v in variants)))
            md.append("")

    det = determinism(rows)
    summary["determinism"] = det
    if det:
        md += ["## Determinism", ""]
        for d in det:
            md.append("- %s planner, %s, seed %d, run twice: %d files compared, %d byte for "
                      "byte identical, %d identical except wall-clock fields (%s: %s); %s." % (
                          d["variant"], d["world"], d["seed"], d["files_compared"],
                          d["files_byte_identical"], len(d["files_identical_except_timing"]),
                          ", ".join(d["files_identical_except_timing"]) or "none",
                          ", ".join(d["timing_keys_ignored"]) or "-",
                          "nothing else differs" if d["identical"] else
                          "DIFFERING: " + ", ".join(d["files_differing"])))
        md.append("")
    summary["plots"] = plots(args.out, summary, rows) if not args.no_plots else []
    write_text(os.path.join(args.out, "summary.md"), "\n".join(md))
    with open(os.path.join(args.out, "summary.json.tmp"), "w") as f:
        json.dump(summary, f, indent=2, sort_keys=True, default=str)
        f.write("\n")
    os.replace(os.path.join(args.out, "summary.json.tmp"), os.path.join(args.out, "summary.json"))
    print("collected %d runs into %s" % (len(rows), args.out), file=sys.stderr)


VIEW_BINS = [(0, 20), (20, 40), (40, 60), (60, 100), (100, None)]


def goal_views(out):
    """{(world, seed): landmarks in the goal's view} from OUT/goal_views.csv
    (goal_views.py), or {} if there is none."""
    path = os.path.join(out, "goal_views.csv")
    if not os.path.exists(path):
        return {}
    views = {}
    with open(path, newline="") as f:
        for i, r in enumerate(csv.DictReader(f), start=2):
            try:
                views[(r["world"], int(r["seed"]))] = int(r["in_view"])
            except (KeyError, TypeError, ValueError) as e:
                sys.exit("collect.py: %s: line %d: bad world, seed or in_view (%s)" % (path, i, e))
    return views


def by_goal_view(rows, variants, views):
    """Successes per variant in bins of the goal view's landmark count."""
    table = []
    flown = {(r["world"], r["seed"]) for r in rows}
    for lo, hi in VIEW_BINS:
        inside = lambda n: n >= lo and (hi is None or n < hi)
        goals = {k for k, n in views.items() if inside(n)}
        b = {"bin": "%d-%d" % (lo, hi - 1) if hi is not None else ">= %d" % lo,
             "goals": len(goals & flown),
             "by_variant": {}}
        for v in variants:
            rv = [r for r in rows if r["variant"] == v and (r["world"], r["seed"]) in goals]
            b["by_variant"][v] = {"flights": len(rv),
                                  "successes": sum(1 for r in rv if r["success"])}
        table.append(b)
    return table


def seed_ranges(seeds):
    if not seeds:
        return "none"
    out, a, b = [], seeds[0], seeds[0]
    for s in seeds[1:]:
        if s == b + 1:
            b = s
        else:
            out.append("%d" % a if a == b else "%d-%d" % (a, b))
            a = b = s
    out.append("%d" % a if a == b else "%d-%d" % (a, b))
    return ", ".join(out)


if __name__ == "__main__":
    main()
