#include "amloc/measures/localization_quality.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/core/rng.h"
#include "amloc/geometry/triangulation.h"
#include "amloc/map/synthetic.h"

namespace amloc {
namespace {

// ---------------------------------------------------------------------------
// Pyramid and relative score, by hand.

std::vector<double> Grid(std::initializer_list<std::pair<int, double>> cells) {
  std::vector<double> q(64, 0.0);
  for (const auto& [idx, v] : cells) q[idx] = v;
  return q;
}
int Bin(int i, int j) { return j * 8 + i; }
const std::vector<int> kRings = {0, 1, 1, 2};

TEST(Pyramid, SaturatedGridScoresOne) {
  const std::vector<double> q(64, 1.0);
  const auto levels = PyramidLevels(q, 8, kRings);
  ASSERT_EQ(levels.size(), 4u);
  for (double l : levels) EXPECT_EQ(l, 1.0);
}

TEST(Pyramid, EmptyGridScoresZero) {
  for (double l : PyramidLevels(std::vector<double>(64, 0.0), 8, kRings)) EXPECT_EQ(l, 0.0);
}

TEST(Pyramid, SingleBinGivesZeroOnGridLevels) {
  // One central bin (3, 4): s_r = q_x * q_x * d(x, x) / d_max = 0 on every
  // grid with more than one cell; level 3 takes the single cell's value.
  const auto levels = PyramidLevels(Grid({{Bin(3, 4), 0.7}}), 8, kRings);
  EXPECT_EQ(levels[0], 0.0);
  EXPECT_EQ(levels[1], 0.0);
  EXPECT_EQ(levels[2], 0.0);
  EXPECT_EQ(levels[3], 0.7);
}

TEST(Pyramid, OppositeBinsByHand) {
  // Bins (1,1) and (6,6) at q = 1.
  //  level 0: from (1,1) the farthest bin centre is (7,7), d_max = 6 sqrt 2,
  //           and d((1,1),(6,6)) = 5 sqrt 2 -> s_r = 5/6 for both.
  //  level 1: cells (0,0) and (3,3) of 4x4 (ring 1 is kept): s_r = 1 each.
  //  level 2: cells (0,0), (1,1) of 2x2: s_r = 1 each.
  //  level 3: both bins have ring 1 < 2 -> 0.
  const auto levels = PyramidLevels(Grid({{Bin(1, 1), 1.0}, {Bin(6, 6), 1.0}}), 8, kRings);
  EXPECT_NEAR(levels[0], 2 * (5.0 / 6.0) / 64, 1e-15);
  EXPECT_NEAR(levels[1], 2.0 / 16, 1e-15);
  EXPECT_NEAR(levels[2], 2.0 / 4, 1e-15);
  EXPECT_EQ(levels[3], 0.0);
}

TEST(Pyramid, OuterRingExcludedAboveLevel0) {
  // Bins (0,0) and (0,1): both in the outer ring.
  // s_r(0,0) = 1 * 1 / (7 sqrt 2); s_r(0,1) = 1 * 1 / sqrt(7^2 + 6^2).
  const auto levels = PyramidLevels(Grid({{Bin(0, 0), 1.0}, {Bin(0, 1), 1.0}}), 8, kRings);
  EXPECT_NEAR(levels[0], (1 / (7 * std::sqrt(2.0)) + 1 / std::sqrt(85.0)) / 64, 1e-15);
  EXPECT_EQ(levels[1], 0.0);
  EXPECT_EQ(levels[2], 0.0);
  EXPECT_EQ(levels[3], 0.0);
}

TEST(Pyramid, GradedValuesByHand) {
  // q(2,2) = 0.5, q(5,5) = 1.
  //  level 0: d = 3 sqrt 2, d_max from (2,2) = d((2,2),(7,7)) = 5 sqrt 2, from
  //           (5,5) = d((5,5),(0,0)) = 5 sqrt 2. s_r = 0.5 * 1 * 0.6 = 0.3
  //           and 1 * 0.5 * 0.6 = 0.3 -> q_0 = 0.6 / 64.
  //  level 1: cells (1,1), (2,2) of 4x4; d = sqrt 2, d_max = 2 sqrt 2:
  //           0.25 + 0.25 -> q_1 = 0.5 / 16.
  //  level 2: cells (0,0), (1,1): d = d_max = sqrt 2: 0.5 + 0.5 -> q_2 = 1/4.
  //  level 3: both ring 2 -> max = 1.
  const auto levels = PyramidLevels(Grid({{Bin(2, 2), 0.5}, {Bin(5, 5), 1.0}}), 8, kRings);
  EXPECT_NEAR(levels[0], 0.6 / 64, 1e-15);
  EXPECT_NEAR(levels[1], 0.5 / 16, 1e-15);
  EXPECT_NEAR(levels[2], 0.25, 1e-15);
  EXPECT_EQ(levels[3], 1.0);
}

TEST(Pyramid, MeanRelativeScoreSmallGrid) {
  // 2x2 grid with values a, b (top row), 0, 0: s_r(a) = a * b * 1/sqrt2,
  // s_r(b) = b * a / sqrt 2 (d_max = sqrt 2 for every cell).
  const double a = 0.4, b = 0.9;
  EXPECT_NEAR(MeanRelativeScore({a, b, 0, 0}, 2), 2 * a * b / std::sqrt(2.0) / 4, 1e-15);
  EXPECT_EQ(MeanRelativeScore({0.3}, 1), 0.3);
}

// ---------------------------------------------------------------------------
// A hand-built map. Camera 80x80 px, f = 40, principal point (40, 40): bins
// are 10 px wide. Keyframes 1..4 at (0,0,0), (1,0,0), (0,1,0), (-1,0,0),
// all looking along +z (identity rotation).
//   P1 (0,0,2)   seen by kf 1, 2         alpha_max = atan(1/2), |K| = 2
//   P2 (0,0,4)   seen by kf 1, 2, 3, 4   alpha_max = 2 atan(1/4), |K| = 4;
//                kf 1 observes it at pyramid level 1
//   P3 (-1,0,2)  seen by kf 1, 4         alpha_max = atan(1/2), |K| = 2
//   P4 (0,0,1)   seen by kf 1            alpha_max = 0, |K| = 1
// alpha_cap = upper quartile of {0, a, a, b} (a = atan(1/2), b = 2 atan(1/4)):
//   h = 2.25 -> a + 0.25 (b - a).
Map HandMap() {
  Map map;
  map.AddCamera(Camera::Pinhole(1, 80, 80, 40, 40, 40, 40));
  const Eigen::Vector3d centres[4] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}};
  for (int k = 0; k < 4; ++k) {
    Keyframe kf;
    kf.id = k + 1;
    kf.camera_id = 1;
    kf.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(), -centres[k]);
    kf.features.resize(4);
    map.AddKeyframe(kf);
  }
  auto add = [&](const Eigen::Vector3d& X, std::vector<keyframe_t> kfs, int feature) {
    Point3D p;
    p.xyz = X;
    const point3D_t id = map.AddPoint(p);
    for (keyframe_t k : kfs) map.AddObservation(id, {k, static_cast<feature_t>(feature)});
    return id;
  };
  add({0, 0, 2}, {1, 2}, 0);
  add({0, 0, 4}, {1, 2, 3, 4}, 1);
  add({-1, 0, 2}, {1, 4}, 2);
  add({0, 0, 1}, {1}, 3);
  map.keyframe(1).features[1].level = 1;
  return map;
}

