# A blank room (uniform texture: no landmarks) and a wall at x = 2.99 whose
# only landmarks are five marks, at (y, z) = (0, 1.2), (-1, 1.2), (1, 1.5),
# (-2.3, 1.2), (0, 2.8) (mark (a, b) = (y + 2.5, z) on the wall). Used by
# FlightLoop.ReportCountsTheWorldsLandmarksInEachGoalsView and
# tests/python/test_flight_goal_views.py.
format: amloc-world
version: 1
name: marks
start: {position: [0.0, 0.0, 1.2], yaw_deg: 0}
textures:
  blank: {type: uniform, base: 0.6}
  dots: {type: marks, base: 0.8, contrast: 0.6, marks: [[2.5, 1.2, 0.05], [1.5, 1.2, 0.05], [3.5, 1.5, 0.05], [0.2, 1.2, 0.05], [2.5, 2.8, 0.05]]}
surfaces:
  - {type: room, name: room, min: [-4.0, -3.0, 0.0], max: [3.0, 3.0, 3.0], texture: blank, floor_texture: blank, ceiling_texture: blank}
  - {type: plane, name: wall, origin: [2.99, -2.5, 0.0], u: [0.0, 5.0, 0.0], v: [0.0, 0.0, 3.0], texture: dots}
