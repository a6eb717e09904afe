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
// poses of a sideways manoeuvre (0.25 m/s to the left) with the second one
// 10 % further from the start, so that its map is 1.1 times the world's.
// False (with *note) if it does not initialise; *c0: the start's camera
// centre.
bool InitialiseLongBaseline(SimDroneLink* link, Localizer* localizer, Eigen::Vector3d* c0,
                            std::string* note) {
  std::string err;
  if (!link->Connect(&err) || !link->Takeoff(&err)) {
    *note = err;
    return false;
  }
  link->Advance(0.05);
  auto frames = link->PollFrames();
  if (frames.empty()) {
    *note = "no frame";
    return false;
  }
  *c0 = frames.back().true_cam_from_world.CentreOfCamFromWorld();
  localizer->Initialise(frames.back(), frames.back().true_cam_from_world.Inverse(), true, note);
  VelocityCommand left;
  left.velocity = Eigen::Vector3d(0, 0.25, 0);
  for (const auto& f : testing_sim::FlyFor(link, left, 4.0)) {
    Rigid3d prior = f.true_cam_from_world.Inverse();
    prior.translation = *c0 + 1.1 * (prior.translation - *c0);
    if (localizer->Initialise(f, prior, false, note)) return true;
  }
  return false;
}

// A map 1.1 times the world's (InitialiseLongBaseline). Localizer::Rescale by
// 1 / 1.1 about the start: the snapshot's keyframe centres and points move
// to centre + s (X - centre), the rotations stay, and tracking from then on
// is metric. Measured: 1.086 times the truth's distance from the start
// (1.34 m) before, 0.115 m off; at most 0.020 m off over the 2 s after
// (0.059 m since session 17, whose initialisation waits for 0.4 m: the map
// comes from a different pair of frames).
// (FeatureSlam's Rescale has its own test; no flight has corrected an ORB
// map: its maps came out metric, docs/online.md.)
TEST(OrbLocalizer, RescaleScalesTheMapAndTrackingFollows) {
  const sim::World world = sim::LoadWorld("stairs_rich");
  SimDroneLink link(world, DefaultSimLinkOptions(3, false, true));
  LocalizerOptions lo;
  lo.kind = "orb";
  auto localizer = MakeLocalizer(link.camera(), lo);
  auto fly = [&](const VelocityCommand& c, double seconds) {
    return testing_sim::FlyFor(&link, c, seconds);
  };
  Eigen::Vector3d c0;
  std::string note;
  ASSERT_TRUE(InitialiseLongBaseline(&link, localizer.get(), &c0, &note)) << note;
  VelocityCommand fwd;
  fwd.velocity = Eigen::Vector3d(0.3, 0, 0);
  Eigen::Vector3d tracked = Eigen::Vector3d::Zero(), truth = Eigen::Vector3d::Zero();
  for (const auto& f : fly(fwd, 3.0)) {
    const auto r = localizer->Track(f, std::nullopt, nullptr);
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
    const auto r = localizer->Track(f, std::nullopt, nullptr);
    if (!r.has_pose) continue;
    ++poses;
    max_err = std::max(
        max_err, (r.world_from_cam.translation - f.true_cam_from_world.CentreOfCamFromWorld()).norm());
  }
  EXPECT_GE(poses, 15);
  // Before: 10 % of the distance from the start; after: a metric map's error.
  EXPECT_GT((tracked - truth).norm(), 0.05);
  EXPECT_LT(max_err, 0.08);
}

