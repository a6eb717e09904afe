#include "amloc/online/feature_slam.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "amloc/ba/bundle_adjustment.h"
#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/geometry/triangulation.h"

namespace amloc::online {
namespace {

constexpr double kDeg = M_PI / 180.0;

}  // namespace

std::string FeatureSlamOptions::Check() const {
  if (!(sigma_px > 0)) return "sigma_px must be > 0";
  if (!(good_ratio >= lost_ratio && lost_ratio >= 0 && good_ratio <= 1))
    return "need 0 <= lost_ratio <= good_ratio <= 1";
  if (min_tracked < 3) return "min_tracked must be >= 3";
  if (init_min_points < 3) return "init_min_points must be >= 3";
  if (min_frames_between_keyframes < 1) return "min_frames_between_keyframes must be >= 1";
  if (max_frames_between_keyframes < min_frames_between_keyframes)
    return "max_frames_between_keyframes must be >= min_frames_between_keyframes";
  if (!(max_reprojection_px > 0)) return "max_reprojection_px must be > 0";
  if (motion_prior && !(prior_sigma_tilt_deg > 0 && prior_sigma_yaw_deg > 0 &&
                        prior_sigma_position_m > 0))
    return "prior sigmas must be > 0";
  if (ba_window < 2) return "ba_window must be >= 2";
  if (reloc_min_matches < 4 || reloc_min_inliers < 3) return "relocalisation minima too small";
  if (!(reloc_max_rotation_deg >= 0 && reloc_max_rotation_deg < 180))
    return "reloc_max_rotation_deg must be in [0, 180) (0: off)";
  if (reloc_gate_frames < 2) return "reloc_gate_frames must be >= 2";
  return pose.Check();
}

FeatureSlam::FeatureSlam(const Camera& camera, const FeatureSlamOptions& options)
    : camera_(camera), options_(options) {
  const std::string problem = options_.Check();
  if (!problem.empty()) throw InputError("feature slam options", "", "", problem);
  camera_.id = 1;
  focal_ = 0.5 * (camera_.FocalX() + camera_.FocalY());
  map_.AddCamera(camera_);
  map_.metadata().up = Eigen::Vector3d::UnitZ();
  map_.metadata().metric_scale = true;
  map_.metadata().source = "online feature slam";
}

keyframe_t FeatureSlam::AddKeyframe(const LinkFrame& frame, const Rigid3d& cam_from_world,
                                    const std::vector<char>& inlier_mapped) {
  Keyframe kf;
  kf.id = map_.NextKeyframeId();
  if (kf.id == 0) kf.id = 1;
  kf.camera_id = camera_.id;
  kf.cam_from_world = cam_from_world;
  kf.timestamp_ns = static_cast<timestamp_t>(std::llround(frame.capture_time * 1e9));
  kf.name = "frame_" + std::to_string(frame.index);
  std::vector<point3D_t> landmarks;
  for (const auto& f : frame.features) {
    Feature feature;
    feature.xy = f.xy;
    feature.level = f.level;
    kf.features.push_back(feature);
    landmarks.push_back(f.landmark_id);
  }
  const keyframe_t id = kf.id;
  map_.AddKeyframe(std::move(kf));
  for (size_t i = 0; i < landmarks.size(); ++i) {
    const TrackElement e{id, static_cast<feature_t>(i)};
    sightings_[landmarks[i]].push_back(e);
    if (map_.HasPoint(landmarks[i]) && (inlier_mapped.empty() || inlier_mapped[i]))
      map_.AddObservation(landmarks[i], e);
  }
  keyframe_landmarks_[id] = std::move(landmarks);
  ++stats_.keyframes;
  ++map_version_;
  frames_since_keyframe_ = 0;
  return id;
}

bool FeatureSlam::Reprojects(const Eigen::Vector3d& xyz, const TrackElement& e) const {
  const Keyframe& kf = map_.keyframe(e.keyframe_id);
  const Eigen::Vector3d pc = kf.cam_from_world * xyz;
  if (pc.z() <= 0.05) return false;
  const auto px = camera_.Project(pc);
  if (!px) return false;
  return (*px - kf.features[e.feature_idx].xy).norm() <= options_.max_reprojection_px;
}

std::optional<Eigen::Vector3d> FeatureSlam::TriangulatePair(const TrackElement& a,
                                                            const TrackElement& b,
                                                            double min_angle_deg) const {
  const Keyframe& ka = map_.keyframe(a.keyframe_id);
  const Keyframe& kb = map_.keyframe(b.keyframe_id);
  const auto x = TriangulatePoint(
      {ka.cam_from_world, kb.cam_from_world},
      {camera_.CamFromImg(ka.features[a.feature_idx].xy),
       camera_.CamFromImg(kb.features[b.feature_idx].xy)});
  if (!x || !x->allFinite()) return std::nullopt;
  if (TriangulationAngle(ka.Centre(), kb.Centre(), *x) < min_angle_deg * kDeg) return std::nullopt;
  if (!Reprojects(*x, a) || !Reprojects(*x, b)) return std::nullopt;
  return x;
}

namespace {
// cam_from_world of a camera whose centre moves to centre + s (C - centre).
Rigid3d ScaledPose(const Rigid3d& cam_from_world, double s, const Eigen::Vector3d& centre) {
  const Eigen::Vector3d c = centre + s * (cam_from_world.CentreOfCamFromWorld() - centre);
  return Rigid3d(cam_from_world.rotation, -(cam_from_world.rotation * c));
}
}  // namespace

void FeatureSlam::Rescale(double s, const Eigen::Vector3d& centre) {
  for (auto& [id, kf] : map_.mutable_keyframes()) {
    kf.cam_from_world = ScaledPose(kf.cam_from_world, s, centre);
    // The translation part of the pose covariance scales; simpler to drop
    // it than to carry it (the measures do not read it).
    kf.pose_covariance.reset();
  }
  for (auto& [id, p] : map_.mutable_points()) {
    p.xyz = centre + s * (p.xyz - centre);
    if (p.covariance) *p.covariance *= s * s;
  }
  last_pose_ = ScaledPose(last_pose_, s, centre);
  ++rescales_;
  ++map_version_;
}

void FeatureSlam::SetFirstKeyframe(const LinkFrame& frame, const Rigid3d& world_from_cam) {
  THROW_CHECK(map_.keyframes().empty());
  AddKeyframe(frame, world_from_cam.Inverse(), {});
  state_ = slam::TrackingState::kNotInitialized;
}

bool FeatureSlam::TryInitialise(const LinkFrame& frame, const Rigid3d& world_from_cam_prior,
                                std::string* why) {
  THROW_CHECK_EQ(map_.keyframes().size(), size_t{1});
  const keyframe_t first = map_.keyframes().begin()->first;
  const Eigen::Vector3d c1 = map_.keyframe(first).Centre();
  if ((world_from_cam_prior.translation - c1).norm() < 1e-3) {
    if (why) *why = "no baseline";
    return false;
  }
  const keyframe_t second = AddKeyframe(frame, world_from_cam_prior.Inverse(), {});
  int created = 0;
  for (size_t i = 0; i < keyframe_landmarks_[second].size(); ++i) {
    const point3D_t lm = keyframe_landmarks_[second][i];
    const auto& s = sightings_[lm];
    if (s.size() < 2 || s.front().keyframe_id != first) continue;
    const TrackElement b{second, static_cast<feature_t>(i)};
    const auto x = TriangulatePair(s.front(), b, options_.init_min_angle_deg);
    if (!x) continue;
    Point3D p;
    p.id = lm;
    p.xyz = *x;
    map_.AddPoint(p);
    map_.AddObservation(lm, s.front());
    map_.AddObservation(lm, b);
    ++created;
  }
  auto fail = [&](const std::string& reason) {
    // Back to one keyframe: forget the second and every point.
    std::vector<point3D_t> ids;
    for (const auto& [id, p] : map_.points()) ids.push_back(id);
    for (point3D_t id : ids) map_.DeletePoint(id);
    map_.DeleteKeyframe(second);
    for (point3D_t lm : keyframe_landmarks_[second]) {
      auto& s = sightings_[lm];
      s.erase(std::remove_if(s.begin(), s.end(),
                             [&](const TrackElement& e) { return e.keyframe_id == second; }),
              s.end());
    }
    keyframe_landmarks_.erase(second);
    --stats_.keyframes;
    ++map_version_;
    if (why) *why = reason;
    return false;
  };
  if (created < options_.init_min_points)
    return fail(std::to_string(created) + " points triangulated (need " +
                std::to_string(options_.init_min_points) + ")");
  BundleAdjustmentOptions ba;
  ba.loss = BaLoss::kHuber;
  ba.loss_scale_px = options_.ba_huber_px;
  ba.gauge = BaGauge::kFirstAndBaseline;
  ba.max_iterations = 30;
  ba.outlier_threshold_px = options_.ba_outlier_px;
  ba.linear_solver = BaLinearSolver::kDenseSchur;
  // Points only: the two poses (known start, IMU-dead-reckoned second) are
  // better than what two views of a roughly fronto-parallel scene tell (yaw
  // of the second view and the common depth trade off there).
  BundleAdjustmentConfig config;
  for (const auto& [id, p] : map_.points()) config.variable_points.insert(id);
  config.constant_keyframes = {first, second};
  const auto summary = BundleAdjust(ba, config, &map_);
  ++stats_.ba_runs;
  if (!summary.success) return fail("initial bundle adjustment failed: " + summary.message);
  if (static_cast<int>(map_.points().size()) < options_.init_min_points)
    return fail(std::to_string(map_.points().size()) + " points after the initial BA");
  stats_.points_triangulated += static_cast<int64_t>(map_.points().size());
  initialised_ = true;
  state_ = slam::TrackingState::kGood;
  last_pose_ = map_.keyframe(second).cam_from_world;
  last_keyframe_found_ = static_cast<int>(map_.keyframe(second).NumMappedFeatures());
  ++map_version_;
  return true;
}

int FeatureSlam::Attempted(const Rigid3d& cam_from_world) const {
  int n = 0;
  for (const auto& [id, p] : map_.points()) {
    const Eigen::Vector3d pc = cam_from_world * p.xyz;
    if (pc.z() <= 0.05) continue;
    const auto px = camera_.Project(pc);
    if (px && camera_.InImage(*px)) ++n;
  }
  return n;
}

int FeatureSlam::Refine(const LinkFrame& frame, Rigid3d* cam_from_world, int* attempted,
                        std::vector<char>* inlier,
                        const std::optional<Rigid3d>& prior_cam_from_world,
                        std::optional<Eigen::Matrix3d>* position_covariance) const {
  if (position_covariance) position_covariance->reset();
  std::vector<slam::PoseObservation> obs;
  std::vector<size_t> which;
  for (size_t i = 0; i < frame.features.size(); ++i) {
    const auto& f = frame.features[i];
    if (!map_.HasPoint(f.landmark_id)) continue;
    slam::PoseObservation o;
    o.point_in_world = map_.point(f.landmark_id).xyz;
    o.normalized = camera_.CamFromImg(f.xy);
    o.sigma_px = options_.sigma_px;
    obs.push_back(o);
    which.push_back(i);
  }
  inlier->assign(frame.features.size(), 0);
  if (obs.size() < 3) {
    *attempted = Attempted(*cam_from_world);
    return 0;
  }
  std::optional<MotionOnlyPosePrior> prior;
  if (prior_cam_from_world && options_.motion_prior) {
    prior.emplace();
    prior->cam_from_world = *prior_cam_from_world;
    prior->sigma_tilt_rad = options_.prior_sigma_tilt_deg * kDeg;
    prior->sigma_yaw_rad = options_.prior_sigma_yaw_deg * kDeg;
    prior->sigma_centre_m = options_.prior_sigma_position_m;
  }
  const auto r = slam::RefinePose(*cam_from_world, obs, focal_, options_.pose, prior);
  *cam_from_world = r.cam_from_world;
  if (position_covariance && r.has_covariance)
    *position_covariance = r.covariance.bottomRightCorner<3, 3>();
  for (size_t k = 0; k < which.size(); ++k) (*inlier)[which[k]] = r.inlier[k];
  *attempted = Attempted(*cam_from_world);
  return r.num_inliers;
}

slam::TrackingState FeatureSlam::Classify(int found, int attempted) const {
  if (found < options_.min_tracked || attempted <= 0) return slam::TrackingState::kLost;
  const double ratio = static_cast<double>(found) / attempted;
  if (ratio >= options_.good_ratio) return slam::TrackingState::kGood;
  if (ratio >= options_.lost_ratio) return slam::TrackingState::kPoor;
  return slam::TrackingState::kLost;
}

bool FeatureSlam::NeedKeyframe(const Rigid3d& cam_from_world, int found) const {
  if (frames_since_keyframe_ < options_.min_frames_between_keyframes) return false;
  if (state_ == slam::TrackingState::kLost) return false;
  if (options_.keyframes_when_good_only && state_ != slam::TrackingState::kGood) return false;
  if (found < options_.keyframe_tracked_ratio * last_keyframe_found_) return true;
  if (state_ != slam::TrackingState::kGood) return false;
  const Eigen::Vector3d c = cam_from_world.CentreOfCamFromWorld();
  const Eigen::Vector3d axis = cam_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ();
  double nearest = 1e30, smallest_angle = 1e30;
  for (const auto& [id, kf] : map_.keyframes()) {
    nearest = std::min(nearest, (kf.Centre() - c).norm());
    const Eigen::Vector3d a = kf.cam_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ();
    smallest_angle = std::min(smallest_angle, std::acos(std::clamp(a.dot(axis), -1.0, 1.0)));
  }
  if (frames_since_keyframe_ >= options_.max_frames_between_keyframes &&
      (nearest > 0.25 * options_.keyframe_distance_m ||
       smallest_angle > 0.25 * options_.keyframe_angle_deg * kDeg))
    return true;
  return nearest > options_.keyframe_distance_m ||
         smallest_angle > options_.keyframe_angle_deg * kDeg;
}

int FeatureSlam::TriangulateNew(keyframe_t id) {
  int created = 0;
  const auto& landmarks = keyframe_landmarks_[id];
  for (size_t i = 0; i < landmarks.size(); ++i) {
    const point3D_t lm = landmarks[i];
    if (map_.HasPoint(lm)) continue;
    const auto& s = sightings_[lm];
    if (s.size() < 2) continue;
    const TrackElement b{id, static_cast<feature_t>(i)};
    // The earlier sighting with the widest angle between the two rays.
    const Eigen::Vector3d cb = map_.keyframe(id).Centre();
    const Eigen::Vector3d rb = map_.keyframe(id).cam_from_world.rotation.inverse() *
                               camera_.CamFromImg(map_.keyframe(id).features[i].xy).homogeneous();
    double best_angle = -1.0;
    TrackElement best;
    for (const auto& e : s) {
      if (e.keyframe_id == id) continue;
      const Keyframe& ka = map_.keyframe(e.keyframe_id);
      if ((ka.Centre() - cb).norm() < 1e-3) continue;
      const Eigen::Vector3d ra = ka.cam_from_world.rotation.inverse() *
                                 camera_.CamFromImg(ka.features[e.feature_idx].xy).homogeneous();
      const double angle = std::acos(std::clamp(ra.normalized().dot(rb.normalized()), -1.0, 1.0));
      if (angle > best_angle) {
        best_angle = angle;
        best = e;
      }
    }
    if (best_angle < options_.min_triangulation_angle_deg * kDeg) continue;
    const auto x = TriangulatePair(best, b, options_.min_triangulation_angle_deg);
    if (!x) continue;
    Point3D p;
    p.id = lm;
    p.xyz = *x;
    map_.AddPoint(p);
    for (const auto& e : s)
      if (e == best || e == b || Reprojects(*x, e)) map_.AddObservation(lm, e);
    ++created;
  }
  stats_.points_triangulated += created;
  return created;
}

void FeatureSlam::LocalBundle() {
  BundleAdjustmentOptions ba;
  ba.loss = BaLoss::kHuber;
  ba.loss_scale_px = options_.ba_huber_px;
  ba.gauge = BaGauge::kFixTwoKeyframes;
  ba.max_iterations = options_.ba_max_iterations;
  ba.outlier_threshold_px = options_.ba_outlier_px;
  ba.resolve_after_outlier_removal = false;
  BundleAdjustmentConfig config = BundleAdjustmentConfig::LocalWindow(map_, options_.ba_window);
  if (!keyframe_odometry_.empty() && !config.variable_keyframes.empty()) {
    std::vector<std::pair<keyframe_t, const slam::FrameOdometry*>> chain;
    auto oldest = map_.keyframes().find(*config.variable_keyframes.begin());
    if (oldest != map_.keyframes().begin()) --oldest;
    for (auto it = oldest; it != map_.keyframes().end(); ++it) {
      if (it != oldest && !config.variable_keyframes.count(it->first)) continue;
      const auto o = keyframe_odometry_.find(it->first);
      chain.emplace_back(it->first, o != keyframe_odometry_.end() ? &o->second : nullptr);
    }
    config.centre_priors = slam::OdometryCentrePriors(chain);
  }
  const auto t0 = std::chrono::steady_clock::now();
  const auto summary = BundleAdjust(ba, config, &map_);
  stats_.ba_centre_priors += summary.num_centre_priors;
  stats_.ba_ms_total +=
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ++stats_.ba_runs;
  if (!summary.success) ++stats_.ba_failures;
  ++map_version_;
}

FeatureTrackResult FeatureSlam::Track(const LinkFrame& frame,
                                      const std::optional<Rigid3d>& prior,
                                      const WorldOdometry* odometry) {
  THROW_CHECK(initialised_);
  FeatureTrackResult r;
  ++stats_.frames;
  ++frames_since_keyframe_;
  const bool was_lost = state_ == slam::TrackingState::kLost;
  std::vector<char> inlier;
  Rigid3d pose = prior ? prior->Inverse() : last_pose_;
  int attempted = 0;
  std::optional<Eigen::Matrix3d> covariance;
  int found = Refine(frame, &pose, &attempted, &inlier,
                     prior && !was_lost ? std::optional<Rigid3d>(pose) : std::nullopt, &covariance);
  slam::TrackingState state = Classify(found, attempted);
  // The attitude gate while lost (FeatureSlamOptions::reloc_max_rotation_deg).
  // A pose refused this frame, by how it differs from the prior (world
  // frame: rotation, centre); the same difference on reloc_gate_frames
  // consecutive frames is taken (the prior itself may be the wrong one).
  std::optional<GateOffset> refused;
  int refused_streak = 0;
  const auto attitude_agrees = [&](const Rigid3d& cam_from_world) {
    if (!was_lost || !prior || !(options_.reloc_max_rotation_deg > 0)) return true;
    const GateOffset d{cam_from_world.rotation.inverse() * prior->rotation.inverse(),
                       cam_from_world.CentreOfCamFromWorld() - prior->translation};
    if (d.rotation.angularDistance(Eigen::Quaterniond::Identity()) <=
        options_.reloc_max_rotation_deg * kDeg)
      return true;
    const bool same = gate_streak_ > 0 && (d.centre - gate_offset_.centre).norm() < 0.1 &&
                      d.rotation.angularDistance(gate_offset_.rotation) < 1.0 * kDeg;
    const int streak = same ? gate_streak_ + 1 : 1;
    if (streak >= options_.reloc_gate_frames) {
      ++stats_.reloc_rotation_overridden;
      return true;
    }
    ++stats_.reloc_rotation_rejected;
    if (streak > refused_streak) {
      refused = d;
      refused_streak = streak;
    }
    return false;
  };
  if (state != slam::TrackingState::kLost && !attitude_agrees(pose))
    state = slam::TrackingState::kLost;
  if (state == slam::TrackingState::kLost || (was_lost && found < options_.reloc_min_inliers)) {
    // Relocalisation: EPnP RANSAC on the frame's mapped features.
    std::vector<cv::Point3f> obj;
    std::vector<cv::Point2f> img;
    for (const auto& f : frame.features) {
      if (!map_.HasPoint(f.landmark_id)) continue;
      const auto& x = map_.point(f.landmark_id).xyz;
      obj.emplace_back(static_cast<float>(x.x()), static_cast<float>(x.y()),
                       static_cast<float>(x.z()));
      img.emplace_back(static_cast<float>(f.xy.x()), static_cast<float>(f.xy.y()));
    }
    state = slam::TrackingState::kLost;
    if (static_cast<int>(obj.size()) >= options_.reloc_min_matches) {
      cv::Mat K = (cv::Mat_<double>(3, 3) << camera_.FocalX(), 0, camera_.PrincipalX(), 0,
                   camera_.FocalY(), camera_.PrincipalY(), 0, 0, 1);
      cv::Mat rvec, tvec;
      std::vector<int> inliers;
      cv::theRNG().state = options_.seed + frame.index;
      const bool ok = cv::solvePnPRansac(obj, img, K, cv::noArray(), rvec, tvec, false, 200,
                                         static_cast<float>(options_.reloc_ransac_px), 0.99,
                                         inliers, cv::SOLVEPNP_EPNP);
      if (ok && static_cast<int>(inliers.size()) >= options_.reloc_min_inliers) {
        cv::Mat R;
        cv::Rodrigues(rvec, R);
        Eigen::Matrix3d rot;
        Eigen::Vector3d t;
        cv::cv2eigen(R, rot);
        cv::cv2eigen(tvec, t);
        Rigid3d candidate(Eigen::Quaterniond(rot).normalized(), t);
        int cand_attempted = 0;
        std::vector<char> cand_inlier;
        std::optional<Eigen::Matrix3d> cand_covariance;
        const int cand_found = Refine(frame, &candidate, &cand_attempted, &cand_inlier,
                                      std::nullopt, &cand_covariance);
        const auto cand_state = Classify(cand_found, cand_attempted);
        if (cand_state != slam::TrackingState::kLost &&
            cand_found >= options_.reloc_min_inliers && attitude_agrees(candidate)) {
          pose = candidate;
          found = cand_found;
          attempted = cand_attempted;
          inlier = cand_inlier;
          covariance = cand_covariance;
          state = cand_state;
        }
      }
    }
    if (was_lost && state != slam::TrackingState::kLost) {
      r.relocalised = true;
      ++stats_.relocalisations;
    }
  } else if (was_lost) {
    r.relocalised = true;
    ++stats_.relocalisations;
  }
  if (state == slam::TrackingState::kLost && !was_lost) ++stats_.losses;
  if (refused && state == slam::TrackingState::kLost) {
    gate_streak_ = refused_streak;
    gate_offset_ = *refused;
  } else {
    gate_streak_ = 0;
  }
  state_ = state;
  r.state = state;
  r.attempted = attempted;
  r.found = found;
  r.ratio = attempted > 0 ? static_cast<double>(found) / attempted : 0.0;
  switch (state) {
    case slam::TrackingState::kGood: ++stats_.good; break;
    case slam::TrackingState::kPoor: ++stats_.poor; break;
    default: ++stats_.lost; break;
  }
  if (state == slam::TrackingState::kLost) return r;
  r.has_pose = true;
  r.world_from_cam = pose.Inverse();
  if (covariance) {
    r.has_covariance = true;
    r.position_covariance = *covariance;
  }
  last_pose_ = pose;
  if (!r.relocalised && NeedKeyframe(pose, found)) {
    const keyframe_t id = AddKeyframe(frame, pose, inlier);
    if (odometry) {
      slam::FrameOdometry o;
      o.segment = odometry->segment + rescales_ * (int64_t{1} << 40);
      o.has_displacement = odometry->has_horizontal;
      o.centre = Eigen::Vector3d(odometry->horizontal.x(), odometry->horizontal.y(), 0.0);
      o.cumulative_variance = odometry->cumulative_variance;
      o.noise_variance = odometry->noise_variance;
      o.has_height = odometry->has_height;
      o.height = odometry->height;
      o.height_sigma = odometry->height_sigma;
      if (!o.Check().empty())
        throw InputError("navdata odometry", "frame " + std::to_string(frame.index), "odometry",
                         o.Check());
      keyframe_odometry_[id] = o;
    }
    r.points_added = TriangulateNew(id);
    LocalBundle();
    r.keyframe = true;
    last_keyframe_found_ = static_cast<int>(map_.keyframe(id).NumMappedFeatures());
    // The keyframe's pose after BA is the better estimate of this frame.
    last_pose_ = map_.keyframe(id).cam_from_world;
    r.world_from_cam = last_pose_.Inverse();
  }
  return r;
}

}  // namespace amloc::online
