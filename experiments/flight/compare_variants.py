#!/usr/bin/python3
"""Side-by-side success of flight variants, one group of bars per experiment.

Reads rows.csv files of collect.py (any number; a row is kept when its
(experiment, variant) pair is asked for) and draws, per experiment, one bar
per variant: the share of its flights that reached every goal, labelled
"reached/flown" and, where flights touched an obstacle, "c=N" (flights with
contacts). Nothing is extrapolated: a variant that did not fly an experiment
has no bar there.

    /usr/bin/python3 experiments/flight/compare_variants.py ROWS.csv [ROWS.csv ...] \\
        --variants paper-q-fa-subn,paper-q-fa-subn-rkrb-rt-kg-vc-fd-sc \\
        --experiments stairs,stairs_all,robustness [--labels baseline,recommended] \\
        [--experiment-labels "plain stairs,..."] -o out.png

An experiment may be named EXP=ALIAS to count rows of EXP under ALIAS (the
main batch's `stairs` and the ablations' `stairs_all` are the same six
flights: `--experiments stairs_all,stairs=stairs_all`).
"""
import argparse
import csv
import os
import sys
import tempfile


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rows", nargs="+", help="rows.csv files of collect.py")
    ap.add_argument("--variants", required=True, help="comma-separated, in bar order")
    ap.add_argument("--experiments", required=True,
                    help="comma-separated, in group order; EXP=ALIAS counts EXP's rows as ALIAS")
    ap.add_argument("--labels", help="legend labels of the variants (comma-separated)")
    ap.add_argument("--experiment-labels", help="axis labels of the groups (comma-separated)")
    ap.add_argument("--title", default="")
    ap.add_argument("-o", "--output", required=True, help="PNG")
    a = ap.parse_args()

    variants = a.variants.split(",")
    labels = a.labels.split(",") if a.labels else variants
    if len(labels) != len(variants):
        sys.exit("compare_variants.py: --labels: %d labels for %d variants" % (len(labels), len(variants)))
    alias, groups = {}, []
    for e in a.experiments.split(","):
        name, _, to = e.partition("=")
        alias[name] = to or name
        if (to or name) not in groups:
            groups.append(to or name)
    glabels = a.experiment_labels.split(",") if a.experiment_labels else groups
    if len(glabels) != len(groups):
        sys.exit("compare_variants.py: --experiment-labels: %d labels for %d experiments"
                 % (len(glabels), len(groups)))

    counts = {}  # (group, variant) -> [flown, reached, with contacts]
    seen = set()
    for path in a.rows:
        try:
            with open(path, newline="") as f:
                for i, r in enumerate(csv.DictReader(f), start=2):
                    for field in ("experiment", "variant", "seed", "success", "collisions"):
                        if r.get(field) is None:
                            sys.exit("compare_variants.py: %s: line %d: no field '%s'" % (path, i, field))
                    g = alias.get(r["experiment"])
                    if g is None or r["variant"] not in variants:
                        continue
                    key = (g, r["variant"], r["seed"], r.get("repetition", "0"))
                    if key in seen:
                        continue  # the same flight in two files
                    seen.add(key)
                    c = counts.setdefault((g, r["variant"]), [0, 0, 0])
                    c[0] += 1
                    c[1] += r["success"] == "True"
                    try:
                        c[2] += int(r["collisions"] or 0) > 0
                    except ValueError:
                        sys.exit("compare_variants.py: %s: line %d: field 'collisions': not a number"
                                 % (path, i))
        except OSError as e:
            sys.exit("compare_variants.py: %s: %s" % (path, e.strerror))
    if not counts:
        sys.exit("compare_variants.py: no row of the variants and experiments asked for")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    width = 0.8 / len(variants)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.5 + len(groups) * (0.3 * len(variants) + 0.4)), 4.5))
    for j, v in enumerate(variants):
        xs, ys, texts = [], [], []
        for i, g in enumerate(groups):
            c = counts.get((g, v))
            if not c:
                continue
            xs.append(i + (j - (len(variants) - 1) / 2) * width)
            ys.append(c[1] / c[0])
            texts.append("%d/%d" % (c[1], c[0]) + ("\nc=%d" % c[2] if c[2] else ""))
        bars = ax.bar(xs, ys, width * 0.95, label=labels[j])
        for x, y, t in zip(xs, ys, texts):
            ax.text(x, y + 0.01, t, ha="center", va="bottom", fontsize=6)
    ax.set_xticks(range(len(groups)))
    ax.set_xticklabels(glabels, fontsize=8)
    ax.set_ylim(0, 1.18)
    ax.set_ylabel("flights reaching every goal")
    if a.title:
        ax.set_title(a.title, fontsize=10)
    ax.legend(fontsize=7, loc="upper left", ncol=min(len(variants), 3))
    fig.tight_layout()
    out_dir = os.path.dirname(os.path.abspath(a.output))
    fd, tmp = tempfile.mkstemp(suffix=".png", dir=out_dir)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=120)
        os.replace(tmp, a.output)
    except BaseException:
        os.unlink(tmp)
        raise
    print("wrote", a.output)


if __name__ == "__main__":
    main()
