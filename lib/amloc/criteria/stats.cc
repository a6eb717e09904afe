#include "amloc/criteria/stats.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace amloc {
namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

std::vector<double> MidRanks(const std::vector<double>& values) {
  const size_t n = values.size();
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return values[a] < values[b]; });
  std::vector<double> ranks(n);
  for (size_t i = 0; i < n;) {
    size_t j = i;
    while (j + 1 < n && values[order[j + 1]] == values[order[i]]) ++j;
    const double r = 0.5 * (double(i) + double(j)) + 1.0;
    for (size_t k = i; k <= j; ++k) ranks[order[k]] = r;
    i = j + 1;
  }
  return ranks;
}

double RocAuc(const std::vector<double>& scores, const std::vector<int>& labels) {
  std::vector<double> s;
  std::vector<int> l;
  for (size_t i = 0; i < scores.size() && i < labels.size(); ++i) {
    if (std::isnan(scores[i])) continue;
    s.push_back(scores[i]);
    l.push_back(labels[i] ? 1 : 0);
  }
  const double n_pos = std::count(l.begin(), l.end(), 1);
  const double n_neg = double(l.size()) - n_pos;
  if (n_pos == 0 || n_neg == 0) return kNaN;
  const std::vector<double> r = MidRanks(s);
  double rank_sum = 0;
  for (size_t i = 0; i < r.size(); ++i)
    if (l[i]) rank_sum += r[i];
  return (rank_sum - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg);
}

double Spearman(const std::vector<double>& x, const std::vector<double>& y) {
  std::vector<double> a, b;
  for (size_t i = 0; i < x.size() && i < y.size(); ++i) {
    if (std::isnan(x[i]) || std::isnan(y[i])) continue;
    a.push_back(x[i]);
    b.push_back(y[i]);
  }
  if (a.size() < 2) return kNaN;
  const std::vector<double> ra = MidRanks(a), rb = MidRanks(b);
  const double n = double(ra.size());
  const double ma = std::accumulate(ra.begin(), ra.end(), 0.0) / n;
  const double mb = std::accumulate(rb.begin(), rb.end(), 0.0) / n;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < ra.size(); ++i) {
    sab += (ra[i] - ma) * (rb[i] - mb);
    saa += (ra[i] - ma) * (ra[i] - ma);
    sbb += (rb[i] - mb) * (rb[i] - mb);
  }
  if (saa == 0 || sbb == 0) return kNaN;
  return sab / std::sqrt(saa * sbb);
}

std::vector<std::pair<double, double>> RocCurve(const std::vector<double>& scores,
                                                const std::vector<int>& labels) {
  std::vector<std::pair<double, int>> v;
  for (size_t i = 0; i < scores.size() && i < labels.size(); ++i)
    if (!std::isnan(scores[i])) v.emplace_back(scores[i], labels[i] ? 1 : 0);
  std::sort(v.begin(), v.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  double n_pos = 0, n_neg = 0;
  for (const auto& e : v) (e.second ? n_pos : n_neg) += 1;
  std::vector<std::pair<double, double>> curve = {{0.0, 0.0}};
  if (n_pos == 0 || n_neg == 0) return curve;
  double tp = 0, fp = 0;
  for (size_t i = 0; i < v.size();) {
    size_t j = i;
    while (j < v.size() && v[j].first == v[i].first) {
      (v[j].second ? tp : fp) += 1;
      ++j;
    }
    curve.emplace_back(fp / n_neg, tp / n_pos);
    i = j;
  }
  return curve;
}

Description Describe(const std::vector<double>& values) {
  Description d;
  double sum = 0;
  d.min = std::numeric_limits<double>::infinity();
  d.max = -std::numeric_limits<double>::infinity();
  for (double v : values) {
    if (!std::isfinite(v)) continue;
    ++d.count;
    sum += v;
    d.min = std::min(d.min, v);
    d.max = std::max(d.max, v);
  }
  if (d.count == 0) return Description{0, kNaN, kNaN, kNaN, kNaN};
  d.mean = sum / double(d.count);
  double ss = 0;
  for (double v : values)
    if (std::isfinite(v)) ss += (v - d.mean) * (v - d.mean);
  d.stddev = d.count > 1 ? std::sqrt(ss / double(d.count - 1)) : 0.0;
  return d;
}

}  // namespace amloc
