#include "amloc/slam/features.h"

#include <algorithm>
#include <cmath>

#include <opencv2/core/hal/hal.hpp>
#include <opencv2/features2d.hpp>

#include "amloc/core/check.h"

namespace amloc::slam {

std::string OrbOptions::Check() const {
  if (num_features < 10) return "num_features must be >= 10";
  if (!(scale_factor > 1.0) || scale_factor > 2.0) return "scale_factor must be in (1, 2]";
  if (num_levels < 1 || num_levels > 8) return "num_levels must be in [1, 8]";
  if (fast_threshold < 1 || min_fast_threshold < 1) return "FAST thresholds must be >= 1";
  if (grid_cols < 1 || grid_rows < 1) return "grid must be at least 1x1";
  if (!(search_cell_px > 1)) return "search_cell_px must be > 1";
  return "";
}

int DescriptorDistance(const cv::Mat& a, int row_a, const cv::Mat& b, int row_b) {
  return cv::hal::normHamming(a.ptr<uint8_t>(row_a), b.ptr<uint8_t>(row_b), a.cols);
}

namespace {

// Keeps at most `budget` keypoints, spread over a grid: each cell first gets
// its best (highest Harris response) ceil(budget / cells) keypoints, the
// remaining budget goes to the best of the rest.
std::vector<cv::KeyPoint> Bucket(std::vector<cv::KeyPoint> kps, int width, int height,
                                 const OrbOptions& o) {
  if (static_cast<int>(kps.size()) <= o.num_features) return kps;
  std::stable_sort(kps.begin(), kps.end(), [](const cv::KeyPoint& a, const cv::KeyPoint& b) {
    return a.response > b.response;
  });
  const int cells = o.grid_cols * o.grid_rows;
  const int per_cell = (o.num_features + cells - 1) / cells;
  std::vector<int> count(cells, 0);
  std::vector<char> taken(kps.size(), 0);
  std::vector<cv::KeyPoint> out;
  for (size_t i = 0; i < kps.size(); ++i) {
    const int c = std::clamp(static_cast<int>(kps[i].pt.x * o.grid_cols / width), 0, o.grid_cols - 1);
    const int r = std::clamp(static_cast<int>(kps[i].pt.y * o.grid_rows / height), 0, o.grid_rows - 1);
    if (count[r * o.grid_cols + c] < per_cell) {
      ++count[r * o.grid_cols + c];
      taken[i] = 1;
      out.push_back(kps[i]);
    }
  }
  for (size_t i = 0; i < kps.size() && static_cast<int>(out.size()) < o.num_features; ++i) {
    if (!taken[i]) out.push_back(kps[i]);
  }
  if (static_cast<int>(out.size()) > o.num_features) out.resize(o.num_features);
  return out;
}

}  // namespace

FrameFeatures ExtractOrb(const cv::Mat& gray, const Camera& camera, const OrbOptions& o) {
  THROW_CHECK_MSG(o.Check().empty(), o.Check());
  THROW_CHECK(gray.type() == CV_8UC1);
  FrameFeatures f;
  f.width = gray.cols;
  f.height = gray.rows;
  f.fx = camera.FocalX();
  f.fy = camera.FocalY();
  f.cx = camera.PrincipalX();
  f.cy = camera.PrincipalY();
  f.level_sigma.resize(o.num_levels);
  for (int l = 0; l < o.num_levels; ++l) f.level_sigma[l] = std::pow(o.scale_factor, l);

  // Detect three times the budget on the whole pyramid, then spread by grid.
  auto detector = cv::ORB::create(3 * o.num_features, static_cast<float>(o.scale_factor),
                                  o.num_levels, 31, 0, 2, cv::ORB::HARRIS_SCORE, 31,
                                  o.fast_threshold);
  std::vector<cv::KeyPoint> kps;
  detector->detect(gray, kps);
  if (static_cast<int>(kps.size()) < o.num_features / 2 && o.min_fast_threshold < o.fast_threshold) {
    detector->setFastThreshold(o.min_fast_threshold);
    kps.clear();
    detector->detect(gray, kps);
  }
  kps = Bucket(std::move(kps), gray.cols, gray.rows, o);
  detector->compute(gray, kps, f.descriptors);
  f.keypoints = std::move(kps);

  const size_t n = f.keypoints.size();
  f.pixels.resize(n);
  f.normalized.resize(n);
  f.undistorted.resize(n);
  f.levels.resize(n);
  f.intensity.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const auto& k = f.keypoints[i];
    f.pixels[i] = Eigen::Vector2d(k.pt.x + 0.5, k.pt.y + 0.5);
    f.normalized[i] = camera.CamFromImg(f.pixels[i]);
    f.undistorted[i] = f.ToPixel(f.normalized[i]);
    f.levels[i] = static_cast<uint8_t>(std::clamp(k.octave, 0, o.num_levels - 1));
    f.intensity[i] = gray.at<uint8_t>(std::clamp(static_cast<int>(k.pt.y), 0, gray.rows - 1),
                                      std::clamp(static_cast<int>(k.pt.x), 0, gray.cols - 1));
  }
  // Search grid over undistorted positions (which can leave the image a bit).
  f.cell_px = o.search_cell_px;
  f.grid_cols = static_cast<int>(std::ceil(f.width / f.cell_px)) + 1;
  f.grid_rows = static_cast<int>(std::ceil(f.height / f.cell_px)) + 1;
  f.grid.assign(static_cast<size_t>(f.grid_cols * f.grid_rows), {});
  for (size_t i = 0; i < n; ++i) {
    const int gc = std::clamp(static_cast<int>(f.undistorted[i].x() / f.cell_px), 0, f.grid_cols - 1);
    const int gr = std::clamp(static_cast<int>(f.undistorted[i].y() / f.cell_px), 0, f.grid_rows - 1);
    f.grid[gr * f.grid_cols + gc].push_back(static_cast<int>(i));
  }
  return f;
}

