#include "amloc/slam/slam_system.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <cstdlib>
#include <filesystem>
#include <iterator>
#include <numeric>
#include <unordered_set>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/timer.h"
#include "amloc/geometry/triangulation.h"

namespace amloc::slam {

namespace {
double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

constexpr double kChi2Mono = 5.991;  // chi2, 2 dof, 95 %
constexpr double kChi2Line = 3.84;   // chi2, 1 dof, 95 %
constexpr double kDeg = M_PI / 180.0;

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
}  // namespace

std::string TrackingStateName(TrackingState state) {
  switch (state) {
    case TrackingState::kNotInitialized: return "not_initialised";
    case TrackingState::kGood: return "good";
    case TrackingState::kPoor: return "poor";
    case TrackingState::kLost: return "lost";
  }
  return "unknown";
}

std::vector<CentrePrior> OdometryCentrePriors(
    const std::vector<std::pair<keyframe_t, const FrameOdometry*>>& chain) {
  std::vector<CentrePrior> out;
  for (size_t n = 1; n < chain.size(); ++n) {
    const FrameOdometry* a = chain[n - 1].second;
    const FrameOdometry* b = chain[n].second;
    if (!a || !b || !a->has_displacement || !b->has_displacement || a->segment != b->segment)
      continue;
    const double var =
        b->cumulative_variance - a->cumulative_variance + a->noise_variance + b->noise_variance;
    if (!(var > 0) || !std::isfinite(var)) continue;
    CentrePrior p;
    p.keyframe = chain[n].first;
    p.relative_to = chain[n - 1].first;
    // axes (c_b - c_a - value) = axes (c_b - c_a) - axes (centre_b - centre_a).
    p.value = b->axes.transpose() * (b->axes * (b->centre - a->centre));
    p.sqrt_information.setZero();
    p.sqrt_information.topRows<2>() = b->axes / std::sqrt(var);
    out.push_back(p);
  }
  for (const auto& [k, o] : chain) {
    if (!o || !o->has_height) continue;
    CentrePrior p;
    p.keyframe = k;
    p.value = o->height * o->up;
    p.sqrt_information.setZero();
    p.sqrt_information.row(0) = o->up.transpose() / o->height_sigma;
    out.push_back(p);
  }
  return out;
}

std::string FrameOdometry::Check() const {
  if (!centre.allFinite() || !axes.allFinite()) return "centre and axes must be finite";
  if (!((axes * axes.transpose()) - Eigen::Matrix2d::Identity()).isZero(1e-6))
    return "the axes must be orthonormal rows";
  if (!(cumulative_variance >= 0) || !std::isfinite(cumulative_variance) ||
      !(noise_variance >= 0) || !std::isfinite(noise_variance))
    return "variances must be finite and >= 0";
  if (has_height) {
    if (!up.allFinite() || std::abs(up.norm() - 1.0) > 1e-6) return "up must be a unit vector";
    if (!std::isfinite(height)) return "height must be finite";
    if (!(height_sigma > 0) || !std::isfinite(height_sigma)) return "height_sigma must be > 0";
  }
  return "";
}

std::string SlamOptions::Check() const {
  for (const std::string& w : {orb.Check(), two_view.Check(), pose.Check(), bundle.Check()}) {
    if (!w.empty()) return w;
  }
  if (!(init_baseline_m >= 0) || !std::isfinite(init_baseline_m)) return "init_baseline_m must be >= 0";
  if (!(init_match_ratio > 0 && init_match_ratio <= 1)) return "init_match_ratio must be in (0, 1]";
  if (!(init_search_radius_px > 0)) return "init_search_radius_px must be > 0";
  if (!(match_ratio > 0 && match_ratio <= 1)) return "match_ratio must be in (0, 1]";
  if (!(triangulation_ratio > 0 && triangulation_ratio <= 1)) return "triangulation_ratio must be in (0, 1]";
  if (!(search_radius_px > 0) || !(local_radius_px > 0)) return "search radii must be > 0";
  if (!(good_ratio >= lost_ratio) || !(lost_ratio >= 0)) return "need good_ratio >= lost_ratio >= 0";
  if (min_tracked < 6) return "min_tracked must be >= 6";
  if (local_keyframes < 1 || ba_window < 1) return "local_keyframes and ba_window must be >= 1";
  if (min_frames_between_keyframes < 1 || max_frames_between_keyframes < min_frames_between_keyframes) {
    return "need 1 <= min_frames_between_keyframes <= max_frames_between_keyframes";
  }
  if (triangulation_neighbours < 1) return "triangulation_neighbours must be >= 1";
  if (reloc_max_keyframes < 1 || reloc_min_matches < 6 || reloc_min_inliers < 6) {
    return "relocalisation counts too small";
  }
  if (snapshot_every < 0) return "snapshot_every must be >= 0";
  if (snapshot_every > 0 && snapshot_dir.empty()) return "snapshot_every needs snapshot_dir";
  return "";
}

SlamSystem::SlamSystem(const Camera& camera, const SlamOptions& options)
    : camera_(camera), options_(options) {
  THROW_CHECK_MSG(options_.Check().empty(), options_.Check());
  if (camera_.id == kInvalidCameraId) camera_.id = 1;
  focal_ = 0.5 * (camera_.FocalX() + camera_.FocalY());
  map_.AddCamera(camera_);
  map_.metadata().up = Eigen::Vector3d(0, -1, 0);
  map_.metadata().metric_scale = options_.init_baseline_m > 0;
  map_.metadata().source = "amloc slam";
  summary_.status = "not initialised: no frames";
  if (options_.snapshot_every > 0) snapshots_ = std::make_unique<SnapshotWriter>();
  if (options_.mapping_thread) mapper_ = std::thread([this] { MappingLoop(); });
}

SlamSystem::~SlamSystem() {
  try {
    Finish();
  } catch (const std::exception& e) {
    LOG(ERROR) << "slam shutdown: " << e.what();
  }
}

void SlamSystem::ForceLost() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (state_ == TrackingState::kNotInitialized) return;
  state_ = TrackingState::kLost;
  velocity_.reset();
}

