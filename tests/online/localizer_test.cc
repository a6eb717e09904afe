#include <gtest/gtest.h>

#include <cmath>

#include "amloc/geometry/rigid3.h"
#include "amloc/online/localizer.h"
#include "amloc/online/sim_link.h"
#include "amloc/sim/world.h"
#include "sim_fly.h"

namespace amloc::online {
namespace {

// The ORB back end (rendered images of stairs_rich) initialised on the true
// poses of a sideways manoeuvre with the second one 10 % further from the
// start, so that its map is 1.1 times the world's. Localizer::Rescale by
// 1 / 1.1 about the start: the snapshot's keyframe centres and points move
// to centre + s (X - centre), the rotations stay, and tracking from then on
// is metric. Measured: 1.086 times the truth's distance from the start
// (1.34 m) before, 0.115 m off; at most 0.020 m off over the 2 s after.
// (FeatureSlam's Rescale has its own test; no flight has corrected an ORB
// map: its maps came out metric, docs/online.md.)
TEST(OrbLocalizer, RescaleScalesTheMapAndTrackingFollows) {
  const sim::World world = sim::LoadWorld("stairs_rich");
  SimDroneLink link(world, DefaultSimLinkOptions(3, false, true));
  std::string err;
  ASSERT_TRUE(link.Connect(&err) && link.Takeoff(&err)) << err;
  LocalizerOptions lo;
  lo.kind = "orb";
  auto localizer = MakeLocalizer(link.camera(), lo);
  auto fly = [&](const VelocityCommand& c, double seconds) {
    return testing_sim::FlyFor(&link, c, seconds);
  };
  link.Advance(0.05);
  auto frames = link.PollFrames();
  ASSERT_FALSE(frames.empty());
  const Eigen::Vector3d c0 = frames.back().true_cam_from_world.CentreOfCamFromWorld();
  std::string note;
  localizer->Initialise(frames.back(), frames.back().true_cam_from_world.Inverse(), true, &note);
  VelocityCommand left;
  left.velocity = Eigen::Vector3d(0, 0.25, 0);
  bool initialised = false;
  for (const auto& f : fly(left, 4.0)) {
    if (initialised) break;
    Rigid3d prior = f.true_cam_from_world.Inverse();
    prior.translation = c0 + 1.1 * (prior.translation - c0);
    initialised = localizer->Initialise(f, prior, false, &note);
  }
  ASSERT_TRUE(initialised) << note;
  VelocityCommand fwd;
  fwd.velocity = Eigen::Vector3d(0.3, 0, 0);
  Eigen::Vector3d tracked = Eigen::Vector3d::Zero(), truth = Eigen::Vector3d::Zero();
  for (const auto& f : fly(fwd, 3.0)) {
    const auto r = localizer->Track(f, std::nullopt);
    if (!r.has_pose) continue;
    tracked = r.world_from_cam.translation;
    truth = f.true_cam_from_world.CentreOfCamFromWorld();
  }
  ASSERT_GT((truth - c0).norm(), 0.5);
  EXPECT_NEAR((tracked - c0).norm() / (truth - c0).norm(), 1.1, 0.04);

  const Map before = localizer->MapSnapshot();
  ASSERT_GE(before.keyframes().size(), 2u);
  ASSERT_GT(before.points().size(), 50u);
  const uint64_t version = localizer->map_version();
  localizer->Rescale(1.0 / 1.1, c0);
  EXPECT_GT(localizer->map_version(), version);
  const Map after = localizer->MapSnapshot();
  ASSERT_EQ(after.points().size(), before.points().size());
  for (const auto& [id, p] : before.points())
    EXPECT_LT((after.point(id).xyz - (c0 + (p.xyz - c0) / 1.1)).norm(), 1e-9);
  for (const auto& [id, kf] : before.keyframes()) {
    const Keyframe& k = after.keyframe(id);
    EXPECT_LT((k.Centre() - (c0 + (kf.Centre() - c0) / 1.1)).norm(), 1e-9);
    EXPECT_LT(RotationAngleBetween(k.cam_from_world.rotation, kf.cam_from_world.rotation), 1e-9);
  }
  double max_err = 0.0;
  int poses = 0;
  for (const auto& f : fly(fwd, 2.0)) {
    const auto r = localizer->Track(f, std::nullopt);
    if (!r.has_pose) continue;
    ++poses;
    max_err = std::max(
        max_err, (r.world_from_cam.translation - f.true_cam_from_world.CentreOfCamFromWorld()).norm());
  }
  EXPECT_GE(poses, 15);
  // Before: 10 % of the distance from the start; after: a metric map's error.
  EXPECT_GT((tracked - truth).norm(), 0.05);
  EXPECT_LT(max_err, 0.05);
}

}  // namespace
}  // namespace amloc::online
