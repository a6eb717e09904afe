#include <gtest/gtest.h>

#include "amloc/map/map_stats.h"
#include "common/test_util.h"

namespace amloc {
namespace {

TEST(MapStats, HandComputedTwoPointMap) {
  Map map;
  map.AddCamera(Camera::Pinhole(1, 640, 480, 500, 500, 320, 240));
  for (keyframe_t id : {1u, 2u}) {
    Keyframe kf;
    kf.id = id;
    kf.camera_id = 1;
    kf.name = "k" + std::to_string(id);
    kf.features.resize(3);
    map.AddKeyframe(kf);
  }
  Point3D a;
  a.xyz = {0, 0, 5};
  Point3D b;
  b.xyz = {1, -1, 10};
  map.AddPoint(a);
  map.AddPoint(b);
  // Point 1 projects to (320, 240) in both identity keyframes; point 2 to
  // (320 + 50, 240 - 50).
  map.keyframe(1).features[0].xy = {323, 244};  // error 5
  map.keyframe(2).features[0].xy = {320, 240};  // error 0
  map.keyframe(1).features[1].xy = {370, 190};  // error 0
  map.keyframe(2).features[1].xy = {370, 202};  // error 12
  map.AddObservation(1, {1, 0});
  map.AddObservation(1, {2, 0});
  map.AddObservation(2, {1, 1});
  map.AddObservation(2, {2, 1});
  const MapStats s = ComputeMapStats(map);
  EXPECT_EQ(s.num_cameras, 1u);
  EXPECT_EQ(s.num_keyframes, 2u);
  EXPECT_EQ(s.num_points, 2u);
  EXPECT_EQ(s.num_observations, 4u);
  EXPECT_EQ(s.num_unmapped_features, 2u);
  EXPECT_DOUBLE_EQ(s.mean_track_length, 2.0);
  EXPECT_MATRIX_NEAR(s.bbox_min, Eigen::Vector3d(0, -1, 5), 0);
  EXPECT_MATRIX_NEAR(s.bbox_max, Eigen::Vector3d(1, 0, 10), 0);
  // Errors {5, 0, 0, 12}: RMSE = sqrt(169/4) = 6.5, median = 2.5, max = 12.
  EXPECT_NEAR(s.reprojection_rmse_px, 6.5, 1e-9);
  EXPECT_NEAR(s.reprojection_median_px, 2.5, 1e-9);
  EXPECT_NEAR(s.reprojection_max_px, 12.0, 1e-9);
  ASSERT_EQ(s.keyframes.size(), 2u);
  EXPECT_EQ(s.keyframes[1].name, "k2");
  EXPECT_EQ(s.keyframes[1].num_features, 3u);
  EXPECT_EQ(s.keyframes[1].num_mapped, 2u);
}

}  // namespace
}  // namespace amloc
