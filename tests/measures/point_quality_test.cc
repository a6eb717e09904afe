#include "amloc/measures/point_quality.h"

#include <cmath>

#include <gtest/gtest.h>

namespace amloc {
namespace {

TEST(UpperQuartile, LinearInterpolationByHand) {
  // n = 5: h = 0.75 * 4 = 3 -> the 4th order statistic.
  EXPECT_EQ(UpperQuartile({5, 1, 4, 2, 3}), 4.0);
  // n = 4: h = 2.25 -> x[2] + 0.25 (x[3] - x[2]) = 3 + 0.25 * 7 = 4.75.
  EXPECT_DOUBLE_EQ(UpperQuartile({10, 1, 3, 2}), 4.75);
  // n = 2: h = 0.75 -> 0 + 0.75 * 8 = 6.
  EXPECT_DOUBLE_EQ(UpperQuartile({8, 0}), 6.0);
  EXPECT_EQ(UpperQuartile({7}), 7.0);
  EXPECT_EQ(UpperQuartile({}), 0.0);
  // n = 6: h = 3.75 -> x[3] + 0.75 (x[4] - x[3]) = 40 + 0.75 * 10 = 47.5.
  EXPECT_DOUBLE_EQ(UpperQuartile({60, 10, 50, 20, 40, 30}), 47.5);
  EXPECT_DOUBLE_EQ(Quantile({0, 10}, 0.5), 5.0);
}

Map FourKeyframeMap() {
  Map map;
  map.AddCamera(Camera::Pinhole(1, 80, 80, 40, 40, 40, 40));
  const Eigen::Vector3d centres[4] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}};
  for (int k = 0; k < 4; ++k) {
    Keyframe kf;
    kf.id = k + 1;
    kf.camera_id = 1;
    kf.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(), -centres[k]);
    kf.features.resize(4);
    map.AddKeyframe(kf);
  }
  return map;
}

TEST(PointQuality, AlphaMaxAndCountByHand) {
  Map map = FourKeyframeMap();
  Point3D p;
  p.xyz = Eigen::Vector3d(0, 0, 4);
  const point3D_t id = map.AddPoint(p);
  for (keyframe_t k = 1; k <= 4; ++k) map.AddObservation(id, {k, 0});
  // Widest pair: keyframes at (1,0,0) and (-1,0,0): 2 atan(1/4).
  EXPECT_NEAR(MaxTriangulationAngle(map, map.point(id)), 2 * std::atan(0.25), 1e-15);
  EXPECT_EQ(NumObservingKeyframes(map.point(id)), 4);

  Point3D q;
  q.xyz = Eigen::Vector3d(0, 0, 2);
  const point3D_t qid = map.AddPoint(q);
  map.AddObservation(qid, {1, 1});
  EXPECT_EQ(MaxTriangulationAngle(map, map.point(qid)), 0.0);
  map.AddObservation(qid, {2, 1});
  EXPECT_NEAR(MaxTriangulationAngle(map, map.point(qid)), std::atan(0.5), 1e-15);
  EXPECT_EQ(NumObservingKeyframes(map.point(qid)), 2);

  // alpha_cap over {2 atan(1/4), atan(1/2)}: h = 0.75 -> lo + 0.75 (hi - lo).
  const double lo = std::atan(0.5), hi = 2 * std::atan(0.25);
  EXPECT_NEAR(AlphaCap(map), lo + 0.75 * (hi - lo), 1e-15);
}

TEST(PointQuality, Eq1And2) {
  EXPECT_DOUBLE_EQ(PointQuality(0.1, 2, 0.4, 4), 0.25 * 0.5);
  EXPECT_DOUBLE_EQ(PointQuality(0.8, 2, 0.4, 4), 1.0 * 0.5);
  EXPECT_DOUBLE_EQ(PointQuality(0.2, 6, 0.4, 4), 0.5 * 1.0);
  EXPECT_DOUBLE_EQ(PointQuality(0.2, 3, 0.4, 2), 0.5);
  EXPECT_EQ(PointQuality(0.0, 1, 0.4, 4), 0.0);
  // Degenerate cap.
  EXPECT_EQ(PointQuality(0.3, 4, 0.0, 4), 1.0);
  EXPECT_EQ(PointQuality(0.0, 4, 0.0, 4), 0.0);
}

}  // namespace
}  // namespace amloc