Rigid3d CamAt(const Eigen::Vector3d& centre) {
  return Rigid3d(Eigen::Quaterniond::Identity(), -centre);
}

TEST(LocalizationQuality, HandMapPointQualities) {
  const Map map = HandMap();
  const LocalizationQuality lq(map);
  const double a = std::atan(0.5), b = 2 * std::atan(0.25);
  const double cap = a + 0.25 * (b - a);
  EXPECT_NEAR(lq.alpha_cap(), cap, 1e-15);
  EXPECT_NEAR(lq.PointQualityOf(0), (a / cap) * 0.5, 1e-15);
  EXPECT_NEAR(lq.PointQualityOf(1), 1.0, 1e-15);
  EXPECT_NEAR(lq.PointQualityOf(2), (a / cap) * 0.5, 1e-15);
  EXPECT_EQ(lq.PointQualityOf(3), 0.0);
}

TEST(LocalizationQuality, HandMapBinScores) {
  const Map map = HandMap();
  QualityOptions opt;
  opt.alpha_cap = 0.4;  // q_f: P1, P3 = min(0.464 / 0.4, 1) * 2/4 = 0.5, P2 = 1, P4 = 0
  const LocalizationQuality lq(map, opt);
  const double q1 = 0.5, q2 = 1.0, q3 = 0.5;

  // Query at the origin: every p_f = 1 (alpha = 0, s = 1). P1, P2, P4 at
  // pixel (40, 40) -> bin (4, 4); P3 at (20, 40) -> bin (2, 4).
  size_t visible = 0;
  auto s = lq.BinScores(CamAt({0, 0, 0}), &visible);
  EXPECT_EQ(visible, 4u);
  EXPECT_NEAR(s[Bin(4, 4)], q1 + q2, 1e-15);
  EXPECT_NEAR(s[Bin(2, 4)], q3, 1e-15);
  double rest = 0;
  for (int k = 0; k < 64; ++k) rest += (k == Bin(4, 4) || k == Bin(2, 4)) ? 0 : s[k];
  EXPECT_EQ(rest, 0.0);

  // Query at (0,0,-1): P1 s = 3/2 -> p_s = 1; P2 s = 5/4 -> 1; P3: pixel
  // u = 40 (-1/3) + 40 = 26.7 -> bin (2, 4), s = sqrt(10)/sqrt(5) -> p_s = 1,
  // cos(alpha) = (1,0,-2)/sqrt5 . (1,0,-3)/sqrt10 = 7 / sqrt 50.
  s = lq.BinScores(CamAt({0, 0, -1}), &visible);
  EXPECT_EQ(visible, 4u);
  EXPECT_NEAR(s[Bin(4, 4)], q1 + q2, 1e-15);
  EXPECT_NEAR(s[Bin(2, 4)], q3 * 7 / std::sqrt(50.0), 1e-15);

  // Query at (0,0,-5): P2 s = 9/4 = 2.25; observed at level 1 by its source
  // kf 1, S_1 = [0.2, 0.4, 3, 5] -> p_s = 1 (at level 0 it would be 0.25).
  // P1 s = 7/2 -> 0; P3: s = sqrt(50)/sqrt(5) = 3.16 -> 0.
  s = lq.BinScores(CamAt({0, 0, -5}), &visible);
  EXPECT_EQ(visible, 4u);
  EXPECT_NEAR(s[Bin(4, 4)], q2, 1e-15);
  EXPECT_EQ(s[Bin(2, 4)], 0.0);

  // Looking away (camera at the origin facing -z): nothing visible.
  const Rigid3d away(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY())),
                     Eigen::Vector3d::Zero());
  const QualityResult r = lq.Evaluate(away, true);
  EXPECT_EQ(r.visible_points, 0u);
  EXPECT_EQ(r.quality, 0.0);
  for (double l : r.levels) EXPECT_EQ(l, 0.0);
}

