// The baseline quality sources (quality_source.h): names, the calibrated map,
// the criterion of a view against an independent Fisher sum (numerical
// derivatives of a hand-written pinhole projection), and the D-opt planner's
// preference for views that see more and better spread points.
#include <cmath>
#include <functional>
#include <limits>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/occupancy/occupancy_map.h"
#include "amloc/planning/planner.h"
#include "amloc/planning/quality_source.h"
#include "common/test_util.h"

namespace amloc {
namespace {

// The calibration as documented in quality_source.h (typed in here, not read
// from the code): threshold h_0 and logistic slopes beta_x, beta_Q.
constexpr double kBetaQ = 5.43806584;
constexpr double kD0 = 79.2869714, kBetaD = 0.372598542;
constexpr double kE0 = 8.86565978, kBetaE = 1.24006829;
constexpr double kT0 = 8.58439341, kBetaT = 1.36132116;

double DocumentedScore(double h, double h0, double beta) {
  return std::clamp(0.35 + beta / kBetaQ * (h - h0), 0.0, 1.0);
}

// Quality = a function of the camera centre; no potential points.
class FakeBase : public PlanningEvaluator {
 public:
  std::function<double(const Eigen::Vector3d&)> quality = [](const Eigen::Vector3d&) {
    return 1.0;
  };
  double Quality(const Rigid3d& cam_from_world) const override {
    return quality(cam_from_world.Inverse().translation);
  }
  size_t NumPotentialPoints() const override { return 0; }
  double Likelihood(const Rigid3d&, const std::vector<uint8_t>*) const override { return 0.0; }
  std::vector<uint32_t> VisiblePotentialPoints(const Rigid3d&) const override { return {}; }
};

constexpr double kF = 500, kCx = 320, kCy = 180;
constexpr int kW = 640, kH = 360;

// An n x n grid of points on the plane x = x_wall (normal along x), spanning
// y in y0 +- half_w and z in 1 +- half_h; each point `copies` times.
void AddWall(Map* map, int n, double x_wall, double y0, double half_w, double half_h,
             int copies = 1) {
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      for (int k = 0; k < copies; ++k) {
        Point3D p;
        p.xyz = Eigen::Vector3d(x_wall, y0 - half_w + 2 * half_w * i / (n - 1),
                                1.0 - half_h + 2 * half_h * j / (n - 1));
        map->AddPoint(p);
      }
    }
  }
}

Map EmptyMap() {
  Map map;
  map.AddCamera(Camera::Pinhole(1, kW, kH, kF, kF, kCx, kCy));
  return map;
}

// Independent Fisher information: I = sum J^T J (sigma = 1 px), J by central
// differences of a pinhole projection under R <- Exp(dtheta) R, c <- c + dc.
Eigen::Matrix<double, 6, 6> IndependentInformation(const Map& map,
                                                   const Rigid3d& world_from_cam) {
  const Eigen::Matrix3d R0 = world_from_cam.rotation.toRotationMatrix();
  const Eigen::Vector3d c0 = world_from_cam.translation;
  auto project = [](const Eigen::Matrix3d& R, const Eigen::Vector3d& c,
                    const Eigen::Vector3d& X) {
    const Eigen::Vector3d p = R.transpose() * (X - c);
    return Eigen::Vector2d(kF * p.x() / p.z() + kCx, kF * p.y() / p.z() + kCy);
  };
  Eigen::Matrix<double, 6, 6> info = Eigen::Matrix<double, 6, 6>::Zero();
  for (const auto& [id, point] : map.points()) {
    const Eigen::Vector3d p = R0.transpose() * (point.xyz - c0);
    if (p.z() <= 0) continue;
    const Eigen::Vector2d px = project(R0, c0, point.xyz);
    if (!(px.x() >= 0 && px.x() < kW && px.y() >= 0 && px.y() < kH)) continue;
    Eigen::Matrix<double, 2, 6> J;
    const double eps = 1e-6;
    for (int k = 0; k < 6; ++k) {
      Eigen::Matrix<double, 6, 1> xi = Eigen::Matrix<double, 6, 1>::Zero();
      xi[k] = eps;
      auto perturbed = [&](double sign) {
        const Eigen::Vector3d dtheta = sign * xi.head<3>();
        const Eigen::Matrix3d dR =
            dtheta.norm() > 0
                ? Eigen::AngleAxisd(dtheta.norm(), dtheta.normalized()).toRotationMatrix()
                : Eigen::Matrix3d::Identity();
        return project(dR * R0, c0 + sign * xi.tail<3>(), point.xyz);
      };
      J.col(k) = (perturbed(+1) - perturbed(-1)) / (2 * eps);
    }
    info += J.transpose() * J;
  }
  return info;
}

const GravityFrame kG;

