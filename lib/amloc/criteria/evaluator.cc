#include "amloc/criteria/evaluator.h"

#include <cmath>
#include <limits>
#include <unordered_map>

#include "amloc/core/error.h"
#include "amloc/core/timer.h"

namespace amloc {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

enum Index {
  kQuality = 0,
  kLikelihood,
  kDOpt,
  kEOpt,
  kTOpt,
  kTOptPosition,
  kTOptRotation,
  kDOptExpected,
  kEOptExpected,
  kTOptExpected,
  kTOptCeres,
  kNumCriteria
};

enum Group { kGQuality = 0, kGLikelihood, kGFisher, kGFisherExpected, kGCeres, kNumGroups };

}  // namespace

const std::vector<std::string>& AllCriterionNames() {
  static const std::vector<std::string> names = {
      "quality",        "likelihood",     "d_opt",          "e_opt",
      "t_opt",          "t_opt_position", "t_opt_rotation", "d_opt_expected",
      "e_opt_expected", "t_opt_expected", "t_opt_ceres"};
  return names;
}

const std::vector<std::string>& CriterionTimingGroups() {
  static const std::vector<std::string> groups = {"quality", "likelihood", "fisher",
                                                  "fisher_expected", "ceres"};
  return groups;
}

std::string CriterionGroup(const std::string& c) {
  if (c == "quality") return "quality";
  if (c == "likelihood") return "likelihood";
  if (c == "t_opt_ceres") return "ceres";
  if (c == "d_opt_expected" || c == "e_opt_expected" || c == "t_opt_expected")
    return "fisher_expected";
  if (c == "d_opt" || c == "e_opt" || c == "t_opt" || c == "t_opt_position" ||
      c == "t_opt_rotation")
    return "fisher";
  return "";
}

bool CriterionHigherIsBetter(const std::string& c) { return c.rfind("t_opt", 0) != 0; }

void CriteriaOptions::Check() const {
  const std::string f = fisher.Check();
  if (!f.empty()) throw InputError("criteria options", "", "fisher", f);
  quality.Check();
  likelihood.Check();
  for (const std::string& g : groups) {
    bool known = false;
    for (const std::string& k : CriterionTimingGroups()) known = known || k == g;
    if (!known) throw InputError("criteria options", "", "groups", "unknown group '" + g + "'");
  }
}

double CriteriaValues::Get(const std::string& criterion) const {
  const auto& names = AllCriterionNames();
  for (size_t i = 0; i < names.size(); ++i)
    if (names[i] == criterion) return values[i];
  return kNaN;
}

struct CriteriaEvaluator::Impl {
  Map map;
  CriteriaOptions options;
  Camera camera;
  bool enabled[kNumGroups] = {false, false, false, false, false};
  std::unique_ptr<LocalizationQuality> quality;
  std::unique_ptr<PotentialPointMap> likelihood;
  std::unique_ptr<TrialScene> assumed;  // p_f of the assumed model
  std::unordered_map<point3D_t, size_t> point_index;
};

CriteriaEvaluator::CriteriaEvaluator(const Map& map, const CriteriaOptions& options)
    : impl_(std::make_unique<Impl>()) {
  options.Check();
  Impl& m = *impl_;
  m.map = map;
  m.options = options;
  for (const std::string& g : options.groups) {
    const auto& all = CriterionTimingGroups();
    for (size_t i = 0; i < all.size(); ++i)
      if (all[i] == g) m.enabled[i] = true;
  }
  if (map.cameras().empty()) throw InputError("map", "", "cameras", "the map has no camera");
  const camera_t cam_id = options.quality.camera_id == kInvalidCameraId
                              ? map.cameras().begin()->first
                              : options.quality.camera_id;
  if (!map.HasCamera(cam_id))
    throw InputError("map", "", "camera", "no camera " + std::to_string(cam_id));
  m.camera = map.camera(cam_id);
  if (m.enabled[kGQuality])
    m.quality = std::make_unique<LocalizationQuality>(map, options.quality);
  if (m.enabled[kGLikelihood])
    m.likelihood = std::make_unique<PotentialPointMap>(map, options.likelihood);
  if (m.enabled[kGFisherExpected]) {
    m.assumed = std::make_unique<TrialScene>(map, map, options.quality.recognition, cam_id);
    for (size_t i = 0; i < m.assumed->points().size(); ++i)
      m.point_index[m.assumed->points()[i].id] = i;
  }
}