void SlamSystem::Finish() {
  if (mapper_.joinable()) {
    {
      std::unique_lock<std::mutex> lock(queue_mutex_);
      mapper_idle_cv_.wait(lock, [this] { return mapper_queue_.empty() && !mapper_busy_; });
      mapper_stop_ = true;
    }
    mapper_cv_.notify_all();
    mapper_.join();
  }
  if (snapshots_) snapshots_->Flush();
}

Map SlamSystem::MapCopy() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return map_;
}

std::vector<std::string> SlamSystem::SnapshotsWritten() const {
  return snapshots_ ? snapshots_->written() : std::vector<std::string>{};
}

SlamSummary SlamSystem::Summary() const {
  std::lock_guard<std::mutex> lock(mutex_);
  SlamSummary s = summary_;
  s.keyframes = static_cast<int64_t>(map_.keyframes().size());
  s.points = static_cast<int64_t>(map_.points().size());
  s.observations = static_cast<int64_t>(map_.NumObservations());
  s.ba_ms_mean = s.ba_runs > 0 ? ba_ms_total_ / static_cast<double>(s.ba_runs) : 0.0;
  s.ba_cpu_ms_mean = s.ba_runs > 0 ? ba_cpu_ms_total_ / static_cast<double>(s.ba_runs) : 0.0;
  s.metric_scale = map_.metadata().metric_scale;
  s.snapshots_written = snapshots_ ? static_cast<int64_t>(snapshots_->written().size()) : 0;
  if (!s.initialised) {
    // The most frequent reason wins ("no parallax" for a camera at rest).
    std::string reason = "no frames";
    int64_t best = 0;
    for (const auto& [r, n] : init_failures_) {
      if (n > best) {
        best = n;
        reason = r;
      }
    }
    s.status = "not initialised: " + reason;
  } else {
    s.status = "tracking";
  }
  return s;
}

size_t SlamSystem::MapperQueueSize() {
  std::lock_guard<std::mutex> lock(queue_mutex_);
  return mapper_queue_.size() + (mapper_busy_ ? 1 : 0);
}

// ---------------------------------------------------------------------------
FrameLog SlamSystem::ProcessFrame(const cv::Mat& gray, timestamp_t timestamp_ns, int64_t index,
                                  const std::string& name,
                                  const std::optional<MotionOnlyPosePrior>& prior,
                                  const std::optional<FrameOdometry>& odometry) {
  Timer total;
  FrameLog log;
  log.index = index;
  log.timestamp_ns = timestamp_ns;
  log.name = name;
  if (gray.type() != CV_8UC1 || gray.cols != camera_.width || gray.rows != camera_.height) {
    throw InputError(name, "frame " + std::to_string(index), "image",
                     "expected an 8-bit grey image of the camera's size");
  }
  if (odometry && !odometry->Check().empty()) {
    throw InputError(name, "frame " + std::to_string(index), "odometry", odometry->Check());
  }
  const double cpu_start = ThreadCpuMs();
  Timer t_feat;
  auto frame = std::make_shared<FrameFeatures>(ExtractOrb(gray, camera_, options_.orb));
  log.ms_features = t_feat.ElapsedMs();
  log.num_features = static_cast<int>(frame->size());

  keyframe_t new_keyframe = kInvalidKeyframeId;
  keyframe_t snapshot_keyframe = kInvalidKeyframeId;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    Timer t_track;
    ++summary_.frames;
    if (state_ == TrackingState::kNotInitialized) {
      TryInitialise(frame, &log, prior ? &prior->cam_from_world : nullptr);
      if (log.initialised_here) snapshot_keyframe = last_keyframe_;
    } else {
      ++frames_since_keyframe_;
      bool ok = state_ != TrackingState::kLost && Track(*frame, &log, prior ? &*prior : nullptr);
      if (!ok) ok = Relocalise(*frame, &log);
      if (!ok) {
        state_ = TrackingState::kLost;
        log.state = TrackingState::kLost;
        log.has_pose = false;
      } else {
        last_frame_ = frame;
        const bool mapper_free = !options_.mapping_thread || MapperQueueSize() < 3;
        if (mapper_free && NeedKeyframe(log.cam_from_world, log.tracked)) {
          frame_odometry_ = odometry;
          new_keyframe = InsertKeyframe(frame, log.cam_from_world, last_matches_, timestamp_ns, name);
          log.keyframe = true;
        }
      }
    }
    switch (log.state) {
      case TrackingState::kGood: ++summary_.frames_good; break;
      case TrackingState::kPoor: ++summary_.frames_poor; break;
      case TrackingState::kLost: ++summary_.frames_lost; break;
      case TrackingState::kNotInitialized: ++summary_.frames_not_initialised; break;
    }
    log.ms_track = t_track.ElapsedMs();
  }
  log.cpu_ms_tracking = ThreadCpuMs() - cpu_start;
  if (new_keyframe != kInvalidKeyframeId) {
    if (options_.mapping_thread) {
      {
        std::lock_guard<std::mutex> lock(queue_mutex_);
        mapper_queue_.push_back(new_keyframe);
      }
      mapper_cv_.notify_all();
    } else {
      Timer t_map;
      MapKeyframe(new_keyframe);
      log.ms_mapping_inline = t_map.ElapsedMs();
    }
  }
  if (snapshot_keyframe != kInvalidKeyframeId) MaybeSnapshot(snapshot_keyframe);
  log.ms_total = total.ElapsedMs();
  return log;
}

