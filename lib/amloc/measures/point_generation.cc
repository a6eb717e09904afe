#include "amloc/measures/point_generation.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <utility>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/rng.h"
#include "amloc/measures/frustum_index.h"

namespace amloc {

void PointGenerationOptions::Check() const {
  const std::string src = "likelihood options";
  if (reject_threshold < 0) throw InputError(src, "", "reject_threshold", "must be >= 0");
  if (features_per_keyframe < 0) {
    throw InputError(src, "", "features_per_keyframe", "must be >= 0");
  }
  if (depth_bins < 1) throw InputError(src, "", "depth_bins", "must be >= 1");
  if (bins < 1) throw InputError(src, "", "bins", "must be >= 1");
  if (leaf_size < 1) throw InputError(src, "", "leaf_size", "must be >= 1");
}

double GenerationAngleScore(double alpha) {
  if (!(alpha >= 0 && alpha <= M_PI / 2)) return 0.0;
  return alpha * std::cos(alpha) / (M_PI / 2);
}

struct PotentialPointMap::Impl {
  PointGenerationOptions options;
  Camera camera;
  internal::PinholeFrustumCamera fcam;
  std::vector<PotentialPoint> points;
  PointGenerationSummary summary;
  // Structure of arrays in index order; `original` maps back to points().
  std::vector<double> px, py, pz, kx, ky, kz, prob;
  std::vector<uint32_t> original;
  internal::FrustumIndex index;

