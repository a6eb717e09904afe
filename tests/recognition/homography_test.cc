#include "amloc/recognition/homography.h"

#include <sstream>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "common/test_util.h"

namespace amloc::recognition {
namespace {

TEST(ParseHomography, ReadsOxfordFormatAndNormalises) {
  std::istringstream in(
      "   2.0   0.0  10.0\n"
      "   0.0   2.0  -4.0\n"
      "   0.0   0.0   2.0\n");
  const Eigen::Matrix3d H = ParseHomography(in, "mem");
  Eigen::Matrix3d expected;
  expected << 1, 0, 5, 0, 1, -2, 0, 0, 1;
  EXPECT_MATRIX_NEAR(H, expected, 1e-15);
}

TEST(ParseHomography, RejectsWrongCountsAndText) {
  std::istringstream eight("1 0 0\n0 1 0\n0 0\n");
  EXPECT_THROW(ParseHomography(eight, "mem"), InputError);
  std::istringstream ten("1 0 0\n0 1 0\n0 0 1 7\n");
  EXPECT_THROW(ParseHomography(ten, "mem"), InputError);
  std::istringstream text("1 0 0\n0 one 0\n0 0 1\n");
  try {
    ParseHomography(text, "h.txt");
    FAIL() << "no throw";
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), "h.txt");
    EXPECT_EQ(e.record(), "line 2");
  }
  std::istringstream singular("1 2 3\n2 4 6\n0 0 1\n");
  EXPECT_THROW(ParseHomography(singular, "mem"), InputError);
  std::istringstream zero_w("1 0 0\n0 1 0\n0 0 0\n");
  EXPECT_THROW(ParseHomography(zero_w, "mem"), InputError);
  EXPECT_THROW(ReadHomography("/nonexistent/H1to2p"), InputError);
}

TEST(HomographyJacobian, AffineIsItsLinearPart) {
  Eigen::Matrix3d H;
  H << 1.5, 0.2, 3, -0.4, 0.9, 7, 0, 0, 1;
  const Eigen::Matrix2d J = HomographyJacobian(H, {12.0, -30.0});
  const Eigen::Matrix2d linear = H.topLeftCorner<2, 2>();
  EXPECT_MATRIX_NEAR(J, linear, 1e-14);
  // Pure zoom by 2: magnification 2 everywhere (s = 1/2: twice as close).
  Eigen::Matrix3d Z = Eigen::Matrix3d::Identity();
  Z(0, 0) = Z(1, 1) = 2;
  EXPECT_NEAR(LocalMagnification(Z, {100, 50}), 2.0, 1e-14);
}

TEST(HomographyJacobian, MatchesCentralDifferencesOnProjectiveH) {
  Eigen::Matrix3d H;  // graf H1to2p
  H << 8.7976964e-01, 3.1245438e-01, -3.9430589e+01, -1.8389418e-01, 9.3847198e-01,
      1.5315784e+02, 1.9641425e-04, -1.6015275e-05, 1.0;
  const Eigen::Vector2d x(400, 300);
  Eigen::Matrix2d numeric;
  const double h = 1e-4;
  for (int k = 0; k < 2; ++k) {
    Eigen::Vector2d d = Eigen::Vector2d::Zero();
    d[k] = h;
    numeric.col(k) = (ApplyHomography(H, x + d) - ApplyHomography(H, x - d)) / (2 * h);
  }
  EXPECT_MATRIX_NEAR(HomographyJacobian(H, x), numeric, 1e-8);
  EXPECT_NEAR(LocalMagnification(H, x), std::sqrt(std::abs(numeric.determinant())), 1e-8);
}

TEST(ApplyHomography, FlagsPointsBehindInfinity) {
  Eigen::Matrix3d H = Eigen::Matrix3d::Identity();
  H(2, 0) = -0.01;  // w = 1 - 0.01 x: negative beyond x = 100
  bool ok = true;
  ApplyHomography(H, {150, 0}, &ok);
  EXPECT_FALSE(ok);
  const Eigen::Vector2d p = ApplyHomography(H, {50, 10}, &ok);
  EXPECT_TRUE(ok);
  EXPECT_NEAR(p.x(), 100.0, 1e-12);  // 50 / 0.5
  EXPECT_NEAR(p.y(), 20.0, 1e-12);
}

}  // namespace
}  // namespace amloc::recognition
