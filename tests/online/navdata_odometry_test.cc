// The navdata odometry (navdata_odometry.h): integration on the yaw by hand,
// the random walk's variance, segments at gaps, the height, bad options.
#include "amloc/online/navdata_odometry.h"

#include <cmath>

#include <gtest/gtest.h>

#include "amloc/core/error.h"

namespace amloc::online {
namespace {

LinkNavdata Velocity(double t, double vx, double vy) {
  LinkNavdata n;
  n.time = t;
  n.has_velocity = true;
  n.velocity = Eigen::Vector2d(vx, vy);
  return n;
}

TEST(NavdataOdometry, IntegratesTheBodyVelocityOnTheYaw) {
  NavdataOdometryOptions o;
  o.velocity_sigma = 0.1;
  o.noise_sigma = 0.02;
  NavdataOdometry odo(o);
  EXPECT_FALSE(odo.At(0.0).has_value());
  // 0.5 m/s forward facing +y (yaw 90 degrees) for 1 s, then 0.2 m/s to the
  // body's left facing +x for 1 s: (0, 0.5) then (0, 0.5 + 0.2).
  for (int k = 0; k <= 10; ++k) odo.Add(Velocity(0.1 * k, 0.5, 0.0), M_PI / 2);
  for (int k = 11; k <= 20; ++k) odo.Add(Velocity(0.1 * k, 0.0, 0.2), 0.0);
  const auto a = odo.At(1.0);
  ASSERT_TRUE(a.has_value());
  EXPECT_NEAR(a->horizontal.x(), 0.0, 1e-12);
  EXPECT_NEAR(a->horizontal.y(), 0.5, 1e-12);
  EXPECT_NEAR(a->cumulative_variance, 0.01 * 1.0, 1e-12);
  EXPECT_NEAR(a->noise_variance, 0.02 * 0.02, 1e-15);
  // At 2.0 s the last sample (2.0 s) holds (0, 0.2) since 1.1 s: the
  // interval 1.0-1.1 s still had the 1.0 s sample's (0, 0.5) in the world.
  const auto b = odo.At(2.0);
  ASSERT_TRUE(b.has_value());
  EXPECT_NEAR(b->horizontal.x(), 0.0, 1e-12);
  EXPECT_NEAR(b->horizontal.y(), 0.5 + 0.05 + 0.2 * 0.9, 1e-12);
  EXPECT_NEAR(b->cumulative_variance, 0.01 * 2.0, 1e-12);
  EXPECT_EQ(a->segment, b->segment);
  // Between samples, and extrapolated up to max_gap_s past the last one.
  const auto c = odo.At(2.3);
  ASSERT_TRUE(c.has_value());
  EXPECT_NEAR(c->horizontal.y(), b->horizontal.y() + 0.2 * 0.3, 1e-12);
  EXPECT_NEAR(c->cumulative_variance, 0.01 * 2.3, 1e-12);
  EXPECT_FALSE(odo.At(2.0 + o.max_gap_s + 0.01).has_value());
  EXPECT_FALSE(c->has_height);
}

TEST(NavdataOdometry, AGapStartsANewSegmentAndTheHeightIsTheAltimeters) {
  NavdataOdometryOptions o;
  o.start_height = 1.2;
  o.altitude_sigma = 0.07;
  NavdataOdometry odo(o);
  for (int k = 0; k <= 5; ++k) {
    LinkNavdata n = Velocity(0.1 * k, 1.0, 0.0);
    n.has_altitude = true;
    n.altitude = 0.1 * k;
    odo.Add(n, 0.0);
  }
  // 2 s of silence (a link lag), then samples again.
  for (int k = 25; k <= 27; ++k) odo.Add(Velocity(0.1 * k, 1.0, 0.0), 0.0);
  const auto before = odo.At(0.5);
  const auto after = odo.At(2.7);
  ASSERT_TRUE(before && after);
  EXPECT_NE(before->segment, after->segment);
  EXPECT_EQ(odo.segments(), 2);
  EXPECT_FALSE(odo.At(1.5).has_value()) << "inside the gap";
  ASSERT_TRUE(before->has_height);
  EXPECT_NEAR(before->height, 1.2 + 0.5, 1e-12);
  EXPECT_EQ(before->height_sigma, 0.07);
  EXPECT_FALSE(after->has_height) << "the last altitude is 2.2 s old";
  // Older samples than the last are ignored.
  odo.Add(Velocity(1.0, 50.0, 0.0), 0.0);
  EXPECT_EQ(odo.At(2.7)->horizontal, after->horizontal);
}

// The altitude alone: heights, no horizontal; nothing without an altitude.
// With the velocity used, a frame without it has no odometry at all.
TEST(NavdataOdometry, AltitudeAloneGivesHeightsOnly) {
  NavdataOdometryOptions o;
  o.use_velocity = false;
  NavdataOdometry odo(o);
  LinkNavdata n = Velocity(0.0, 1.0, 0.0);
  n.has_altitude = true;
  n.altitude = 0.3;
  odo.Add(n, 0.0);
  const auto a = odo.At(0.2);
  ASSERT_TRUE(a.has_value());
  EXPECT_FALSE(a->has_horizontal);
  EXPECT_TRUE(a->has_height);
  EXPECT_NEAR(a->height, 0.3, 1e-12);
  EXPECT_FALSE(odo.At(1.0).has_value()) << "the altitude is 1 s old";
  NavdataOdometry with_velocity{NavdataOdometryOptions()};
  LinkNavdata alt_only;
  alt_only.time = 0.0;
  alt_only.has_altitude = true;
  with_velocity.Add(alt_only, 0.0);
  EXPECT_FALSE(with_velocity.At(0.1).has_value());
}

TEST(NavdataOdometry, BadOptionsThrow) {
  NavdataOdometryOptions o;
  EXPECT_EQ(o.Check(), "");
  o.velocity_sigma = 0.0;
  EXPECT_THROW(NavdataOdometry{o}, InputError);
  o = NavdataOdometryOptions();
  o.max_gap_s = std::nan("");
  EXPECT_NE(o.Check(), "");
  o = NavdataOdometryOptions();
  o.history_s = o.max_gap_s;
  EXPECT_NE(o.Check(), "");
}

}  // namespace
}  // namespace amloc::online