TEST(LocalizationQuality, HandMapFullScoreAndReference) {
  const Map map = HandMap();
  QualityOptions opt;
  opt.alpha_cap = 0.4;
  LocalizationQuality lq(map, opt);
  const double q1 = 0.5, q2 = 1.0, q3 = 0.5;
  // Default reference = last keyframe (id 4, centre (-1,0,0)): pixels
  // P1 (0,0,2): u = 40 (1/2) + 40 = 60 -> bin (6, 4); P2: u = 50 -> (5, 4);
  // P3: (4, 4); P4: u = 80 -> outside. Recognition from kf 4 (source kf 1):
  //   P1: n = (0,0,-1), view (-1,0,-2)/sqrt5 -> cos = 2/sqrt5; s = sqrt5/2
  //       = 1.118 -> p_s = 1
  //   P2: cos = 4/sqrt17; s = sqrt17/4 = 1.03 -> 1
  //   P3: n = (1,0,-2)/sqrt5, view (0,0,-2)/2 -> cos = 2/sqrt5; s = 2/sqrt5
  //       = 0.894 -> 1
  const double s_p1 = q1 * 2 / std::sqrt(5.0), s_p2 = q2 * 4 / std::sqrt(17.0),
               s_p3 = q3 * 2 / std::sqrt(5.0);
  const double expected_max = std::max({s_p1, s_p2, s_p3});
  EXPECT_NEAR(lq.s0_max(), expected_max, 1e-15);

  // Reference = the origin view: bins (4,4) = q1 + q2 and (2,4) = q3.
  EXPECT_NEAR(lq.SetReference(CamAt({0, 0, 0})), q1 + q2, 1e-15);
  const QualityResult r = lq.Evaluate(CamAt({0, 0, 0}), true);
  ASSERT_EQ(r.q_b.size(), 64u);
  const double qa = 1.0, qb = q3 / (q1 + q2);
  EXPECT_NEAR(r.q_b[Bin(4, 4)], qa, 1e-15);
  EXPECT_NEAR(r.q_b[Bin(2, 4)], qb, 1e-15);
  // Level 0: d((4,4),(2,4)) = 2; d_max(4,4) = d to (0,0) = sqrt(32);
  // d_max(2,4) = d to (7,0) = sqrt(25 + 16) = sqrt 41.
  const double l0 = (qa * qb * 2 / std::sqrt(32.0) + qb * qa * 2 / std::sqrt(41.0)) / 64;
  // Level 1: cells (2,2) and (1,2) of 4x4; d = 1; d_max(2,2) = sqrt 8,
  // d_max(1,2) = d to (3,0) = sqrt 8.
  const double l1 = (qa * qb / std::sqrt(8.0) + qb * qa / std::sqrt(8.0)) / 16;
  // Level 2: (4,4) -> cell (1,1), (2,4) -> cell (0,1) of 2x2; d = 1,
  // d_max = sqrt 2.
  const double l2 = (2 * qa * qb / std::sqrt(2.0)) / 4;
  // Level 3: both bins have ring >= 2: max = qa.
  const double l3 = qa;
  ASSERT_EQ(r.levels.size(), 4u);
  EXPECT_NEAR(r.levels[0], l0, 1e-15);
  EXPECT_NEAR(r.levels[1], l1, 1e-15);
  EXPECT_NEAR(r.levels[2], l2, 1e-15);
  EXPECT_NEAR(r.levels[3], l3, 1e-15);
  EXPECT_NEAR(r.quality, (l0 + l1 + l2 + l3) / 4, 1e-15);
  EXPECT_EQ(r.visible_points, 4u);

  // s0_max = 0: every q_b is 0.
  lq.SetS0Max(0.0);
  EXPECT_EQ(lq.Evaluate(CamAt({0, 0, 0})).quality, 0.0);
}

