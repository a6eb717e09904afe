#include <cmath>

#include <gtest/gtest.h>

#include "amloc/core/rng.h"
#include "amloc/slam/bundle.h"
#include "amloc/slam/two_view.h"

namespace amloc::slam {
namespace {

// Features of `points` seen from cam_from_world, with pixel noise, level 0.
FrameFeatures Project(const std::vector<Eigen::Vector3d>& points, const Rigid3d& cam_from_world,
                      double f, double noise_px, Rng* rng) {
  FrameFeatures ff;
  ff.fx = ff.fy = f;
  ff.cx = 320;
  ff.cy = 240;
  ff.width = 640;
  ff.height = 480;
  ff.level_sigma = {1.0, 1.2, 1.44};
  for (const auto& X : points) {
    const Eigen::Vector3d p = cam_from_world * X;
    const Eigen::Vector2d n = p.hnormalized() + rng->NormalVector2(noise_px / f);
    ff.normalized.push_back(n);
    ff.undistorted.push_back(ff.ToPixel(n));
    ff.pixels.push_back(ff.undistorted.back());
    ff.levels.push_back(0);
    ff.keypoints.emplace_back(static_cast<float>(ff.pixels.back().x()),
                              static_cast<float>(ff.pixels.back().y()), 31.f);
  }
  return ff;
}

std::vector<Eigen::Vector3d> Scene(int n, Rng* rng) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < n; ++i) {
    pts.emplace_back(rng->Uniform(-2, 2), rng->Uniform(-1.5, 1.5), rng->Uniform(3, 7));
  }
  return pts;
}

std::vector<std::pair<int, int>> Identity(int n) {
  std::vector<std::pair<int, int>> m;
  for (int i = 0; i < n; ++i) m.emplace_back(i, i);
  return m;
}

TEST(TwoView, RecoversRelativePoseOfAGeneralScene) {
  Rng rng(11);
  const auto pts = Scene(300, &rng);
  // Second camera: 0.4 m to the right and slightly forward, turned 3 deg.
  const Rigid3d c2(Eigen::Quaterniond(Eigen::AngleAxisd(3 * M_PI / 180, Eigen::Vector3d::UnitY())),
                   Eigen::Vector3d::Zero());
  Rigid3d cam2_from_world = c2;
  cam2_from_world.translation = -(c2.rotation * Eigen::Vector3d(0.4, 0.0, 0.1));
  const FrameFeatures f1 = Project(pts, Rigid3d(), 500, 0.5, &rng);
  const FrameFeatures f2 = Project(pts, cam2_from_world, 500, 0.5, &rng);
  const TwoViewResult r = InitializeTwoView(f1, f2, Identity(300), TwoViewOptions());
  ASSERT_TRUE(r.success) << r.failure;
  EXPECT_FALSE(r.used_homography);
  EXPECT_NEAR(r.cam2_from_cam1.translation.norm(), 1.0, 1e-9);
  const Eigen::Vector3d t_true = cam2_from_world.translation.normalized();
  EXPECT_GT(r.cam2_from_cam1.translation.dot(t_true), std::cos(2.0 * M_PI / 180));
  EXPECT_LT(r.cam2_from_cam1.rotation.angularDistance(cam2_from_world.rotation), 0.3 * M_PI / 180);
  EXPECT_GT(static_cast<int>(r.points.size()), 250);
  // Points are true points / |t_true| (scale of the unit baseline).
  const double s = 1.0 / cam2_from_world.translation.norm();
  int close = 0;
  for (size_t k = 0; k < r.points.size(); ++k) {
    const int m = r.point_match[k];
    if ((r.points[k] - s * pts[m]).norm() < 0.05 * s * pts[m].norm()) ++close;
  }
  EXPECT_GT(close, 0.9 * r.points.size());
  // Parallax: baseline 0.41 m at 3-7 m gives 3.4-7.8 deg.
  EXPECT_GT(r.median_parallax_deg, 3.0);
  EXPECT_LT(r.median_parallax_deg, 8.0);
}

