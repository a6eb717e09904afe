#include "amloc/criteria/trials.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/rng.h"

namespace amloc {
namespace {

uint64_t SplitMix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

double Median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::infinity();
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

Eigen::Quaterniond RandomSmallRotation(Rng& rng, double sigma) {
  const Eigen::Vector3d w = rng.NormalVector3(sigma);
  const double a = w.norm();
  if (a == 0) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(a, w / a));
}

// OpenCV's rvec/tvec (cam_from_world) -> world_from_cam.
Rigid3d FromCv(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat Rcv;
  cv::Rodrigues(rvec, Rcv);
  Eigen::Matrix3d R;
  cv::cv2eigen(Rcv, R);
  const Eigen::Vector3d t(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
  return Rigid3d(Eigen::Quaterniond(R).normalized(), t).Inverse();
}

}  // namespace

uint64_t MixSeed(uint64_t seed, uint64_t key) {
  return SplitMix64(SplitMix64(seed) ^ (key + 0x632be59bd9b4e019ULL));
}

std::string TrialOptions::Check() const {
  std::ostringstream s;
  if (repetitions < 1) s << "repetitions must be >= 1; ";
  if (!(pixel_noise >= 0)) s << "pixel_noise must be >= 0; ";
  if (!(outlier_share >= 0 && outlier_share < 1)) s << "outlier_share must be in [0, 1); ";
  if (min_inliers < 4) s << "min_inliers must be >= 4; ";
  if (!(max_position_error > 0)) s << "max_position_error must be > 0; ";
  if (!(max_rotation_error_deg > 0)) s << "max_rotation_error_deg must be > 0; ";
  if (!(prior_translation_sigma >= 0) || !(prior_rotation_sigma >= 0))
    s << "prior sigmas must be >= 0; ";
  if (!(prior_loss_px > 0)) s << "prior_loss_px must be > 0; ";
  if (!(ransac_px > 0)) s << "ransac_px must be > 0; ";
  if (ransac_iterations < 1) s << "ransac_iterations must be >= 1; ";
  if (!(ransac_confidence > 0 && ransac_confidence < 1))
    s << "ransac_confidence must be in (0, 1); ";
  if (!(inlier_threshold_px > 0)) s << "inlier_threshold_px must be > 0; ";
  if (!(min_depth >= 0) || !(max_depth >= 0)) s << "depth limits must be >= 0; ";
  s << refine.Check();
  return s.str();
}

TrialScene::TrialScene(const Map& truth, const Map& map, RecognitionModel true_recognition,
                       camera_t camera_id)
    : recognition_(std::move(true_recognition)) {
  recognition_.Check("true recognition model");
  if (truth.cameras().empty()) throw InputError("trial scene", "", "cameras", "no camera");
  if (camera_id == kInvalidCameraId) camera_id = truth.cameras().begin()->first;
  if (!truth.HasCamera(camera_id))
    throw InputError("trial scene", "", "camera", "no camera " + std::to_string(camera_id));
  camera_ = truth.camera(camera_id);
  points_.reserve(truth.points().size());
  for (const auto& [id, p] : truth.points()) {
    if (!map.HasPoint(id)) continue;
    ScenePoint sp;
    sp.id = id;
    sp.truth_xyz = p.xyz;
    sp.map_xyz = map.point(id).xyz;
    // Source keyframe: smallest id in the track (its smallest feature index).
    const TrackElement* best = nullptr;
    for (const TrackElement& el : p.track) {
      if (!truth.HasKeyframe(el.keyframe_id)) continue;
      if (!best || el.keyframe_id < best->keyframe_id ||
          (el.keyframe_id == best->keyframe_id && el.feature_idx < best->feature_idx))
        best = &el;
    }
    if (best) {
      const Keyframe& kf = truth.keyframe(best->keyframe_id);
      sp.has_source = true;
      sp.source_centre = kf.Centre();
      if (best->feature_idx < kf.features.size()) sp.level = kf.features[best->feature_idx].level;
    }
    points_.push_back(sp);
  }
}

double TrialScene::RecognitionProbability(size_t i, const Eigen::Vector3d& centre) const {
  const ScenePoint& p = points_[i];
  if (!p.has_source) return 0.0;
  const Eigen::Vector3d to_source = p.source_centre - p.truth_xyz;
  const Eigen::Vector3d to_query = centre - p.truth_xyz;
  const double ds = to_source.norm(), dq = to_query.norm();
  if (!(ds > 0) || !(dq > 0)) return 0.0;
  const double cos_alpha = to_source.dot(to_query) / (ds * dq);
  const double pa = recognition_.PAlphaFromCos(cos_alpha);
  if (pa <= 0) return 0.0;
  return pa * recognition_.PScale(dq / ds, p.level);
}

TrialOutcome TrialScene::RunTrial(const Rigid3d& true_world_from_cam,
                                  const std::optional<Rigid3d>& prior,
                                  const TrialOptions& options, uint64_t seed) const {
  const std::string problems = options.Check();
  if (!problems.empty()) throw InputError("trial options", "", "", problems);
  Rng rng(seed);
  TrialOutcome out;
  const Eigen::Matrix3d R = true_world_from_cam.rotation.toRotationMatrix();
  const Eigen::Vector3d& c = true_world_from_cam.translation;

  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;  // normalised coordinates
  std::vector<PoseObservation> observations;
  const double info = options.pixel_noise > 0 ? 1.0 / (options.pixel_noise * options.pixel_noise)
                                              : 1.0;
  auto add_match = [&](const Eigen::Vector3d& X, const Eigen::Vector2d& pixel) {
    const Eigen::Vector2d n = camera_.CamFromImg(pixel);
    object.emplace_back(X.x(), X.y(), X.z());
    image.emplace_back(n.x(), n.y());
    observations.push_back({X, pixel, info * Eigen::Matrix2d::Identity()});
  };
  for (size_t i = 0; i < points_.size(); ++i) {
    const ScenePoint& p = points_[i];
    const Eigen::Vector3d pc = R.transpose() * (p.truth_xyz - c);
    if (!(pc.z() > options.min_depth)) continue;
    if (options.max_depth > 0 && pc.z() > options.max_depth) continue;
    const auto px = camera_.Project(pc);
    if (!px || !camera_.InImage(*px)) continue;
    ++out.visible_points;
    // Always draw the same number of variates per visible point, so that the
    // stream stays aligned whatever the recognition outcome.
    const double draw = rng.Uniform();
    const Eigen::Vector2d noise = rng.NormalVector2(1.0) * options.pixel_noise;
    if (!(draw < RecognitionProbability(i, c))) continue;
    ++out.recognised;
    add_match(p.map_xyz, *px + noise);
  }
  const int num_outliers =
      points_.empty() ? 0
                      : static_cast<int>(std::lround(out.recognised * options.outlier_share /
                                                     (1.0 - options.outlier_share)));
  for (int k = 0; k < num_outliers; ++k) {
    const size_t idx = static_cast<size_t>(rng.UniformInt(0, int64_t(points_.size()) - 1));
    const Eigen::Vector2d px(rng.Uniform(0, camera_.width), rng.Uniform(0, camera_.height));
    add_match(points_[idx].map_xyz, px);
  }
  out.matches = static_cast<int>(object.size());
  if (out.matches < 6) return out;

  Rigid3d prior_pose = true_world_from_cam;
  if (options.use_motion_prior) {
    if (prior) {
      prior_pose = *prior;
    } else {
      prior_pose.translation += rng.NormalVector3(options.prior_translation_sigma);
      prior_pose.rotation =
          (RandomSmallRotation(rng, options.prior_rotation_sigma) * prior_pose.rotation)
              .normalized();
    }
  }

  auto count_inliers = [&](const Rigid3d& est, std::vector<PoseObservation>* inliers) {
    const Eigen::Matrix3d Re = est.rotation.toRotationMatrix();
    int n = 0;
    for (const PoseObservation& obs : observations) {
      const auto px = camera_.Project(Re.transpose() * (obs.point_in_world - est.translation));
      if (px && (*px - obs.pixel).norm() <= options.inlier_threshold_px) {
        ++n;
        if (inliers) inliers->push_back(obs);
      }
    }
    return n;
  };

  Rigid3d estimate;
  bool have_estimate = false;
  if (options.use_motion_prior) {
    // Tracker: robust refinement from the prior on all matches, then on the
    // inliers at the refined pose.
    estimate = prior_pose;
    MotionOnlyRefineOptions cauchy = options.refine;
    cauchy.loss = MotionOnlyRefineOptions::Loss::kCauchy;
    cauchy.loss_scale = options.prior_loss_px;
    RefinePoseMotionOnly(camera_, observations, cauchy, &estimate);
    std::vector<PoseObservation> gated;
    if (count_inliers(estimate, &gated) >= options.min_inliers) {
      RefinePoseMotionOnly(camera_, gated, options.refine, &estimate);
      have_estimate = estimate.translation.allFinite() && estimate.rotation.coeffs().allFinite();
    }
    out.pnp_ok = have_estimate;
  }
  if (!have_estimate) {
    // Cold start (or the tracker lost it: relocalise): RANSAC + EPnP.
    const double focal = 0.5 * (camera_.FocalX() + camera_.FocalY());
    cv::Mat rvec, tvec;
    std::vector<int> inlier_idx;
    bool ok = false;
    try {
      ok = cv::solvePnPRansac(object, image, cv::Mat::eye(3, 3, CV_64F), cv::noArray(), rvec,
                              tvec, false, options.ransac_iterations,
                              static_cast<float>(options.ransac_px / focal),
                              options.ransac_confidence, inlier_idx, cv::SOLVEPNP_EPNP);
    } catch (const cv::Exception&) {
      ok = false;  // degenerate sample sets: a failed trial, not an error
    }
    if (!ok || inlier_idx.size() < 4 || rvec.empty() || tvec.empty()) return out;
    rvec.convertTo(rvec, CV_64F);
    tvec.convertTo(tvec, CV_64F);
    estimate = FromCv(rvec, tvec);
    if (!estimate.translation.allFinite() || !estimate.rotation.coeffs().allFinite()) return out;
    out.pnp_ok = true;
    std::vector<PoseObservation> ransac_inliers;
    ransac_inliers.reserve(inlier_idx.size());
    for (int k : inlier_idx) ransac_inliers.push_back(observations[static_cast<size_t>(k)]);
    RefinePoseMotionOnly(camera_, ransac_inliers, options.refine, &estimate);
  }

  // Recount inliers at the refined pose.
  out.inliers = count_inliers(estimate, nullptr);
  out.position_error = (estimate.translation - c).norm();
  out.rotation_error_deg =
      RotationAngleBetween(estimate.rotation, true_world_from_cam.rotation) * 180.0 / M_PI;
  out.success = out.inliers >= options.min_inliers &&
                out.position_error < options.max_position_error &&
                out.rotation_error_deg < options.max_rotation_error_deg;
  return out;
}

TrialSummary TrialScene::RunTrials(const Rigid3d& true_world_from_cam,
                                   const std::optional<Rigid3d>& prior,
                                   const TrialOptions& options) const {
  TrialSummary s;
  s.repetitions = options.repetitions;
  std::vector<double> pos_err, rot_err;
  double recognised = 0, inliers = 0;
  for (int m = 0; m < options.repetitions; ++m) {
    const TrialOutcome o =
        RunTrial(true_world_from_cam, prior, options, MixSeed(options.seed, uint64_t(m)));
    s.successes += o.success ? 1 : 0;
    s.visible_points = o.visible_points;
    recognised += o.recognised;
    inliers += o.inliers;
    if (o.pnp_ok) {
      pos_err.push_back(o.position_error);
      rot_err.push_back(o.rotation_error_deg);
    }
  }
  s.success_rate = double(s.successes) / options.repetitions;
  s.mean_recognised = recognised / options.repetitions;
  s.mean_inliers = inliers / options.repetitions;
  s.median_position_error = Median(pos_err);
  s.median_rotation_error_deg = Median(rot_err);
  return s;
}

}  // namespace amloc
