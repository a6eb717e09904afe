#include <gtest/gtest.h>

#include <cmath>

#include "amloc/online/feature_slam.h"
#include "amloc/online/sim_link.h"
#include "amloc/sim/vehicle.h"
#include "amloc/sim/world.h"
#include "sim_fly.h"

namespace amloc::online {
namespace {

// A room whose +x wall is a checkerboard (many landmarks) and whose other
// surfaces are uniform grey without landmarks ("blank").
sim::World OneTexturedWall() {
  return sim::WorldFromYamlString(R"(
format: amloc-world
version: 1
name: one_wall
start: {position: [0.0, 0.0, 1.2], yaw_deg: 0}
textures:
  checker: {type: checker, base: 0.5, contrast: 0.4, cell: 0.2}
  blank: {type: uniform, base: 0.6}
surfaces:
  - {type: room, name: room, min: [-4.0, -4.0, 0.0], max: [4.0, 4.0, 3.0], texture: blank, floor_texture: blank, ceiling_texture: blank}
  - {type: plane, name: wall, origin: [3.99, 3.9, 0.05], u: [0.0, -7.8, 0.0], v: [0.0, 0.0, 2.9], texture: checker}
)",
                                  "one_wall");
}

struct Rig {
  explicit Rig(const sim::World& w) : world(w), link(world, Options()) {
    std::string err;
    EXPECT_TRUE(link.Connect(&err) && link.Takeoff(&err));
  }
  static SimLinkOptions Options() {
    SimLinkOptions o = DefaultSimLinkOptions(5, true, false);
    return o;
  }
  // Flies `c` for `seconds`, returning the frames that arrived.
  std::vector<LinkFrame> Fly(const VelocityCommand& c, double seconds) {
    return testing_sim::FlyFor(&link, c, seconds);
  }
  const sim::World& world;
  SimDroneLink link;
};

// Initialises on the true poses of a 0.5 m sideways manoeuvre.
void Initialise(Rig* rig, FeatureSlam* slam) {
  rig->link.Advance(0.05);
  auto frames = rig->link.PollFrames();
  ASSERT_FALSE(frames.empty());
  slam->SetFirstKeyframe(frames.back(), frames.back().true_cam_from_world.Inverse());
  VelocityCommand left;
  left.velocity = Eigen::Vector3d(0, 0.25, 0);
  frames = rig->Fly(left, 2.0);
  ASSERT_FALSE(frames.empty());
  std::string why;
  ASSERT_TRUE(slam->TryInitialise(frames.back(), frames.back().true_cam_from_world.Inverse(), &why))
      << why;
  ASSERT_TRUE(slam->initialised());
  EXPECT_TRUE(slam->map().metadata().metric_scale);
  EXPECT_GE(slam->map().points().size(), 15u);
}

TEST(FeatureSlam, StraightFlightPoseErrorIsSmall) {
  const sim::World world = sim::LoadWorld("stairs");
  Rig rig(world);
  FeatureSlam slam(rig.link.camera(), FeatureSlamOptions());
  Initialise(&rig, &slam);
  VelocityCommand fwd;
  fwd.velocity = Eigen::Vector3d(0.3, 0, 0);
  const auto frames = rig.Fly(fwd, 6.0);  // 1.8 m toward the stairs
  double max_err = 0.0;
  int good = 0;
  for (const auto& f : frames) {
    const auto r = slam.Track(f, std::nullopt);
    ASSERT_TRUE(r.has_pose) << "frame " << f.index;
    if (r.state == slam::TrackingState::kGood) ++good;
    const Eigen::Vector3d truth = f.true_cam_from_world.CentreOfCamFromWorld();
    max_err = std::max(max_err, (r.world_from_cam.translation - truth).norm());
    EXPECT_LT(RotationAngleBetween(r.world_from_cam.rotation,
                                   f.true_cam_from_world.Inverse().rotation),
              0.02);
  }
  EXPECT_EQ(good, static_cast<int>(frames.size()));
  // The true baseline fixes the scale: a few centimetres over 1.8 m.
  EXPECT_LT(max_err, 0.06);
  EXPECT_GT(slam.map().keyframes().size(), 3u);
  EXPECT_GT(slam.stats().points_triangulated, slam.map().keyframes().begin()->second.features.size() / 4);
  EXPECT_GT(slam.stats().ba_runs, 1);
  slam.map().Validate("feature slam map");
}

TEST(FeatureSlam, LosesTrackingFacingABlankWallAndRelocalisesOnReturn) {
  const sim::World world = OneTexturedWall();
  Rig rig(world);
  FeatureSlam slam(rig.link.camera(), FeatureSlamOptions());
  Initialise(&rig, &slam);
  // Turn 180 degrees toward the blank -x wall at 0.3 rad/s.
  VelocityCommand turn;
  turn.yaw_rate = 0.3;
  bool lost = false;
  for (const auto& f : rig.Fly(turn, M_PI / 0.3)) {
    const auto r = slam.Track(f, std::nullopt);
    if (r.state == slam::TrackingState::kLost) lost = true;
  }
  EXPECT_TRUE(lost);
  EXPECT_EQ(slam.state(), slam::TrackingState::kLost);
  EXPECT_GE(slam.stats().losses, 1);
  // Turn back: the checkerboard's points come back and relocalise.
  turn.yaw_rate = -0.3;
  bool relocalised = false;
  double err = 1e9;
  for (const auto& f : rig.Fly(turn, M_PI / 0.3 + 1.0)) {
    const auto r = slam.Track(f, std::nullopt);
    relocalised = relocalised || r.relocalised;
    if (r.has_pose)
      err = (r.world_from_cam.translation - f.true_cam_from_world.CentreOfCamFromWorld()).norm();
  }
  EXPECT_TRUE(relocalised);
  EXPECT_NE(slam.state(), slam::TrackingState::kLost);
  EXPECT_LT(err, 0.1);
  EXPECT_GE(slam.stats().relocalisations, 1);
}

// Four in five of the frame's features hidden (an occlusion: the map's
// points still project into the image) after 1 s of hovering: the found
// count falls to about a fifth of what is attempted, tracking is poor, and
// by default that fall makes a keyframe in the poor state; with
// keyframes_when_good_only (PTAM's rule) none.
TEST(FeatureSlam, KeyframesWhenGoodOnlyMakesNoneWhileTrackingIsPoor) {
  const sim::World world = sim::LoadWorld("stairs");
  auto occluded = [&](bool good_only, int* poor_frames) {
    Rig rig(world);
    FeatureSlamOptions o;
    o.keyframes_when_good_only = good_only;
    FeatureSlam slam(rig.link.camera(), o);
    Initialise(&rig, &slam);
    int poor_keyframes = 0;
    *poor_frames = 0;
    for (auto f : rig.Fly(VelocityCommand(), 3.0)) {
      if (f.capture_time > rig.link.Now() - 2.0) {
        std::vector<LinkFeature> kept;
        for (size_t k = 0; k < f.features.size(); k += 5) kept.push_back(f.features[k]);
        f.features = kept;
      }
      const auto r = slam.Track(f, std::nullopt);
      if (r.state == slam::TrackingState::kPoor) {
        ++*poor_frames;
        if (r.keyframe) ++poor_keyframes;
      }
    }
    return poor_keyframes;
  };
  int poor_default = 0, poor_good_only = 0;
  EXPECT_GE(occluded(false, &poor_default), 1);
  EXPECT_GE(poor_default, 5);
  EXPECT_EQ(occluded(true, &poor_good_only), 0);
  EXPECT_GE(poor_good_only, 5);
}

// The attitude gate of a relocalisation (reloc_max_rotation_deg): tracking
// is lost for 1 s (no features), then the frames come back with a prior, as
// the flight loop's dead reckoning gives one: 0.3 m off, and turned by
// `yaw_error` from the true camera. Without the gate, or with the prior's
// rotation within it, tracking relocalises at the true pose on the first
// frame back; with the prior 10 degrees off and a 5 degree gate the true
// pose is refused, until it has been refused on reloc_gate_frames frames in
// a row (the prior may be the wrong one): then it is taken, also while the
// vehicle turns at 0.3 rad/s (the refused poses then differ from frame to
// frame by 1.7 degrees, their difference from the prior does not).
TEST(FeatureSlam, RelocalisationAttitudeGateRefusesAPoseTurnedFromThePrior) {
  const sim::World world = sim::LoadWorld("stairs");
  struct Outcome {
    int first_relocalised = -1;  // frame count since tracking came back
    double error_m = 1e9;
    int64_t rejected = 0, overridden = 0;
  };
  auto run = [&](double gate_deg, double yaw_error_deg, int gate_frames,
                 double yaw_rate = 0.0) {
    Rig rig(world);
    FeatureSlamOptions o;
    o.reloc_max_rotation_deg = gate_deg;
    o.reloc_gate_frames = gate_frames;
    FeatureSlam slam(rig.link.camera(), o);
    Initialise(&rig, &slam);
    for (auto f : rig.Fly(VelocityCommand(), 1.0)) {
      f.features.clear();
      slam.Track(f, std::nullopt);
    }
    EXPECT_EQ(slam.state(), slam::TrackingState::kLost);
    Outcome out;
    int n = 0;
    VelocityCommand back;
    back.yaw_rate = yaw_rate;
    for (const auto& f : rig.Fly(back, 1.0)) {
      ++n;
      Rigid3d prior = f.true_cam_from_world.Inverse();
      prior.translation += Eigen::Vector3d(0.3, -0.2, 0.1);
      prior.rotation =
          Eigen::AngleAxisd(yaw_error_deg * M_PI / 180.0, Eigen::Vector3d::UnitZ()) *
          prior.rotation;
      const auto r = slam.Track(f, prior);
      if (r.relocalised && out.first_relocalised < 0) out.first_relocalised = n;
      if (r.has_pose)
        out.error_m =
            (r.world_from_cam.translation - f.true_cam_from_world.CentreOfCamFromWorld()).norm();
    }
    EXPECT_GE(n, 8);
    out.rejected = slam.stats().reloc_rotation_rejected;
    out.overridden = slam.stats().reloc_rotation_overridden;
    return out;
  };
  const Outcome off = run(0.0, 10.0, 5);
  EXPECT_EQ(off.first_relocalised, 1);
  EXPECT_LT(off.error_m, 0.05);
  EXPECT_EQ(off.rejected, 0);
  const Outcome within = run(5.0, 2.0, 5);
  EXPECT_EQ(within.first_relocalised, 1);
  EXPECT_LT(within.error_m, 0.05);
  EXPECT_EQ(within.rejected, 0);
  // Refused on frames 1-4 (the prior's refinement and RANSAC's pose each),
  // taken on the fifth.
  const Outcome yields = run(5.0, 10.0, 5);
  EXPECT_EQ(yields.first_relocalised, 5);
  EXPECT_LT(yields.error_m, 0.05);
  EXPECT_GE(yields.rejected, 4);
  EXPECT_EQ(yields.overridden, 1);
  const Outcome turning = run(5.0, 10.0, 5, 0.3);
  EXPECT_EQ(turning.first_relocalised, 5);
  EXPECT_LT(turning.error_m, 0.05);
  EXPECT_EQ(turning.overridden, 1);
  const Outcome holds = run(5.0, 10.0, 1000);
  EXPECT_EQ(holds.first_relocalised, -1);
  EXPECT_GE(holds.rejected, 8);
  EXPECT_EQ(holds.overridden, 0);
}

// A second initialisation keyframe 10 % too far from the first (a dead
// reckoning that overestimated the baseline) gives a map 1.1 times too
// large; Rescale(1 / 1.1) about the first camera centre puts every keyframe
// and point where the scaling says, and tracking goes on metric.
TEST(FeatureSlam, RescaleScalesTheMapAndTrackingFollows) {
  const sim::World world = sim::LoadWorld("stairs");
  Rig rig(world);
  FeatureSlam slam(rig.link.camera(), FeatureSlamOptions());
  rig.link.Advance(0.05);
  auto frames = rig.link.PollFrames();
  ASSERT_FALSE(frames.empty());
  const Eigen::Vector3d c0 = frames.back().true_cam_from_world.CentreOfCamFromWorld();
  slam.SetFirstKeyframe(frames.back(), frames.back().true_cam_from_world.Inverse());
  VelocityCommand left;
  left.velocity = Eigen::Vector3d(0, 0.25, 0);
  frames = rig.Fly(left, 2.0);
  Rigid3d second = frames.back().true_cam_from_world.Inverse();
  second.translation = c0 + 1.1 * (second.translation - c0);
  std::string why;
  ASSERT_TRUE(slam.TryInitialise(frames.back(), second, &why)) << why;
  VelocityCommand fwd;
  fwd.velocity = Eigen::Vector3d(0.3, 0, 0);
  Eigen::Vector3d tracked = Eigen::Vector3d::Zero(), truth = Eigen::Vector3d::Zero();
  for (const auto& f : rig.Fly(fwd, 3.0)) {
    const auto r = slam.Track(f, std::nullopt);
    ASSERT_TRUE(r.has_pose);
    tracked = r.world_from_cam.translation;
    truth = f.true_cam_from_world.CentreOfCamFromWorld();
  }
  // About 1.1 times as far from the start as the truth.
  EXPECT_NEAR((tracked - c0).norm() / (truth - c0).norm(), 1.1, 0.03);

  const Map before = slam.map();
  const uint64_t version = slam.map_version();
  slam.Rescale(1.0 / 1.1, c0);
  EXPECT_GT(slam.map_version(), version);
  ASSERT_EQ(slam.map().points().size(), before.points().size());
  for (const auto& [id, p] : before.points())
    EXPECT_LT((slam.map().point(id).xyz - (c0 + (p.xyz - c0) / 1.1)).norm(), 1e-12);
  for (const auto& [id, kf] : before.keyframes()) {
    const Keyframe& k = slam.map().keyframe(id);
    EXPECT_LT((k.Centre() - (c0 + (kf.Centre() - c0) / 1.1)).norm(), 1e-9);
    EXPECT_LT(RotationAngleBetween(k.cam_from_world.rotation, kf.cam_from_world.rotation), 1e-12);
  }
  double max_err = 0.0;
  for (const auto& f : rig.Fly(fwd, 3.0)) {
    const auto r = slam.Track(f, std::nullopt);
    ASSERT_TRUE(r.has_pose);
    EXPECT_EQ(r.state, slam::TrackingState::kGood);
    max_err = std::max(max_err,
                       (r.world_from_cam.translation - f.true_cam_from_world.CentreOfCamFromWorld()).norm());
  }
  // Before the rescale the error was 10 % of 1.1 m from the start; now it
  // is the few centimetres of a true baseline (StraightFlightPoseErrorIsSmall).
  EXPECT_GT((tracked - truth).norm(), 0.08);
  EXPECT_LT(max_err, 0.06);
}

TEST(FeatureSlam, InitialisationNeedsSharedLandmarks) {
  const sim::World world = OneTexturedWall();
  Rig rig(world);
  FeatureSlam slam(rig.link.camera(), FeatureSlamOptions());
  rig.link.Advance(0.05);
  auto frames = rig.link.PollFrames();
  // An empty frame (blank view) as the second keyframe: nothing to triangulate.
  LinkFrame blank = frames.back();
  slam.SetFirstKeyframe(frames.back(), frames.back().true_cam_from_world.Inverse());
  blank.features.clear();
  blank.index += 1;
  Rigid3d moved = frames.back().true_cam_from_world.Inverse();
  moved.translation += Eigen::Vector3d(0, 0.5, 0);
  std::string why;
  EXPECT_FALSE(slam.TryInitialise(blank, moved, &why));
  EXPECT_NE(why.find("0 points"), std::string::npos) << why;
  EXPECT_FALSE(slam.initialised());
  EXPECT_EQ(slam.map().keyframes().size(), 1u);
  EXPECT_TRUE(slam.map().points().empty());
}

}  // namespace
}  // namespace amloc::online
