#!/usr/bin/python3
"""Calibration of the baseline planners' quality sources (quality_source.h).

From the committed ablation rows (notebooks-data/ablation/rows.csv; label =
trial success rate >= 0.5, as in the ablation's summary) this computes, for
the paper's quality Q and for h(x) of each criterion x

    d-opt: h = D-opt (log det I)     e-opt: h = ln E-opt     t-opt: h = -ln T-opt

  * the ROC-optimal threshold h_0: the threshold of "h >= h_0 predicts
    success" with the largest Youden J = TPR - FPR (ties: the smallest h_0);
  * a one-variable logistic fit P(success) = 1 / (1 + exp(-(alpha + beta h)))
    by Newton's method (maximum likelihood, on standardised h);

and the planner's map score = clamp(q_min + beta_x / beta_Q * (h - h_0), 0, 1).
Writes notebooks-data/flight/calibration.json (or --out).

    /usr/bin/python3 experiments/flight/calibrate.py
"""
import argparse
import csv
import json
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))

SOURCES = {  # planner source -> (ablation column, transform name)
    "paper": ("quality", "identity"),
    "d-opt": ("d_opt", "identity"),
    "e-opt": ("e_opt", "log"),
    "t-opt": ("t_opt", "minus_log"),
}


def transform(kind, v):
    v = np.asarray(v, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        if kind == "identity":
            h = v.copy()
        elif kind == "log":
            h = np.where(v > 0, np.log(np.where(v > 0, v, 1.0)), -np.inf)
        else:
            h = np.where((v > 0) & np.isfinite(v), -np.log(np.where(v > 0, v, 1.0)), -np.inf)
    h[~np.isfinite(h)] = -np.inf  # singular / NaN: the worst value
    return h


def youden(h, y):
    pos = y.sum()
    neg = len(y) - pos
    best = (-1.0, None, None, None)
    for t in np.unique(h[np.isfinite(h)]):
        pred = h >= t
        tpr = float((pred & (y == 1)).sum()) / pos
        fpr = float((pred & (y == 0)).sum()) / neg
        if tpr - fpr > best[0]:
            best = (tpr - fpr, float(t), tpr, fpr)
    return best


def logistic(h, y):
    m = np.isfinite(h)
    x = h[m]
    yy = y[m]
    mu, sd = x.mean(), x.std()
    z = np.c_[np.ones(len(x)), (x - mu) / sd]
    w = np.zeros(2)
    for _ in range(200):
        p = 1.0 / (1.0 + np.exp(-z @ w))
        g = z.T @ (yy - p)
        hess = (z * (p * (1 - p))[:, None]).T @ z
        step = np.linalg.solve(hess, g)
        w += step
        if np.abs(step).max() < 1e-12:
            break
    return float(w[0] - w[1] * mu / sd), float(w[1] / sd), int(m.sum())


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rows", default=os.path.join(ROOT, "notebooks-data/ablation/rows.csv"))
    ap.add_argument("--out", default=os.path.join(ROOT, "notebooks-data/flight/calibration.json"))
    ap.add_argument("--min-quality", type=float, default=0.35, help="q_min (paper: 0.35)")
    args = ap.parse_args()
    with open(args.rows) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit("calibrate.py: no rows in " + args.rows)
    y = np.array([float(r["trial_success_rate"]) >= 0.5 for r in rows], float)
    out = {
        "rows": os.path.relpath(args.rows, ROOT),
        "n_rows": len(rows),
        "n_success": int(y.sum()),
        "label": "trial_success_rate >= 0.5",
        "min_quality": args.min_quality,
        "score": "clamp(min_quality + slope * (h - threshold), 0, 1), slope = beta / beta_paper",
        "sources": {},
    }
    fits = {}
    for name, (column, kind) in SOURCES.items():
        h = transform(kind, [float(r[column]) for r in rows])
        j, t, tpr, fpr = youden(h, y)
        alpha, beta, n = logistic(h, y)
        fits[name] = dict(column=column, transform=kind, youden_j=j, threshold=t, tpr=tpr,
                          fpr=fpr, logistic_alpha=alpha, logistic_beta=beta, n_finite=n)
    beta_q = fits["paper"]["logistic_beta"]
    for name, fit in fits.items():
        if name != "paper":
            fit["slope"] = fit["logistic_beta"] / beta_q
            q_improve = 0.4
            fit["h_at_score_0"] = fit["threshold"] - args.min_quality / fit["slope"]
            fit["h_at_q_improve"] = fit["threshold"] + (q_improve - args.min_quality) / fit["slope"]
            fit["h_at_score_1"] = fit["threshold"] + (1 - args.min_quality) / fit["slope"]
        out["sources"][name] = fit
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    tmp = args.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(out, f, indent=2, sort_keys=True)
        f.write("\n")
    os.replace(tmp, args.out)
    for name, fit in fits.items():
        print("%-6s h_0 = %.9g (J %.4f, TPR %.3f, FPR %.3f)  beta = %.9g%s" % (
            name, fit["threshold"], fit["youden_j"], fit["tpr"], fit["fpr"], fit["logistic_beta"],
            "  slope = %.9g" % fit["slope"] if "slope" in fit else ""))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