TEST(QualitySource, NamesRoundTrip) {
  for (QualitySource s : {QualitySource::kPaper, QualitySource::kDOptimal,
                          QualitySource::kEOptimal, QualitySource::kTOptimal}) {
    EXPECT_EQ(QualitySourceFromName(QualitySourceName(s)), s);
  }
  EXPECT_EQ(QualitySourceName(QualitySource::kDOptimal), "d-opt");
  EXPECT_FALSE(QualitySourceFromName("D-opt").has_value());
  EXPECT_EQ(PlannerOptions().quality_source, QualitySource::kPaper);
}

TEST(QualitySource, ScoreIsTheDocumentedCalibratedMap) {
  const CriterionCalibration d = DefaultCriterionCalibration(QualitySource::kDOptimal);
  const CriterionCalibration e = DefaultCriterionCalibration(QualitySource::kEOptimal);
  const CriterionCalibration t = DefaultCriterionCalibration(QualitySource::kTOptimal);
  // The ROC-optimal threshold is q_min.
  EXPECT_NEAR(CriterionScore(kD0, d), 0.35, 1e-9);
  EXPECT_NEAR(CriterionScore(kE0, e), 0.35, 1e-9);
  EXPECT_NEAR(CriterionScore(kT0, t), 0.35, 1e-9);
  // Hand values: D-opt 80: 0.35 + 0.0685167 * 0.7130286 = 0.398854.
  EXPECT_NEAR(CriterionScore(80.0, d), 0.398854, 2e-6);
  // E-opt = 1e4: 0.35 + 0.228035 * (9.210340 - 8.865660) = 0.428599.
  EXPECT_NEAR(CriterionScore(std::log(1e4), e), 0.428599, 2e-6);
  // T-opt = 1e-4: 0.35 + 0.250332 * (9.210340 - 8.584393) = 0.506694.
  EXPECT_NEAR(CriterionScore(-std::log(1e-4), t), 0.506694, 2e-6);
  // Clipping and singular views.
  EXPECT_EQ(CriterionScore(10.0, d), 0.0);
  EXPECT_EQ(CriterionScore(200.0, d), 1.0);
  EXPECT_EQ(CriterionScore(-std::numeric_limits<double>::infinity(), d), 0.0);
  EXPECT_EQ(CriterionScore(std::nan(""), d), 0.0);
  FisherCriteria singular;  // default: kSingular
  EXPECT_EQ(CriterionTransform(QualitySource::kDOptimal, singular),
            -std::numeric_limits<double>::infinity());
  EXPECT_THROW(DefaultCriterionCalibration(QualitySource::kPaper), std::exception);
}

TEST(CriterionQualityEvaluator, ScoresEqualAnIndependentFisherSum) {
  Map map = EmptyMap();
  AddWall(&map, 10, 3.0, 0.0, 1.6, 0.9);  // 100 points, all in view from the origin
  const FakeBase base;
  const Rigid3d world_from_cam = kG.HorizontalPose({0, 0, 1}, 0.1);
  const Eigen::Matrix<double, 6, 6> info = IndependentInformation(map, world_from_cam);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig(info);
  const Eigen::Matrix<double, 6, 1> lambda = eig.eigenvalues();
  const double d = lambda.array().log().sum();
  const double e = std::log(lambda[0]);
  const double t = -std::log(lambda.cwiseInverse().sum());
  struct Case {
    QualitySource source;
    double expected;
  };
  for (const Case& c : {Case{QualitySource::kDOptimal, DocumentedScore(d, kD0, kBetaD)},
                        Case{QualitySource::kEOptimal, DocumentedScore(e, kE0, kBetaE)},
                        Case{QualitySource::kTOptimal, DocumentedScore(t, kT0, kBetaT)}}) {
    CriterionQualityOptions o;
    o.source = c.source;
    const CriterionQualityEvaluator ev(map, base, o);
    ASSERT_GT(c.expected, 0.0) << QualitySourceName(c.source);  // not clipped
    ASSERT_LT(c.expected, 1.0) << QualitySourceName(c.source);
    EXPECT_NEAR(ev.Quality(world_from_cam.Inverse()), c.expected, 1e-5)
        << QualitySourceName(c.source);
    const std::vector<double> many =
        ev.QualityMany({world_from_cam.Inverse(), world_from_cam.Inverse()}, 2);
    EXPECT_EQ(many[0], ev.Quality(world_from_cam.Inverse()));
    EXPECT_EQ(many[1], many[0]);
  }
  // A view of nothing (looking at -y) is singular: score 0.
  CriterionQualityOptions o;
  const CriterionQualityEvaluator ev(map, base, o);
  EXPECT_EQ(ev.Quality(kG.HorizontalPose({0, 0, 1}, -M_PI / 2).Inverse()), 0.0);

  // max_with_base (session 25): the larger of the score and the base's
  // quality, here 0.9 for the view of nothing and 0.01 for the wall's.
  FakeBase graded;
  o.max_with_base = true;
  const Rigid3d nothing = kG.HorizontalPose({0, 0.5, 1}, -M_PI / 2);
  graded.quality = [&](const Eigen::Vector3d& c) {
    return (c - nothing.translation).norm() < 1e-9 ? 0.9 : 0.01;
  };
  const CriterionQualityEvaluator either(map, graded, o);
  EXPECT_EQ(either.Quality(nothing.Inverse()), 0.9);
  const double wall = DocumentedScore(d, kD0, kBetaD);
  ASSERT_GT(wall, 0.01);
  EXPECT_NEAR(either.Quality(world_from_cam.Inverse()), wall, 1e-5);
}