TEST(LocalizationQuality, NormalAndSourceRules) {
  const Map map = HandMap();
  QualityOptions opt;
  opt.alpha_cap = 0.4;
  opt.s0_max = 1.0;
  // Minus the optical axis: n = (0,0,-1) for every point (kf 1 looks +z).
  // Query (0,0,-1): P3 (-1,0,2): view (1,0,-3)/sqrt10 -> cos = 3/sqrt10.
  opt.normal = NormalRule::kMinusOpticalAxis;
  const double q2 = 1.0, q3 = 0.5;
  {
    const LocalizationQuality lq(map, opt);
    const auto s = lq.BinScores(CamAt({0, 0, -1}));
    EXPECT_NEAR(s[Bin(2, 4)], q3 * 3 / std::sqrt(10.0), 1e-15);
  }
  // Largest p_f over the observing keyframes, query centre (-1,0,-1).
  // Pixels: P3 (-1,0,2): Xc = (0,0,3) -> (40,40), bin (4,4); P2 (0,0,4):
  // Xc = (1,0,5) -> u = 48, bin (4,4); P1: u = 53.3, bin (5,4); P4: bin (6,4).
  // P3, seen by kf 1 and kf 4 (centre (-1,0,0)): kf 4 gives alpha = 0 and
  //   s = 3/2 -> p_f = 1; kf 1 gives cos = 2/sqrt5.
  // P2, seen by kf 1..4, view (-1,0,-5)/sqrt26: kf 1 (level 1) cos = 5/sqrt26,
  //   kf 2 cos = 19/sqrt442, kf 3 cos = 20/sqrt442, kf 4 cos = 21/sqrt442;
  //   every s is in [1.2, 1.3] -> p_s = 1, so the best is kf 4: 21/sqrt442.
  opt.normal = NormalRule::kToSourceCentre;
  opt.source_keyframe = SourceKeyframeRule::kLargestRecognition;
  {
    const LocalizationQuality lq(map, opt);
    const auto s = lq.BinScores(CamAt({-1, 0, -1}));
    EXPECT_NEAR(s[Bin(4, 4)], q3 * 1.0 + q2 * 21 / std::sqrt(442.0), 1e-15);
  }
  opt.source_keyframe = SourceKeyframeRule::kSmallestId;
  {
    const LocalizationQuality lq(map, opt);
    const auto s = lq.BinScores(CamAt({-1, 0, -1}));
    // Source kf 1: P3 cos = 2/sqrt5, s = 3/sqrt5 = 1.342 -> p_s = 1;
    // P2 cos = 5/sqrt26, s = sqrt26/4 = 1.27 at level 1 -> p_s = 1.
    EXPECT_NEAR(s[Bin(4, 4)], q3 * 2 / std::sqrt(5.0) + q2 * 5 / std::sqrt(26.0), 1e-15);
  }
}

