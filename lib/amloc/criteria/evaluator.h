// Every criterion of a candidate pose on one map, with its evaluation time:
// the paper's localization quality and point generation likelihood
// (measures/), and the covariance-based criteria of fisher.h in three
// variants:
//
//   d_opt, e_opt, t_opt, t_opt_position, t_opt_rotation
//       analytic Fisher information, w_f = 1;
//   d_opt_expected, e_opt_expected, t_opt_expected
//       expected information, w_f = p_f of the *assumed* recognition model
//       (the measure's, QualityOptions::recognition; source keyframe and
//       patch normal as in trials.h);
//   t_opt_ceres
//       tr of the pose covariance from ceres::Covariance on the motion-only
//       problem (motion_only.h); numerically equal to t_opt, it exists to
//       time the literal covariance path.
//
// Orientation: larger is better for quality, likelihood, d_opt*, e_opt*;
// smaller is better for t_opt* (CriterionHigherIsBetter).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "amloc/criteria/fisher.h"
#include "amloc/criteria/motion_only.h"
#include "amloc/criteria/trials.h"
#include "amloc/map/map.h"
#include "amloc/measures/localization_quality.h"
#include "amloc/measures/point_generation.h"

namespace amloc {

// Criterion names in output order.
const std::vector<std::string>& AllCriterionNames();
// Timing groups (one evaluation computes each group's criteria):
// "quality", "likelihood", "fisher", "fisher_expected", "ceres".
const std::vector<std::string>& CriterionTimingGroups();
// The group a criterion belongs to ("" for an unknown name).
std::string CriterionGroup(const std::string& criterion);
bool CriterionHigherIsBetter(const std::string& criterion);

struct CriteriaOptions {
  // Covariance-based criteria (pixel sigma, point covariances, ...).
  FisherOptions fisher;
  // The paper's measure (reference view, alpha_cap, assumed recognition model).
  QualityOptions quality;
  // Point generation likelihood.
  PointGenerationOptions likelihood;
  // Which timing groups to evaluate (names of CriterionTimingGroups()).
  std::vector<std::string> groups = {"quality", "likelihood", "fisher", "fisher_expected",
                                     "ceres"};

  // Throws InputError("criteria options", "", field, ...) on a bad value.
  void Check() const;
};

struct CriteriaValues {
  // Values by criterion name (AllCriterionNames order); NaN for groups that
  // were not evaluated; -inf / +inf as fisher.h for a singular information.
  std::vector<double> values;
  // Microseconds per timing group (CriterionTimingGroups order; NaN if not
  // evaluated).
  std::vector<double> time_us;
  size_t visible_points = 0;        // fisher.h's count (0 if not evaluated)
  FisherStatus fisher_status = FisherStatus::kSingular;
  bool ceres_ok = false;

  double Get(const std::string& criterion) const;
};

class CriteriaEvaluator {
 public:
  // Precomputes the measures' per-map data (quality, potential points) and
  // the per-point source data of the expected-information weights. Throws
  // InputError on a map the measures reject (no points, no keyframes).
  CriteriaEvaluator(const Map& map, const CriteriaOptions& options);
  ~CriteriaEvaluator();
  CriteriaEvaluator(CriteriaEvaluator&&) noexcept;

  // All enabled criteria at world_from_cam. Thread-safe (const).
  CriteriaValues Evaluate(const Rigid3d& world_from_cam) const;

  const Camera& camera() const;
  const Map& map() const;
  const CriteriaOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The default "true" recognition model of the trials: stricter than the
// paper's (cos^2 for the angle, S_0 = [0.2, 0.35, 1.3, 2.0]), so that the
// trials do not share the measure's assumptions.
RecognitionModel DefaultTrueRecognitionModel();

}  // namespace amloc