TEST(CriterionQualityEvaluator, DOptPrefersViewsThatSeeMoreAndBetterSpreadPoints) {
  // Three walls, each filling the view of a camera at the origin looking at it:
  //   +x (yaw 0):   25 well spread positions, each 4 times (100 points)
  //   +y (yaw pi/2) the same 25 positions once (rotated by 90 degrees)
  //   -x (yaw pi):  100 points clustered in 0.3 x 0.2 m
  Map map = EmptyMap();
  AddWall(&map, 5, 3.0, 0.0, 1.6, 0.9, /*copies=*/4);
  for (int i = 0; i < 5; ++i) {
    for (int j = 0; j < 5; ++j) {
      Point3D p;
      p.xyz = Eigen::Vector3d(1.6 - 3.2 * i / 4, 3.0, 1.0 - 0.9 + 1.8 * j / 4);
      map.AddPoint(p);
    }
  }
  AddWall(&map, 10, -3.0, 0.0, 0.15, 0.1);
  const FakeBase base;
  CriterionQualityOptions o;
  o.source = QualitySource::kDOptimal;
  const CriterionQualityEvaluator ev(map, base, o);
  const Rigid3d more = kG.HorizontalPose({0, 0, 1}, 0.0);
  const Rigid3d fewer = kG.HorizontalPose({0, 0, 1}, M_PI / 2);
  const Rigid3d cluster = kG.HorizontalPose({0, 0, 1}, M_PI);
  const FisherCriteria c_more = ev.Criteria(more.Inverse());
  const FisherCriteria c_fewer = ev.Criteria(fewer.Inverse());
  const FisherCriteria c_cluster = ev.Criteria(cluster.Inverse());
  EXPECT_EQ(c_more.visible_points, 100u);
  EXPECT_EQ(c_fewer.visible_points, 25u);
  EXPECT_EQ(c_cluster.visible_points, 100u);
  // Four times every observation: I_more = 4 R I_fewer R^T (the scene rotated
  // by 90 degrees about z, perturbations in the world frame), so
  // log det differs by exactly 6 ln 4.
  EXPECT_NEAR(c_more.d_opt - c_fewer.d_opt, 6 * std::log(4.0), 1e-6);
  // The independent sums give the cluster's value (and it is far lower).
  const auto logdet = [](const Eigen::Matrix<double, 6, 6>& m) {
    return Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>>(m)
        .eigenvalues()
        .array()
        .log()
        .sum();
  };
  const double d_more = logdet(IndependentInformation(map, more));
  const double d_cluster = logdet(IndependentInformation(map, cluster));
  EXPECT_NEAR(c_more.d_opt, d_more, 1e-4);
  EXPECT_NEAR(c_cluster.d_opt, d_cluster, 1e-4);
  EXPECT_GT(d_more - d_cluster, 20.0);
  // Scores: more > fewer, more > cluster; the scores straddle q_min.
  const double q_more = ev.Quality(more.Inverse());
  const double q_fewer = ev.Quality(fewer.Inverse());
  const double q_cluster = ev.Quality(cluster.Inverse());
  EXPECT_NEAR(q_more - q_fewer, 0.372598542 / kBetaQ * 6 * std::log(4.0), 1e-6);
  EXPECT_GT(q_more, 0.4);
  EXPECT_LT(q_fewer, 0.35);
  EXPECT_EQ(q_cluster, 0.0);  // D-opt ~55, far below the clip at 74.2
}

// Free space: a 7 x 7 x 3.6 m block centred on (0, 0, 1).
OccupancyMap OpenSpace() {
  OccupancyMap occ;
  occ.CarveFreeCuboid(kG.HorizontalPose({0, 0, 1}, 0.0), kG, Eigen::Vector3d(7, 7, 3.6));
  return occ;
}

