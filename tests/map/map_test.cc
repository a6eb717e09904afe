#include <cmath>
#include <limits>
#include <sstream>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/map/map.h"
#include "common/test_util.h"

namespace amloc {
namespace {

// Two keyframes looking down +z from x = 0 and x = 1, one point at (0.5, 0, 5)
// seen by both, and one unmapped feature.
Map TinyMap() {
  Map map;
  map.AddCamera(Camera::Pinhole(1, 640, 480, 500, 500, 320, 240));
  for (keyframe_t id : {1u, 2u}) {
    Keyframe kf;
    kf.id = id;
    kf.camera_id = 1;
    kf.cam_from_world.translation = Eigen::Vector3d(-(double(id) - 1.0), 0, 0);
    kf.features.resize(2);
    map.AddKeyframe(kf);
  }
  Point3D p;
  p.xyz = Eigen::Vector3d(0.5, 0, 5);
  const point3D_t pid = map.AddPoint(p);
  // Pixels: kf1 sees x = 0.5/5 -> 320 + 50; kf2 sees -0.5/5 -> 320 - 50.
  map.keyframe(1).features[0].xy = {370, 240};
  map.keyframe(2).features[0].xy = {270, 240};
  map.keyframe(1).features[1].xy = {100, 100};
  map.AddObservation(pid, {1, 0});
  map.AddObservation(pid, {2, 0});
  return map;
}

TEST(Map, CountsAndLookups) {
  Map map = TinyMap();
  EXPECT_EQ(map.cameras().size(), 1u);
  EXPECT_EQ(map.keyframes().size(), 2u);
  EXPECT_EQ(map.points().size(), 1u);
  EXPECT_EQ(map.NumObservations(), 2u);
  EXPECT_EQ(map.NumFeatures(), 4u);
  EXPECT_EQ(map.NumUnmappedFeatures(), 2u);
  EXPECT_EQ(map.point(1).track.size(), 2u);
  EXPECT_EQ(map.keyframe(1).features[0].point3D_id, 1u);
  EXPECT_EQ(map.NextPointId(), 2u);
  EXPECT_EQ(map.NextKeyframeId(), 3u);
  EXPECT_NO_THROW(map.Validate("tiny"));
  // Keyframe 2's centre is at x = 1: t = -R c.
  EXPECT_MATRIX_NEAR(map.keyframe(2).Centre(), Eigen::Vector3d(1, 0, 0), 1e-15);
}

TEST(Map, LookupOfMissingIdNamesIt) {
  Map map = TinyMap();
  try {
    map.keyframe(42);
    FAIL();
  } catch (const NotFoundError& e) {
    EXPECT_NE(std::string(e.what()).find("keyframe 42"), std::string::npos) << e.what();
  }
  EXPECT_THROW(map.point(7), NotFoundError);
  EXPECT_THROW(map.camera(9), InputError);
}

TEST(Map, ReprojectionErrorsByHand) {
  Map map = TinyMap();
  map.UpdateReprojectionErrors();
  EXPECT_NEAR(map.point(1).error, 0.0, 1e-9);
  map.keyframe(1).features[0].xy = {373, 244};  // 3-4-5 triangle: 5 px
  const auto err = map.ReprojectionError(map.point(1), {1, 0});
  ASSERT_TRUE(err.has_value());
  EXPECT_NEAR(*err, 5.0, 1e-9);
  map.UpdateReprojectionErrors();
  EXPECT_NEAR(map.point(1).error, 2.5, 1e-9);
}

TEST(Map, DuplicateIdsAndDanglingReferencesRejected) {
  Map map = TinyMap();
  EXPECT_THROW(map.AddCamera(Camera::Pinhole(1, 10, 10, 1, 1, 5, 5)), InputError);
  Keyframe kf;
  kf.id = 1;
  kf.camera_id = 1;
  EXPECT_THROW(map.AddKeyframe(kf), InputError);
  kf.id = 3;
  kf.camera_id = 5;
  EXPECT_THROW(map.AddKeyframe(kf), InputError);
  Point3D p;
  p.id = 1;
  EXPECT_THROW(map.AddPoint(p), InputError);
  // Feature index out of range, and a feature that already observes a point.
  EXPECT_THROW(map.AddObservation(1, {1, 5}), InputError);
  EXPECT_THROW(map.AddObservation(1, {1, 0}), InputError);
  EXPECT_THROW(map.AddObservation(1, {9, 0}), NotFoundError);
}

TEST(Map, DeleteObservationPointKeyframe) {
  Map map = TinyMap();
  map.DeleteObservation({2, 0});
  EXPECT_EQ(map.point(1).track.size(), 1u);
  EXPECT_FALSE(map.keyframe(2).features[0].IsMapped());
  EXPECT_NO_THROW(map.Validate());
  map.DeletePoint(1);
  EXPECT_FALSE(map.keyframe(1).features[0].IsMapped());
  EXPECT_EQ(map.points().size(), 0u);
  Map m2 = TinyMap();
  m2.DeleteKeyframe(1);
  EXPECT_EQ(m2.point(1).track.size(), 1u);
  EXPECT_EQ(m2.point(1).track[0].keyframe_id, 2u);
  EXPECT_NO_THROW(m2.Validate());
}

TEST(Map, ValidateNamesRecordAndField) {
  auto expect_error = [](const Map& m, const std::string& record, const std::string& field) {
    try {
      m.Validate("x.amap");
      FAIL() << "no error for " << record;
    } catch (const InputError& e) {
      EXPECT_EQ(e.source(), "x.amap");
      EXPECT_EQ(e.record(), record) << e.what();
      EXPECT_EQ(e.field(), field) << e.what();
    }
  };
  {
    Map m = TinyMap();
    m.mutable_points().at(1).xyz.x() = std::numeric_limits<double>::quiet_NaN();
    expect_error(m, "point 1", "xyz");
  }
  {
    Map m = TinyMap();
    m.mutable_keyframes().at(2).cam_from_world.rotation.coeffs() << 0, 0, 0, 2;
    expect_error(m, "keyframe 2", "rotation");
  }
  {
    Map m = TinyMap();
    m.mutable_points().at(1).track.push_back({7, 0});
    expect_error(m, "point 1", "track");
  }
  {
    Map m = TinyMap();
    m.mutable_points().at(1).track.push_back({1, 1});  // feature 1 is unmapped
    expect_error(m, "point 1", "track");
  }
  {
    Map m = TinyMap();
    m.mutable_keyframes().at(1).features[1].point3D_id = 99;
    expect_error(m, "keyframe 1 feature 1", "point3D_id");
  }
  {
    Map m = TinyMap();
    m.mutable_cameras().at(1).params[0] = -1;
    expect_error(m, "camera 1", "params");
  }
  {
    Map m = TinyMap();
    m.mutable_cameras().at(1).height = 0;
    expect_error(m, "camera 1", "height");
  }
  {
    Map m = TinyMap();
    m.mutable_keyframes().at(1).features[0].xy.y() = std::numeric_limits<double>::infinity();
    expect_error(m, "keyframe 1 feature 0", "y");
  }
}

}  // namespace
}  // namespace amloc