// ---------------------------------------------------------------------------
void SlamSystem::TryInitialise(const std::shared_ptr<const FrameFeatures>& frame, FrameLog* log,
                               const Rigid3d* prior) {
  log->state = TrackingState::kNotInitialized;
  const int64_t index = log->index;
  auto set_reference = [&](const std::string& why) {
    reference_prior_ = prior ? std::optional<Rigid3d>(*prior) : std::nullopt;
    reference_ = frame;
    reference_index_ = index;
    reference_t_ = log->timestamp_ns;
    reference_name_ = log->name;
    log->note = why;
  };
  if (!reference_ || reference_->size() < 100) {
    if (frame->size() >= 100) {
      set_reference("reference frame");
    } else {
      log->note = "too few features";
      ++init_failures_["too few features"];
    }
    return;
  }
  const auto dm = MatchInWindow(*reference_, *frame, options_.init_search_radius_px,
                                options_.init_match_max_distance, options_.init_match_ratio);
  if (static_cast<double>(dm.size()) <
      options_.init_reference_min_share * static_cast<double>(reference_->size())) {
    ++init_failures_["too few matches"];
    set_reference("too few matches: new reference frame");
    return;
  }
  std::vector<std::pair<int, int>> pairs;
  pairs.reserve(dm.size());
  for (const auto& m : dm) pairs.emplace_back(m.query, m.train);
  TwoViewOptions tvo = options_.two_view;
  tvo.seed = options_.seed + static_cast<uint64_t>(index);
  if (prior && reference_prior_) tvo.motion_prior = *prior * reference_prior_->Inverse();
  const TwoViewResult r = InitializeTwoView(*reference_, *frame, pairs, tvo);
  if (!r.success) {
    ++init_failures_[r.failure];
    last_init_failure_ = r.failure;
    char buf[160];
    std::snprintf(buf, sizeof(buf), "%s (median parallax %.3f deg, %d inliers, R_H %.2f)",
                  r.failure.c_str(), r.median_parallax_deg, r.num_inliers, r.homography_ratio);
    log->note = buf;
    return;
  }
  // Scale: |t| = baseline (metric) or median depth 1 (arbitrary).
  std::vector<double> depths;
  for (const auto& X : r.points) depths.push_back(X.z());
  const double scale = options_.init_baseline_m > 0 ? options_.init_baseline_m : 1.0 / Median(depths);
  Rigid3d cam2_from_cam1 = r.cam2_from_cam1;
  cam2_from_cam1.translation *= scale;

  auto make_keyframe = [&](const FrameFeatures& f, const Rigid3d& pose, timestamp_t t,
                           const std::string& name) {
    Keyframe kf;
    kf.id = map_.NextKeyframeId();
    kf.camera_id = camera_.id;
    kf.cam_from_world = pose;
    kf.timestamp_ns = t;
    kf.name = name;
    kf.features.resize(f.size());
    for (size_t i = 0; i < f.size(); ++i) {
      kf.features[i].xy = f.pixels[i];
      kf.features[i].level = f.levels[i];
      kf.features[i].scale = f.keypoints[i].size;
      kf.features[i].orientation = static_cast<float>(f.keypoints[i].angle * kDeg);
    }
    const keyframe_t id = kf.id;
    map_.AddKeyframe(std::move(kf));
    return id;
  };
  const keyframe_t k0 = make_keyframe(*reference_, Rigid3d(), reference_t_, reference_name_);
  keyframe_data_[k0].features = reference_;
  const keyframe_t k1 = make_keyframe(*frame, cam2_from_cam1, log->timestamp_ns, log->name);
  keyframe_data_[k1].features = frame;
  for (size_t k = 0; k < r.points.size(); ++k) {
    const auto [a, b] = pairs[r.point_match[k]];
    CreatePoint(scale * r.points[k], k0, a, k1, b);
  }
  // Initial two-view BA (first keyframe fixed), then outlier removal.
  {
    BundleProblem bp;
    bp.focal = focal_;
    bp.cams_from_world = {map_.keyframe(k0).cam_from_world, map_.keyframe(k1).cam_from_world};
    bp.camera_fixed = {1, 0};
    std::vector<point3D_t> pids;
    for (const auto& [pid, p] : map_.points()) {
      const int pi = static_cast<int>(bp.points.size());
      bp.points.push_back(p.xyz);
      pids.push_back(pid);
      for (const auto& te : p.track) {
        const auto& f = *keyframe_data_[te.keyframe_id].features;
        bp.observations.push_back({te.keyframe_id == k0 ? 0 : 1, pi, f.normalized[te.feature_idx],
                                   f.level_sigma[f.levels[te.feature_idx]]});
      }
    }
    BundleOptions bo = options_.bundle;
    bo.max_iterations = std::max(bo.max_iterations, 20);
    const BundleSummary bs = SolveBundle(&bp, bo);
    if (bs.usable) {
      // Restore the scale convention (BA may drift the free gauge slightly).
      double s = 1.0;
      if (options_.init_baseline_m > 0) {
        s = options_.init_baseline_m / bp.cams_from_world[1].CentreOfCamFromWorld().norm();
      }
      map_.keyframe(k1).cam_from_world = bp.cams_from_world[1];
      map_.keyframe(k1).cam_from_world.translation *= s;
      for (size_t i = 0; i < pids.size(); ++i) map_.point(pids[i]).xyz = s * bp.points[i];
    }
    std::vector<point3D_t> to_delete;
    for (auto& [pid, p] : map_.points()) {
      std::vector<TrackElement> bad;
      for (const auto& te : p.track) {
        const auto& f = *keyframe_data_[te.keyframe_id].features;
        if (ReprojectionChi2(map_.keyframe(te.keyframe_id).cam_from_world, p.xyz,
                             f.normalized[te.feature_idx], f.level_sigma[f.levels[te.feature_idx]],
                             focal_) > kChi2Mono) {
          bad.push_back(te);
        }
      }
      if (!bad.empty()) to_delete.push_back(pid);
    }
    for (point3D_t pid : to_delete) {
      map_.DeletePoint(pid);
      point_data_.erase(pid);
    }
  }
  if (static_cast<int>(map_.points().size()) < options_.init_min_points) {
    ++init_failures_["too few points after the initial BA"];
    log->note = "too few points after the initial BA";
    const Camera cam = camera_;
    const MapMetadata meta = map_.metadata();
    map_ = Map();
    map_.AddCamera(cam);
    map_.metadata() = meta;
    keyframe_data_.clear();
    point_data_.clear();
    return;
  }
  // Tracking starts from the second keyframe.
  state_ = TrackingState::kGood;
  last_pose_ = map_.keyframe(k1).cam_from_world;
  velocity_.reset();
  last_frame_ = frame;
  last_matches_.assign(frame->size(), kInvalidPoint3DId);
  const auto& kf1 = map_.keyframe(k1);
  std::vector<double> d;
  for (size_t i = 0; i < kf1.features.size(); ++i) {
    if (kf1.features[i].IsMapped()) {
      last_matches_[i] = kf1.features[i].point3D_id;
      d.push_back((kf1.cam_from_world * map_.point(last_matches_[i]).xyz).z());
    }
  }
  last_median_depth_ = Median(d);
  last_keyframe_ = k1;
  last_keyframe_tracked_ = static_cast<int>(map_.points().size());
  frames_since_keyframe_ = 0;
  summary_.initialised = true;
  summary_.init_frame = index;
  summary_.init_reference_frame = reference_index_;
  summary_.init_median_parallax_deg = r.median_parallax_deg;
  summary_.init_homography = r.used_homography;
  log->state = TrackingState::kGood;
  log->has_pose = true;
  log->cam_from_world = last_pose_;
  log->tracked = static_cast<int>(map_.points().size());
  log->keyframe = true;
  log->initialised_here = true;
  char buf[160];
  std::snprintf(buf, sizeof(buf), "initialised from frames %lld and %lld (%s, parallax %.2f deg)",
                static_cast<long long>(reference_index_), static_cast<long long>(index),
                r.used_homography ? "homography" : "essential", r.median_parallax_deg);
  log->note = buf;
  LOG(INFO) << log->note << ", " << map_.points().size() << " points";
  reference_.reset();
}

