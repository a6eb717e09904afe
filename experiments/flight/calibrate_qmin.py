#!/usr/bin/python3
"""q_min for the simulator's SLAM: the ROC-optimal localization-quality threshold.

The paper's q_min = 0.35 was chosen for PTAM on the AR.Drone's images; the
simulator's feature SLAM (docs/online.md) tracks a different number and
spread of features, so the Q at which it loses tracking differs. This script
measures it on the naive planner's flights (they ignore Q, so they fly through
good and bad views alike) of the batch in --runs:

  * samples: every tick in phase fly or recover whose tracking state is good
    and whose quality is finite, at least horizon_s before the flight's end;
  * label: tracking is not lost at any tick within the next horizon_s (1 s);
  * score: the tick's Q (the current pose on the current map snapshot);
  * threshold: the Q_0 of "Q >= Q_0 predicts the label" with the largest
    Youden J = TPR - FPR (ties: the smallest Q_0), and the success rate per
    0.05-wide Q bin.

Writes notebooks-data/flight/qmin_calibration.json (or --out) atomically.

    /usr/bin/python3 experiments/flight/calibrate_qmin.py
"""
import argparse
import bisect
import csv
import glob
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))


def samples(ticks_path, horizon_s):
    with open(ticks_path) as f:
        t = [r for r in csv.DictReader(f) if r["phase"] in ("fly", "recover")]
    times = [float(r["time"]) for r in t]
    out = []
    for i, r in enumerate(t):
        if r["tracking"] != "good":
            continue
        q = float(r["quality"]) if r["quality"] not in ("", "nan") else math.nan
        if not math.isfinite(q):
            continue
        j = bisect.bisect_left(times, times[i] + horizon_s)
        if j >= len(t):
            continue
        ok = all(t[k]["tracking"] != "lost" for k in range(i, j + 1))
        out.append((q, ok))
    return out


def youden(rows):
    pos = sum(1 for _, o in rows if o)
    neg = len(rows) - pos
    if pos == 0 or neg == 0:
        return None
    rows = sorted(rows)
    # Sweep thresholds upward: predicted positive = q >= th.
    best = None
    tp, fp = pos, neg
    i = 0
    while i < len(rows):
        th = rows[i][0]
        j = i
        while j < len(rows) and rows[j][0] == th:
            j += 1
        J = tp / pos - fp / neg
        if best is None or J > best["youden_j"] + 1e-12:
            best = dict(threshold=th, youden_j=J, tpr=tp / pos, fpr=fp / neg)
        for k in range(i, j):
            if rows[k][1]:
                tp -= 1
            else:
                fp -= 1
        i = j
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", default=os.path.join(ROOT, "notebooks-data", "flight", "runs"))
    ap.add_argument("--variant", default="naive")
    ap.add_argument("--horizon", type=float, default=1.0, help="label horizon (s)")
    ap.add_argument("--out", default=os.path.join(ROOT, "notebooks-data", "flight",
                                                  "qmin_calibration.json"))
    args = ap.parse_args()
    dirs = sorted(d for d in glob.glob(os.path.join(args.runs, "*__%s__*" % args.variant))
                  if os.path.exists(os.path.join(d, "ticks.csv")))
    if not dirs:
        sys.exit("calibrate_qmin.py: no %s runs with ticks.csv under %s (run.py first)" %
                 (args.variant, args.runs))
    rows, flights = [], []
    for d in dirs:
        s = samples(os.path.join(d, "ticks.csv"), args.horizon)
        flights.append(dict(run=os.path.basename(d), samples=len(s),
                            positives=sum(1 for _, o in s if o)))
        rows += s
    best = youden(rows)
    if best is None:
        sys.exit("calibrate_qmin.py: need both outcomes among %d samples" % len(rows))
    bins = []
    for k in range(0, 20):
        lo, hi = 0.05 * k, 0.05 * (k + 1)
        sel = [o for q, o in rows if lo <= q < hi or (k == 19 and q == 1.0)]
        if sel:
            bins.append(dict(q_from=round(lo, 2), q_to=round(hi, 2), samples=len(sel),
                             not_lost_rate=sum(sel) / len(sel)))
    out = dict(
        description="ROC-optimal Q threshold for the simulator's SLAM (calibrate_qmin.py)",
        variant=args.variant, horizon_s=args.horizon, flights=flights, samples=len(rows),
        positives=sum(1 for _, o in rows if o), roc=best,
        q_min=round(best["threshold"] / 0.05) * 0.05, bins=bins)
    out["q_min"] = round(out["q_min"], 2)
    out["q_improve"] = round(out["q_min"] + 0.05, 2)
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    os.replace(tmp, args.out)
    print("%d samples from %d flights: Youden J %.3f at Q >= %.4f (TPR %.3f, FPR %.3f) -> "
          "q_min %.2f, q_improve %.2f; %s" % (
              len(rows), len(dirs), best["youden_j"], best["threshold"], best["tpr"],
              best["fpr"], out["q_min"], out["q_improve"], os.path.relpath(args.out, ROOT)))


if __name__ == "__main__":
    main()