TEST(LocalizationQuality, SaturatedViewScoresExactlyOne) {
  // One point at the centre of each of the 64 bins, seen by two keyframes.
  Map map;
  map.AddCamera(Camera::Pinhole(1, 80, 80, 40, 40, 40, 40));
  for (int k = 0; k < 2; ++k) {
    Keyframe kf;
    kf.id = k + 1;
    kf.camera_id = 1;
    kf.cam_from_world = CamAt({0.2 * k, 0, 0});
    kf.features.resize(64);
    map.AddKeyframe(kf);
  }
  for (int j = 0; j < 8; ++j) {
    for (int i = 0; i < 8; ++i) {
      Point3D p;
      const double u = 10 * i + 5, v = 10 * j + 5;
      p.xyz = Eigen::Vector3d((u - 40) / 40 * 3, (v - 40) / 40 * 3, 3);
      const point3D_t id = map.AddPoint(p);
      map.AddObservation(id, {1, static_cast<feature_t>(j * 8 + i)});
      map.AddObservation(id, {2, static_cast<feature_t>(j * 8 + i)});
    }
  }
  QualityOptions opt;
  opt.s0_max = 1e-9;  // every non-empty bin saturates
  const LocalizationQuality lq(map, opt);
  const QualityResult r = lq.Evaluate(CamAt({0, 0, 0}), true);
  EXPECT_EQ(r.visible_points, 64u);
  for (double q : r.q_b) EXPECT_EQ(q, 1.0);
  EXPECT_EQ(r.quality, 1.0);
}

TEST(LocalizationQuality, SingleBinGivesZeroLevel0) {
  const Map map = HandMap();
  QualityOptions opt;
  opt.alpha_cap = 0.4;
  opt.s0_max = 0.1;
  const LocalizationQuality lq(map, opt);
  // From (0,0,-5) only P2 scores (bin (4,4)): q_0 = q_1 = q_2 = 0, q_3 = 1.
  const QualityResult r = lq.Evaluate(CamAt({0, 0, -5}));
  EXPECT_EQ(r.levels[0], 0.0);
  EXPECT_EQ(r.levels[1], 0.0);
  EXPECT_EQ(r.levels[2], 0.0);
  EXPECT_EQ(r.levels[3], 1.0);
  EXPECT_EQ(r.quality, 0.25);
}

TEST(LocalizationQuality, BadInput) {
  Map empty;
  empty.AddCamera(Camera::Pinhole(1, 80, 80, 40, 40, 40, 40));
  EXPECT_THROW(LocalizationQuality{empty}, InputError);
  Map no_kf = empty;
  no_kf.AddPoint(Point3D{});
  EXPECT_THROW(LocalizationQuality{no_kf}, InputError);
  QualityOptions opt;
  opt.camera_id = 9;
  EXPECT_THROW(LocalizationQuality(HandMap(), opt), InputError);
  opt = QualityOptions();
  opt.bins = 6;
  EXPECT_THROW(opt.Check(), InputError);
  opt = QualityOptions();
  opt.alpha_cap = -1;
  EXPECT_THROW(opt.Check(), InputError);
  opt = QualityOptions();
  opt.excluded_rings = {0, 1};
  EXPECT_THROW(opt.Check(), InputError);
}

// ---------------------------------------------------------------------------
// Independent reference: a plain loop over all map points using the Map API.

struct Reference {
  std::vector<double> scores;
  size_t visible = 0;
};

