// Statistics of the ablation: how well a criterion predicts localization.
//
//   RocAuc(scores, labels): area under the ROC curve of predicting label 1
//     from a larger score = P(score of a random positive > score of a random
//     negative) + 0.5 P(tie) (the Mann-Whitney U statistic / (n_pos n_neg)),
//     computed from mid-ranks. NaN scores are dropped; +-inf rank as extremes.
//     NaN if either class is empty.
//   Spearman(x, y): Pearson correlation of the mid-ranks (ties share the mean
//     rank). Pairs with a NaN are dropped. NaN if fewer than 2 pairs or a
//     constant input.
//   RocCurve(scores, labels): the (false positive rate, true positive rate)
//     points for thresholds at every distinct score, from (0, 0) to (1, 1).
//   Describe(values): mean, sample standard deviation (n - 1), min, max, count
//     over the finite values.
#pragma once

#include <cstddef>
#include <utility>
#include <vector>

namespace amloc {

// Mid-ranks (1-based) of `values`; ties get the mean of their ranks.
std::vector<double> MidRanks(const std::vector<double>& values);

double RocAuc(const std::vector<double>& scores, const std::vector<int>& labels);
double Spearman(const std::vector<double>& x, const std::vector<double>& y);
std::vector<std::pair<double, double>> RocCurve(const std::vector<double>& scores,
                                                const std::vector<int>& labels);

struct Description {
  size_t count = 0;
  double mean = 0.0, stddev = 0.0, min = 0.0, max = 0.0;
};
Description Describe(const std::vector<double>& values);

}  // namespace amloc