  // Calls visit(k) for each potential point k (index order) inside the view;
  // returns nothing. alpha etc. computed by the caller.
  template <typename Visit>
  void ForVisible(const Rigid3d& cam_from_world, Visit&& visit) const;
  double Sum(const Rigid3d& cam_from_world, const uint8_t* mask) const;
};

template <typename Visit>
void PotentialPointMap::Impl::ForVisible(const Rigid3d& cam_from_world, Visit&& visit) const {
  const Eigen::Matrix3d R = cam_from_world.rotation.toRotationMatrix();
  const Eigen::Vector3d t = cam_from_world.translation;
  const double fx = fcam.fx, fy = fcam.fy, ppx = fcam.cx, ppy = fcam.cy;
  const double W = fcam.width, H = fcam.height;
  auto run = [&](uint32_t begin, uint32_t end) {
    for (uint32_t i = begin; i < end; ++i) {
      const double X = px[i], Y = py[i], Z = pz[i];
      const double z = R(2, 0) * X + R(2, 1) * Y + R(2, 2) * Z + t.z();
      if (!(z > 0)) continue;
      const double x = R(0, 0) * X + R(0, 1) * Y + R(0, 2) * Z + t.x();
      const double y = R(1, 0) * X + R(1, 1) * Y + R(1, 2) * Z + t.y();
      const double u = fx * (x / z) + ppx;
      const double v = fy * (y / z) + ppy;
      if (!(u >= 0 && u < W && v >= 0 && v < H)) continue;
      visit(i);
    }
  };
  if (!options.use_spatial_index) {
    run(0, static_cast<uint32_t>(px.size()));
    return;
  }
  std::vector<std::pair<uint32_t, uint32_t>> ranges;
  index.Query(cam_from_world, fcam, &ranges);
  for (const auto& [b, e] : ranges) run(b, e);
}

double PotentialPointMap::Impl::Sum(const Rigid3d& cam_from_world, const uint8_t* mask) const {
  const Eigen::Vector3d c = cam_from_world.CentreOfCamFromWorld();
  double sum = 0.0;
  ForVisible(cam_from_world, [&](uint32_t i) {
    if (mask && !mask[original[i]]) return;
    // alpha at X between c_k - X and c_i - X (atan2 form, accurate everywhere).
    const double ax = kx[i] - px[i], ay = ky[i] - py[i], az = kz[i] - pz[i];
    const double bx = c.x() - px[i], by = c.y() - py[i], bz = c.z() - pz[i];
    const double cxp = ay * bz - az * by, cyp = az * bx - ax * bz, czp = ax * by - ay * bx;
    const double alpha =
        std::atan2(std::sqrt(cxp * cxp + cyp * cyp + czp * czp), ax * bx + ay * by + az * bz);
    if (alpha > M_PI / 2) return;
    sum += alpha * std::cos(alpha) / (M_PI / 2) * prob[i];
  });
  return sum;
}

PotentialPointMap::PotentialPointMap(const Map& map, const PointGenerationOptions& options)
    : impl_(std::make_unique<Impl>()) {
  options.Check();
  Impl& im = *impl_;
  im.options = options;
  if (map.keyframes().empty()) {
    throw InputError("map", "", "keyframes", "the map has no keyframes");
  }
  im.camera = internal::SelectQueryCamera(map, options.camera_id, "likelihood options");
  im.fcam = internal::PinholeFrustumCamera::From(im.camera);

  // All map points once, for the per-keyframe bin counts.
  std::vector<Eigen::Vector3d> map_points;
  map_points.reserve(map.points().size());
  for (const auto& [id, p] : map.points()) map_points.push_back(p.xyz);

  Rng rng(options.seed);
  const int B = options.bins;
  const int K = options.depth_bins;
  std::vector<int> counts(static_cast<size_t>(B) * B);
  for (const auto& [kf_id, kf] : map.keyframes()) {
    ++im.summary.num_keyframes;
    const Camera& kcam = map.camera(kf.camera_id);
    const Eigen::Matrix3d R = kf.cam_from_world.rotation.toRotationMatrix();
    const Eigen::Vector3d& t = kf.cam_from_world.translation;
    const double fx = kcam.FocalX(), fy = kcam.FocalY(), ppx = kcam.PrincipalX(),
                 ppy = kcam.PrincipalY();
    const double W = kcam.width, H = kcam.height;
    auto bin_of = [&](double u, double v) {
      const int bi = std::min(static_cast<int>(B * u / W), B - 1);
      const int bj = std::min(static_cast<int>(B * v / H), B - 1);
      return bj * B + bi;
    };
    // Map points projecting into each bin (pinhole, Sec. IV).
    std::fill(counts.begin(), counts.end(), 0);
    for (const Eigen::Vector3d& X : map_points) {
      const Eigen::Vector3d Xc = R * X + t;
      if (!(Xc.z() > 0)) continue;
      const double u = fx * (Xc.x() / Xc.z()) + ppx;
      const double v = fy * (Xc.y() / Xc.z()) + ppy;
      if (!(u >= 0 && u < W && v >= 0 && v < H)) continue;
      ++counts[bin_of(u, v)];
    }
    // Unmapped features in sparse bins.
    std::vector<feature_t> kept;
    for (size_t f = 0; f < kf.features.size(); ++f) {
      const Feature& feat = kf.features[f];
      if (feat.IsMapped()) continue;
      ++im.summary.num_unmapped_features;
      const double u = feat.xy.x(), v = feat.xy.y();
      if (!(u >= 0 && u < W && v >= 0 && v < H) ||
          counts[bin_of(u, v)] > options.reject_threshold) {
        ++im.summary.num_rejected_features;
        continue;
      }
      kept.push_back(static_cast<feature_t>(f));
    }
    // Seeded subset of n (partial Fisher-Yates), then index order.
    const size_t n = static_cast<size_t>(options.features_per_keyframe);
    if (kept.size() > n) {
      for (size_t a = 0; a < n; ++a) {
        const size_t b = static_cast<size_t>(
            rng.UniformInt(static_cast<int64_t>(a), static_cast<int64_t>(kept.size() - 1)));
        std::swap(kept[a], kept[b]);
      }
      kept.resize(n);
      std::sort(kept.begin(), kept.end());
    }
    im.summary.num_selected_features += kept.size();
    // Variable depth distribution of k.
    std::vector<double> depths;
    for (const Feature& feat : kf.features) {
      if (!feat.IsMapped()) continue;
      const double z = (kf.cam_from_world * map.point(feat.point3D_id).xyz).z();
      if (z > 0) depths.push_back(z);
    }
    if (depths.empty()) {
      ++im.summary.num_keyframes_without_depths;
      continue;
    }
    const double z_max = *std::max_element(depths.begin(), depths.end());
    std::vector<size_t> bin_count(K, 0);
    std::vector<double> bin_sum(K, 0.0);
    for (double z : depths) {
      const int j = std::min(static_cast<int>(K * z / z_max), K - 1);
      ++bin_count[j];
      bin_sum[j] += z;
    }
    const Rigid3d world_from_cam = kf.cam_from_world.Inverse();
    const Eigen::Vector3d ck = kf.Centre();
    for (feature_t f : kept) {
      const Eigen::Vector2d ray = kcam.CamFromImg(kf.features[f].xy);
      for (int j = 0; j < K; ++j) {
        if (bin_count[j] == 0) continue;
        PotentialPoint pp;
        pp.depth = bin_sum[j] / static_cast<double>(bin_count[j]);
        pp.probability = static_cast<double>(bin_count[j]) / static_cast<double>(depths.size());
        pp.position = world_from_cam * Eigen::Vector3d(pp.depth * ray.x(), pp.depth * ray.y(),
                                                       pp.depth);
        pp.keyframe_id = kf_id;
        pp.source_centre = ck;
        pp.feature_idx = f;
        pp.depth_bin = j;
        im.points.push_back(pp);
      }
    }
  }
  im.summary.num_potential_points = im.points.size();

  // Index and structure of arrays.
  std::vector<Eigen::Vector3d> positions;
  positions.reserve(im.points.size());
  for (const PotentialPoint& p : im.points) positions.push_back(p.position);
  if (options.use_spatial_index) {
    im.index.Build(positions, options.leaf_size);
    im.original = im.index.order();
  } else {
    im.original.resize(positions.size());
    std::iota(im.original.begin(), im.original.end(), 0u);
  }
  for (uint32_t k : im.original) {
    const PotentialPoint& p = im.points[k];
    im.px.push_back(p.position.x());
    im.py.push_back(p.position.y());
    im.pz.push_back(p.position.z());
    im.kx.push_back(p.source_centre.x());
    im.ky.push_back(p.source_centre.y());
    im.kz.push_back(p.source_centre.z());
    im.prob.push_back(p.probability);
  }
  LOG(INFO) << "potential point map: " << im.points.size() << " potential points from "
            << im.summary.num_selected_features << " features of "
            << im.summary.num_keyframes << " keyframes";
}

PotentialPointMap::PotentialPointMap(const Map& map)
    : PotentialPointMap(map, PointGenerationOptions()) {}

PotentialPointMap::~PotentialPointMap() = default;
PotentialPointMap::PotentialPointMap(PotentialPointMap&&) noexcept = default;
PotentialPointMap& PotentialPointMap::operator=(PotentialPointMap&&) noexcept = default;

const std::vector<PotentialPoint>& PotentialPointMap::points() const { return impl_->points; }
size_t PotentialPointMap::size() const { return impl_->points.size(); }
const PointGenerationSummary& PotentialPointMap::summary() const { return impl_->summary; }
const Camera& PotentialPointMap::camera() const { return impl_->camera; }
const PointGenerationOptions& PotentialPointMap::options() const { return impl_->options; }

double PotentialPointMap::Likelihood(const Rigid3d& cam_from_world) const {
  return impl_->Sum(cam_from_world, nullptr);
}

double PotentialPointMap::Likelihood(const Rigid3d& cam_from_world,
                                     const std::vector<uint8_t>& mask) const {
  THROW_CHECK_EQ(mask.size(), impl_->points.size());
  return impl_->Sum(cam_from_world, mask.data());
}

std::vector<uint32_t> PotentialPointMap::VisiblePoints(const Rigid3d& cam_from_world) const {
  std::vector<uint32_t> out;
  impl_->ForVisible(cam_from_world, [&](uint32_t i) { out.push_back(impl_->original[i]); });
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<double> PotentialPointMap::LikelihoodMany(
    const std::vector<Rigid3d>& cams_from_world, int num_threads) const {
  return LikelihoodMany(cams_from_world, {}, num_threads);
}

std::vector<double> PotentialPointMap::LikelihoodMany(
    const std::vector<Rigid3d>& cams_from_world, const std::vector<uint8_t>& mask,
    int num_threads) const {
  if (!mask.empty()) THROW_CHECK_EQ(mask.size(), impl_->points.size());
  const uint8_t* m = mask.empty() ? nullptr : mask.data();
  std::vector<double> out(cams_from_world.size());
  tbb::task_arena arena(num_threads > 0 ? num_threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, cams_from_world.size(), 4),
                      [&](const tbb::blocked_range<size_t>& r) {
                        for (size_t k = r.begin(); k < r.end(); ++k) {
                          out[k] = impl_->Sum(cams_from_world[k], m);
                        }
                      });
  });
  return out;
}

}  // namespace amloc
