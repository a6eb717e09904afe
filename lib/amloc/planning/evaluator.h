// What the planner needs to know about a pose besides free space, behind a
// small interface so that the modes can be tested on constructed situations:
//
//   Quality(cam_from_world)      localization quality in [0, 1] (paper Sec. III)
//   Likelihood(cam_from_world,   point generation likelihood (paper Sec. IV),
//              mask)             optionally counting only the potential points j
//                                with mask[j] != 0
//   VisiblePotentialPoints(...)  indices of the potential points a view sees
//
// MeasuresEvaluator implements it with amloc/measures (LocalizationQuality and
// PotentialPointMap, built once per map snapshot). Poses are cam_from_world
// here, the map's convention.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "amloc/geometry/rigid3.h"
#include "amloc/map/map.h"
#include "amloc/measures/localization_quality.h"
#include "amloc/measures/point_generation.h"

namespace amloc {

class PlanningEvaluator {
 public:
  virtual ~PlanningEvaluator() = default;
  virtual double Quality(const Rigid3d& cam_from_world) const = 0;
  // Quality of many views, in input order. Default: a loop over Quality.
  virtual std::vector<double> QualityMany(const std::vector<Rigid3d>& cams_from_world,
                                          int num_threads) const;
  virtual size_t NumPotentialPoints() const = 0;
  // `mask` is nullptr (all potential points) or has NumPotentialPoints() entries.
  virtual double Likelihood(const Rigid3d& cam_from_world,
                            const std::vector<uint8_t>* mask) const = 0;
  // Default: a loop over Likelihood.
  virtual std::vector<double> LikelihoodMany(const std::vector<Rigid3d>& cams_from_world,
                                             const std::vector<uint8_t>* mask,
                                             int num_threads) const;
  // Ascending indices of the potential points projecting into the view.
  virtual std::vector<uint32_t> VisiblePotentialPoints(const Rigid3d& cam_from_world) const = 0;
  // The potential points themselves (index = the mask's), for masks built
  // from their geometry (goal-space exploration); nullptr: not available.
  virtual const std::vector<PotentialPoint>* PotentialPoints() const { return nullptr; }
};

struct MeasuresEvaluatorOptions {
  // Options of the localization quality (paper Eq. 1-9).
  QualityOptions quality;
  // Options of the potential point map (paper Sec. IV).
  PointGenerationOptions generation;
};

// The measures of issue 3 on one map snapshot. Throws InputError on an empty
// map or a map without keyframes (from the measures' constructors).
class MeasuresEvaluator : public PlanningEvaluator {
 public:
  explicit MeasuresEvaluator(const Map& map,
                             const MeasuresEvaluatorOptions& options = MeasuresEvaluatorOptions());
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
    return &potential_.points();
  }

  const LocalizationQuality& quality() const { return quality_; }
  const PotentialPointMap& potential_points() const { return potential_; }

 private:
  LocalizationQuality quality_;
  PotentialPointMap potential_;
};

}  // namespace amloc
