#!/usr/bin/python3
"""Plots of an `amloc ablate` run (Debian's python3-matplotlib).

Usage: /usr/bin/python3 experiments/ablation/plot.py DIR [-o OUTDIR]

Reads DIR/rows.csv and DIR/summary.json and writes
  table1.png  the criteria at the point of loss (Table I protocol), as a
              fraction of the central view, per scene kind; the quality's
              absolute value next to the paper's numbers
  roc.png     ROC curves of predicting trial success (success rate >= 0.5)
  cost.png    cost per evaluation of each criterion (and of one trial), log scale
"""
import argparse
import csv
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

PAPER = {"sparse": (0.112, 0.061, 0.036, 0.183), "rich": (0.049, 0.054, 0.002, 0.177)}


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def roc(scores, labels):
    pairs = sorted(((s, l) for s, l in zip(scores, labels) if not math.isnan(s)),
                   key=lambda p: -p[0])
    npos = sum(l for _, l in pairs)
    nneg = len(pairs) - npos
    if npos == 0 or nneg == 0:
        return [0, 1], [0, 1]
    fpr, tpr, tp, fp, i = [0.0], [0.0], 0, 0, 0
    while i < len(pairs):
        j = i
        while j < len(pairs) and pairs[j][0] == pairs[i][0]:
            tp += pairs[j][1]
            fp += 1 - pairs[j][1]
            j += 1
        fpr.append(fp / nneg)
        tpr.append(tp / npos)
        i = j
    return fpr, tpr


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir")
    ap.add_argument("-o", "--out", default=None)
    a = ap.parse_args()
    out = a.out or a.dir
    os.makedirs(out, exist_ok=True)
    rows = read_rows(os.path.join(a.dir, "rows.csv"))
    summary = json.load(open(os.path.join(a.dir, "summary.json")))
    criteria = list(summary["criteria"].keys())

    # --- Table I
    kinds = sorted(summary.get("table1", {}).keys())
    if kinds:
        fig, axes = plt.subplots(1, 2, figsize=(13, 4.8),
                                 gridspec_kw={"width_ratios": [3, 1]})
        ax = axes[0]
        # The likelihood is not a localization criterion (its central-view
        # value is often ~0): left out of the relative plot, kept in the tables.
        rel = [c for c in criteria if c != "likelihood"]
        width = 0.8 / max(1, len(kinds))
        for k, kind in enumerate(kinds):
            t = summary["table1"][kind]["criteria"]
            means = [t[c]["fraction"]["mean"] if t[c]["fraction"]["mean"] is not None else 0
                     for c in rel]
            stds = [t[c]["fraction"]["std"] or 0 for c in rel]
            xs = [i + (k - (len(kinds) - 1) / 2) * width for i in range(len(rel))]
            ax.bar(xs, means, width, yerr=stds, capsize=2,
                   label="%s (%d losses)" % (kind, summary["table1"][kind]["losses"]))
        ax.set_xticks(range(len(rel)))
        ax.set_xticklabels(rel, rotation=35, ha="right")
        ax.set_ylim(0, 1.5)
        ax.set_ylabel("value at loss relative to the central view")
        ax.set_title("Table I protocol: criteria at the point of loss (relative)")
        ax.axhline(1.0, color="k", lw=0.5)
        ax.legend()
        ax = axes[1]
        labels, ours, ours_err, paper, paper_err = [], [], [], [], []
        for kind in kinds:
            q = summary["table1"][kind]["criteria"].get("quality")
            if not q:
                continue
            labels.append(kind)
            ours.append(q["mean"] or 0)
            ours_err.append(q["std"] or 0)
            p = PAPER.get(kind)
            paper.append(p[0] if p else float("nan"))
            paper_err.append(p[1] if p else 0)
        xs = range(len(labels))
        ax.bar([x - 0.2 for x in xs], ours, 0.4, yerr=ours_err, capsize=3, label="amloc")
        ax.bar([x + 0.2 for x in xs], paper, 0.4, yerr=paper_err, capsize=3, label="paper")
        ax.axhline(0.2, color="r", lw=0.8, ls="--")
        ax.set_xticks(list(xs))
        ax.set_xticklabels(labels)
        ax.set_ylabel("localization quality at loss")
        ax.set_title("quality at loss vs paper")
        ax.legend()
        fig.tight_layout()
        fig.savefig(os.path.join(out, "table1.png"), dpi=90)
        plt.close(fig)

    # --- ROC
    labels = [1 if float(r["trial_success_rate"]) >= 0.5 else 0 for r in rows]
    fig, ax = plt.subplots(figsize=(6.5, 6))
    for c in criteria:
        sign = 1.0 if summary["criteria"][c]["higher_is_better"] else -1.0
        scores = [sign * float(r[c]) for r in rows]
        fpr, tpr = roc(scores, labels)
        auc = summary["criteria"][c]["roc_auc"]
        ax.plot(fpr, tpr, lw=1.2, label="%s (AUC %s)" % (c, "%.3f" % auc if auc else "n/a"))
    ax.plot([0, 1], [0, 1], "k:", lw=0.8)
    ax.set_xlabel("false positive rate")
    ax.set_ylabel("true positive rate")
    ax.set_title("Predicting trial success (%d poses)" % len(rows))
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "roc.png"), dpi=90)
    plt.close(fig)

    # --- Cost
    groups, costs = [], []
    seen = set()
    for c in criteria:
        g = summary["criteria"][c]["time_group"]
        if g in seen:
            continue
        seen.add(g)
        t = summary["criteria"][c]["time_us_mean"]
        if t:
            groups.append(g)
            costs.append(t)
    if summary.get("trial_time_us_mean"):
        groups.append("one trial")
        costs.append(summary["trial_time_us_mean"])
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.bar(groups, costs, color="tab:gray")
    ax.set_yscale("log")
    ax.set_ylabel("microseconds per evaluation (mean)")
    ax.set_title("Cost per evaluation")
    for i, v in enumerate(costs):
        ax.text(i, v, "%.3g" % v, ha="center", va="bottom", fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "cost.png"), dpi=90)
    plt.close(fig)
    print("wrote", ", ".join(os.path.join(out, f) for f in ("table1.png", "roc.png", "cost.png")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