// The lab: the first frame stays the SLAM's reference and the second
// keyframe comes at the first frames past init_min_baseline_m, so the map's
// first keyframe sits on the first frame's (true) centre. Session 17: the
// SLAM replaced its reference once the view had moved on (the first frame's
// features out of its 100 px window) and initialised on two frames 0.1 m
// apart (parallax 1.3 deg); and from the first frame, the planar wall's
// homography was "ambiguous" up to 1.3 m, until the dead-reckoned motion
// picked the pose (TwoViewOptions::motion_prior). Measured: initialised at
// 0.45 m (frame 9), the second keyframe 0.023 m off its frame's centre.
//
// Then the map is one plane (every point on the +x wall, 3.8-4.2 m away),
// where a sideways or vertical translation and a rotation move the image
// alike, and the map's own error (its plane 3.6 deg off) pulls the pose.
// Tracking the manoeuvre's rest and a turn to the left that climbs and moves
// right: measured 0.38 m off at worst without a prior, 0.28 m with the prior
// the loop gives (the last estimate moved by the motion since, here the true
// one: an exact IMU). In the flights the prior made the difference
// (docs/online.md, "orb").
TEST(OrbLocalizer, InitialisesAtTheLeastBaselineAndTracksAPlaneWithThePrior) {
  const sim::World world = sim::LoadWorld("lab");
  SimDroneLink link(world, DefaultSimLinkOptions(1, false, true));
  std::string err;
  ASSERT_TRUE(link.Connect(&err) && link.Takeoff(&err)) << err;
  link.Advance(0.05);
  auto first = link.PollFrames();
  ASSERT_FALSE(first.empty());
  VelocityCommand left;
  left.velocity = Eigen::Vector3d(0, 0.5, 0);
  const auto manoeuvre = testing_sim::FlyFor(&link, left, 2.6);
  VelocityCommand turn;
  turn.velocity = Eigen::Vector3d(0, -0.3, 0.2);
  turn.yaw_rate = 0.2;
  const auto turning = testing_sim::FlyFor(&link, turn, 3.0);
  auto world_from_cam = [](const LinkFrame& f) { return f.true_cam_from_world.Inverse(); };
  const Eigen::Vector3d c0 = world_from_cam(first.back()).translation;

  double max_err[2] = {0.0, 0.0};
  for (const bool with_prior : {false, true}) {
    LocalizerOptions lo;
    lo.kind = "orb";
    auto localizer = MakeLocalizer(link.camera(), lo);
    std::string note;
    localizer->Initialise(first.back(), world_from_cam(first.back()), true, &note);
    bool initialised = false;
    int too_short = 0;
    Eigen::Vector3d c1 = Eigen::Vector3d::Zero();
    std::vector<const LinkFrame*> track;
    for (const auto& f : manoeuvre) {
      if (initialised) {
        track.push_back(&f);
        continue;
      }
      initialised = localizer->Initialise(f, world_from_cam(f), false, &note);
      too_short += note == "baseline too short";
      c1 = world_from_cam(f).translation;
    }
    for (const auto& f : turning) track.push_back(&f);
    ASSERT_TRUE(initialised) << note;
    EXPECT_GE((c1 - c0).norm(), lo.init_min_baseline_m);
    EXPECT_GE(too_short, 7);  // 0.4 m at 0.05 m per frame
    EXPECT_LT((c1 - c0).norm(), 0.6);
    const Map m = localizer->MapSnapshot();
    ASSERT_EQ(m.keyframes().size(), 2u);
    EXPECT_LT((m.keyframes().begin()->second.Centre() - c0).norm(), 0.01);
    EXPECT_LT((m.keyframes().rbegin()->second.Centre() - c1).norm(), 0.05);

    // The prior: the last estimate moved by the true motion since.
    std::optional<Rigid3d> last_estimate;
    const LinkFrame* last_frame = nullptr;
    int poses = 0;
    for (const LinkFrame* frame : track) {
      const LinkFrame& f = *frame;
      std::optional<Rigid3d> prior;
      if (with_prior && last_estimate)
        prior = *last_estimate * (world_from_cam(*last_frame).Inverse() * world_from_cam(f));
      const auto r = localizer->Track(f, prior, nullptr);
      if (!r.has_pose) continue;
      ++poses;
      last_estimate = r.world_from_cam;
      last_frame = &f;
      max_err[with_prior] = std::max(
          max_err[with_prior], (r.world_from_cam.translation - world_from_cam(f).translation).norm());
    }
    EXPECT_GE(poses, 40);
  }
  EXPECT_GT(max_err[0], 0.25) << "without the prior";
  EXPECT_LT(max_err[1], 0.8 * max_err[0]) << "with the prior";
}

// The ORB back end's odometry (WorldOdometry into the SLAM's frame and units
// through world_from_slam): the same map 1.1 times the world's as above, then
// 4 s forward at 0.3 m/s with the true camera centres as the odometry (a
// random walk of 0.03 m/sqrt(s)). Without it the tracked distance from the
// start stays 1.1 times the truth's; with it the local BAs hold the new
// keyframes' displacements to the world's, and the error of the last
// tracked pose is less than half. Measured: 0.216 m without, 0.020 m with.
TEST(OrbLocalizer, OdometryHoldsTheMapToTheWorldsScale) {
  const sim::World world = sim::LoadWorld("stairs_rich");
  double error[2] = {0.0, 0.0};
  int64_t priors[2] = {0, 0};
  for (const bool with_odometry : {false, true}) {
    SimDroneLink link(world, DefaultSimLinkOptions(3, false, true));
    LocalizerOptions lo;
    lo.kind = "orb";
    auto localizer = MakeLocalizer(link.camera(), lo);
    Eigen::Vector3d c0;
    std::string note;
    ASSERT_TRUE(InitialiseLongBaseline(&link, localizer.get(), &c0, &note)) << note;
    VelocityCommand fwd;
    fwd.velocity = Eigen::Vector3d(0.3, 0, 0);
    Eigen::Vector3d tracked = Eigen::Vector3d::Zero(), truth = Eigen::Vector3d::Zero();
    const double t0 = link.Now();
    for (const auto& f : testing_sim::FlyFor(&link, fwd, 4.0)) {
      const Eigen::Vector3d c = f.true_cam_from_world.CentreOfCamFromWorld();
      WorldOdometry o;
      o.horizontal = c.head<2>();
      o.cumulative_variance = 0.03 * 0.03 * (f.capture_time - t0);
      o.noise_variance = 1e-4;
      o.has_height = true;
      o.height = c.z();
      o.height_sigma = 0.05;
      const auto r = localizer->Track(f, std::nullopt, with_odometry ? &o : nullptr);
      if (!r.has_pose) continue;
      tracked = r.world_from_cam.translation;
      truth = c;
    }
    ASSERT_GT((truth - c0).norm(), 1.0);
    error[with_odometry] = (tracked - truth).norm();
    priors[with_odometry] = localizer->Stats().ba_centre_priors;
  }
  EXPECT_EQ(priors[0], 0);
  EXPECT_GT(priors[1], 0);
  EXPECT_GT(error[0], 0.08) << "the map 1.1 times the world's";
  EXPECT_LT(error[1], 0.5 * error[0]) << error[1] << " against " << error[0];
}

}  // namespace
}  // namespace amloc::online