CriteriaEvaluator::~CriteriaEvaluator() = default;
CriteriaEvaluator::CriteriaEvaluator(CriteriaEvaluator&&) noexcept = default;

const Camera& CriteriaEvaluator::camera() const { return impl_->camera; }
const Map& CriteriaEvaluator::map() const { return impl_->map; }
const CriteriaOptions& CriteriaEvaluator::options() const { return impl_->options; }

CriteriaValues CriteriaEvaluator::Evaluate(const Rigid3d& world_from_cam) const {
  const Impl& m = *impl_;
  CriteriaValues out;
  out.values.assign(kNumCriteria, kNaN);
  out.time_us.assign(kNumGroups, kNaN);
  const Rigid3d cam_from_world = world_from_cam.Inverse();
  if (m.enabled[kGQuality]) {
    Timer t;
    const QualityResult q = m.quality->Evaluate(cam_from_world);
    out.time_us[kGQuality] = 1e6 * t.ElapsedSeconds();
    out.values[kQuality] = q.quality;
  }
  if (m.enabled[kGLikelihood]) {
    Timer t;
    const double l = m.likelihood->Likelihood(cam_from_world);
    out.time_us[kGLikelihood] = 1e6 * t.ElapsedSeconds();
    out.values[kLikelihood] = l;
  }
  if (m.enabled[kGFisher]) {
    Timer t;
    const FisherCriteria f =
        ComputeFisherCriteria(m.map, m.camera, world_from_cam, m.options.fisher);
    out.time_us[kGFisher] = 1e6 * t.ElapsedSeconds();
    out.values[kDOpt] = f.d_opt;
    out.values[kEOpt] = f.e_opt;
    out.values[kTOpt] = f.t_opt;
    out.values[kTOptPosition] = f.t_opt_position;
    out.values[kTOptRotation] = f.t_opt_rotation;
    out.visible_points = f.visible_points;
    out.fisher_status = f.status;
  }
  if (m.enabled[kGFisherExpected]) {
    Timer t;
    const Eigen::Vector3d c = world_from_cam.translation;
    const PointWeightFn weight = [&](const Point3D& p) {
      const auto it = m.point_index.find(p.id);
      return it == m.point_index.end() ? 0.0 : m.assumed->RecognitionProbability(it->second, c);
    };
    const FisherCriteria f =
        ComputeFisherCriteria(m.map, m.camera, world_from_cam, m.options.fisher, weight);
    out.time_us[kGFisherExpected] = 1e6 * t.ElapsedSeconds();
    out.values[kDOptExpected] = f.d_opt;
    out.values[kEOptExpected] = f.e_opt;
    out.values[kTOptExpected] = f.t_opt;
  }
  if (m.enabled[kGCeres]) {
    Timer t;
    const auto cov = MotionOnlyCovariance(
        m.camera, world_from_cam,
        VisibleObservations(m.map, m.camera, world_from_cam, m.options.fisher));
    out.time_us[kGCeres] = 1e6 * t.ElapsedSeconds();
    out.ceres_ok = cov.has_value();
    out.values[kTOptCeres] = cov ? cov->trace() : std::numeric_limits<double>::infinity();
  }
  return out;
}

RecognitionModel DefaultTrueRecognitionModel() {
  RecognitionModel m;
  m.angle_model = RecognitionModel::AngleModel::kCosPower;
  m.angle_exponent = 2.0;
  m.s0 = {0.2, 0.35, 1.3, 2.0};
  m.source = "amloc criteria default true model (stricter than the paper's)";
  return m;
}

}  // namespace amloc
