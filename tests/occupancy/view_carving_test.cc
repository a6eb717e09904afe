#include "amloc/occupancy/view_carving.h"

#include <cmath>
#include <set>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "amloc/occupancy/occupancy_map.h"

namespace amloc {
namespace {

// The AR.Drone's camera (640 x 360, f = 560 px), at the world origin looking
// along +z: world = camera frame.
Camera TestCamera() { return Camera::Pinhole(1, 640, 360, 560, 560, 320, 180); }

Eigen::Vector2d Pixel(const Eigen::Vector3d& X) {
  return Eigen::Vector2d(320 + 560 * X.x() / X.z(), 180 + 560 * X.y() / X.z());
}

// Points on the wall z = depth, every `step` m over x in [-2, 2], y in [-1, 1]
// (35 px apart at 4 m with step 0.25), minus those `hidden` says.
template <typename Hidden>
std::vector<ViewVertex> Wall(double depth, double step, const Hidden& hidden) {
  std::vector<ViewVertex> v;
  const int nx = int(std::lround(4.0 / step)), ny = int(std::lround(2.0 / step));
  for (int i = 0; i <= nx; ++i)
    for (int j = 0; j <= ny; ++j) {
      const Eigen::Vector3d X(-2.0 + i * step, -1.0 + j * step, depth);
      if (hidden(X)) continue;
      v.push_back({Pixel(X), X, true});
    }
  return v;
}
std::vector<ViewVertex> Wall(double depth, double step) {
  return Wall(depth, step, [](const Eigen::Vector3d&) { return false; });
}

using CellSet = std::set<std::tuple<int, int, int>>;
CellSet Cells(const ViewCarvingResult& r) {
  CellSet s;
  for (const auto& c : r.cells) s.emplace(c.x(), c.y(), c.z());
  return s;
}

// The eight corners of cell (i, j, k) at 0.1 m.
std::vector<Eigen::Vector3d> Corners(int i, int j, int k) {
  std::vector<Eigen::Vector3d> c;
  for (int n = 0; n < 8; ++n)
    c.emplace_back(0.1 * (i + (n >> 2)), 0.1 * (j + ((n >> 1) & 1)), 0.1 * (k + (n & 1)));
  return c;
}

TEST(ViewCarving, CarvesTheWallsViewingConeUpToTheMargin) {
  // A flat wall at 4 m seen head-on; the points span pixels [40, 600] x
  // [40, 320]. The free space is the cone over that rectangle up to depth
  // 4 - 0.3 = 3.7 m. With 4 px blocks a cell is carved exactly if its
  // corners project into [40, 600) x [40, 320) and none is deeper than 3.7 m.
  // Checked away from those boundaries (0.5 px, 1 mm) against that rule.
  const ViewCarvingParams p;  // 80 px, ratio 1.25, margin 0.3
  const ViewCarvingResult r = ViewCarvingCells(TestCamera(), Rigid3d(), Wall(4.0, 0.25), p, 0.1);
  EXPECT_GT(r.triangles_kept, 200u);
  EXPECT_EQ(r.triangles_kept, r.triangles);  // a plane: every triangle kept
  const CellSet carved = Cells(r);
  int inside = 0, outside = 0, near_boundary = 0;
  for (int i = -25; i < 25; ++i)
    for (int j = -12; j < 12; ++j)
      for (int k = 0; k < 45; ++k) {
        double umin = 1e9, umax = -1e9, vmin = 1e9, vmax = -1e9, zmin = 1e9, zmax = 0;
        for (const Eigen::Vector3d& c : Corners(i, j, k)) {
          zmin = std::min(zmin, c.z());
          zmax = std::max(zmax, c.z());
          if (c.z() <= 0) continue;
          const Eigen::Vector2d px = Pixel(c);
          umin = std::min(umin, px.x());
          umax = std::max(umax, px.x());
          vmin = std::min(vmin, px.y());
          vmax = std::max(vmax, px.y());
        }
        const bool in = zmin > 0 && umin >= 40.5 && umax <= 599.5 && vmin >= 40.5 &&
                        vmax <= 319.5 && zmax <= 3.699;
        const bool out = zmin <= 0 || umin < 39.5 || umax > 600.5 || vmin < 39.5 ||
                         vmax > 320.5 || zmax > 3.701;
        const bool got = carved.count({i, j, k}) > 0;
        if (in) {
          ++inside;
          EXPECT_TRUE(got) << "cell " << i << " " << j << " " << k;
        } else if (out) {
          ++outside;
          EXPECT_FALSE(got) << "cell " << i << " " << j << " " << k;
        } else {
          ++near_boundary;
        }
      }
  EXPECT_GT(inside, 5000);
  EXPECT_GT(outside, 5000);
  // Nothing behind the margin: the last carved layer ends at 3.7 m.
  for (const auto& [i, j, k] : carved) EXPECT_LE(k, 36);
  EXPECT_GT(carved.count({0, 0, 35}), 0u);
}

TEST(ViewCarving, AnUnmarkedBoxHidingTheWallIsNotCarved) {
  // A box without marks, x, y in [-0.3, 0.3], z in [2, 2.6], hides the wall
  // points behind its front face (|x|, |y| < 0.6 at 4 m): a hole of 1.5 m
  // (210 px) between the points around it. With 80 px edges no triangle
  // spans it; with 1000 px the Delaunay triangles over the hole carve
  // through the box.
  const auto hidden = [](const Eigen::Vector3d& X) {
    return std::abs(X.x()) < 0.6 && std::abs(X.y()) < 0.6;
  };
  const auto in_box = [](int i, int j, int k) {
    // The cell box [0.1 i, 0.1 (i + 1)] ... intersects the box.
    return i + 1 > -3 && i < 3 && j + 1 > -3 && j < 3 && k + 1 > 20 && k < 26;
  };
  const auto box_cells = [&](const ViewCarvingResult& r) {
    int n = 0;
    for (const auto& [i, j, k] : Cells(r)) n += in_box(i, j, k);
    return n;
  };
  ViewCarvingParams p;
  const ViewCarvingResult tight = ViewCarvingCells(TestCamera(), Rigid3d(), Wall(4.0, 0.25, hidden), p, 0.1);
  EXPECT_GT(tight.cells.size(), 2000u);  // the rest of the cone is carved
  EXPECT_EQ(box_cells(tight), 0);
  p.max_edge_px = 1000;
  const ViewCarvingResult loose = ViewCarvingCells(TestCamera(), Rigid3d(), Wall(4.0, 0.25, hidden), p, 0.1);
  EXPECT_GT(box_cells(loose), 20);
}

TEST(ViewCarving, TrianglesAcrossADepthStepAreDropped) {
  // A box, x, y in [-0.5, 0.5], z in [2, 2.6], with marks on the middle of
  // its front face only (points at z = 2 over |x|, |y| <= 0.25, 70 px); it
  // hides the wall points with |x|, |y| <= 1 at 4 m. Triangles joining the
  // face's points to the wall's span an occlusion boundary (depth ratio 2).
  // With ratio 1.25 they are dropped: nothing behind the face is carved, the
  // face's own triangles carve before it (up to 1.7 m). With ratio 3 the
  // joined triangles carve into the box behind the face's unmarked rim.
  const auto hidden = [](const Eigen::Vector3d& X) {
    return std::abs(X.x()) <= 1.0 && std::abs(X.y()) <= 1.0;
  };
  std::vector<ViewVertex> v = Wall(4.0, 0.25, hidden);
  for (int i = -2; i <= 2; ++i)
    for (int j = -2; j <= 2; ++j) {
      const Eigen::Vector3d X(0.125 * i, 0.125 * j, 2.0);
      v.push_back({Pixel(X), X, true});
    }
  const auto in_box = [](int i, int j, int k) {
    return i + 1 > -5 && i < 5 && j + 1 > -5 && j < 5 && k + 1 > 20 && k < 26;
  };
  ViewCarvingParams p;
  p.max_edge_px = 1000;
  const ViewCarvingResult strict = ViewCarvingCells(TestCamera(), Rigid3d(), v, p, 0.1);
  int into = 0, before_face = 0;
  for (const auto& [i, j, k] : Cells(strict)) {
    into += in_box(i, j, k);
    before_face += i >= -1 && i <= 0 && j >= -1 && j <= 0 && k == 15;  // z in [1.5, 1.6]
  }
  EXPECT_EQ(into, 0);
  EXPECT_EQ(before_face, 4);
  EXPECT_LT(strict.triangles_kept, strict.triangles);
  p.max_depth_ratio = 3.0;
  const ViewCarvingResult lax = ViewCarvingCells(TestCamera(), Rigid3d(), v, p, 0.1);
  into = 0;
  for (const auto& [i, j, k] : Cells(lax)) into += in_box(i, j, k);
  EXPECT_GT(into, 0);
}

TEST(ViewCarving, AMapPointInFrontOfATriangleDropsIt) {
  // The wall at 4 m, and one map point this keyframe does not observe (an
  // obstacle's edge another keyframe mapped) at (0.06, 0.04, 2): the
  // triangle it projects into is dropped, so the ray through it is not
  // carved anywhere (before or behind the point); a point on the wall's
  // plane, or behind it, drops nothing.
  const std::vector<ViewVertex> wall = Wall(4.0, 0.25);
  const ViewCarvingParams p;
  const ViewCarvingResult open = ViewCarvingCells(TestCamera(), Rigid3d(), wall, p, 0.1);
  const Eigen::Vector3d blocker(0.06, 0.04, 2.0);
  const std::vector<Eigen::Vector3d> blockers = {blocker, Eigen::Vector3d(0.5, 0.3, 4.05),
                                                 Eigen::Vector3d(-0.5, 0.2, 3.8)};
  const ViewCarvingResult guarded = ViewCarvingCells(TestCamera(), Rigid3d(), wall, p, 0.1, &blockers);
  EXPECT_EQ(guarded.triangles_occluded, 1u);
  EXPECT_EQ(guarded.triangles_kept, open.triangles_kept);
  const CellSet a = Cells(open), b = Cells(guarded);
  EXPECT_LT(b.size(), a.size());
  for (const auto& c : b) EXPECT_GT(a.count(c), 0u);  // only ever fewer cells
  // The cells holding the blocker's ray at 1.5, 2 and 3 m: carved without
  // the check, not with it.
  for (double t : {0.75, 1.0, 1.5}) {
    const Eigen::Vector3d q = t * blocker;
    const std::tuple<int, int, int> c(int(std::floor(q.x() * 10)), int(std::floor(q.y() * 10)),
                                      int(std::floor(q.z() * 10)));
    EXPECT_GT(a.count(c), 0u) << t;
    EXPECT_EQ(b.count(c), 0u) << t;
  }
}

TEST(ViewCarving, RefreshCarvesOnlyTrianglesWithANewVertex) {
  std::vector<ViewVertex> v = Wall(4.0, 0.25);
  for (auto& x : v) x.is_new = x.world.x() > 0.9;  // the right part is new
  const ViewCarvingResult r = ViewCarvingCells(TestCamera(), Rigid3d(), v, ViewCarvingParams(), 0.1);
  const CellSet s = Cells(r);
  EXPECT_GT(s.size(), 100u);
  // In front of the old part (x < 0.5 at 3.5 m: u < 400 px) nothing.
  for (const auto& [i, j, k] : s) {
    const double x_over_z = 0.1 * (i + 1) / (0.1 * k);
    EXPECT_GT(x_over_z, 0.5 / 3.5) << i << " " << j << " " << k;
  }
  EXPECT_LT(r.triangles_kept, r.triangles);
}

TEST(ViewCarving, TooFewPointsOrPointsBehindCarveNothing) {
  std::vector<ViewVertex> v = Wall(4.0, 0.25);
  v.resize(2);
  EXPECT_TRUE(ViewCarvingCells(TestCamera(), Rigid3d(), v, ViewCarvingParams(), 0.1).cells.empty());
  // Every point behind the camera (a bad pose): no triangle is kept.
  std::vector<ViewVertex> behind = Wall(4.0, 0.25);
  for (auto& x : behind) x.world.z() = -4.0;
  const ViewCarvingResult r = ViewCarvingCells(TestCamera(), Rigid3d(), behind, ViewCarvingParams(), 0.1);
  EXPECT_EQ(r.triangles_kept, 0u);
  EXPECT_TRUE(r.cells.empty());
  // A corrupt observation (NaN, or far off the image) takes no part: the
  // others carve as without it.
  std::vector<ViewVertex> corrupt = Wall(4.0, 0.25);
  const size_t clean = ViewCarvingCells(TestCamera(), Rigid3d(), corrupt, ViewCarvingParams(), 0.1).cells.size();
  corrupt.push_back({Eigen::Vector2d(std::nan(""), 10.0), Eigen::Vector3d(0, 0, 4), true});
  corrupt.push_back({Eigen::Vector2d(1e12, 10.0), Eigen::Vector3d(0, 0, 4), true});
  corrupt.push_back({Eigen::Vector2d(100.0, 10.0), Eigen::Vector3d(std::nan(""), 0, 4), true});
  EXPECT_EQ(ViewCarvingCells(TestCamera(), Rigid3d(), corrupt, ViewCarvingParams(), 0.1).cells.size(),
            clean);
  // Points beyond max_range, or deeper than max_depth.
  ViewCarvingParams p;
  p.max_range = 3.0;
  EXPECT_TRUE(ViewCarvingCells(TestCamera(), Rigid3d(), Wall(4.0, 0.25), p, 0.1).cells.empty());
  p = ViewCarvingParams();
  p.max_depth = 3.9;
  EXPECT_TRUE(ViewCarvingCells(TestCamera(), Rigid3d(), Wall(4.0, 0.25), p, 0.1).cells.empty());
  p.max_depth = 4.1;
  EXPECT_FALSE(ViewCarvingCells(TestCamera(), Rigid3d(), Wall(4.0, 0.25), p, 0.1).cells.empty());
}

TEST(ViewCarvingParams, CheckNamesBadValues) {
  EXPECT_EQ(ViewCarvingParams().Check(), "");
  ViewCarvingParams p;
  p.max_edge_px = 0;
  EXPECT_NE(p.Check().find("max_edge_px"), std::string::npos);
  p = ViewCarvingParams();
  p.max_depth_ratio = 0.9;
  EXPECT_NE(p.Check().find("max_depth_ratio"), std::string::npos);
  p = ViewCarvingParams();
  p.margin = -1;
  EXPECT_NE(p.Check().find("margin"), std::string::npos);
  p = ViewCarvingParams();
  p.max_depth = 0;
  EXPECT_NE(p.Check().find("max_depth"), std::string::npos);
  OccupancyOptions o;
  o.view_carving = true;
  o.view_carving_params.buffer_px = 0;
  EXPECT_NE(o.Check().find("buffer_px"), std::string::npos);
}

// One keyframe at the origin looking along +x (world z up) at a wall x = 4
// with points every 0.25 m; features at their projections. Without
// `right_part` the points at world y < -0.9 (the image's right) are in the
// map but not observed: the same feature indices and point ids, so a map
// with them is the same keyframe grown.
Map WallMap(bool right_part) {
  Map map;
  map.AddCamera(TestCamera());
  Keyframe kf;
  kf.id = 1;
  kf.camera_id = 1;
  // cam z = world x, cam x = -world y, cam y = -world z.
  Eigen::Matrix3d R;
  R << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  kf.cam_from_world = Rigid3d(Eigen::Quaterniond(R), Eigen::Vector3d::Zero());
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i <= 16; ++i)
    for (int j = 0; j <= 8; ++j) {
      const Eigen::Vector3d X(4.0, -2.0 + 0.25 * i, -1.0 + 0.25 * j);
      pts.push_back(X);
      Feature f;
      f.xy = Pixel(R * X);
      kf.features.push_back(f);
    }
  map.AddKeyframe(kf);
  for (size_t n = 0; n < pts.size(); ++n) {
    Point3D p;
    p.xyz = pts[n];
    const point3D_t id = map.AddPoint(p);
    if (right_part || pts[n].y() > -0.9) map.AddObservation(id, TrackElement{1, feature_t(n)});
  }
  return map;
}

TEST(OccupancyMap, ViewCarvingFreesTheSpaceBetweenTheRays) {
  const Map map = WallMap(true);
  OccupancyOptions o;
  o.initial_free_space = false;
  o.keyframe_free_radius = 0.0;
  const OccupancyMap rays = OccupancyMap::FromMap(map, o);
  o.view_carving = true;
  const OccupancyMap carved = OccupancyMap::FromMap(map, o);
  const double miss = 1.0 / (1.0 + std::exp(-std::log(0.4 / 0.6)));
  // Between the rays, 3 m out (the rays pass at y, z = 0.0625 k x there:
  // 0.1875-0.194 and 0.375-0.3875 for k = 1, 2 in the cell x in [3, 3.1]):
  // unknown with rays only, free (one miss) with the carving.
  const Eigen::Vector3d between(3.05, 0.25, 0.25);
  EXPECT_FALSE(rays.IsKnown(between));
  EXPECT_NEAR(carved.Occupancy(between), miss, 1e-6);
  // The wall's points stay occupied, the margin before them unknown.
  EXPECT_TRUE(carved.IsOccupied(Eigen::Vector3d(4.0, 0.0, 0.0)));
  EXPECT_FALSE(carved.IsKnown(Eigen::Vector3d(3.85, 0.15, 0.15)));
  // The vehicle's ball at 2 m is free with the carving (one miss: 0.4, the
  // planner's c_max), not without.
  EXPECT_LE(carved.CollisionProbability(Eigen::Vector3d(2.0, 0.0, 0.0)), miss + 1e-6);
  EXPECT_GE(rays.CollisionProbability(Eigen::Vector3d(2.0, 0.0, 0.0)), 0.5);
  EXPECT_GT(carved.Stats().num_view_carved_cells, 1000u);
  EXPECT_GT(carved.Stats().num_view_triangles, 100u);
  EXPECT_EQ(rays.Stats().num_view_carved_cells, 0u);
}

TEST(OccupancyMap, ViewCarvingOfLatePointsCarvesTheirTrianglesOnly) {
  // The keyframe first observes the wall's left part, then the right part's
  // points get observed by it too (as a SLAM that triangulates them with a
  // later keyframe): the refresh carves in front of the new part and leaves
  // the cells in front of the old part as they were.
  OccupancyOptions o;
  o.initial_free_space = false;
  o.keyframe_free_radius = 0.0;
  o.view_carving = true;
  OccupancyMap occ = OccupancyMap::FromMap(WallMap(false), o);
  // Cells no ray crosses (see above), before the old and the new part.
  const Eigen::Vector3d old_part(3.05, 0.25, 0.25), new_part(3.05, -1.25, 0.25);
  const double before = occ.Occupancy(old_part);
  EXPECT_LT(before, 0.5);
  EXPECT_FALSE(occ.IsKnown(new_part));
  const size_t cells_before = occ.Stats().num_view_carved_cells;
  EXPECT_EQ(occ.InsertKeyframes(WallMap(true)), 0u);  // no new keyframe: a refresh
  EXPECT_GT(occ.Stats().num_late_rays_inserted, 0u);
  EXPECT_GT(occ.Stats().num_view_carved_cells, cells_before);
  EXPECT_EQ(occ.Occupancy(old_part), before);
  EXPECT_LT(occ.Occupancy(new_part), 0.5);
}

}  // namespace
}  // namespace amloc
