"""experiments/flight/timeouts.py: the cause of a flight from hand-written
logs (run.json, report.json, ticks.csv and a goal CSV)."""

import json
import math
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "experiments" / "flight"))
import timeouts  # noqa: E402

TICK_COLUMNS = ["time", "phase", "mode", "true_x", "true_y", "true_z", "true_yaw"]


def _run(tmp_path, ticks, goal=(4.0, 0.0, 1.2), success=False):
    """A run folder with 100 s of ticks at 1 s: ticks is a function of the
    time t (0..99) returning (phase, mode, x, y, yaw)."""
    goals = tmp_path / "goals"
    goals.mkdir(parents=True, exist_ok=True)
    gpath = goals / "random-001.csv"
    gpath.write_text("id,tx,ty,tz,qw,qx,qy,qz\n1,%g,%g,%g,1,0,0,0\n" % goal)
    run = tmp_path / "runs" / "robustness__paper__random__s001"
    run.mkdir(parents=True)
    (run / "run.json").write_text(json.dumps(
        dict(seed=1, command=["amloc", "fly", "--goals", str(gpath)])))
    (run / "report.json").write_text(json.dumps(dict(success=success, localization_losses=0)))
    lines = [",".join(TICK_COLUMNS)]
    for t in range(100):
        phase, mode, x, y, yaw = ticks(t)
        lines.append("%d,%s,%s,%g,%g,1.2,%g" % (t, phase, mode, x, y, yaw))
    (run / "ticks.csv").write_text("\n".join(lines) + "\n")
    return str(run)


def test_reached_and_initialisation_failed(tmp_path):
    run = _run(tmp_path / "a", lambda t: ("fly", "goal", 0, 0, 0), success=True)
    assert timeouts.classify(run, str(tmp_path / "a"))[0] == "reached"
    run = _run(tmp_path / "b", lambda t: ("init", "init", 0, 0, 0))
    assert timeouts.classify(run, str(tmp_path / "b"))[0] == "init"


def test_hovering_a_third_of_the_flight_is_a_dead_end(tmp_path):
    # 34 of 100 ticks in hover: >= 1/3 of the 99 s; 32 would not be.
    run = _run(tmp_path / "a", lambda t: ("fly", "hover" if t < 34 else "goal", 0, 0, 0))
    cause, details = timeouts.classify(run, str(tmp_path / "a"))
    assert cause == "dead_end"
    assert details["hover_s"] == 34
    run = _run(tmp_path / "b", lambda t: ("fly", "hover" if t < 32 else "goal", 0, 0, 0))
    assert timeouts.classify(run, str(tmp_path / "b"))[0] != "dead_end"


def test_near_the_goal_and_slow_progress(tmp_path):
    # Straight toward the goal (4, 0): to 3.75 m (0.25 m short) or 3 m.
    run = _run(tmp_path / "a", lambda t: ("fly", "goal", min(3.75, 0.05 * t), 0, 0))
    cause, details = timeouts.classify(run, str(tmp_path / "a"))
    assert cause == "at_goal"
    assert abs(details["closest_m"] - 0.25) < 1e-9
    run = _run(tmp_path / "b", lambda t: ("fly", "goal", min(3.0, 0.05 * t), 0, 0))
    cause, details = timeouts.classify(run, str(tmp_path / "b"))
    assert cause == "other"
    assert details["bearing_deg"] == 0


def test_goal_behind_faced_late(tmp_path):
    # Goal at (-4, 0), start yaw 0: 180 deg off. Turning at 2 deg per s the
    # camera is within 45 deg of the goal's direction from t = 68 s (136 deg),
    # after a third of the flight (33 s); at 5 deg/s from t = 28 s, before.
    def turning(rate):
        return lambda t: ("fly", "explore", 0, 0, math.radians(rate * t))
    run = _run(tmp_path / "a", turning(2.0), goal=(-4.0, 0.0, 1.2))
    cause, details = timeouts.classify(run, str(tmp_path / "a"))
    assert cause == "behind"
    assert details["bearing_deg"] == 180
    assert details["faced_at_s"] == 68
    run = _run(tmp_path / "b", turning(5.0), goal=(-4.0, 0.0, 1.2))
    assert timeouts.classify(run, str(tmp_path / "b"))[0] == "other"
