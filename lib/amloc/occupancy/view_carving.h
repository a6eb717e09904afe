// View carving (our addition, session 22; off by default): free space from
// the surfaces a keyframe saw, not only from the lines of its rays.
//
// A keyframe's rays carve one cell wide lines; in a barely textured room the
// space between them stays unknown (C = 0.5 > c_max) and the planner cannot
// fly there (docs/flight-experiments.md: the plain lab's turn, the plain
// stairs' goal). Here the mapped observations of one keyframe are joined by
// a Delaunay triangulation in its image (OpenCV's Subdiv2D). A triangle is
// kept as a piece of seen surface if
//   - each image edge is at most `max_edge_px` long (an object without marks
//     that hides the wall behind it leaves a hole wider than that between
//     the points around it: the triangles over it are dropped),
//   - its three points lie in front of the camera, within max_range (if > 0)
//     and `max_depth` (20 m), and their largest depth / smallest depth <=
//     `max_depth_ratio` (a triangle joining a
//     near object's edge to the wall behind spans an occlusion boundary).
// The plane through the triangle's three points is what the camera saw
// through it: nothing opaque lies between the camera and that plane inside
// the triangle's viewing cone, except what is too small to hide a point of a
// neighbouring triangle. Free space is the cone up to the plane minus
// `margin` (in depth, camera z).
//
// Occlusion check: a map point (of any keyframe; `blockers`) that projects
// into a kept triangle more than `margin` in front of its plane lies in the
// space the triangle would carve: something stands there (an obstacle's side
// that this keyframe sees edge-on or without marks, but another keyframe
// mapped), so the triangle is dropped.
//
// Rasterisation: a buffer of `buffer_px` x `buffer_px` pixel blocks over the
// image; a block is covered if its four corners lie in kept triangles, and
// its free depth is the least of the four corners' (plane depth - margin)
// (on one plane 1/z is affine in the image, so z's minimum over a block lies
// at a corner; across a ridge between two triangles the margin absorbs the
// difference). A cell (box of `resolution`) is carved if its eight corners
// lie in front of the camera and every block the bounding rectangle of their
// projections touches is covered with a free depth >= the largest corner
// depth: the whole box lies in the free space (its projection lies in that
// rectangle, and no point of it is deeper than its deepest corner). Cells
// that the test calls free are therefore free as a whole (every sub-cell).
//
// What it assumes: a surface between neighbouring mapped points (the marks
// of one wall) is continuous; an unmarked object narrower than max_edge_px
// in the image that stands in front of a marked wall and hides none of its
// points is carved through. Hence opt-in, and an ablation
// (docs/planning.md, docs/flight-experiments.md, "Session 22").
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"

namespace amloc {

struct ViewCarvingParams {
  double max_edge_px = 80.0;
  double max_depth_ratio = 1.25;
  double margin = 0.3;     // m, in camera depth
  double max_range = -1.0; // m; <= 0: none
  // Triangles with a point deeper than this (m, camera depth) are not kept:
  // the carving is for rooms, and it bounds the cells a view tests.
  double max_depth = 20.0;
  int buffer_px = 4;

  // Human-readable problems ("" if fine).
  std::string Check() const;
};

struct ViewVertex {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();  // observed pixel
  Eigen::Vector3d world = Eigen::Vector3d::Zero();  // the map point
  // Refresh: only triangles with at least one new vertex carve.
  bool is_new = true;
};

struct ViewCarvingResult {
  // Cell indices floor(x * (1 / resolution)) per axis (OctoMap's coordToKey
  // minus its offset) of the cells wholly inside the free space.
  std::vector<Eigen::Vector3i> cells;
  size_t triangles = 0;       // Delaunay triangles between observed points
  size_t triangles_kept = 0;  // kept as seen surface (and with a new vertex)
  size_t triangles_occluded = 0;  // of those, dropped by the occlusion check
};

// blockers: map points (world) for the occlusion check; null or empty: none.
ViewCarvingResult ViewCarvingCells(const Camera& camera, const Rigid3d& cam_from_world,
                                   const std::vector<ViewVertex>& vertices,
                                   const ViewCarvingParams& params, double resolution,
                                   const std::vector<Eigen::Vector3d>* blockers = nullptr);

}  // namespace amloc
