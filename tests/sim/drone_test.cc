#include "amloc/sim/drone.h"

#include <cmath>

#include <gtest/gtest.h>

#include "common/test_util.h"

namespace amloc::sim {
namespace {

// A 6 x 4 x 3 m room with blobs, start at the origin facing +x.
World SmallRoom() {
  World w;
  w.texel_size = 0.02;
  TextureSpec t;
  t.type = TextureType::kBlobs;
  t.density = 5;
  w.AddTexture("t", t);
  w.AddRoom("room", Eigen::Vector3d(-2, -2, 0), Eigen::Vector3d(4, 2, 3), 0, 0, 0);
  w.start_position = Eigen::Vector3d(0, 0, 1.2);
  return w;
}

SimDroneOptions FeatureOnly() {
  SimDroneOptions o;
  o.render_images = false;
  o.feature_frames = true;
  return o;
}

TEST(SimDrone, FramesImuAndTruthWithoutFaults) {
  const World w = SmallRoom();
  SimDrone d(w, FeatureOnly());
  d.Advance(1.0);
  EXPECT_NEAR(d.time(), 1.0, 1e-9);
  const auto frames = d.PollFrames();
  ASSERT_EQ(frames.size(), 11u);  // captures at 0, 0.1, ..., 1.0
  for (size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(frames[i].index, i);
    EXPECT_NEAR(frames[i].capture_time, 0.1 * static_cast<double>(i), 1e-9);
    EXPECT_EQ(frames[i].arrival_time, frames[i].capture_time);
    EXPECT_GT(frames[i].features.features.size(), 0u);
  }
  EXPECT_EQ(d.PollImu().size(), 200u);  // dt = 5 ms
  EXPECT_TRUE(d.PollFrames().empty());
  EXPECT_EQ(d.stats().frames_delivered, 11u);
  EXPECT_EQ(d.stats().collisions, 0u);
}

TEST(SimDrone, LatencyDelaysAndDropsLoseFrames) {
  const World w = SmallRoom();
  SimDroneOptions o = FeatureOnly();
  o.faults.latency_s = 0.25;
  SimDrone d(w, o);
  d.Advance(1.0);
  // Captures 0 .. 0.7 arrive by 0.95; 0.8 .. 1.0 are still in flight.
  const auto frames = d.PollFrames();
  ASSERT_EQ(frames.size(), 8u);
  EXPECT_NEAR(frames.back().arrival_time, 0.95, 1e-9);
  o.faults.latency_s = 0;
  o.faults.frame_drop_probability = 1.0;
  SimDrone none(w, o);
  none.Advance(1.0);
  EXPECT_TRUE(none.PollFrames().empty());
  EXPECT_EQ(none.stats().frames_lost, 11u);
}

TEST(SimDrone, LinkLagsLoseFramesImuAndSetpoints) {
  const World w = SmallRoom();
  SimDroneOptions o = FeatureOnly();
  o.faults.seed = 2;
  o.faults.lag_rate_per_min = 6.0;
  o.faults.lag_min_s = 2.0;
  o.faults.lag_max_s = 5.0;
  SimDrone d(w, o);
  // Find the first lag and check the link's behaviour inside it.
  const auto& ev = d.faults().events();
  ASSERT_FALSE(ev.empty());
  const FaultEvent lag = ev.front();
  d.Advance(std::ceil((lag.start + 0.5) / 0.005) * 0.005);
  ASSERT_TRUE(d.LinkDown());
  EXPECT_FALSE(d.SetSetpoint(Eigen::Vector3d(1, 0, 1.2), 0));
  EXPECT_EQ(d.stats().setpoints_lost, 1u);
  d.Advance(lag.end - d.time() + 0.5);
  EXPECT_TRUE(d.SetSetpoint(Eigen::Vector3d(1, 0, 1.2), 0));
  for (const SimFrame& f : d.PollFrames()) {
    EXPECT_FALSE(d.faults().LinkDown(f.capture_time)) << f.capture_time;
  }
  for (const ImuSample& s : d.PollImu()) EXPECT_FALSE(d.faults().LinkDown(s.time));
  EXPECT_GT(d.stats().imu_samples_lost, 0u);
  EXPECT_GT(d.stats().frames_lost, 0u);
}

TEST(SimDrone, CollisionsAreCountedOnContact) {
  const World w = SmallRoom();
  SimDroneOptions o = FeatureOnly();
  o.vehicle.radius = 0.3;
  SimDrone d(w, o);
  // Fly to 0.1 m before the +x wall at x = 4 (no physics: the sphere overlaps).
  d.SetSetpoint(Eigen::Vector3d(3.9, 0, 1.2), 0);
  d.Advance(8.0);
  EXPECT_TRUE(d.InCollision());
  EXPECT_EQ(d.stats().collisions, 1u);
  EXPECT_LT(d.last_collision_check().distance, 0.3);
  // Back off: contact ends; then up through the ceiling (z = 3): one more.
  d.SetSetpoint(Eigen::Vector3d(0, 0, 1.2), 0);
  d.Advance(6.0);
  EXPECT_FALSE(d.InCollision());
  d.SetSetpoint(Eigen::Vector3d(0, 0, 5), 0);
  d.Advance(6.0);
  EXPECT_EQ(d.stats().collisions, 2u);
}

TEST(SimDrone, OccludedFramesAreUniformAndRunsAreDeterministic) {
  const World w = SmallRoom();
  SimDroneOptions o;
  o.camera = Camera::Pinhole(0, 64, 36, 56, 56, 32, 18);
  o.render_images = true;
  o.feature_frames = true;
  o.faults = FaultOptions::AllOn(9);
  o.faults.occlusion_rate_per_min = 30;
  o.vehicle.wind_stddev = 0.2;
  o.imu.seed = 4;
  SimDrone a(w, o), b(w, o);
  a.SetSetpoint(Eigen::Vector3d(1, 0.5, 1.5), 1.0);
  b.SetSetpoint(Eigen::Vector3d(1, 0.5, 1.5), 1.0);
  a.Advance(20.0);
  b.Advance(20.0);
  const auto fa = a.PollFrames(), fb = b.PollFrames();
  ASSERT_EQ(fa.size(), fb.size());
  int occluded = 0;
  for (size_t i = 0; i < fa.size(); ++i) {
    EXPECT_EQ(fa[i].index, fb[i].index);
    EXPECT_EQ(fa[i].image.data, fb[i].image.data);
    EXPECT_EQ(fa[i].truth.position, fb[i].truth.position);
    if (fa[i].occluded) {
      ++occluded;
      EXPECT_TRUE(fa[i].features.features.empty());
      for (uint8_t p : fa[i].image.data) ASSERT_EQ(p, 0);
    }
  }
  EXPECT_GT(occluded, 0);
  EXPECT_EQ(a.truth().position, b.truth().position);
  const auto ia = a.PollImu(), ib = b.PollImu();
  ASSERT_EQ(ia.size(), ib.size());
  EXPECT_EQ(ia.back().accel, ib.back().accel);
}

}  // namespace
}  // namespace amloc::sim
