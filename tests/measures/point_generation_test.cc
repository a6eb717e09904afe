#include "amloc/measures/point_generation.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/core/rng.h"
#include "amloc/geometry/triangulation.h"
#include "amloc/map/synthetic.h"

namespace amloc {
namespace {

Rigid3d CamAt(const Eigen::Vector3d& centre) {
  return Rigid3d(Eigen::Quaterniond::Identity(), -centre);
}

// One keyframe at the origin looking along +z; camera 80x80 px, f = 40,
// principal point (40, 40) (bins of 10 px).
//   mapped features 0..3 observe points (-0.9 z, -0.9 z, z), z = 1, 2, 3, 10,
//     all at pixel (4, 4): bin (0, 0) holds 4 projected points;
//   unmapped features 4 (45, 45) bin (4, 4); 5 (5, 5) bin (0, 0);
//     6 (75, 5) bin (7, 0); 7 (85, 5) outside the image.
// VDD with K = 4 over [0, 10]: j = floor(4 z / 10) -> z = 1, 2 in bin 0
//   (P = 0.5, mu = 1.5), z = 3 in bin 1 (P = 0.25, mu = 3), z = 10 in bin 3
//   (P = 0.25, mu = 10).
Map TinyMap() {
  Map map;
  map.AddCamera(Camera::Pinhole(1, 80, 80, 40, 40, 40, 40));
  Keyframe kf;
  kf.id = 1;
  kf.camera_id = 1;
  kf.cam_from_world = CamAt({0, 0, 0});
  for (int k = 0; k < 4; ++k) {
    Feature f;
    f.xy = Eigen::Vector2d(4, 4);
    kf.features.push_back(f);
  }
  const Eigen::Vector2d unmapped[4] = {{45, 45}, {5, 5}, {75, 5}, {85, 5}};
  for (const auto& xy : unmapped) {
    Feature f;
    f.xy = xy;
    kf.features.push_back(f);
  }
  map.AddKeyframe(kf);
  const double depths[4] = {1, 2, 3, 10};
  for (int k = 0; k < 4; ++k) {
    Point3D p;
    p.xyz = Eigen::Vector3d(-0.9 * depths[k], -0.9 * depths[k], depths[k]);
    const point3D_t id = map.AddPoint(p);
    map.AddObservation(id, {1, static_cast<feature_t>(k)});
  }
  return map;
}

double SAlpha(const Eigen::Vector3d& X, const Eigen::Vector3d& ck, const Eigen::Vector3d& ci) {
  const Eigen::Vector3d a = (ck - X).normalized(), b = (ci - X).normalized();
  const double alpha = std::acos(a.dot(b));
  return alpha <= M_PI / 2 ? alpha * std::cos(alpha) / (M_PI / 2) : 0.0;
}

TEST(PointGeneration, AngleScore) {
  EXPECT_EQ(GenerationAngleScore(0.0), 0.0);
  EXPECT_NEAR(GenerationAngleScore(M_PI / 3), (M_PI / 3) * 0.5 / (M_PI / 2), 1e-15);
  EXPECT_NEAR(GenerationAngleScore(M_PI / 2), 0.0, 1e-15);
  EXPECT_EQ(GenerationAngleScore(2.0), 0.0);
}

TEST(PointGeneration, TinyMapByHand) {
  const Map map = TinyMap();
  PointGenerationOptions opt;
  opt.depth_bins = 4;
  const PotentialPointMap pm(map, opt);
  EXPECT_EQ(pm.summary().num_unmapped_features, 4u);
  EXPECT_EQ(pm.summary().num_rejected_features, 2u);  // 5 (dense bin), 7 (outside)
  EXPECT_EQ(pm.summary().num_selected_features, 2u);
  ASSERT_EQ(pm.size(), 6u);
  const double mu[3] = {1.5, 3.0, 10.0}, P[3] = {0.5, 0.25, 0.25};
  const int bins[3] = {0, 1, 3};
  const Eigen::Vector2d rays[2] = {{0.125, 0.125}, {0.875, -0.875}};
  const feature_t feats[2] = {4, 6};
  std::vector<Eigen::Vector3d> expected;
  for (int f = 0; f < 2; ++f) {
    for (int j = 0; j < 3; ++j) {
      const PotentialPoint& pp = pm.points()[f * 3 + j];
      const Eigen::Vector3d X(mu[j] * rays[f].x(), mu[j] * rays[f].y(), mu[j]);
      expected.push_back(X);
      EXPECT_EQ(pp.feature_idx, feats[f]);
      EXPECT_EQ(pp.keyframe_id, 1u);
      EXPECT_EQ(pp.depth_bin, bins[j]);
      EXPECT_NEAR(pp.depth, mu[j], 1e-15);
      EXPECT_NEAR(pp.probability, P[j], 1e-15);
      EXPECT_NEAR((pp.position - X).norm(), 0.0, 1e-14);
      EXPECT_NEAR(pp.source_centre.norm(), 0.0, 1e-15);
    }
  }
  // Query at (1,0,0): all six project inside (u in [18, 72], v in [5, 45]).
  double like = 0;
  for (int k = 0; k < 6; ++k) like += SAlpha(expected[k], {0, 0, 0}, {1, 0, 0}) * P[k % 3];
  EXPECT_NEAR(pm.Likelihood(CamAt({1, 0, 0})), like, 1e-14);
  EXPECT_EQ(pm.VisiblePoints(CamAt({1, 0, 0})).size(), 6u);
  // Query at (-3,0,0): only feature 4 at depth 10 stays inside
  // (Xc = (4.25, 1.25, 10) -> u = 57); the others leave through u >= 80.
  EXPECT_EQ(pm.VisiblePoints(CamAt({-3, 0, 0})), std::vector<uint32_t>{2});
  EXPECT_NEAR(pm.Likelihood(CamAt({-3, 0, 0})), SAlpha(expected[2], {0, 0, 0}, {-3, 0, 0}) * 0.25,
              1e-15);
  // Mask: drop the depth-10 potential points.
  std::vector<uint8_t> mask(6, 1);
  mask[2] = mask[5] = 0;
  double masked = 0;
  for (int k = 0; k < 6; ++k) {
    if (mask[k]) masked += SAlpha(expected[k], {0, 0, 0}, {1, 0, 0}) * P[k % 3];
  }
  EXPECT_NEAR(pm.Likelihood(CamAt({1, 0, 0}), mask), masked, 1e-14);
  EXPECT_EQ(pm.Likelihood(CamAt({-3, 0, 0}), mask), 0.0);

  // t = 4 keeps feature 5 too.
  opt.reject_threshold = 4;
  EXPECT_EQ(PotentialPointMap(map, opt).size(), 9u);
  // K = 1: one potential point per feature at the mean depth 4, P = 1.
  opt.reject_threshold = 3;
  opt.depth_bins = 1;
  const PotentialPointMap one(map, opt);
  ASSERT_EQ(one.size(), 2u);
  EXPECT_NEAR(one.points()[0].depth, 4.0, 1e-15);
  EXPECT_EQ(one.points()[0].probability, 1.0);
}

TEST(PointGeneration, SeedIndependenceWhenAllFeaturesFit) {
  SynthOptions so;
  so.num_landmarks = 3000;
  so.num_keyframes = 5;
  const Map map = SynthesizeRoom(so).map;
  size_t max_unmapped = 0;
  for (const auto& [id, kf] : map.keyframes()) {
    max_unmapped = std::max(max_unmapped, kf.features.size() - kf.NumMappedFeatures());
  }
  ASSERT_GT(max_unmapped, 3u);
  PointGenerationOptions a, b;
  a.features_per_keyframe = b.features_per_keyframe = static_cast<int>(max_unmapped);
  a.seed = 1;
  b.seed = 987654321;
  const PotentialPointMap pa(map, a), pb(map, b);
  ASSERT_EQ(pa.size(), pb.size());
  ASSERT_GT(pa.size(), 0u);
  for (size_t k = 0; k < pa.size(); ++k) {
    EXPECT_EQ(pa.points()[k].position, pb.points()[k].position);
    EXPECT_EQ(pa.points()[k].probability, pb.points()[k].probability);
  }
  const Rigid3d pose = map.keyframes().begin()->second.cam_from_world;
  EXPECT_EQ(pa.Likelihood(pose), pb.Likelihood(pose));
  EXPECT_EQ(pa.summary().num_selected_features,
            pa.summary().num_unmapped_features - pa.summary().num_rejected_features);

  // A small n makes the draw matter, takes exactly n per keyframe, and the
  // same seed reproduces it.
  PointGenerationOptions c = a, d = a;
  c.features_per_keyframe = d.features_per_keyframe = 2;
  c.seed = 1;
  d.seed = 2;
  const PotentialPointMap pc(map, c), pd(map, d), pc2(map, c);
  EXPECT_EQ(pc.summary().num_selected_features, 2 * map.keyframes().size());
  bool differ = false;
  for (size_t k = 0; k < std::min(pc.size(), pd.size()); ++k) {
    differ = differ || pc.points()[k].feature_idx != pd.points()[k].feature_idx;
  }
  EXPECT_TRUE(differ);
  ASSERT_EQ(pc.size(), pc2.size());
  for (size_t k = 0; k < pc.size(); ++k) EXPECT_EQ(pc.points()[k].position, pc2.points()[k].position);
}

// Reference: a plain loop over the potential points.
double ReferenceLikelihood(const PotentialPointMap& pm, const Rigid3d& cam_from_world,
                           const std::vector<uint8_t>* mask, std::vector<uint32_t>* visible) {
  const Camera& cam = pm.camera();
  const Eigen::Vector3d c = cam_from_world.CentreOfCamFromWorld();
  double sum = 0;
  for (size_t k = 0; k < pm.size(); ++k) {
    const PotentialPoint& pp = pm.points()[k];
    const auto px = cam.Project(cam_from_world * pp.position);
    if (!px || !cam.InImage(*px)) continue;
    if (visible) visible->push_back(static_cast<uint32_t>(k));
    if (mask && !(*mask)[k]) continue;
    const double alpha = TriangulationAngle(pp.source_centre, c, pp.position);
    if (alpha > M_PI / 2) continue;
    sum += alpha * std::cos(alpha) / (M_PI / 2) * pp.probability;
  }
  return sum;
}

TEST(PointGeneration, EqualsReferenceOnRandomPoses) {
  SynthOptions so;
  so.seed = 7;
  so.num_landmarks = 6000;
  so.num_keyframes = 12;
  so.full_turn = true;
  so.point_noise = 0.01;
  const Map map = SynthesizeRoom(so).map;
  for (int leaf : {32, 2}) {
    PointGenerationOptions opt;
    opt.leaf_size = leaf;
    const PotentialPointMap pm(map, opt);
    ASSERT_GT(pm.size(), 1000u);
    Rng rng(11);
    std::vector<uint8_t> mask(pm.size());
    for (auto& m : mask) m = rng.Bernoulli(0.5) ? 1 : 0;
    std::vector<Rigid3d> poses;
    for (int i = 0; i < 40; ++i) {
      const Eigen::Vector3d centre(rng.Uniform(-2, 2), rng.Uniform(-1.5, 1.5),
                                   rng.Uniform(0.5, 2));
      const double yaw = rng.Uniform(-M_PI, M_PI);
      poses.push_back(LookAt(centre, centre + Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0.1),
                             Eigen::Vector3d::UnitZ()));
    }
    const std::vector<double> many = pm.LikelihoodMany(poses, 2);
    const std::vector<double> many_masked = pm.LikelihoodMany(poses, mask, 2);
    size_t seen = 0;
    for (size_t i = 0; i < poses.size(); ++i) {
      std::vector<uint32_t> visible;
      const double ref = ReferenceLikelihood(pm, poses[i], nullptr, &visible);
      const double ref_masked = ReferenceLikelihood(pm, poses[i], &mask, nullptr);
      const double got = pm.Likelihood(poses[i]);
      EXPECT_NEAR(got, ref, 1e-12 * std::max(1.0, ref)) << "pose " << i;
      EXPECT_NEAR(pm.Likelihood(poses[i], mask), ref_masked, 1e-12 * std::max(1.0, ref));
      EXPECT_EQ(pm.VisiblePoints(poses[i]), visible);
      EXPECT_EQ(many[i], got);
      EXPECT_EQ(many_masked[i], pm.Likelihood(poses[i], mask));
      seen += visible.size();
    }
    EXPECT_GT(seen, 1000u);
  }
}

TEST(PointGeneration, BadInput) {
  Map map;
  map.AddCamera(Camera::Pinhole(1, 80, 80, 40, 40, 40, 40));
  EXPECT_THROW(PotentialPointMap{map}, InputError);  // no keyframes
  PointGenerationOptions opt;
  opt.depth_bins = 0;
  EXPECT_THROW(PotentialPointMap(TinyMap(), opt), InputError);
  opt = PointGenerationOptions();
  opt.camera_id = 5;
  EXPECT_THROW(PotentialPointMap(TinyMap(), opt), InputError);
}

}  // namespace
}  // namespace amloc
