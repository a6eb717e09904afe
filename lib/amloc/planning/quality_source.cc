#include "amloc/planning/quality_source.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/measures/frustum_index.h"

namespace amloc {

std::string QualitySourceName(QualitySource source) {
  switch (source) {
    case QualitySource::kPaper: return "paper";
    case QualitySource::kDOptimal: return "d-opt";
    case QualitySource::kEOptimal: return "e-opt";
    case QualitySource::kTOptimal: return "t-opt";
  }
  return "?";
}

std::optional<QualitySource> QualitySourceFromName(const std::string& name) {
  for (QualitySource s : {QualitySource::kPaper, QualitySource::kDOptimal,
                          QualitySource::kEOptimal, QualitySource::kTOptimal}) {
    if (QualitySourceName(s) == name) return s;
  }
  return std::nullopt;
}

CriterionCalibration DefaultCriterionCalibration(QualitySource source) {
  // experiments/flight/calibrate.py on notebooks-data/ablation/rows.csv
  // (notebooks-data/flight/calibration.json); see the header.
  CriterionCalibration c;
  c.reference_quality = 0.35;
  switch (source) {
    case QualitySource::kDOptimal:
      c.threshold = 79.2869714;
      c.slope = 0.372598542 / 5.43806584;
      break;
    case QualitySource::kEOptimal:
      c.threshold = 8.86565978;
      c.slope = 1.24006829 / 5.43806584;
      break;
    case QualitySource::kTOptimal:
      c.threshold = 8.58439341;
      c.slope = 1.36132116 / 5.43806584;
      break;
    case QualitySource::kPaper:
      THROW_CHECK_MSG(false, "the paper's quality source has no criterion calibration");
  }
  return c;
}

double CriterionTransform(QualitySource source, const FisherCriteria& criteria) {
  constexpr double kMinusInf = -std::numeric_limits<double>::infinity();
  if (criteria.status != FisherStatus::kOk) return kMinusInf;
  switch (source) {
    case QualitySource::kDOptimal:
      return std::isfinite(criteria.d_opt) ? criteria.d_opt : kMinusInf;
    case QualitySource::kEOptimal:
      return criteria.e_opt > 0 && std::isfinite(criteria.e_opt) ? std::log(criteria.e_opt)
                                                                 : kMinusInf;
    case QualitySource::kTOptimal:
      return criteria.t_opt > 0 && std::isfinite(criteria.t_opt) ? -std::log(criteria.t_opt)
                                                                 : kMinusInf;
    case QualitySource::kPaper: break;
  }
  THROW_CHECK_MSG(false, "the paper's quality source has no criterion");
  return kMinusInf;
}

double CriterionScore(double h, const CriterionCalibration& calibration) {
  if (!(h > -std::numeric_limits<double>::infinity())) return 0.0;  // -inf or NaN
  const double s =
      calibration.reference_quality + calibration.slope * (h - calibration.threshold);
  return std::clamp(s, 0.0, 1.0);
}

CriterionQualityEvaluator::CriterionQualityEvaluator(const Map& map,
                                                     const PlanningEvaluator& base,
                                                     const CriterionQualityOptions& options)
    : options_(options), base_(&base) {
  THROW_CHECK_MSG(options.source != QualitySource::kPaper,
                  "CriterionQualityEvaluator needs a criterion source (d-opt, e-opt, t-opt)");
  const std::string problems = options.fisher.Check();
  if (!problems.empty()) throw InputError("quality source options", "", "fisher", problems);
  calibration_ = options.calibration ? *options.calibration
                                     : DefaultCriterionCalibration(options.source);
  if (!(calibration_.slope > 0) || !std::isfinite(calibration_.threshold)) {
    throw InputError("quality source options", "", "calibration",
                     "the slope must be > 0 and the threshold finite");
  }
  if (map.points().empty()) {
    throw InputError("map", "", "points", "the map has no points: no criterion to evaluate");
  }
  camera_ = internal::SelectQueryCamera(map, options.camera_id, "quality source options");
  points_.AddCamera(camera_);
  for (const auto& [id, point] : map.points()) {
    Point3D p;
    p.id = id;
    p.xyz = point.xyz;
    p.covariance = point.covariance;
    points_.AddPoint(std::move(p));
  }
}

FisherCriteria CriterionQualityEvaluator::Criteria(const Rigid3d& cam_from_world) const {
  return ComputeFisherCriteria(points_, camera_, cam_from_world.Inverse(), options_.fisher);
}

double CriterionQualityEvaluator::Quality(const Rigid3d& cam_from_world) const {
  const double score =
      CriterionScore(CriterionTransform(options_.source, Criteria(cam_from_world)), calibration_);
  return options_.max_with_base ? std::max(score, base_->Quality(cam_from_world)) : score;
}

std::vector<double> CriterionQualityEvaluator::QualityMany(
    const std::vector<Rigid3d>& cams_from_world, int num_threads) const {
  std::vector<double> out(cams_from_world.size(), 0.0);
  tbb::task_arena arena(num_threads > 0 ? num_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cams_from_world.size(), 2),
                      [&](const tbb::blocked_range<size_t>& r) {
                        for (size_t i = r.begin(); i != r.end(); ++i) {
                          out[i] = Quality(cams_from_world[i]);
                        }
                      });
  });
  return out;
}

size_t CriterionQualityEvaluator::NumPotentialPoints() const {
  return base_->NumPotentialPoints();
}

double CriterionQualityEvaluator::Likelihood(const Rigid3d& cam_from_world,
                                             const std::vector<uint8_t>* mask) const {
  return base_->Likelihood(cam_from_world, mask);
}

std::vector<double> CriterionQualityEvaluator::LikelihoodMany(
    const std::vector<Rigid3d>& cams_from_world, const std::vector<uint8_t>* mask,
    int num_threads) const {
  return base_->LikelihoodMany(cams_from_world, mask, num_threads);
}

std::vector<uint32_t> CriterionQualityEvaluator::VisiblePotentialPoints(
    const Rigid3d& cam_from_world) const {
  return base_->VisiblePotentialPoints(cam_from_world);
}

}  // namespace amloc
