"""experiments/flight/goals.py: the goal of a random world must be reachable
from the start (hand-built geometries, no CLI)."""

import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "experiments" / "flight"))
import goals  # noqa: E402


def _rect(name, origin, edge_u, edge_v):
    return dict(name=name, origin=list(origin), edge_u=list(edge_u), edge_v=list(edge_v))


def _room(lo, hi):
    """The four walls of an axis-aligned room (floor and ceiling are ignored
    by choose_goal)."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    h = z1 - z0
    return [
        _rect("room/wall-y", (x0, y0, z0), (x1 - x0, 0, 0), (0, 0, h)),
        _rect("room/wall+y", (x0, y1, z0), (x1 - x0, 0, 0), (0, 0, h)),
        _rect("room/wall-x", (x0, y0, z0), (0, y1 - y0, 0), (0, 0, h)),
        _rect("room/wall+x", (x1, y0, z0), (0, y1 - y0, 0), (0, 0, h)),
        _rect("room/floor", (x0, y0, z0), (x1 - x0, 0, 0), (0, y1 - y0, 0)),
    ]


def _box(name, lo, hi):
    """The four side faces and the top of a box on the floor."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    dx, dy, dz = x1 - x0, y1 - y0, z1 - z0
    return [
        _rect(name + "/-y", (x0, y0, z0), (dx, 0, 0), (0, 0, dz)),
        _rect(name + "/+y", (x0, y1, z0), (dx, 0, 0), (0, 0, dz)),
        _rect(name + "/-x", (x0, y0, z0), (0, dy, 0), (0, 0, dz)),
        _rect(name + "/+x", (x1, y0, z0), (0, dy, 0), (0, 0, dz)),
        _rect(name + "/top", (x0, y0, z1), (dx, 0, 0), (0, dy, 0)),
    ]


def _geometry(surfaces, lo=(-2, -5, 0), hi=(8, 5, 3)):
    return dict(start_position=[0, 0, 1.2], bounds_min=list(lo), bounds_max=list(hi),
                surfaces=_room(lo, hi) + surfaces)


def test_open_room_takes_the_farthest_free_point():
    # Room x in [-2, 8], y in [-5, 5]: the points 4 m from the start that are
    # >= 0.9 m from the walls are the circle's arc with |y| <= 4.1; on the
    # 0.25 grid only (4, 0) and (0, +-4) are exactly 4 m away; the grid order
    # (x, then y, ascending) takes (0, -4) first.
    p, yaw, d = goals.choose_goal(_geometry([]))
    assert d == 4.0
    np.testing.assert_allclose(p, [0.0, -4.0, 1.2])
    assert abs(yaw - (-np.pi / 2)) < 1e-12


def test_goal_behind_a_wall_across_the_room_is_not_chosen():
    # A floor-to-ceiling wall x in [2.75, 3] across the whole room, and two
    # pillars that leave no room for (0, +-4): without the reachability
    # check the farthest free point is (4, 0), 1 m beyond the wall. The
    # start's side: x <= 2.75 - 0.9 = 1.85, where no grid point is 4 m from
    # the start.
    wall = _box("obstacle0", (2.75, -5, 0), (3.0, 5, 3))
    pillars = _box("obstacle1", (-0.5, 3.0, 0), (0.5, 5, 3)) + \
        _box("obstacle2", (-0.5, -5, 0), (0.5, -3.0, 3))
    geometry = _geometry(wall + pillars)
    # The farthest point ignoring connectivity is behind the wall.
    unchecked = goals.choose_goal(geometry, passage=0.0)
    np.testing.assert_allclose(unchecked[0], [4.0, 0.0, 1.2])
    p, _, d = goals.choose_goal(geometry)
    assert p[0] <= 1.85
    assert d < 4.0


def test_goal_inside_a_large_obstacle_is_not_chosen():
    # A 4 x 4 m box x in [1.5, 5.5], |y| <= 2 floor to ceiling: its middle,
    # x in [2.4, 4.6], |y| <= 1.1, is >= 0.9 m from all of its faces; with
    # pillars blocking (0, +-4), the farthest such point, (4, 0), lies inside.
    box = _box("obstacle0", (1.5, -2, 0), (5.5, 2, 3))
    pillars = _box("obstacle1", (-0.5, 3.0, 0), (0.5, 5, 3)) + \
        _box("obstacle2", (-0.5, -5, 0), (0.5, -3.0, 3))
    geometry = _geometry(box + pillars)
    np.testing.assert_allclose(goals.choose_goal(geometry, passage=0.0)[0], [4.0, 0.0, 1.2])
    p, _, _ = goals.choose_goal(geometry)
    assert not (1.5 < p[0] < 5.5 and -2 < p[1] < 2)


def test_narrow_gap_does_not_connect():
    # The wall of the first test with a 0.6 m gap at y in [-0.3, 0.3]: the
    # gap's cells are at most 0.3 m from its edges, below the 0.4 m passage
    # (the vehicle's ball is 0.3 m), so (4, 0) stays unreachable; with a
    # 1.4 m gap it is reachable again.
    pillars = _box("obstacle1", (-0.5, 3.0, 0), (0.5, 5, 3)) + \
        _box("obstacle2", (-0.5, -5, 0), (0.5, -3.0, 3))

    def wall_with_gap(half):
        return _box("obstacle0", (2.75, -5, 0), (3.0, -half, 3)) + \
            _box("obstacle3", (2.75, half, 0), (3.0, 5, 3))

    p, _, _ = goals.choose_goal(_geometry(wall_with_gap(0.3) + pillars))
    assert p[0] <= 1.85
    p, _, _ = goals.choose_goal(_geometry(wall_with_gap(0.7) + pillars))
    np.testing.assert_allclose(p, [4.0, 0.0, 1.2])


def test_accept_takes_the_farthest_accepted_candidate():
    # The open room of the first test: (0, -4), (0, 4) and (4, 0) are the grid
    # points 4 m away, in that grid order. Refusing every point farther than
    # 3.9 m leaves the farthest at or below it; refusing the two at y = -4 and
    # y = 4 takes (4, 0); refusing all gives None.
    geometry = _geometry([])
    p, yaw, d = goals.choose_goal(geometry, accept=lambda q, _: abs(q[1]) < 3.9)
    np.testing.assert_allclose(p, [4.0, 0.0, 1.2])
    assert d == 4.0 and abs(yaw) < 1e-12
    p, _, d = goals.choose_goal(geometry, accept=lambda q, _: np.linalg.norm(q[:2]) <= 3.9)
    assert d <= 3.9
    assert d == max(np.hypot(x, y) for x in np.arange(-2, 8.01, 0.25)
                    for y in np.arange(-5, 5.01, 0.25) if np.hypot(x, y) <= 3.9 and
                    min(x + 2, 8 - x, y + 5, 5 - y) >= 0.9)
    assert goals.choose_goal(geometry, accept=lambda q, _: False) is None
    # The yaw handed to accept is the goal's: the direction from the start.
    seen = []
    goals.choose_goal(geometry, accept=lambda q, y: seen.append(y) or True)
    assert seen == [-np.pi / 2]
