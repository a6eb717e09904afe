#include <cmath>
#include <sstream>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/map/pose_io.h"
#include "common/test_util.h"

namespace amloc {
namespace {

TEST(PoseIo, ParsesWorldFromCam) {
  const double h = std::sqrt(0.5);
  const Rigid3d p = ParsePoseString("1,2,3," + std::to_string(h) + ",0,0," + std::to_string(h),
                                    "--pose");
  EXPECT_MATRIX_NEAR(p.translation, Eigen::Vector3d(1, 2, 3), 0);
  // 90 degrees about z: camera x axis maps to world y.
  EXPECT_MATRIX_NEAR(p.rotation * Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), 1e-6);
}

TEST(PoseIo, RejectsNonUnitAndMalformed) {
  EXPECT_THROW(ParsePoseString("0,0,0,1.01,0,0,0", "--pose"), InputError);
  EXPECT_THROW(ParsePoseString("0,0,0,0,0,0,0", "--pose"), InputError);
  EXPECT_THROW(ParsePoseString("0,0,0,1,0,0", "--pose"), InputError);
  EXPECT_THROW(ParsePoseString("0,0,nan,1,0,0,0", "--pose"), InputError);
  // Within 1e-6 of unit: accepted and normalised.
  const Rigid3d p = ParsePoseString("0,0,0,1.0000005,0,0,0", "--pose");
  EXPECT_DOUBLE_EQ(p.rotation.norm(), 1.0);
}

TEST(PoseIo, CsvRoundTripIsExact) {
  std::vector<PoseRecord> poses(2);
  poses[0].id = 3;
  poses[0].world_from_cam.translation = Eigen::Vector3d(0.1, -2.0 / 3.0, 1e-9);
  poses[1].id = -1;
  poses[1].world_from_cam.rotation =
      Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  std::stringstream s;
  WritePosesCsv(s, poses);
  const auto back = ReadPosesCsv(s, "mem");
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].id, 3);
  EXPECT_EQ(back[0].world_from_cam.translation, poses[0].world_from_cam.translation);
  EXPECT_EQ(back[1].id, -1);
  EXPECT_MATRIX_NEAR(back[1].world_from_cam.rotation.coeffs(),
                     poses[1].world_from_cam.rotation.coeffs(), 1e-16);
}

// Found by fuzz/fuzz_poses.cc: a quaternion normalised on reading was
// normalised again when its file was read back, and its last bits changed.
TEST(PoseIo, AReadPoseWrittenAndReadBackIsBitIdentical) {
  std::stringstream in(
      "id,tx,ty,tz,qw,qx,qy,qz\n"
      "2,2.5,1.5,1.2,0.7071067811865476,0,0,0.707106781555555551865476\n");
  const auto first = ReadPosesCsv(in, "mem");
  ASSERT_EQ(first.size(), 1u);
  std::stringstream again;
  WritePosesCsv(again, first);
  const auto second = ReadPosesCsv(again, "mem again");
  ASSERT_EQ(second.size(), 1u);
  EXPECT_EQ(second[0].world_from_cam.rotation.coeffs(), first[0].world_from_cam.rotation.coeffs());
  // A unit quaternion written by this library is kept as is.
  const Eigen::Quaterniond q(0.52573111211913359, 0, 0, -0.85065080835203988);
  const Rigid3d p = ParsePoseString("0,0,0,0.52573111211913359,0,0,-0.85065080835203988", "--pose");
  EXPECT_EQ(p.rotation.coeffs(), q.coeffs());
}

TEST(PoseIo, CsvErrorsNameLineAndField) {
  {
    std::istringstream s("id,tx,ty,tz,qw,qx,qy,qz\n1,0,0,0,1,0,0,0\n2,0,0,x,1,0,0,0\n");
    try {
      ReadPosesCsv(s, "p.csv");
      FAIL();
    } catch (const InputError& e) {
      EXPECT_EQ(e.record(), "line 3");
      EXPECT_EQ(e.field(), "tz");
    }
  }
  {
    std::istringstream s("x,y\n");
    EXPECT_THROW(ReadPosesCsv(s, "p.csv"), InputError);
  }
  {
    std::istringstream s("");
    EXPECT_THROW(ReadPosesCsv(s, "p.csv"), InputError);
  }
  {
    std::istringstream s("id,tx,ty,tz,qw,qx,qy,qz\n");
    EXPECT_THROW(ReadPosesCsv(s, "p.csv"), InputError);
  }
  {
    std::istringstream s("id,tx,ty,tz,qw,qx,qy,qz\n1,0,0,0,1,0,0\n");
    EXPECT_THROW(ReadPosesCsv(s, "p.csv"), InputError);
  }
}

}  // namespace
}  // namespace amloc