TEST(Planner, DOptSourceImprovesLocalizationAtTheKeyframeThatSeesSpreadPoints) {
  // Keyframe 1 (0.2 m away) looks at a 0.3 x 0.2 m cluster of 100 points;
  // keyframe 2 (0.3 m away) at 100 points spread over its view. The current
  // view (yaw -pi/2) sees no point.
  Map map = EmptyMap();
  AddWall(&map, 10, 3.0, 0.0, 1.5, 0.8);
  AddWall(&map, 10, -3.0, 0.0, 0.15, 0.1);
  auto add_keyframe = [&map](keyframe_t id, const Eigen::Vector3d& c, double yaw) {
    Keyframe kf;
    kf.id = id;
    kf.camera_id = 1;
    kf.cam_from_world = kG.HorizontalPose(c, yaw).Inverse();
    map.AddKeyframe(kf);
  };
  add_keyframe(1, {0, 0.2, 1}, M_PI);
  add_keyframe(2, {0.3, 0, 1}, 0.0);
  const OccupancyMap occ = OpenSpace();
  FakeBase base;  // the paper source's quality: 0 at the current centre, else 1
  base.quality = [](const Eigen::Vector3d& c) {
    return (c - Eigen::Vector3d(0, 0, 1)).norm() < 1e-9 ? 0.0 : 1.0;
  };
  const Rigid3d current = kG.HorizontalPose({0, 0, 1}, -M_PI / 2);
  const Rigid3d goal = kG.HorizontalPose({0, -2, 1}, -M_PI / 2);

  PlannerOptions o;
  const PlanResult paper = Planner(map, base, occ, o).Plan(current, goal);
  EXPECT_EQ(paper.mode, PlanMode::kImprovement);
  EXPECT_EQ(paper.status, PlanStatus::kOk);
  EXPECT_EQ(paper.current_quality, 0.0);
  // The closest keyframe (the paper's Q is 1 there).
  EXPECT_MATRIX_NEAR(paper.world_from_cam.translation, Eigen::Vector3d(0, 0.2, 1), 1e-9);

  o.quality_source = QualitySource::kDOptimal;
  const PlanResult dopt = Planner(map, base, occ, o).Plan(current, goal);
  EXPECT_EQ(dopt.mode, PlanMode::kImprovement);
  EXPECT_EQ(dopt.status, PlanStatus::kOk);
  EXPECT_EQ(dopt.current_quality, 0.0);  // no point in view: singular
  EXPECT_MATRIX_NEAR(dopt.world_from_cam.translation, Eigen::Vector3d(0.3, 0, 1), 1e-9);
  // Its score is the documented map of the independent D-opt.
  const double d2 = Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>>(
                        IndependentInformation(map, kG.HorizontalPose({0.3, 0, 1}, 0.0)))
                        .eigenvalues()
                        .array()
                        .log()
                        .sum();
  EXPECT_NEAR(dopt.quality, DocumentedScore(d2, kD0, kBetaD), 1e-5);
  EXPECT_GT(dopt.quality, 0.4);

  // Another q_min and h_0 (session 25): the score of h_0 is q_min, the slope
  // is kept; the flight loop's checks take the same calibration.
  o.min_quality = 0.2;
  o.improvement_quality = 0.25;
  o.criterion_threshold = kD0 + 2.0;
  const CriterionCalibration cal = PlannerCriterionCalibration(o);
  EXPECT_EQ(cal.threshold, kD0 + 2.0);
  EXPECT_EQ(cal.reference_quality, 0.2);
  EXPECT_NEAR(cal.slope, kBetaD / kBetaQ, 1e-6);
  const PlanResult shifted = Planner(map, base, occ, o).Plan(current, goal);
  EXPECT_EQ(shifted.mode, PlanMode::kImprovement);
  EXPECT_MATRIX_NEAR(shifted.world_from_cam.translation, Eigen::Vector3d(0.3, 0, 1), 1e-9);
  EXPECT_NEAR(shifted.quality,
              std::clamp(0.2 + kBetaD / kBetaQ * (d2 - (kD0 + 2.0)), 0.0, 1.0), 1e-5);
  EXPECT_LT(shifted.quality, dopt.quality);
  o.criterion_threshold.reset();
  EXPECT_EQ(PlannerCriterionCalibration(o).threshold,
            DefaultCriterionCalibration(QualitySource::kDOptimal).threshold);
  o.criterion_threshold = std::nan("");
  EXPECT_NE(o.Check().find("criterion_threshold"), std::string::npos);
  PlannerOptions paper_max;
  paper_max.quality_max_with_paper = true;
  EXPECT_NE(paper_max.Check().find("quality_max_with_paper"), std::string::npos);
  PlannerOptions paper_source;
  paper_source.criterion_threshold = 80.0;
  EXPECT_NE(paper_source.Check().find("criterion_threshold"), std::string::npos);
}

}  // namespace
}  // namespace amloc