Reference ReferenceBinScores(const Map& map, const QualityOptions& opt, double alpha_cap,
                             const Rigid3d& cam_from_world) {
  const Camera& cam = map.cameras().begin()->second;
  const int B = opt.bins;
  Reference ref;
  ref.scores.assign(B * B, 0.0);
  const Eigen::Vector3d c = cam_from_world.CentreOfCamFromWorld();
  for (const auto& [id, p] : map.points()) {
    const Eigen::Vector3d Xc = cam_from_world * p.xyz;
    if (!(Xc.z() > 0)) continue;
    const Eigen::Vector2d uv = cam.ImgFromCam(Eigen::Vector2d(Xc.x() / Xc.z(), Xc.y() / Xc.z()));
    if (!(uv.x() >= 0 && uv.x() < cam.width && uv.y() >= 0 && uv.y() < cam.height)) continue;
    ++ref.visible;
    const int bi = std::min(static_cast<int>(std::floor(B * uv.x() / cam.width)), B - 1);
    const int bj = std::min(static_cast<int>(std::floor(B * uv.y() / cam.height)), B - 1);
    // q_f.
    std::vector<keyframe_t> kfs;
    for (const auto& e : p.track) {
      if (std::find(kfs.begin(), kfs.end(), e.keyframe_id) == kfs.end()) {
        kfs.push_back(e.keyframe_id);
      }
    }
    double amax = 0;
    for (keyframe_t a : kfs) {
      for (keyframe_t b : kfs) {
        amax = std::max(amax, TriangulationAngle(map.keyframe(a).Centre(),
                                                 map.keyframe(b).Centre(), p.xyz));
      }
    }
    const double qf = std::min(amax / alpha_cap, 1.0) *
                      std::min(static_cast<double>(kfs.size()) / opt.n_g, 1.0);
    // p_f over the candidate keyframes.
    std::sort(kfs.begin(), kfs.end());
    if (opt.source_keyframe == SourceKeyframeRule::kSmallestId) kfs.resize(1);
    double pf = 0;
    for (keyframe_t k : kfs) {
      const Keyframe& kf = map.keyframe(k);
      int level = -1;
      feature_t best_f = kInvalidFeatureIdx;
      for (const auto& e : p.track) {
        if (e.keyframe_id == k && e.feature_idx < best_f) {
          best_f = e.feature_idx;
          level = kf.features[e.feature_idx].level;
        }
      }
      const Eigen::Vector3d n =
          opt.normal == NormalRule::kToSourceCentre
              ? Eigen::Vector3d((kf.Centre() - p.xyz).normalized())
              : Eigen::Vector3d(-(kf.cam_from_world.rotation.toRotationMatrix().row(2)));
      const Eigen::Vector3d view = (c - p.xyz).normalized();
      const double cos_alpha = n.dot(view);
      const double alpha = std::acos(std::clamp(cos_alpha, -1.0, 1.0));
      double pa = alpha <= M_PI / 2 ? std::max(cos_alpha, 0.0) : 0.0;
      if (opt.recognition.angle_model == RecognitionModel::AngleModel::kCosPower) {
        pa = std::pow(pa, opt.recognition.angle_exponent);
      }
      const double s = (p.xyz - c).norm() / (p.xyz - kf.Centre()).norm();
      const double f = std::pow(2.0, level);
      const double a = 0.1 * f, b = 0.2 * f, cc = 1.5 * f, d = 2.5 * f;
      double ps = 0;
      if (s > a && s < b) ps = (s - a) / (b - a);
      if (s >= b && s <= cc) ps = 1;
      if (s > cc && s < d) ps = (d - s) / (d - cc);
      pf = std::max(pf, pa * ps);
    }
    ref.scores[bj * B + bi] += pf * qf;
  }
  return ref;
}

// Straightforward Eq. (8), (9) and the pyramid.
std::vector<double> ReferenceLevels(const std::vector<double>& scores, double s0_max) {
  std::vector<double> q(64);
  for (int b = 0; b < 64; ++b) q[b] = s0_max > 0 ? std::min(scores[b] / s0_max, 1.0) : 0.0;
  std::vector<double> levels;
  for (int l = 0; l < 4; ++l) {
    const int n = 8 >> l, c = 1 << l;
    std::vector<double> v(n * n, 0.0);
    for (int j = 0; j < 8; ++j) {
      for (int i = 0; i < 8; ++i) {
        const int ring = std::min({i, j, 7 - i, 7 - j});
        if (ring < kRings[l]) continue;
        double& cell = v[(j / c) * n + (i / c)];
        cell = std::max(cell, q[j * 8 + i]);
      }
    }
    if (n == 1) {
      levels.push_back(v[0]);
      continue;
    }
    double sum = 0;
    for (int x = 0; x < n * n; ++x) {
      double dmax = 0, best = 0;
      for (int y = 0; y < n * n; ++y) {
        dmax = std::max(dmax, std::hypot(x % n - y % n, x / n - y / n));
      }
      for (int y = 0; y < n * n; ++y) {
        best = std::max(best, v[y] * std::hypot(x % n - y % n, x / n - y / n) / dmax);
      }
      sum += v[x] * best;
    }
    levels.push_back(sum / (n * n));
  }
  return levels;
}