std::vector<int> FrameFeatures::InWindow(const Eigen::Vector2d& c, double radius, int min_level,
                                         int max_level) const {
  std::vector<int> out;
  if (grid.empty()) return out;
  const int c0 = std::clamp(static_cast<int>(std::floor((c.x() - radius) / cell_px)), 0, grid_cols - 1);
  const int c1 = std::clamp(static_cast<int>(std::floor((c.x() + radius) / cell_px)), 0, grid_cols - 1);
  const int r0 = std::clamp(static_cast<int>(std::floor((c.y() - radius) / cell_px)), 0, grid_rows - 1);
  const int r1 = std::clamp(static_cast<int>(std::floor((c.y() + radius) / cell_px)), 0, grid_rows - 1);
  for (int r = r0; r <= r1; ++r) {
    for (int col = c0; col <= c1; ++col) {
      for (int i : grid[r * grid_cols + col]) {
        const Eigen::Vector2d d = undistorted[i] - c;
        if (std::abs(d.x()) <= radius && std::abs(d.y()) <= radius && levels[i] >= min_level &&
            levels[i] <= max_level) {
          out.push_back(i);
        }
      }
    }
  }
  return out;
}

std::vector<DescriptorMatch> MatchDescriptors(const cv::Mat& query, const cv::Mat& train,
                                              int max_distance, double ratio) {
  std::vector<DescriptorMatch> best_for_query;
  if (query.empty() || train.empty()) return best_for_query;
  for (int q = 0; q < query.rows; ++q) {
    int best = 1 << 30, second = 1 << 30, best_t = -1;
    const uint8_t* qp = query.ptr<uint8_t>(q);
    for (int t = 0; t < train.rows; ++t) {
      const int d = cv::hal::normHamming(qp, train.ptr<uint8_t>(t), query.cols);
      if (d < best) {
        second = best;
        best = d;
        best_t = t;
      } else if (d < second) {
        second = d;
      }
    }
    if (best_t >= 0 && best <= max_distance && best < ratio * second) {
      best_for_query.push_back({q, best_t, best});
    }
  }
  // One-to-one: keep the best query per train feature.
  std::vector<int> owner(train.rows, -1);
  for (size_t i = 0; i < best_for_query.size(); ++i) {
    const int t = best_for_query[i].train;
    if (owner[t] < 0 || best_for_query[i].distance < best_for_query[owner[t]].distance) {
      owner[t] = static_cast<int>(i);
    }
  }
  std::vector<DescriptorMatch> out;
  for (size_t i = 0; i < best_for_query.size(); ++i) {
    if (owner[best_for_query[i].train] == static_cast<int>(i)) out.push_back(best_for_query[i]);
  }
  return out;
}

std::vector<DescriptorMatch> MatchInWindow(const FrameFeatures& q, const FrameFeatures& t,
                                           double radius_px, int max_distance, double ratio) {
  std::vector<DescriptorMatch> best_for_query;
  const int max_level = static_cast<int>(t.level_sigma.size()) - 1;
  for (size_t i = 0; i < q.size(); ++i) {
    const int lvl = q.levels[i];
    const auto cands = t.InWindow(q.undistorted[i], radius_px, std::max(0, lvl - 1),
                                  std::min(max_level, lvl + 1));
    int best = 1 << 20, second = 1 << 20, best_t = -1;
    for (int c : cands) {
      const int d = DescriptorDistance(q.descriptors, static_cast<int>(i), t.descriptors, c);
      if (d < best) {
        second = best;
        best = d;
        best_t = c;
      } else if (d < second) {
        second = d;
      }
    }
    if (best_t >= 0 && best <= max_distance && best < ratio * second) {
      best_for_query.push_back({static_cast<int>(i), best_t, best});
    }
  }
  std::vector<int> owner(t.size(), -1);
  for (size_t i = 0; i < best_for_query.size(); ++i) {
    const int tr = best_for_query[i].train;
    if (owner[tr] < 0 || best_for_query[i].distance < best_for_query[owner[tr]].distance) {
      owner[tr] = static_cast<int>(i);
    }
  }
  std::vector<DescriptorMatch> out;
  for (size_t i = 0; i < best_for_query.size(); ++i) {
    if (owner[best_for_query[i].train] == static_cast<int>(i)) out.push_back(best_for_query[i]);
  }
  return out;
}

}  // namespace amloc::slam