TEST(TwoView, CameraAtRestReportsNoParallax) {
  Rng rng(5);
  const auto pts = Scene(300, &rng);
  const Rigid3d rest(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.002, 0, 0));
  const FrameFeatures f1 = Project(pts, Rigid3d(), 500, 0.3, &rng);
  const FrameFeatures f2 = Project(pts, rest, 500, 0.3, &rng);
  const TwoViewResult r = InitializeTwoView(f1, f2, Identity(300), TwoViewOptions());
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.failure, "no parallax");
  EXPECT_LT(r.median_parallax_deg, 1.0);
}

TEST(TwoView, PureRotationReportsNoParallax) {
  Rng rng(6);
  const auto pts = Scene(300, &rng);
  const Rigid3d rot(Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitY())),
                    Eigen::Vector3d::Zero());
  const FrameFeatures f1 = Project(pts, Rigid3d(), 500, 0.3, &rng);
  const FrameFeatures f2 = Project(pts, rot, 500, 0.3, &rng);
  const TwoViewResult r = InitializeTwoView(f1, f2, Identity(300), TwoViewOptions());
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.failure, "no parallax");
  EXPECT_GT(r.homography_ratio, 0.45);  // a rotation is a homography
}

TEST(TwoView, PlanarSceneChoosesHomography) {
  Rng rng(8);
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 300; ++i) pts.emplace_back(rng.Uniform(-2, 2), rng.Uniform(-1.5, 1.5), 5.0);
  Rigid3d cam2;
  cam2.translation = Eigen::Vector3d(-0.6, 0.0, 0.0);
  const FrameFeatures f1 = Project(pts, Rigid3d(), 500, 0.3, &rng);
  const FrameFeatures f2 = Project(pts, cam2, 500, 0.3, &rng);
  const TwoViewResult r = InitializeTwoView(f1, f2, Identity(300), TwoViewOptions());
  ASSERT_TRUE(r.success) << r.failure;
  EXPECT_TRUE(r.used_homography);
  EXPECT_GT(r.cam2_from_cam1.translation.dot(Eigen::Vector3d(-1, 0, 0)), std::cos(3.0 * M_PI / 180));
}

// A plane patch at 4 m seen across a 0.45 m sideways step (the lab's wall
// and poster in the flight's initialisation). A plane makes the essential
// matrix degenerate: with 1 px noise the model selection takes E, and the
// pair is accepted with a translation about 50 deg off (measured). With the
// IMU's relative motion as the prior no candidate pose agrees with it, and
// the pair is refused; with 0.5 px over a wider patch a homography
// decomposition agrees and is taken (measured 4 deg off the prior, rotation
// and direction together).
TEST(TwoView, MotionPriorRefusesAPlanesWrongPoseAndTakesTheAgreeingOne) {
  auto plane_pair = [](double half_w, double half_h, double noise_px) {
    Rng rng(8);
    std::vector<Eigen::Vector3d> pts;
    for (int i = 0; i < 300; ++i)
      pts.emplace_back(rng.Uniform(-half_w, half_w), rng.Uniform(-half_h, half_h), 4.0);
    Rigid3d cam2;
    cam2.translation = Eigen::Vector3d(-0.45, 0.0, 0.0);
    FrameFeatures f1 = Project(pts, Rigid3d(), 560, noise_px, &rng);
    FrameFeatures f2 = Project(pts, cam2, 560, noise_px, &rng);
    return std::make_pair(std::move(f1), std::move(f2));
  };
  Rigid3d prior;
  prior.translation = Eigen::Vector3d(-0.8, 0.0, 0.0);  // the length does not count
  TwoViewOptions with_prior;
  with_prior.motion_prior = prior;
  const Eigen::Vector3d right(-1, 0, 0);

  const auto [a1, a2] = plane_pair(1.0, 0.6, 1.0);
  const TwoViewResult plain = InitializeTwoView(a1, a2, Identity(300), TwoViewOptions());
  ASSERT_TRUE(plain.success) << plain.failure;
  EXPECT_FALSE(plain.used_homography);
  EXPECT_LT(plain.cam2_from_cam1.translation.dot(right), std::cos(30.0 * M_PI / 180));
  const TwoViewResult refused = InitializeTwoView(a1, a2, Identity(300), with_prior);
  EXPECT_FALSE(refused.success);
  EXPECT_EQ(refused.failure, "disagrees with the motion prior");

  const auto [b1, b2] = plane_pair(1.5, 0.9, 0.5);
  const TwoViewResult r = InitializeTwoView(b1, b2, Identity(300), with_prior);
  ASSERT_TRUE(r.success) << r.failure;
  EXPECT_TRUE(r.used_homography);
  EXPECT_GT(r.cam2_from_cam1.translation.dot(right), std::cos(5.0 * M_PI / 180));
  EXPECT_LT(r.cam2_from_cam1.rotation.angularDistance(Eigen::Quaterniond::Identity()),
            2.0 * M_PI / 180);

  TwoViewOptions bad = with_prior;
  bad.prior_max_deg = 0;
  EXPECT_NE(bad.Check(), "");
  bad.prior_max_deg = 30;
  bad.motion_prior->translation.x() = std::nan("");
  EXPECT_NE(bad.Check(), "");
}