point3D_t SlamSystem::CreatePoint(const Eigen::Vector3d& xyz, keyframe_t kf_a, int feat_a,
                                  keyframe_t kf_b, int feat_b) {
  const auto& fb = *keyframe_data_.at(kf_b).features;
  Point3D p;
  p.xyz = xyz;
  const uint8_t g = fb.intensity[feat_b];
  p.color = Eigen::Matrix<uint8_t, 3, 1>(g, g, g);
  const point3D_t id = map_.AddPoint(std::move(p));
  map_.AddObservation(id, {kf_a, static_cast<feature_t>(feat_a)});
  map_.AddObservation(id, {kf_b, static_cast<feature_t>(feat_b)});
  PointData pd;
  pd.descriptor = fb.descriptors.row(feat_b).clone();
  pd.ref_distance = (xyz - map_.keyframe(kf_b).Centre()).norm();
  pd.ref_level = fb.levels[feat_b];
  point_data_[id] = std::move(pd);
  return id;
}

// ---------------------------------------------------------------------------
int SlamSystem::SearchLastFrame(const FrameFeatures& frame, const Rigid3d& predicted,
                                double radius, std::vector<point3D_t>* matches) const {
  int n = 0;
  const FrameFeatures& last = *last_frame_;
  const int max_level = static_cast<int>(frame.level_sigma.size()) - 1;
  for (size_t j = 0; j < last.size(); ++j) {
    const point3D_t pid = last_matches_[j];
    if (pid == kInvalidPoint3DId || !map_.HasPoint(pid)) continue;
    const Eigen::Vector3d p = predicted * map_.point(pid).xyz;
    if (p.z() <= 0) continue;
    const Eigen::Vector2d uv = frame.ToPixel(p.hnormalized());
    const int lvl = last.levels[j];
    const auto cands = frame.InWindow(uv, radius * frame.level_sigma[lvl], std::max(0, lvl - 1),
                                      std::min(max_level, lvl + 1));
    int best = options_.match_max_distance + 1, best_c = -1;
    for (int c : cands) {
      if ((*matches)[c] != kInvalidPoint3DId) continue;
      const int d = DescriptorDistance(last.descriptors, static_cast<int>(j), frame.descriptors, c);
      if (d < best) {
        best = d;
        best_c = c;
      }
    }
    if (best_c >= 0) {
      (*matches)[best_c] = pid;
      ++n;
    }
  }
  return n;
}

std::vector<keyframe_t> SlamSystem::LocalKeyframes(const std::vector<point3D_t>& matches) const {
  std::map<keyframe_t, int> count;
  for (point3D_t pid : matches) {
    if (pid == kInvalidPoint3DId || !map_.HasPoint(pid)) continue;
    for (const auto& te : map_.point(pid).track) ++count[te.keyframe_id];
  }
  std::vector<std::pair<int, keyframe_t>> ranked;
  for (const auto& [kf, n] : count) ranked.emplace_back(-n, kf);
  std::sort(ranked.begin(), ranked.end());
  std::vector<keyframe_t> out;
  const size_t want = static_cast<size_t>(options_.local_keyframes);
  for (const auto& [n, kf] : ranked) {
    if (out.size() >= want) break;
    out.push_back(kf);
  }
  for (auto it = map_.keyframes().rbegin(); it != map_.keyframes().rend() && out.size() < want; ++it) {
    if (std::find(out.begin(), out.end(), it->first) == out.end()) out.push_back(it->first);
  }
  return out;
}

int SlamSystem::SearchLocalMap(const FrameFeatures& frame, const Rigid3d& pose,
                               std::vector<point3D_t>* matches,
                               std::vector<point3D_t>* visible) const {
  std::unordered_set<point3D_t> matched(matches->begin(), matches->end());
  std::unordered_set<point3D_t> seen;
  const Eigen::Vector3d centre = pose.CentreOfCamFromWorld();
  const double log_scale = std::log(options_.orb.scale_factor);
  const int max_level = static_cast<int>(frame.level_sigma.size()) - 1;
  int attempted = 0;
  for (keyframe_t kf : LocalKeyframes(*matches)) {
    for (const auto& feat : map_.keyframe(kf).features) {
      const point3D_t pid = feat.point3D_id;
      if (pid == kInvalidPoint3DId || !seen.insert(pid).second) continue;
      const Eigen::Vector3d& X = map_.point(pid).xyz;
      const Eigen::Vector3d p = pose * X;
      if (p.z() <= 0) continue;
      const Eigen::Vector2d uv = frame.ToPixel(p.hnormalized());
      if (uv.x() < 0 || uv.y() < 0 || uv.x() >= frame.width || uv.y() >= frame.height) continue;
      const auto it = point_data_.find(pid);
      if (it == point_data_.end()) continue;
      const PointData& pd = it->second;
      const double dist = (X - centre).norm();
      const int level = std::clamp(
          pd.ref_level + static_cast<int>(std::lround(std::log(pd.ref_distance / dist) / log_scale)),
          0, max_level);
      ++attempted;
      visible->push_back(pid);
      if (matched.count(pid)) continue;
      const auto cands = frame.InWindow(uv, options_.local_radius_px * frame.level_sigma[level],
                                        std::max(0, level - 1), std::min(max_level, level + 1));
      int best = 1 << 20, second = 1 << 20, best_c = -1;
      for (int c : cands) {
        if ((*matches)[c] != kInvalidPoint3DId) continue;
        const int d = DescriptorDistance(pd.descriptor, 0, frame.descriptors, c);
        if (d < best) {
          second = best;
          best = d;
          best_c = c;
        } else if (d < second) {
          second = d;
        }
      }
      if (best_c >= 0 && best <= options_.match_max_distance &&
          best < options_.match_ratio * second) {
        (*matches)[best_c] = pid;
      }
    }
  }
  return attempted;
}

