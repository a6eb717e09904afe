#include "amloc/planning/evaluator.h"

namespace amloc {

std::vector<double> PlanningEvaluator::QualityMany(const std::vector<Rigid3d>& cams_from_world,
                                                   int /*num_threads*/) const {
  std::vector<double> out;
  out.reserve(cams_from_world.size());
  for (const auto& c : cams_from_world) out.push_back(Quality(c));
  return out;
}

std::vector<double> PlanningEvaluator::LikelihoodMany(const std::vector<Rigid3d>& cams_from_world,
                                                      const std::vector<uint8_t>* mask,
                                                      int /*num_threads*/) const {
  std::vector<double> out;
  out.reserve(cams_from_world.size());
  for (const auto& c : cams_from_world) out.push_back(Likelihood(c, mask));
  return out;
}

MeasuresEvaluator::MeasuresEvaluator(const Map& map, const MeasuresEvaluatorOptions& options)
    : quality_(map, options.quality), potential_(map, options.generation) {}

double MeasuresEvaluator::Quality(const Rigid3d& cam_from_world) const {
  return quality_.Evaluate(cam_from_world).quality;
}

std::vector<double> MeasuresEvaluator::QualityMany(const std::vector<Rigid3d>& cams_from_world,
                                                   int num_threads) const {
  const auto results = quality_.EvaluateMany(cams_from_world, num_threads);
  std::vector<double> out;
  out.reserve(results.size());
  for (const auto& r : results) out.push_back(r.quality);
  return out;
}

size_t MeasuresEvaluator::NumPotentialPoints() const { return potential_.size(); }

double MeasuresEvaluator::Likelihood(const Rigid3d& cam_from_world,
                                     const std::vector<uint8_t>* mask) const {
  return mask ? potential_.Likelihood(cam_from_world, *mask)
              : potential_.Likelihood(cam_from_world);
}

std::vector<double> MeasuresEvaluator::LikelihoodMany(const std::vector<Rigid3d>& cams_from_world,
                                                      const std::vector<uint8_t>* mask,
                                                      int num_threads) const {
  return mask ? potential_.LikelihoodMany(cams_from_world, *mask, num_threads)
              : potential_.LikelihoodMany(cams_from_world, num_threads);
}

std::vector<uint32_t> MeasuresEvaluator::VisiblePotentialPoints(
    const Rigid3d& cam_from_world) const {
  return potential_.VisiblePoints(cam_from_world);
}

}  // namespace amloc
