"""experiments/flight/calibrate_criteria.py: the criterion's h_0 on the
simulator from hand-written naive flights (ticks.csv) and an ablation
calibration."""

import json
import pathlib
import subprocess
import sys

SCRIPT = pathlib.Path(__file__).resolve().parents[2] / "experiments" / "flight" / \
    "calibrate_criteria.py"


def _flight(runs, variant, quality_good, quality_bad, lost_shift=0):
    """200 ticks at 0.1 s in periods of 40: 30 ticks good at quality_good,
    5 good at quality_bad, 5 lost (shifted by lost_shift ticks)."""
    d = runs / ("stairs__%s__stairs__s001" % variant)
    d.mkdir(parents=True)
    lines = ["time,phase,tracking,quality"]
    for k in range(200):
        i = k % 40
        q = quality_good if i < 30 else quality_bad
        lost = 35 + lost_shift <= i < 40 + lost_shift
        lines.append("%.1f,fly,%s,%g" % (0.1 * k, "lost" if lost else "good", q))
    (d / "ticks.csv").write_text("\n".join(lines) + "\n")


def _ablation(path):
    sources = {s: dict(threshold=80.0, slope=0.1) for s in ("d-opt", "e-opt", "t-opt")}
    path.write_text(json.dumps(dict(sources=sources)))


def _run(tmp_path, runs):
    out = tmp_path / "cal.json"
    p = subprocess.run([sys.executable, str(SCRIPT), "--runs", str(runs), "--experiments",
                        "stairs", "--ablation", str(tmp_path / "abl.json"), "--out", str(out)],
                       capture_output=True, text=True)
    return p, out


def test_thresholds_line_up_at_both_roc_optima(tmp_path):
    runs = tmp_path / "runs"
    # In every period ticks 0-24 are not followed by a loss within 1 s, 25-34
    # are (the last period's 30-34 have no full second after them): 125
    # positives, all at Q 0.3, and 25 + 20 negatives, 25 of them at Q 0.3.
    # Q >= 0.3 (the score >= 0.5) is the best cut, J = 1 - 25/45.
    _flight(runs, "naive", 0.3, 0.1)
    for s in ("d-opt", "e-opt", "t-opt"):
        _flight(runs, "naive-" + s, 0.5, 0.2)
    _ablation(tmp_path / "abl.json")
    p, out = _run(tmp_path, runs)
    assert p.returncode == 0, p.stderr
    j = json.loads(out.read_text())
    assert j["paper"]["roc"]["threshold"] == 0.3
    assert abs(j["paper"]["roc"]["youden_j"] - (1 - 25 / 45)) < 1e-12
    for s in ("d-opt", "e-opt", "t-opt"):
        c = j["sources"][s]
        assert c["roc_score"]["threshold"] == 0.5
        # h* = 80 + (0.5 - 0.35) / 0.1; h_0' = h* + (0.20 - 0.3) / 0.1.
        assert abs(c["h_star"] - 81.5) < 1e-9
        assert abs(c["criterion_threshold"] - 80.5) < 1e-9
    assert not (tmp_path / "cal.json.tmp").exists()


def test_flights_that_are_not_the_same_are_refused(tmp_path):
    runs = tmp_path / "runs"
    _flight(runs, "naive", 0.3, 0.1)
    _flight(runs, "naive-d-opt", 0.5, 0.2, lost_shift=-2)  # another flight
    _flight(runs, "naive-e-opt", 0.5, 0.2)
    _flight(runs, "naive-t-opt", 0.5, 0.2)
    _ablation(tmp_path / "abl.json")
    p, out = _run(tmp_path, runs)
    assert p.returncode != 0
    assert "naive-d-opt" in p.stderr and "tick for tick" in p.stderr
    assert not out.exists()