int SlamSystem::RefineAgainst(const FrameFeatures& frame, Rigid3d* pose,
                              std::vector<point3D_t>* matches,
                              const MotionOnlyPosePrior* prior, FrameLog* log) const {
  std::vector<PoseObservation> obs;
  std::vector<int> idx;
  for (size_t i = 0; i < matches->size(); ++i) {
    const point3D_t pid = (*matches)[i];
    if (pid == kInvalidPoint3DId) continue;
    if (!map_.HasPoint(pid)) {
      (*matches)[i] = kInvalidPoint3DId;
      continue;
    }
    obs.push_back({map_.point(pid).xyz, frame.normalized[i], frame.level_sigma[frame.levels[i]]});
    idx.push_back(static_cast<int>(i));
  }
  if (obs.size() < 6) return 0;
  const PoseRefineResult r =
      RefinePose(*pose, obs, focal_, options_.pose,
                 prior ? std::optional<MotionOnlyPosePrior>(*prior) : std::nullopt);
  *pose = r.cam_from_world;
  if (log) {
    log->has_covariance = r.has_covariance;
    log->pose_covariance = r.covariance;
    log->variance_factor = r.variance_factor;
  }
  for (size_t k = 0; k < idx.size(); ++k) {
    if (!r.inlier[k]) (*matches)[idx[k]] = kInvalidPoint3DId;
  }
  return r.num_inliers;
}

bool SlamSystem::Track(const FrameFeatures& frame, FrameLog* log,
                       const MotionOnlyPosePrior* prior) {
  const Rigid3d predicted =
      prior ? prior->cam_from_world : (velocity_ ? *velocity_ * last_pose_ : last_pose_);
  std::vector<point3D_t> matches(frame.size(), kInvalidPoint3DId);
  int n = SearchLastFrame(frame, predicted, options_.search_radius_px, &matches);
  if (n < 2 * options_.min_tracked) {
    std::fill(matches.begin(), matches.end(), kInvalidPoint3DId);
    n = SearchLastFrame(frame, predicted, 2 * options_.search_radius_px, &matches);
  }
  if (n < options_.min_tracked / 2) return false;
  Rigid3d pose = predicted;
  if (RefineAgainst(frame, &pose, &matches, prior) < options_.min_tracked / 2) return false;
  return FinishTracking(frame, pose, std::move(matches), log, prior);
}

bool SlamSystem::FinishTracking(const FrameFeatures& frame, Rigid3d pose,
                                std::vector<point3D_t> matches, FrameLog* log,
                                const MotionOnlyPosePrior* prior) {
  std::vector<point3D_t> visible;
  const int attempted = SearchLocalMap(frame, pose, &matches, &visible);
  const int found = RefineAgainst(frame, &pose, &matches, prior, log);
  for (point3D_t pid : visible) ++point_data_[pid].visible;
  std::vector<double> depths;
  for (point3D_t pid : matches) {
    if (pid == kInvalidPoint3DId) continue;
    ++point_data_[pid].found;
    depths.push_back((pose * map_.point(pid).xyz).z());
  }
  log->attempted = attempted;
  log->tracked = found;
  const double q = attempted > 0 ? static_cast<double>(found) / attempted : 0.0;
  TrackingState st = TrackingState::kLost;
  if (found >= options_.min_tracked) {
    if (q >= options_.good_ratio) {
      st = TrackingState::kGood;
    } else if (q >= options_.lost_ratio) {
      st = TrackingState::kPoor;
    }
  }
  if (st == TrackingState::kLost) return false;
  velocity_ = pose * last_pose_.Inverse();
  last_pose_ = pose;
  last_matches_ = std::move(matches);
  last_median_depth_ = Median(depths);
  state_ = st;
  log->state = st;
  log->has_pose = true;
  log->cam_from_world = pose;
  return true;
}

