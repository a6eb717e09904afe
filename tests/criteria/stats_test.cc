#include "amloc/criteria/stats.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace amloc {
namespace {

TEST(MidRanks, TiesShareTheMeanRank) {
  const std::vector<double> r = MidRanks({10, 20, 20, 5});
  EXPECT_EQ(r, (std::vector<double>{2, 3.5, 3.5, 1}));
}

TEST(RocAuc, PerfectInvertedAndTiedByHand) {
  EXPECT_DOUBLE_EQ(RocAuc({0.1, 0.2, 0.8, 0.9}, {0, 0, 1, 1}), 1.0);
  EXPECT_DOUBLE_EQ(RocAuc({0.9, 0.8, 0.2, 0.1}, {0, 0, 1, 1}), 0.0);
  EXPECT_DOUBLE_EQ(RocAuc({0.5, 0.5, 0.5, 0.5}, {0, 1, 0, 1}), 0.5);
  // Pairs (pos, neg): (0.3 vs 0.1, 0.4): 1 + 0; (0.6 vs 0.1, 0.4): 1 + 1 -> 3/4.
  EXPECT_DOUBLE_EQ(RocAuc({0.1, 0.3, 0.4, 0.6}, {0, 1, 0, 1}), 0.75);
  // -inf counts as the lowest score, NaN is dropped.
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_DOUBLE_EQ(RocAuc({-inf, 1.0, std::nan("")}, {0, 1, 1}), 1.0);
  EXPECT_TRUE(std::isnan(RocAuc({1, 2}, {1, 1})));
}

TEST(Spearman, MonotoneAndHandComputed) {
  EXPECT_NEAR(Spearman({1, 2, 3, 4}, {10, 100, 1000, 1e4}), 1.0, 1e-12);
  EXPECT_NEAR(Spearman({1, 2, 3, 4}, {4, 3, 2, 1}), -1.0, 1e-12);
  // Ranks x = 1 2 3 4, y = 1 3 2 4: 1 - 6 sum d^2 / (n (n^2 - 1)) = 1 - 12/60.
  EXPECT_NEAR(Spearman({1, 2, 3, 4}, {1, 3, 2, 4}), 0.8, 1e-12);
  EXPECT_TRUE(std::isnan(Spearman({1, 1, 1}, {1, 2, 3})));
}

TEST(RocCurve, StepsThroughDistinctScores) {
  const auto c = RocCurve({0.9, 0.8, 0.7, 0.1}, {1, 0, 1, 0});
  ASSERT_EQ(c.size(), 5u);
  EXPECT_DOUBLE_EQ(c[1].first, 0.0);
  EXPECT_DOUBLE_EQ(c[1].second, 0.5);
  EXPECT_DOUBLE_EQ(c[2].first, 0.5);
  EXPECT_DOUBLE_EQ(c[4].first, 1.0);
  EXPECT_DOUBLE_EQ(c[4].second, 1.0);
}

TEST(Describe, MeanStdMinMax) {
  const Description d = Describe({1, 2, 3, 4, std::numeric_limits<double>::infinity()});
  EXPECT_EQ(d.count, 4u);
  EXPECT_DOUBLE_EQ(d.mean, 2.5);
  EXPECT_NEAR(d.stddev, std::sqrt(5.0 / 3.0), 1e-12);
  EXPECT_DOUBLE_EQ(d.min, 1);
  EXPECT_DOUBLE_EQ(d.max, 4);
  EXPECT_EQ(Describe({}).count, 0u);
}

}  // namespace
}  // namespace amloc