std::vector<Rigid3d> RandomPoses(int count, uint64_t seed) {
  Rng rng(seed);
  std::vector<Rigid3d> poses;
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector3d centre(rng.Uniform(-2, 2), rng.Uniform(-1.5, 1.5), rng.Uniform(0.5, 2));
    const double yaw = rng.Uniform(-M_PI, M_PI), pitch = rng.Uniform(-0.4, 0.4);
    const Eigen::Vector3d dir(std::cos(yaw) * std::cos(pitch), std::sin(yaw) * std::cos(pitch),
                              std::sin(pitch));
    poses.push_back(LookAt(centre, centre + dir, Eigen::Vector3d::UnitZ()));
  }
  return poses;
}

void CompareWithReference(const QualityOptions& opt, uint64_t seed) {
  SynthOptions so;
  so.seed = seed;
  so.num_landmarks = 4000;
  so.num_keyframes = 6;
  so.point_noise = 0.01;
  const Map map = SynthesizeRoom(so).map;
  const LocalizationQuality lq(map, opt);
  std::vector<double> alphas;
  for (const auto& [id, p] : map.points()) {
    std::vector<keyframe_t> kfs;
    for (const auto& e : p.track) kfs.push_back(e.keyframe_id);
    double amax = 0;
    for (keyframe_t a : kfs) {
      for (keyframe_t b : kfs) {
        amax = std::max(amax, TriangulationAngle(map.keyframe(a).Centre(),
                                                 map.keyframe(b).Centre(), p.xyz));
      }
    }
    alphas.push_back(amax);
  }
  std::sort(alphas.begin(), alphas.end());
  const double h = 0.75 * (alphas.size() - 1);
  const size_t lo = static_cast<size_t>(h);
  const double cap = alphas[lo] + (h - lo) * (alphas[lo + 1] - alphas[lo]);
  ASSERT_NEAR(lq.alpha_cap(), cap, 1e-15);
  const Reference ref_kf =
      ReferenceBinScores(map, opt, cap, map.keyframes().rbegin()->second.cam_from_world);
  const double s0_max = *std::max_element(ref_kf.scores.begin(), ref_kf.scores.end());
  ASSERT_GT(s0_max, 0.0);
  EXPECT_NEAR(lq.s0_max(), s0_max, 1e-12);

  const std::vector<Rigid3d> poses = RandomPoses(60, seed + 100);
  const std::vector<QualityResult> many = lq.EvaluateMany(poses, 2, true);
  size_t total_visible = 0;
  for (size_t k = 0; k < poses.size(); ++k) {
    const Reference ref = ReferenceBinScores(map, opt, cap, poses[k]);
    const std::vector<double> levels = ReferenceLevels(ref.scores, s0_max);
    const QualityResult r = lq.Evaluate(poses[k], true);
    EXPECT_EQ(r.visible_points, ref.visible) << "pose " << k;
    total_visible += ref.visible;
    for (int b = 0; b < 64; ++b) EXPECT_NEAR(r.bin_scores[b], ref.scores[b], 1e-12);
    double mean = 0;
    for (int l = 0; l < 4; ++l) {
      EXPECT_NEAR(r.levels[l], levels[l], 1e-12) << "pose " << k << " level " << l;
      mean += levels[l] / 4;
    }
    EXPECT_NEAR(r.quality, mean, 1e-12);
    // The batch gives the same numbers bit for bit.
    EXPECT_EQ(many[k].quality, r.quality);
    EXPECT_EQ(many[k].visible_points, r.visible_points);
  }
  EXPECT_GT(total_visible, 1000u);  // the poses do see the map
}

TEST(LocalizationQuality, EqualsReferenceDefault) { CompareWithReference(QualityOptions(), 3); }

TEST(LocalizationQuality, EqualsReferenceAllRulesAndSmallLeaves) {
  QualityOptions opt;
  opt.source_keyframe = SourceKeyframeRule::kLargestRecognition;
  opt.normal = NormalRule::kMinusOpticalAxis;
  opt.leaf_size = 3;
  CompareWithReference(opt, 4);
}

TEST(LocalizationQuality, EqualsReferenceCosPowerWithoutIndex) {
  QualityOptions opt;
  opt.recognition.angle_model = RecognitionModel::AngleModel::kCosPower;
  opt.recognition.angle_exponent = 2.5;
  opt.use_spatial_index = false;
  opt.n_g = 3;
  CompareWithReference(opt, 5);
}