bool SlamSystem::Relocalise(const FrameFeatures& frame, FrameLog* log) {
  if (map_.keyframes().empty() || frame.size() < 10) return false;
  // Candidate keyframes: the most recent half, and evenly spread older ones.
  std::vector<keyframe_t> ids;
  for (const auto& [id, kf] : map_.keyframes()) ids.push_back(id);
  std::vector<keyframe_t> cands;
  const size_t max_k = static_cast<size_t>(options_.reloc_max_keyframes);
  if (ids.size() <= max_k) {
    cands = ids;
  } else {
    const size_t recent = max_k / 2;
    const size_t older = ids.size() - recent;
    for (size_t i = 0; i < max_k - recent; ++i) cands.push_back(ids[i * older / (max_k - recent)]);
    for (size_t i = older; i < ids.size(); ++i) cands.push_back(ids[i]);
  }
  struct Candidate {
    keyframe_t id;
    std::vector<DescriptorMatch> matches;
    std::vector<point3D_t> pids;
  };
  std::vector<Candidate> ranked;
  for (keyframe_t id : cands) {
    const auto& kf = map_.keyframe(id);
    const auto& kd = keyframe_data_.at(id);
    cv::Mat desc;
    Candidate c{id, {}, {}};
    for (size_t i = 0; i < kf.features.size(); ++i) {
      if (!kf.features[i].IsMapped()) continue;
      desc.push_back(kd.features->descriptors.row(static_cast<int>(i)));
      c.pids.push_back(kf.features[i].point3D_id);
    }
    if (desc.rows < options_.reloc_min_matches) continue;
    c.matches = MatchDescriptors(frame.descriptors, desc, options_.match_max_distance, 0.8);
    if (static_cast<int>(c.matches.size()) >= options_.reloc_min_matches) ranked.push_back(std::move(c));
  }
  std::sort(ranked.begin(), ranked.end(), [](const Candidate& a, const Candidate& b) {
    return a.matches.size() > b.matches.size() || (a.matches.size() == b.matches.size() && a.id < b.id);
  });
  const cv::Mat K = (cv::Mat_<double>(3, 3) << frame.fx, 0, frame.cx, 0, frame.fy, frame.cy, 0, 0, 1);
  for (size_t k = 0; k < std::min<size_t>(3, ranked.size()); ++k) {
    const Candidate& c = ranked[k];
    std::vector<cv::Point3d> obj;
    std::vector<cv::Point2d> img;
    for (const auto& m : c.matches) {
      const Eigen::Vector3d& X = map_.point(c.pids[m.train]).xyz;
      obj.emplace_back(X.x(), X.y(), X.z());
      img.emplace_back(frame.undistorted[m.query].x(), frame.undistorted[m.query].y());
    }
    cv::Mat rvec, tvec;
    std::vector<int> inliers;
    cv::theRNG().state = options_.seed + static_cast<uint64_t>(log->index);
    const bool ok = cv::solvePnPRansac(obj, img, K, cv::noArray(), rvec, tvec, false, 300,
                                       static_cast<float>(options_.reloc_ransac_px), 0.99, inliers,
                                       cv::SOLVEPNP_EPNP);
    if (!ok || static_cast<int>(inliers.size()) < options_.reloc_min_matches / 2) continue;
    cv::Mat R;
    cv::Rodrigues(rvec, R);
    Eigen::Matrix3d r;
    Eigen::Vector3d t;
    cv::cv2eigen(R, r);
    cv::cv2eigen(tvec, t);
    Rigid3d pose(Eigen::Quaterniond(r).normalized(), t);
    std::vector<point3D_t> matches(frame.size(), kInvalidPoint3DId);
    for (int i : inliers) matches[c.matches[i].query] = c.pids[c.matches[i].train];
    if (RefineAgainst(frame, &pose, &matches) < options_.reloc_min_matches / 2) continue;
    FrameLog trial = *log;
    if (!FinishTracking(frame, pose, matches, &trial) || trial.tracked < options_.reloc_min_inliers) {
      continue;
    }
    *log = trial;
    log->relocalised = true;
    velocity_.reset();
    ++summary_.relocalisations;
    LOG(INFO) << "frame " << log->index << ": relocalised against keyframe " << c.id << " ("
              << log->tracked << " points)";
    return true;
  }
  return false;
}

bool SlamSystem::NeedKeyframe(const Rigid3d& pose, int tracked) const {
  if (state_ == TrackingState::kLost) return false;
  if (frames_since_keyframe_ < options_.min_frames_between_keyframes) return false;
  // Weak tracking (poor) is the strongest reason for new points.
  if (tracked < options_.keyframe_tracked_ratio * last_keyframe_tracked_) return true;
  if (state_ != TrackingState::kGood) return false;
  if (frames_since_keyframe_ >= options_.max_frames_between_keyframes) return true;
  const Eigen::Vector3d c = pose.CentreOfCamFromWorld();
  double nearest = std::numeric_limits<double>::infinity();
  for (const auto& [id, kf] : map_.keyframes()) nearest = std::min(nearest, (kf.Centre() - c).norm());
  return nearest > options_.keyframe_distance_ratio * last_median_depth_;
}

keyframe_t SlamSystem::InsertKeyframe(const std::shared_ptr<const FrameFeatures>& frame,
                                      const Rigid3d& pose, const std::vector<point3D_t>& matches,
                                      timestamp_t t, const std::string& name) {
  Keyframe kf;
  kf.id = map_.NextKeyframeId();
  kf.camera_id = camera_.id;
  kf.cam_from_world = pose;
  kf.timestamp_ns = t;
  kf.name = name;
  kf.features.resize(frame->size());
  for (size_t i = 0; i < frame->size(); ++i) {
    kf.features[i].xy = frame->pixels[i];
    kf.features[i].level = frame->levels[i];
    kf.features[i].scale = frame->keypoints[i].size;
    kf.features[i].orientation = static_cast<float>(frame->keypoints[i].angle * kDeg);
  }
  const keyframe_t id = kf.id;
  map_.AddKeyframe(std::move(kf));
  keyframe_data_[id].features = frame;
  keyframe_data_[id].odometry = frame_odometry_;
  frame_odometry_.reset();
  int tracked = 0;
  for (size_t i = 0; i < matches.size(); ++i) {
    const point3D_t pid = matches[i];
    if (pid == kInvalidPoint3DId || !map_.HasPoint(pid)) continue;
    map_.AddObservation(pid, {id, static_cast<feature_t>(i)});
    point_data_[pid].descriptor = frame->descriptors.row(static_cast<int>(i)).clone();
    ++tracked;
  }
  last_keyframe_ = id;
  last_keyframe_tracked_ = tracked;
  frames_since_keyframe_ = 0;
  return id;
}

// ---------------------------------------------------------------------------
void SlamSystem::MappingLoop() {
  std::unique_lock<std::mutex> lock(queue_mutex_);
  while (true) {
    mapper_cv_.wait(lock, [this] { return mapper_stop_ || !mapper_queue_.empty(); });
    if (mapper_queue_.empty()) {
      if (mapper_stop_) return;
      continue;
    }
    const keyframe_t id = mapper_queue_.front();
    mapper_queue_.pop_front();
    mapper_busy_ = true;
    lock.unlock();
    try {
      MapKeyframe(id);
    } catch (const std::exception& e) {
      LOG(ERROR) << "mapping keyframe " << id << " failed: " << e.what();
    }
    lock.lock();
    mapper_busy_ = false;
    mapper_idle_cv_.notify_all();
  }
}

