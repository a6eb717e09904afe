"""experiments/flight/collect.py: the last goal's position and the true
distance from a goal when it was declared reached, from hand-written run
folders (scene.json, report.json, ticks.csv, a goal CSV)."""

import json
import math
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "experiments" / "flight"))
import collect  # noqa: E402


def _run(tmp_path, goals, ticks, report, goal_file=None):
    """ticks: (goal_index, x, y, z) per tick."""
    run = tmp_path / "run"
    run.mkdir()
    if goals is not None:
        (run / "scene.json").write_text(json.dumps(dict(goals=[
            dict(id=i + 1, position=list(p), yaw=0.0) for i, p in enumerate(goals)])))
    (run / "report.json").write_text(json.dumps(report))
    lines = ["time,goal_index,true_x,true_y,true_z"]
    for t, (gi, x, y, z) in enumerate(ticks):
        lines.append("%g,%d,%g,%g,%g" % (0.1 * t, gi, x, y, z))
    (run / "ticks.csv").write_text("\n".join(lines) + "\n")
    rec = dict(command=["amloc", "fly", "--goals", str(goal_file)] if goal_file else ["amloc"])
    return str(run), rec


def test_the_first_tick_of_the_next_goal_index_is_where_the_goal_was_reached(tmp_path):
    goals = [(2.0, 0.0, 1.2), (0.0, 3.0, 1.2)]
    ticks = [(0, 0.0, 0.0, 1.2), (0, 1.9, 0.0, 1.2),  # still goal 0
             (1, 2.0, 0.3, 1.2),                      # goal 0 reached here: 0.3 m
             (1, 0.1, 2.9, 1.2), (2, 0.0, 3.0, 1.6)]  # goal 1 reached: 0.4 m
    d, rec = _run(tmp_path, goals, ticks, dict(goals_reached=2))
    assert math.isclose(collect.goal_true_error(d, json.load(open(d + "/report.json"))), 0.4)
    assert collect.last_goal_position(d, rec) == (0.0, 3.0, 1.2)


def test_the_report_field_wins_and_no_goal_reached_is_none(tmp_path):
    d, _ = _run(tmp_path, [(2.0, 0.0, 1.2)], [(0, 0.0, 0.0, 1.2), (1, 2.0, 0.0, 1.2)],
                dict(goals_reached=1, goal_true_errors_m=[0.12, 0.31]))
    assert collect.goal_true_error(d, dict(goals_reached=1, goal_true_errors_m=[0.12, 0.31])) == 0.31
    assert collect.goal_true_error(d, dict(goals_reached=0, goal_true_errors_m=[])) is None
    assert collect.goal_true_error(d, dict(goals_reached=0)) is None


def test_without_scene_the_goal_file_gives_the_last_goal_and_a_removed_one_none(tmp_path):
    gfile = tmp_path / "g.csv"
    gfile.write_text("id,tx,ty,tz,qw,qx,qy,qz\n1,1,0,1.2,1,0,0,0\n2,4,-1,1.5,1,0,0,0\n")
    d, rec = _run(tmp_path, None, [(0, 0.0, 0.0, 1.2)], dict(goals_reached=0), gfile)
    assert collect.last_goal_position(d, rec) == (4.0, -1.0, 1.5)
    gfile.unlink()
    assert collect.last_goal_position(d, rec) is None
    assert collect.closest_approach(d, rec) is None
