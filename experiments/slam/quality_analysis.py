#!/usr/bin/python3
"""Summarise notebooks-data/slam/quality-*/ (written by quality_run.sh).

Per run: frames, frames scored, quality mean by tracking state, Pearson and
Spearman correlation of the live-map quality with PTAM's found/attempted
ratio, and for every loss of tracking (a frame with a pose followed by a lost
frame) the quality of the last frames before it against the run's
distribution. Also the live-map vs snapshot vs final-map quality means.
Writes quality-summary.json and quality-summary.md into the folder given.
"""
import csv
import json
import math
import os
import sys


def load(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def pearson(a, b):
    n = len(a)
    if n < 3:
        return None
    ma, mb = sum(a) / n, sum(b) / n
    sab = sum((x - ma) * (y - mb) for x, y in zip(a, b))
    saa = sum((x - ma) ** 2 for x in a)
    sbb = sum((y - mb) ** 2 for y in b)
    return sab / math.sqrt(saa * sbb) if saa > 0 and sbb > 0 else None


def ranks(v):
    order = sorted(range(len(v)), key=lambda i: v[i])
    r = [0.0] * len(v)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and v[order[j + 1]] == v[order[i]]:
            j += 1
        for k in range(i, j + 1):
            r[order[k]] = (i + j) / 2.0
        i = j + 1
    return r


def mean(v):
    return sum(v) / len(v) if v else None


def analyse(folder):
    rows = load(os.path.join(folder, "quality.csv"))
    scored = [r for r in rows if r["evaluated"] == "1"]
    q = [float(r["quality"]) for r in scored]
    by_state = {}
    for r in scored:
        by_state.setdefault(r["state"], []).append(float(r["quality"]))
    pairs = [(float(r["quality"]), float(r["tracked"]) / float(r["attempted"]))
             for r in scored if r["attempted"] not in ("", "0")]
    qa, ra = [p[0] for p in pairs], [p[1] for p in pairs]
    losses = []
    for i in range(1, len(rows)):
        if rows[i]["state"] == "lost" and rows[i - 1]["state"] in ("good", "poor"):
            before = [float(rows[k]["quality"]) for k in range(max(0, i - 5), i)
                      if rows[k]["evaluated"] == "1"]
            last = before[-1] if before else None
            pct = (100.0 * sum(1 for v in q if v < last) / len(q)) if last is not None else None
            losses.append({"lost_at_frame": int(rows[i]["id"]),
                           "quality_last_5": before,
                           "quality_last": last,
                           "percentile_of_last_among_scored": pct})
    # Low quality (< 0.1) against the tracking state of the same frame and
    # of the next one (poor or lost).
    low = [r for r in scored if float(r["quality"]) < 0.1]
    nxt = [(float(rows[i]["quality"]), rows[i + 1]["state"]) for i in range(len(rows) - 1)
           if rows[i]["evaluated"] == "1"]
    bad = ("poor", "lost")
    nlow = [s for v, s in nxt if v < 0.1]
    nhigh = [s for v, s in nxt if v >= 0.1]
    out_low = {
        "frames_quality_below_0.1": len(low),
        "poor_share_quality_below_0.1": (sum(r["state"] == "poor" for r in low) / len(low)) if low else None,
        "poor_share_all_scored": (sum(r["state"] == "poor" for r in scored) / len(scored)) if scored else None,
        "next_poor_or_lost_given_below_0.1": [sum(s in bad for s in nlow), len(nlow)],
        "next_poor_or_lost_given_at_least_0.1": [sum(s in bad for s in nhigh), len(nhigh)],
    }
    out = {
        "low_quality": out_low,
        "frames": len(rows),
        "frames_scored": len(scored),
        "quality_mean": mean(q),
        "quality_min": min(q) if q else None,
        "quality_max": max(q) if q else None,
        "quality_mean_by_state": {k: mean(v) for k, v in sorted(by_state.items())},
        "frames_by_state": {k: sum(1 for r in rows if r["state"] == k)
                            for k in sorted(set(r["state"] for r in rows))},
        "pearson_quality_found_ratio": pearson(qa, ra),
        "spearman_quality_found_ratio": pearson(ranks(qa), ranks(ra)) if len(qa) >= 3 else None,
        "correlation_frames": len(pairs),
        "losses": losses,
    }
    for name in ("quality-snapshots.csv", "quality-final-map.csv"):
        p = os.path.join(folder, name)
        if os.path.exists(p):
            rr = [r for r in load(p) if r["evaluated"] == "1"]
            out[name.replace(".csv", "") + "_mean"] = mean([float(r["quality"]) for r in rr])
            out[name.replace(".csv", "") + "_scored"] = len(rr)
    s = json.load(open(os.path.join(folder, "summary.json")))
    out["tracked_share"] = s.get("tracked_share")
    out["keyframes"] = s.get("keyframes")
    out["quality_build_ms_mean"] = s.get("quality", {}).get("build_ms_mean")
    out["quality_eval_ms_mean"] = s.get("quality", {}).get("eval_ms_mean")
    return out


def fmt(v, spec="%.3f"):
    return "-" if v is None else spec % v


def main():
    root = sys.argv[1]
    res = {}
    for d in sorted(os.listdir(root)):
        if d.startswith("quality-") and os.path.isdir(os.path.join(root, d)):
            res[d[len("quality-"):]] = analyse(os.path.join(root, d))
    json.dump(res, open(os.path.join(root, "quality-summary.json"), "w"), indent=2)
    lines = ["| run | frames | scored | quality mean (good / poor) | Pearson / Spearman vs found/attempted "
             "| live / snapshots / final map mean | losses: frame, last quality (percentile) "
             "| poor share: q < 0.1 / all | next frame poor or lost: q < 0.1 / q >= 0.1 |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, r in res.items():
        st = r["quality_mean_by_state"]
        loss = "; ".join("%d: %s (%s %%)" % (l["lost_at_frame"], fmt(l["quality_last"]),
                                             fmt(l["percentile_of_last_among_scored"], "%.0f"))
                         for l in r["losses"]) or "none"
        lo = r["low_quality"]
        nl, nh = lo["next_poor_or_lost_given_below_0.1"], lo["next_poor_or_lost_given_at_least_0.1"]
        lines.append("| %s | %d | %d | %s (%s / %s) | %s / %s | %s / %s / %s | %s | %s / %s | %d/%d / %d/%d |" % (
            name, r["frames"], r["frames_scored"], fmt(r["quality_mean"]), fmt(st.get("good")),
            fmt(st.get("poor")), fmt(r["pearson_quality_found_ratio"], "%.2f"),
            fmt(r["spearman_quality_found_ratio"], "%.2f"), fmt(r["quality_mean"]),
            fmt(r.get("quality-snapshots_mean")), fmt(r.get("quality-final-map_mean")), loss,
            fmt(lo["poor_share_quality_below_0.1"], "%.2f"), fmt(lo["poor_share_all_scored"], "%.2f"),
            nl[0], nl[1], nh[0], nh[1]))
    open(os.path.join(root, "quality-summary.md"), "w").write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