void SlamSystem::MapKeyframe(keyframe_t id) {
  TriangulateNewPoints(id);
  bool more_waiting = false;
  if (options_.mapping_thread) {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    more_waiting = !mapper_queue_.empty();
  }
  // When keyframes queue up, skip this BA: the next keyframe's covers it.
  if (!more_waiting) LocalBundle(id);
  MaybeSnapshot(id);
}

int SlamSystem::TriangulateNewPoints(keyframe_t id) {
  struct View {
    keyframe_t id;
    Rigid3d pose;
    std::shared_ptr<const FrameFeatures> f;
    std::vector<char> unmapped;
  };
  View cur;
  std::vector<View> nbs;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!map_.HasKeyframe(id)) return 0;
    auto fill = [&](keyframe_t k) {
      const auto& kf = map_.keyframe(k);
      View v{k, kf.cam_from_world, keyframe_data_.at(k).features, {}};
      v.unmapped.resize(kf.features.size());
      for (size_t i = 0; i < kf.features.size(); ++i) v.unmapped[i] = !kf.features[i].IsMapped();
      return v;
    };
    cur = fill(id);
    std::map<keyframe_t, int> shared;
    for (const auto& feat : map_.keyframe(id).features) {
      if (!feat.IsMapped()) continue;
      for (const auto& te : map_.point(feat.point3D_id).track) {
        if (te.keyframe_id != id) ++shared[te.keyframe_id];
      }
    }
    std::vector<std::pair<int, keyframe_t>> ranked;
    for (const auto& [k, n] : shared) ranked.emplace_back(-n, k);
    std::sort(ranked.begin(), ranked.end());
    std::vector<keyframe_t> chosen;
    for (const auto& [n, k] : ranked) {
      if (static_cast<int>(chosen.size()) >= options_.triangulation_neighbours) break;
      chosen.push_back(k);
    }
    for (auto it = map_.keyframes().rbegin();
         it != map_.keyframes().rend() && static_cast<int>(chosen.size()) < options_.triangulation_neighbours;
         ++it) {
      if (it->first != id && std::find(chosen.begin(), chosen.end(), it->first) == chosen.end()) {
        chosen.push_back(it->first);
      }
    }
    for (keyframe_t k : chosen) nbs.push_back(fill(k));
  }
  struct NewPoint {
    Eigen::Vector3d xyz;
    int a;
    keyframe_t nb;
    int b;
  };
  std::vector<NewPoint> created;
  const double min_cos = std::cos(options_.min_triangulation_angle_deg * kDeg);
  const Eigen::Vector3d c_cur = cur.pose.CentreOfCamFromWorld();
  for (View& nb : nbs) {
    const Eigen::Vector3d c_nb = nb.pose.CentreOfCamFromWorld();
    if ((c_nb - c_cur).norm() < 1e-9) continue;
    // x_nb^T E x_cur = 0 with nb_from_cur = [R | t], E = [t]x R.
    const Rigid3d nb_from_cur = nb.pose * cur.pose.Inverse();
    Eigen::Matrix3d tx;
    const Eigen::Vector3d& t = nb_from_cur.translation;
    tx << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
    const Eigen::Matrix3d E = tx * nb_from_cur.rotation.toRotationMatrix();
    std::vector<int> nb_free;
    for (size_t b = 0; b < nb.unmapped.size(); ++b) if (nb.unmapped[b]) nb_free.push_back(static_cast<int>(b));
    std::vector<std::pair<int, int>> cand;  // (a, b)
    std::vector<int> best_dist_for_b(nb.f->size(), 1 << 20), owner_b(nb.f->size(), -1);
    for (size_t a = 0; a < cur.unmapped.size(); ++a) {
      if (!cur.unmapped[a]) continue;
      const Eigen::Vector3d l = E * cur.f->normalized[a].homogeneous();
      const double ln = l.head<2>().norm();
      if (ln < 1e-12) continue;
      int best = 1 << 20, second = 1 << 20, best_b = -1;
      for (int b : nb_free) {
        const double d = focal_ * std::abs(nb.f->normalized[b].homogeneous().dot(l)) / ln;
        const double sig = nb.f->level_sigma[nb.f->levels[b]];
        if (d * d > kChi2Line * sig * sig) continue;
        if (std::abs(int(nb.f->levels[b]) - int(cur.f->levels[a])) > 2) continue;
        const int dd = DescriptorDistance(cur.f->descriptors, static_cast<int>(a), nb.f->descriptors, b);
        if (dd < best) {
          second = best;
          best = dd;
          best_b = b;
        } else if (dd < second) {
          second = dd;
        }
      }
      if (best_b < 0 || best > options_.triangulation_max_distance ||
          !(best < options_.triangulation_ratio * second)) {
        continue;
      }
      if (best < best_dist_for_b[best_b]) {
        best_dist_for_b[best_b] = best;
        owner_b[best_b] = static_cast<int>(a);
      }
    }
    for (size_t b = 0; b < owner_b.size(); ++b) {
      if (owner_b[b] >= 0) cand.emplace_back(owner_b[b], static_cast<int>(b));
    }
    for (const auto& [a, b] : cand) {
      const auto X = TriangulatePoint({cur.pose, nb.pose}, {cur.f->normalized[a], nb.f->normalized[b]});
      if (!X) continue;
      const Eigen::Vector3d r1 = (*X - c_cur).normalized(), r2 = (*X - c_nb).normalized();
      if (r1.dot(r2) > min_cos) continue;
      if (ReprojectionChi2(cur.pose, *X, cur.f->normalized[a], cur.f->level_sigma[cur.f->levels[a]],
                           focal_) > kChi2Mono ||
          ReprojectionChi2(nb.pose, *X, nb.f->normalized[b], nb.f->level_sigma[nb.f->levels[b]],
                           focal_) > kChi2Mono) {
        continue;
      }
      created.push_back({*X, a, nb.id, b});
      cur.unmapped[a] = 0;
      nb.unmapped[b] = 0;
    }
  }
  int added = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& np : created) {
      if (!map_.HasKeyframe(id) || !map_.HasKeyframe(np.nb)) continue;
      if (map_.keyframe(id).features[np.a].IsMapped() || map_.keyframe(np.nb).features[np.b].IsMapped()) {
        continue;
      }
      CreatePoint(np.xyz, np.nb, np.b, id, np.a);
      ++added;
    }
    summary_.points_triangulated += added;
  }
  return added;
}

