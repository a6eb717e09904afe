"""experiments/flight/goal_views.py: the world's landmarks in the goal's view,
on a hand-built world whose only landmarks are five marks on one wall."""

import csv
import pathlib
import subprocess
import sys

import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "experiments" / "flight"))
import goal_views  # noqa: E402
from conftest import SOURCE_DIR, _binary  # noqa: E402

# tests/online/data/marks_world.yaml: a blank room (uniform texture: no
# landmarks) and a wall at x = 2.99 with five marks at (y, z) = (0, 1.2),
# (-1, 1.2), (1, 1.5), (-2.3, 1.2), (0, 2.8).
# The body at (0, 0, 1.2) looking along +x puts the camera (the AR.Drone's,
# 640 x 360 at f = 560 px: half-angles atan(320/560) = 29.7 deg across,
# atan(180/560) = 17.8 deg up) 0.2 m ahead, at x = 0.2: the view at 2.79 m
# spans |y| < 1.59 and |z - 1.2| < 0.90, the first three marks; looking
# along -x it sees the blank wall: none.
WORLD = SOURCE_DIR / "tests" / "online" / "data" / "marks_world.yaml"
SCRIPT = SOURCE_DIR / "experiments" / "flight" / "goal_views.py"


def _goal(path, qw, qz, x=0.0):
    path.write_text("id,tx,ty,tz,qw,qx,qy,qz\n1,%g,0,1.2,%r,0,0,%r\n" % (x, qw, qz))


def test_counts_the_marks_in_the_goal_view(tmp_path):
    binary = _binary()
    if not binary.exists():
        pytest.fail(f"the amloc CLI is not built: {binary} (set AMLOC_BINARY)")
    world = WORLD
    goals = tmp_path / "goals"
    goals.mkdir()
    _goal(goals / "marks-001.csv", 1.0, 0.0)  # yaw 0: the marked wall
    _goal(goals / "marks-002.csv", 0.0, 1.0)  # yaw 180 deg: the blank wall
    _goal(goals / "marks-003.csv", 1.0, 0.0, x=-3.0)  # 5.79 m away: |y| < 3.31, |z - 1.2| < 1.86
    subprocess.run([sys.executable, str(SCRIPT), "-o", str(tmp_path), "--amloc", str(binary),
                    "--world", str(world)], check=True, capture_output=True, text=True)
    rows = list(csv.DictReader(open(tmp_path / "goal_views.csv")))
    assert [int(r["seed"]) for r in rows] == [1, 2, 3]
    assert [int(r["in_view"]) for r in rows] == [3, 0, 5]
    assert float(rows[1]["goal_yaw_deg"]) == pytest.approx(180.0)
    assert not (tmp_path / "goal_views.csv.tmp").exists()


def test_a_bad_goal_file_is_one_error_naming_it(tmp_path):
    bad = tmp_path / "random-001.csv"
    bad.write_text("id,tx,ty,tz,qw,qx,qy,qz\n1,0,0,nan,1,0,0,0\n")
    with pytest.raises(ValueError, match="random-001.csv: record 1"):
        goal_views.read_goal(str(bad))
    bad.write_text("id,tx,ty,tz,qw,qx,qy,qz\n1,0,0,1.2,1,0,0,0\n2,1,0,1.2,1,0,0,0\n")
    with pytest.raises(ValueError, match="expected one goal, found 2"):
        goal_views.read_goal(str(bad))
    bad.write_text("id,tx,ty,tz,qw,qx,qy,qz\n1,0,0,1.2,one,0,0,0\n")
    with pytest.raises(ValueError, match="bad pose field"):
        goal_views.read_goal(str(bad))