// The vectorised single-source kernel on ranges of every length (leaves of 5
// and 1 points, so ranges are rarely multiples of the 4 lanes), and on the
// whole map in one range.
TEST(LocalizationQuality, EqualsReferenceOddLeaves) {
  QualityOptions opt;
  opt.leaf_size = 5;
  CompareWithReference(opt, 6);
  opt.leaf_size = 1;
  CompareWithReference(opt, 7);
}

TEST(LocalizationQuality, EqualsReferenceDefaultWithoutIndex) {
  QualityOptions opt;
  opt.use_spatial_index = false;
  CompareWithReference(opt, 8);
}

TEST(LocalizationQuality, EqualsReferenceCosPowerOpticalAxisWithIndex) {
  QualityOptions opt;
  opt.recognition.angle_model = RecognitionModel::AngleModel::kCosPower;
  opt.recognition.angle_exponent = 1.7;
  opt.normal = NormalRule::kMinusOpticalAxis;
  opt.leaf_size = 7;
  CompareWithReference(opt, 9);
}

// 16 x 16 bins: the bin index and the spill bin of the kernel depend on B.
TEST(LocalizationQuality, SixteenBinsEqualReference) {
  SynthOptions so;
  so.seed = 10;
  so.num_landmarks = 3000;
  so.num_keyframes = 5;
  const Map map = SynthesizeRoom(so).map;
  QualityOptions opt;
  opt.bins = 16;
  opt.excluded_rings = {0, 1, 1, 2, 3};
  opt.leaf_size = 9;
  opt.alpha_cap = 0.05;
  const LocalizationQuality lq(map, opt);
  size_t total_visible = 0;
  for (const Rigid3d& pose : RandomPoses(30, 110)) {
    const Reference ref = ReferenceBinScores(map, opt, 0.05, pose);
    size_t visible = 0;
    const std::vector<double> s = lq.BinScores(pose, &visible);
    ASSERT_EQ(s.size(), 256u);
    EXPECT_EQ(visible, ref.visible);
    total_visible += visible;
    for (int b = 0; b < 256; ++b) EXPECT_NEAR(s[b], ref.scores[b], 1e-12) << "bin " << b;
  }
  EXPECT_GT(total_visible, 500u);
}

// EvaluateMany scores poses in groups over cache tiles; every pose must get
// exactly Evaluate's numbers, whatever the number of poses (groups of 8 with
// a remainder), the threads, and with poses that see nothing in a group.
TEST(LocalizationQuality, EvaluateManyEqualsEvaluateBitForBit) {
  SynthOptions so;
  so.seed = 11;
  so.num_landmarks = 6000;
  so.num_keyframes = 6;
  const Map map = SynthesizeRoom(so).map;
  const LocalizationQuality lq(map);
  std::vector<Rigid3d> poses = RandomPoses(23, 111);
  // Far outside the room looking away: sees nothing.
  poses[3] = LookAt({50, 0, 1}, {60, 0, 1}, Eigen::Vector3d::UnitZ());
  poses[12] = poses[3];
  for (size_t count : {size_t{1}, size_t{7}, size_t{8}, size_t{9}, size_t{23}}) {
    const std::vector<Rigid3d> subset(poses.begin(), poses.begin() + count);
    for (int threads : {1, 2}) {
      const std::vector<QualityResult> many = lq.EvaluateMany(subset, threads, true);
      ASSERT_EQ(many.size(), count);
      for (size_t k = 0; k < count; ++k) {
        const QualityResult one = lq.Evaluate(subset[k], true);
        EXPECT_EQ(many[k].quality, one.quality) << "pose " << k << " of " << count;
        EXPECT_EQ(many[k].levels, one.levels);
        EXPECT_EQ(many[k].visible_points, one.visible_points);
        EXPECT_EQ(many[k].bin_scores, one.bin_scores);
        EXPECT_EQ(many[k].q_b, one.q_b);
      }
    }
  }
  EXPECT_EQ(lq.Evaluate(poses[3]).visible_points, 0u);
  EXPECT_EQ(lq.Evaluate(poses[3]).quality, 0.0);
  EXPECT_GT(lq.Evaluate(poses[0]).visible_points + lq.Evaluate(poses[1]).visible_points, 0u);
}

}  // namespace
}  // namespace amloc
