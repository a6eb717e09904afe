"""Collects notebooks-data/slam/*/summary.json + eval.json into results.md/.json."""
import json
import os
import sys

out = sys.argv[1]
rows = []
for name in sorted(os.listdir(out)):
    d = os.path.join(out, name)
    s_path = os.path.join(d, "summary.json")
    if not os.path.isfile(s_path) or name.startswith("quality-"):
        continue  # quality-* are quality_run.sh's (quality-summary.md)
    s = json.load(open(s_path))
    e_path = os.path.join(d, "eval.json")
    e = json.load(open(e_path)) if os.path.isfile(e_path) else {}
    rows.append({
        "run": name,
        "status": s["status"],
        "frames": s["frames_processed"],
        "tracked_share": s["tracked_share"],
        "keyframes": s["keyframes"],
        "points": s["points"],
        "relocalisations": s["relocalisations"],
        "mapping": s["mapping"],
        "ms_tracking_mean": s["ms_tracking_mean"],
        "ms_tracking_p95": s["ms_tracking_p95"],
        "cpu_ms_tracking_mean": s.get("cpu_ms_tracking_mean", float("nan")),
        "cpu_ms_tracking_p95": s.get("cpu_ms_tracking_p95", float("nan")),
        "ms_frame_mean": s["ms_frame_mean"],
        "ms_frame_p95": s["ms_frame_p95"],
        "ba_ms_mean": s["ba_ms_mean"],
        "ate_rmse_m": e.get("ate_rmse_m"),
        "truth_length_m": e.get("truth_length_m"),
        "rpe_trans_rmse_m": e.get("rpe_trans_rmse_m"),
        "rpe_rot_rmse_deg": e.get("rpe_rot_rmse_deg"),
        "poses_associated": e.get("poses_associated"),
    })
json.dump(rows, open(os.path.join(out, "results.json"), "w"), indent=2)


def f(x, fmt):
    return "-" if x is None else fmt % x


lines = ["| run | status | frames | tracked | KFs | points | reloc | mapping | tracking CPU ms mean / p95 | tracking wall ms mean / p95 | frame ms mean / p95 | BA ms | ATE rmse (m) / path (m) | RPE trans (m) / rot (deg) |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
for r in rows:
    lines.append("| %s | %s | %d | %.1f %% | %d | %d | %d | %s | %.1f / %.1f | %.1f / %.1f | %.1f / %.1f | %.0f | %s / %s | %s / %s |" % (
        r["run"], r["status"], r["frames"], 100 * r["tracked_share"], r["keyframes"], r["points"],
        r["relocalisations"], r["mapping"], r["cpu_ms_tracking_mean"], r["cpu_ms_tracking_p95"], r["ms_tracking_mean"], r["ms_tracking_p95"],
        r["ms_frame_mean"], r["ms_frame_p95"], r["ba_ms_mean"], f(r["ate_rmse_m"], "%.3f"),
        f(r["truth_length_m"], "%.2f"), f(r["rpe_trans_rmse_m"], "%.3f"), f(r["rpe_rot_rmse_deg"], "%.3f")))
open(os.path.join(out, "results.md"), "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