TEST(TwoView, TooFewMatches) {
  Rng rng(1);
  const auto pts = Scene(30, &rng);
  const FrameFeatures f1 = Project(pts, Rigid3d(), 500, 0.3, &rng);
  const TwoViewResult r = InitializeTwoView(f1, f1, Identity(30), TwoViewOptions());
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.failure, "too few matches");
}

TEST(RefinePose, RecoversPerturbedPoseAndFlagsOutliers) {
  Rng rng(2);
  const auto pts = Scene(200, &rng);
  const Rigid3d truth(Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d(0, 1, 0.3).normalized())),
                      Eigen::Vector3d(0.3, -0.1, 0.2));
  std::vector<PoseObservation> obs;
  for (size_t i = 0; i < pts.size(); ++i) {
    Eigen::Vector2d n = (truth * pts[i]).hnormalized();
    if (i % 10 == 0) n += Eigen::Vector2d(0.05, -0.04);  // 25 px outliers at f=500
    obs.push_back({pts[i], n, 1.0});
  }
  Rigid3d init = truth;
  init.translation += Eigen::Vector3d(0.05, 0.03, -0.04);
  init.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitX())) * init.rotation;
  const PoseRefineResult r = RefinePose(init, obs, 500, PoseRefineOptions());
  EXPECT_EQ(r.num_inliers, 180);
  for (size_t i = 0; i < obs.size(); ++i) EXPECT_EQ(r.inlier[i] != 0, i % 10 != 0) << i;
  EXPECT_LT((r.cam_from_world.translation - truth.translation).norm(), 1e-6);
  EXPECT_LT(r.cam_from_world.rotation.angularDistance(truth.rotation), 1e-7);
}

TEST(SolveBundle, ConvergesFromPerturbedPointsAndPose) {
  Rng rng(4);
  const auto pts = Scene(100, &rng);
  BundleProblem bp;
  bp.focal = 500;
  const Rigid3d c0, c1(Eigen::Quaterniond(Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitY())),
                       Eigen::Vector3d(-0.5, 0, 0)),
      c2(Eigen::Quaterniond(Eigen::AngleAxisd(-0.05, Eigen::Vector3d::UnitY())), Eigen::Vector3d(0.5, 0.1, 0));
  bp.cams_from_world = {c0, c1, c2};
  bp.camera_fixed = {1, 1, 0};  // two fixed cameras fix the gauge including scale
  for (size_t j = 0; j < pts.size(); ++j) {
    bp.points.push_back(pts[j] + rng.NormalVector3(0.05));
    for (int c = 0; c < 3; ++c) {
      bp.observations.push_back({c, static_cast<int>(j), (bp.cams_from_world[c] * pts[j]).hnormalized(), 1.0});
    }
  }
  bp.cams_from_world[2].translation += Eigen::Vector3d(0.03, -0.02, 0.02);
  BundleOptions o;
  o.max_iterations = 50;
  const BundleSummary s = SolveBundle(&bp, o);
  ASSERT_TRUE(s.usable);
  EXPECT_LT(s.final_cost, 1e-8);
  EXPECT_LT((bp.cams_from_world[2].translation - c2.translation).norm(), 1e-5);
  double worst = 0;
  for (size_t j = 0; j < pts.size(); ++j) worst = std::max(worst, (bp.points[j] - pts[j]).norm());
  EXPECT_LT(worst, 1e-4);
  EXPECT_LT(ReprojectionChi2(c0, pts[0], (c0 * pts[0]).hnormalized(), 1.0, 500), 1e-20);
}

}  // namespace
}  // namespace amloc::slam
