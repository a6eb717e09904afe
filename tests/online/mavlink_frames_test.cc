// ENU/FLU <-> NED/FRD conversions and the take-off frame, against hand
// derivations.
#include "amloc/online/mavlink_frames.h"

#include <gtest/gtest.h>

#include <cmath>

namespace amloc::online {
namespace {

void ExpectNear(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double tol = 1e-12) {
  EXPECT_LT((a - b).norm(), tol) << a.transpose() << " vs " << b.transpose();
}

TEST(Frames, AxisSwaps) {
  // 1 m east, 2 m north, 3 m up = 2 m north, 1 m east, 3 m up (down -3).
  ExpectNear(NedFromEnu({1, 2, 3}), {2, 1, -3});
  ExpectNear(EnuFromNed({2, 1, -3}), {1, 2, 3});
  // 1 m forward, 2 m left, 3 m up = forward 1, right -2, down -3.
  ExpectNear(FrdFromFlu({1, 2, 3}), {1, -2, -3});
  ExpectNear(FluFromFrd({1, -2, -3}), {1, 2, 3});
}

TEST(Frames, BodyRotationsAcrossConventions) {
  // A body facing north in ENU (its x along ENU y): R_enu_from_flu = Rz(+90).
  const Eigen::Matrix3d enu_from_flu =
      Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Matrix3d ned_from_frd = NedFrdFromEnuFlu(enu_from_flu);
  // Facing north in NED is the identity (yaw 0).
  EXPECT_LT((ned_from_frd - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_LT((EnuFluFromNedFrd(ned_from_frd) - enu_from_flu).norm(), 1e-12);
  // Facing east in ENU (identity) is NED yaw +90 deg (clockwise from north).
  const Eigen::Vector3d rpy =
      RollPitchYawFromRotation(NedFrdFromEnuFlu(Eigen::Matrix3d::Identity()));
  EXPECT_NEAR(rpy.x(), 0, 1e-12);
  EXPECT_NEAR(rpy.y(), 0, 1e-12);
  EXPECT_NEAR(rpy.z(), M_PI / 2, 1e-12);
}

TEST(Frames, EulerRoundTrip) {
  const Eigen::Matrix3d r = RotationFromRollPitchYaw(0.1, -0.2, 2.5);
  const Eigen::Vector3d rpy = RollPitchYawFromRotation(r);
  EXPECT_NEAR(rpy.x(), 0.1, 1e-12);
  EXPECT_NEAR(rpy.y(), -0.2, 1e-12);
  EXPECT_NEAR(rpy.z(), 2.5, 1e-12);
  // Nose up (positive pitch in FRD) lifts the body x axis: its NED z < 0.
  const Eigen::Vector3d x_axis = RotationFromRollPitchYaw(0, 0.3, 0).col(0);
  EXPECT_LT(x_axis.z(), 0);
}

TEST(TakeoffFrame, HandDerivedPoints) {
  TakeoffFrame f;
  f.origin_ned = Eigen::Vector3d(10, 20, -1);
  f.yaw0_ned = M_PI / 2;  // took off facing east
  // 1 m forward (east), 2 m left (north), 3 m up.
  ExpectNear(f.NedFromWorld({1, 2, 3}), {12, 21, -4});
  ExpectNear(f.WorldFromNed({12, 21, -4}), {1, 2, 3});
  ExpectNear(f.NedFromWorldDirection({1, 0, 0}), {0, 1, 0}, 1e-12);
  // Facing north (NED yaw 0) is 90 deg to the left of the take-off heading.
  EXPECT_NEAR(f.WorldYawFromNedYaw(0.0), M_PI / 2, 1e-12);
  EXPECT_NEAR(f.NedYawFromWorldYaw(M_PI / 2), 0.0, 1e-12);
  // yaw0 = 0: world is forward-left-up of a north-facing take-off.
  TakeoffFrame g;
  ExpectNear(g.NedFromWorld({1, 2, 3}), {1, -2, -3});
}

TEST(TakeoffFrame, RotationsAgreeWithYaw) {
  TakeoffFrame f;
  f.yaw0_ned = 0.4;
  // A body turned 0.3 rad CCW in the world has NED yaw 0.4 - 0.3.
  const Eigen::Matrix3d world_from_flu =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d rpy = RollPitchYawFromRotation(f.NedFrdFromWorldFlu(world_from_flu));
  EXPECT_NEAR(rpy.z(), 0.1, 1e-12);
  EXPECT_NEAR(rpy.x(), 0.0, 1e-12);
  EXPECT_LT((f.WorldFluFromNedFrd(f.NedFrdFromWorldFlu(world_from_flu)) - world_from_flu).norm(),
            1e-12);
}

// HIGHRES_IMU's body FRD vectors in the level FLU body frame (yaw kept).
TEST(Frames, LevelBodyFromTiltedImu) {
  const double g = 9.80665, roll = -0.2, pitch = 0.3;
  // At rest the accelerometer measures the specific force R' (0, 0, -g)_ned;
  // with the yaw left out R = Ry(pitch) Rx(roll) (Z-Y-X), so
  // f_frd = Rx(roll)' Ry(pitch)' (0, 0, -g):
  //   = (g sin(pitch), -g cos(pitch) sin(roll), -g cos(pitch) cos(roll)).
  const Eigen::Vector3d f_frd(g * std::sin(pitch), -g * std::cos(pitch) * std::sin(roll),
                              -g * std::cos(pitch) * std::cos(roll));
  ExpectNear(LevelFluFromBodyFrd(f_frd, roll, pitch), {0, 0, g}, 1e-12);
  // Level: only the axis swap (y and z change sign).
  ExpectNear(LevelFluFromBodyFrd({1, 2, 3}, 0, 0), {1, -2, -3});
  // Pitched nose up by 90 deg: the body x axis points up, so a body-forward
  // vector is level up (FLU z); roll 0.
  ExpectNear(LevelFluFromBodyFrd({1, 0, 0}, 0, M_PI / 2), {0, 0, 1}, 1e-12);
  // A clockwise yaw rate of a level body (FRD z) is a negative CCW rate.
  ExpectNear(LevelFluFromBodyFrd({0, 0, 0.4}, 0, 0), {0, 0, -0.4});
}

}  // namespace
}  // namespace amloc::online