void SlamSystem::LocalBundle(keyframe_t id) {
  BundleProblem bp;
  bp.focal = focal_;
  std::vector<keyframe_t> cam_ids;
  std::vector<point3D_t> pids;
  std::vector<TrackElement> obs_elements;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!map_.HasKeyframe(id)) return;
    std::vector<keyframe_t> window;
    for (auto it = map_.keyframes().rbegin();
         it != map_.keyframes().rend() && static_cast<int>(window.size()) < options_.ba_window; ++it) {
      window.push_back(it->first);
    }
    const keyframe_t first = map_.keyframes().begin()->first;
    std::map<keyframe_t, int> cam_index;
    auto add_cam = [&](keyframe_t k, bool fixed) {
      auto it = cam_index.find(k);
      if (it != cam_index.end()) return it->second;
      const int i = static_cast<int>(bp.cams_from_world.size());
      cam_index[k] = i;
      bp.cams_from_world.push_back(map_.keyframe(k).cam_from_world);
      bp.camera_fixed.push_back(fixed ? 1 : 0);
      cam_ids.push_back(k);
      return i;
    };
    for (keyframe_t k : window) add_cam(k, k == first);
    // FrameOdometry priors on the window and the keyframe before it.
    {
      std::vector<std::pair<keyframe_t, const FrameOdometry*>> chain;
      auto before = map_.keyframes().find(window.back());  // the oldest of the window
      if (before != map_.keyframes().begin()) chain.emplace_back(std::prev(before)->first, nullptr);
      for (auto it = window.rbegin(); it != window.rend(); ++it) chain.emplace_back(*it, nullptr);
      for (auto& [k, o] : chain) {
        const auto it = keyframe_data_.find(k);
        if (it != keyframe_data_.end() && it->second.odometry) o = &*it->second.odometry;
      }
      for (const CentrePrior& c : OdometryCentrePriors(chain)) {
        BundleCentrePrior p;
        p.camera = add_cam(c.keyframe, true);  // a window keyframe is in already
        if (c.relative_to != kInvalidKeyframeId) p.relative_to = add_cam(c.relative_to, true);
        p.value = c.value;
        p.sqrt_information = c.sqrt_information;
        bp.centre_priors.push_back(p);
      }
    }
    std::unordered_set<point3D_t> seen;
    for (keyframe_t k : window) {
      for (const auto& feat : map_.keyframe(k).features) {
        if (!feat.IsMapped() || !seen.insert(feat.point3D_id).second) continue;
        const auto& p = map_.point(feat.point3D_id);
        const int pi = static_cast<int>(bp.points.size());
        bp.points.push_back(p.xyz);
        pids.push_back(p.id);
        for (const auto& te : p.track) {
          const int ci = add_cam(te.keyframe_id, true);
          const auto& f = *keyframe_data_.at(te.keyframe_id).features;
          bp.observations.push_back({ci, pi, f.normalized[te.feature_idx],
                                     f.level_sigma[f.levels[te.feature_idx]]});
          obs_elements.push_back(te);
        }
      }
    }
  }
  if (bp.observations.empty()) return;
  const double cpu_start = ThreadCpuMs();
  const BundleSummary bs = SolveBundle(&bp, options_.bundle);
  const double cpu_ms = ThreadCpuMs() - cpu_start;
  std::lock_guard<std::mutex> lock(mutex_);
  ++summary_.ba_runs;
  summary_.ba_centre_priors += bs.centre_priors;
  ba_ms_total_ += 1e3 * bs.seconds;
  ba_cpu_ms_total_ += cpu_ms;
  if (!bs.usable) return;
  for (size_t i = 0; i < cam_ids.size(); ++i) {
    if (!bp.camera_fixed[i] && map_.HasKeyframe(cam_ids[i])) {
      map_.keyframe(cam_ids[i]).cam_from_world = bp.cams_from_world[i];
    }
  }
  for (size_t i = 0; i < pids.size(); ++i) {
    if (map_.HasPoint(pids[i])) map_.point(pids[i]).xyz = bp.points[i];
  }
  // Outlier observations, then short tracks and rarely found points.
  for (size_t k = 0; k < obs_elements.size(); ++k) {
    const auto& te = obs_elements[k];
    const auto& ob = bp.observations[k];
    const point3D_t pid = pids[ob.point];
    if (!map_.HasPoint(pid) || !map_.HasKeyframe(te.keyframe_id)) continue;
    if (map_.keyframe(te.keyframe_id).features[te.feature_idx].point3D_id != pid) continue;
    if (ReprojectionChi2(map_.keyframe(te.keyframe_id).cam_from_world, map_.point(pid).xyz,
                         ob.normalized, ob.sigma_px, focal_) > kChi2Mono) {
      map_.DeleteObservation(te);
    }
  }
  for (point3D_t pid : pids) {
    if (!map_.HasPoint(pid)) continue;
    const auto& pd = point_data_[pid];
    const bool rarely_found = pd.visible >= options_.cull_min_visible &&
                              pd.found < options_.cull_min_found_ratio * pd.visible;
    if (map_.point(pid).track.size() < 2 || rarely_found) {
      map_.DeletePoint(pid);
      point_data_.erase(pid);
      ++summary_.points_culled;
    }
  }
}

void SlamSystem::MaybeSnapshot(keyframe_t id) {
  if (!snapshots_ || options_.snapshot_every <= 0) return;
  // Keyframe ids count from 1 (Map::NextKeyframeId), so id = ordinal.
  if (id % static_cast<keyframe_t>(options_.snapshot_every) != 0) return;
  Map copy;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    copy = map_;
  }
  copy.UpdateReprojectionErrors();
  // Created with the first snapshot: a run that never initialises leaves none.
  std::error_code ec;
  std::filesystem::create_directories(options_.snapshot_dir, ec);
  char name[64];
  std::snprintf(name, sizeof(name), "kf_%06u.amap", static_cast<unsigned>(id));
  snapshots_->Submit((std::filesystem::path(options_.snapshot_dir) / name).string(), std::move(copy));
}

}  // namespace amloc::slam
