#!/usr/bin/python3
"""The D/E/T-optimal criteria calibrated to the simulator's SLAM (session 25).

The criteria's scores (docs/planning.md, "Baseline quality sources") map each
criterion h onto Q's scale from the ablation rooms: the ROC-optimal h_0 of
localization-trial success scores q_min, one unit of score is the same change
of fitted log-odds. calibrate_qmin.py found that Q's threshold differs on the
simulator's SLAM; this script does the same for each criterion and gives the
h_0 (`amloc fly --criterion-threshold`) that lines the criterion up with Q on
the simulator:

  * samples and label as calibrate_qmin.py (ticks in phase fly or recover
    with good tracking, label: not lost within horizon_s), from the naive
    flights of --runs: variant `naive` (the tick's Q) and `naive-d-opt`,
    `naive-e-opt`, `naive-t-opt` (the same flights, tick for tick, logging
    the criterion's score with the ablation calibration at reference 0.35);
  * Q* and s*: the ROC-optimal (largest Youden J) thresholds of Q and of the
    score; h* = h_0 + (s* - 0.35) / slope, the criterion's own threshold;
  * h_0' = h* + (q_min - Q*) / slope: with it the score of h* is Q*, so a
    criterion pose at its simulator threshold scores what a Q pose at Q's
    does, and q_min (0.20, the preset's) sits the same log-odds above both.

Only the experiments in --experiments count (the random worlds have no
naive-X-opt flights). Writes --out atomically.

    /usr/bin/python3 experiments/flight/calibrate_criteria.py --runs OUT/runs \\
        --out notebooks-data/flight/recommended/criteria_calibration.json
"""
import argparse
import glob
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
import calibrate_qmin  # noqa: E402

REFERENCE = 0.35  # the logged scores' reference quality (naive flies with q_min 0.35)


def variant_samples(runs, experiments, variant, horizon):
    dirs = sorted(d for e in experiments
                  for d in glob.glob(os.path.join(runs, "%s__%s__*" % (e, variant)))
                  if os.path.exists(os.path.join(d, "ticks.csv")))
    rows = []
    for d in dirs:
        rows += calibrate_qmin.samples(os.path.join(d, "ticks.csv"), horizon)
    return [os.path.basename(d) for d in dirs], rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", required=True, help="run.py's OUT/runs of criteria.yaml")
    ap.add_argument("--experiments", default="lab360,lab360_rich,stairs,stairs_low,stairs_rich")
    ap.add_argument("--ablation", default=os.path.join(ROOT, "notebooks-data", "flight",
                                                       "calibration.json"))
    ap.add_argument("--min-quality", type=float, default=0.20)
    ap.add_argument("--horizon", type=float, default=1.0, help="label horizon (s)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    experiments = args.experiments.split(",")
    with open(args.ablation) as f:
        ablation = json.load(f)["sources"]
    runs_q, rows_q = variant_samples(args.runs, experiments, "naive", args.horizon)
    if not rows_q:
        sys.exit("calibrate_criteria.py: no naive flights with ticks.csv under %s" % args.runs)
    best_q = calibrate_qmin.youden(rows_q)
    out = dict(description="criteria calibrated to the simulator's SLAM (calibrate_criteria.py)",
               experiments=experiments, horizon_s=args.horizon, min_quality=args.min_quality,
               paper=dict(flights=len(runs_q), samples=len(rows_q), roc=best_q), sources={})
    for source in ("d-opt", "e-opt", "t-opt"):
        runs_s, rows_s = variant_samples(args.runs, experiments, "naive-" + source, args.horizon)
        names = [r.replace("__naive-%s__" % source, "__naive__") for r in runs_s]
        if names != runs_q or len(rows_s) != len(rows_q):
            sys.exit("calibrate_criteria.py: naive-%s flights differ from the naive ones "
                     "(%d against %d flights, %d against %d samples)" %
                     (source, len(runs_s), len(runs_q), len(rows_s), len(rows_q)))
        if [o for _, o in rows_s] != [o for _, o in rows_q]:
            sys.exit("calibrate_criteria.py: naive-%s flights are not the naive ones tick for "
                     "tick (labels differ)" % source)
        best = calibrate_qmin.youden(rows_s)
        h0, slope = ablation[source]["threshold"], ablation[source]["slope"]
        h_star = h0 + (best["threshold"] - REFERENCE) / slope
        h0_sim = h_star + (args.min_quality - best_q["threshold"]) / slope
        out["sources"][source] = dict(
            flights=len(runs_s), samples=len(rows_s), roc_score=best, h_0_ablation=h0,
            slope=slope, h_star=h_star, criterion_threshold=h0_sim,
            score_shift=best_q["threshold"] - best["threshold"])
    tmp = args.out + ".tmp"
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(tmp, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    os.replace(tmp, args.out)
    print("Q: J %.3f at %.4f (%d samples, %d flights)" % (
        best_q["youden_j"], best_q["threshold"], len(rows_q), len(runs_q)))
    for source, s in out["sources"].items():
        print("%s: J %.3f at score %.4f (h* = %.4f); --criterion-threshold %.4f" % (
            source, s["roc_score"]["youden_j"], s["roc_score"]["threshold"], s["h_star"],
            s["criterion_threshold"]))


if __name__ == "__main__":
    main()
