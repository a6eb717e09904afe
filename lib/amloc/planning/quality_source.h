// Baseline planners (issue 9, experiments): the planner of planner.h with the
// paper's localization quality Q(s) replaced by a score from a
// covariance-based criterion of the pose at s (criteria/fisher.h):
//
//   source   criterion x                h(x) (larger = better)
//   d-opt    D-opt = log det I          h = x
//   e-opt    E-opt = lambda_min(I)      h = ln x          (-inf for x <= 0)
//   t-opt    T-opt = tr(I^-1)           h = -ln x         (-inf for x = inf)
//
// I is the 6x6 Fisher information of the pose from the map points it sees,
// w_f = 1, pixel sigma 1 px, without point covariances (the conditions of the
// calibration below: the ablation's synthetic maps carry none).
//
// The score is a monotone (affine, clipped) map of h onto the quality's
// scale, so that the planner's thresholds (q_min, q_improve) keep their
// meaning:
//
//   score(x) = clamp(q_ref + slope * (h(x) - h_0), 0, 1),
//
// with, from the committed ablation (notebooks-data/ablation/rows.csv: 2311
// (scene, pose) rows of four synthetic rooms, label = trial success rate
// >= 0.5), computed by experiments/flight/calibrate.py and written to
// notebooks-data/flight/calibration.json:
//
//   h_0    the criterion's ROC-optimal threshold (largest Youden J = TPR - FPR
//          of "h >= h_0 predicts success"), so the criterion's best decision
//          threshold is exactly q_ref = q_min (the paper's 0.35);
//   slope  beta_x / beta_Q, the ratio of the slopes of one-variable logistic
//          fits P(success) = 1 / (1 + exp(-(alpha + beta * v))) of h(x) and of
//          Q on the same rows: one unit of score changes the fitted log-odds
//          of localization success by the same amount whichever source it
//          comes from (beta_Q = 5.438 per unit of Q).
//
//   source   h_0                      slope (score per unit of h)
//   d-opt    79.2869714               0.0685167   (beta 0.372599)
//   e-opt    8.86565978 (e = 7084)    0.228035    (beta 1.240068)
//   t-opt    8.58439341 (t = 1.87e-4) 0.250332    (beta 1.361321)
//
// so score 0 / q_improve 0.4 / 1 lie at h = 74.18 / 80.02 / 88.77 (d-opt),
// 7.33 / 9.08 / 11.72 (e-opt, ln E), 7.19 / 8.78 / 11.18 (t-opt, -ln T).
//
// (For comparison, the quality's own ROC-optimal threshold on these rows is
// 0.388, between q_min = 0.35 and q_improve = 0.4.) A singular information
// (fewer than 3 points, degenerate geometry) scores 0.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "amloc/criteria/fisher.h"
#include "amloc/geometry/camera.h"
#include "amloc/map/map.h"
#include "amloc/planning/evaluator.h"

namespace amloc {

enum class QualitySource { kPaper, kDOptimal, kEOptimal, kTOptimal };
// "paper", "d-opt", "e-opt", "t-opt".
std::string QualitySourceName(QualitySource source);
std::optional<QualitySource> QualitySourceFromName(const std::string& name);

// score = clamp(reference_quality + slope * (h - threshold), 0, 1).
struct CriterionCalibration {
  double threshold = 0.0;          // h_0 (units of h)
  double slope = 0.0;              // score per unit of h (> 0)
  double reference_quality = 0.35; // the score at h_0 (the planner's q_min)
};

// The calibration of the table above (reference_quality = 0.35). Throws
// (THROW_CHECK) for kPaper, which has none.
CriterionCalibration DefaultCriterionCalibration(QualitySource source);

// h(x) of the source's criterion in `criteria` (table above); -inf when the
// information is singular or the criterion is not positive / finite.
double CriterionTransform(QualitySource source, const FisherCriteria& criteria);

// The clipped affine score in [0, 1] (0 for h = -inf).
double CriterionScore(double h, const CriterionCalibration& calibration);

struct CriterionQualityOptions {
  QualitySource source = QualitySource::kDOptimal;
  // Default: pixel sigma 1 px, no point covariances (the calibration's
  // conditions).
  FisherOptions fisher = [] {
    FisherOptions o;
    o.use_point_covariance = false;
    return o;
  }();
  // Default: DefaultCriterionCalibration(source).
  std::optional<CriterionCalibration> calibration;
  // Quality = the larger of the criterion's score and `base`'s quality
  // (session 25): the paper's Q gives a sparse view partial credit where the
  // criterion scores it 0, the criterion scores cluttered views higher.
  bool max_with_base = false;
  // The camera whose image bounds and intrinsics count (kInvalidCameraId:
  // the map's camera with the smallest id, as the measures).
  camera_t camera_id = kInvalidCameraId;
};

// A PlanningEvaluator whose Quality is the criterion score; Likelihood and
// the potential points come from `base` (kept by reference, must outlive
// this). Copies the map's point positions (and covariances) and the query
// camera, so `map` may go away after construction. Throws InputError on a
// map without points or cameras, THROW_CHECK on source = kPaper.
class CriterionQualityEvaluator : public PlanningEvaluator {
 public:
  CriterionQualityEvaluator(const Map& map, const PlanningEvaluator& base,
                            const CriterionQualityOptions& options);

  double Quality(const Rigid3d& cam_from_world) const override;
  std::vector<double> QualityMany(const std::vector<Rigid3d>& cams_from_world,
                                  int num_threads) const override;
  size_t NumPotentialPoints() const override;
  double Likelihood(const Rigid3d& cam_from_world,
                    const std::vector<uint8_t>* mask) const override;
  std::vector<double> LikelihoodMany(const std::vector<Rigid3d>& cams_from_world,
                                     const std::vector<uint8_t>* mask,
                                     int num_threads) const override;
  std::vector<uint32_t> VisiblePotentialPoints(const Rigid3d& cam_from_world) const override;
  const std::vector<PotentialPoint>* PotentialPoints() const override {
    return base_->PotentialPoints();
  }

  // The criteria of a view (cam_from_world, the map's convention).
  FisherCriteria Criteria(const Rigid3d& cam_from_world) const;
  const CriterionCalibration& calibration() const { return calibration_; }
  const CriterionQualityOptions& options() const { return options_; }

 private:
  CriterionQualityOptions options_;
  CriterionCalibration calibration_;
  const PlanningEvaluator* base_;
  Map points_;  // the query camera and the points (no keyframes, no tracks)
  Camera camera_;
};

}  // namespace amloc
