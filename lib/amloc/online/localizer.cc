#include "amloc/online/localizer.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "amloc/core/error.h"

namespace amloc::online {
namespace {

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

class FeatureLocalizer : public Localizer {
 public:
  FeatureLocalizer(const Camera& camera, const LocalizerOptions& options)
      : options_(options), slam_(camera, options.features) {}
  std::string Name() const override { return "features"; }

  bool Initialise(const LinkFrame& frame, const Rigid3d& prior, bool first,
                  std::string* note) override {
    const auto t0 = std::chrono::steady_clock::now();
    bool ok = false;
    if (first || !slam_.HasFirstKeyframe()) {
      slam_.SetFirstKeyframe(frame, prior);
      first_centre_ = prior.translation;
      if (note) *note = "first keyframe";
    } else if ((prior.translation - first_centre_).norm() < options_.init_min_baseline_m) {
      if (note) *note = "baseline too short";
    } else {
      ok = slam_.TryInitialise(frame, prior, note);
    }
    ms_ += MsSince(t0);
    return ok;
  }
  bool initialised() const override { return slam_.initialised(); }
  FeatureTrackResult Track(const LinkFrame& frame, const std::optional<Rigid3d>& prior,
                           const WorldOdometry* odometry) override {
    const auto t0 = std::chrono::steady_clock::now();
    auto r = slam_.Track(frame, prior, odometry);
    ms_ += MsSince(t0);
    return r;
  }
  uint64_t map_version() const override { return slam_.map_version(); }
  void Rescale(double s, const Eigen::Vector3d& centre) override { slam_.Rescale(s, centre); }
  void Invalidate() override { slam_.ForceLost(); }
  Map MapSnapshot() const override { return slam_.map(); }
  LocalizerStats Stats() const override {
    const auto& s = slam_.stats();
    LocalizerStats o;
    o.frames = s.frames;
    o.good = s.good;
    o.poor = s.poor;
    o.lost = s.lost;
    o.keyframes = static_cast<int64_t>(slam_.map().keyframes().size());
    o.points = static_cast<int64_t>(slam_.map().points().size());
    o.relocalisations = s.relocalisations;
    o.reloc_rotation_rejected = s.reloc_rotation_rejected;
    o.reloc_rotation_overridden = s.reloc_rotation_overridden;
    o.losses = s.losses;
    o.ba_runs = s.ba_runs;
    o.ba_centre_priors = s.ba_centre_priors;
    o.ms_total = ms_;
    return o;
  }

 private:
  LocalizerOptions options_;
  FeatureSlam slam_;
  Eigen::Vector3d first_centre_ = Eigen::Vector3d::Zero();
  double ms_ = 0.0;
};

// world_from_slam as a similarity.
struct Similarity {
  double scale = 1.0;
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d Point(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
  // world_from_cam of a slam cam_from_world.
  Rigid3d Pose(const Rigid3d& slam_cam_from_world) const {
    const Rigid3d slam_from_cam = slam_cam_from_world.Inverse();
    return Rigid3d((rotation * slam_from_cam.rotation).normalized(),
                   Point(slam_from_cam.translation));
  }
  // The inverse of Pose: the slam cam_from_world of a world_from_cam.
  Rigid3d SlamCamFromWorld(const Rigid3d& world_from_cam) const {
    const Eigen::Quaterniond r_inv = rotation.conjugate();
    const Rigid3d slam_from_cam((r_inv * world_from_cam.rotation).normalized(),
                                r_inv * (world_from_cam.translation - translation) / scale);
    return slam_from_cam.Inverse();
  }
};

class OrbLocalizer : public Localizer {
 public:
  OrbLocalizer(const Camera& camera, const LocalizerOptions& options)
      : init_min_baseline_m_(options.init_min_baseline_m),
        motion_prior_(options.features.motion_prior),
        prior_sigma_rot_rad_(std::min(options.features.prior_sigma_tilt_deg,
                                      options.features.prior_sigma_yaw_deg) *
                             M_PI / 180.0),
        prior_sigma_centre_m_(options.features.prior_sigma_position_m) {
    slam::SlamOptions o = options.orb;
    o.mapping_thread = false;  // deterministic flights
    o.init_baseline_m = 0.0;   // the scale comes from the IMU baseline below
    // The manoeuvre's first frame stays the reference: the second keyframe
    // is tried from init_min_baseline_m on, where the view has moved by
    // f b / Z and fewer of the reference's features match.
    o.init_reference_min_share = 0.0;
    o.init_search_radius_px = options.orb_init_search_radius_px;
    slam_ = std::make_unique<slam::SlamSystem>(camera, o);
  }
  std::string Name() const override { return "orb"; }

  bool Initialise(const LinkFrame& frame, const Rigid3d& prior, bool first,
                  std::string* note) override {
    const auto t0 = std::chrono::steady_clock::now();
    if (first || !has_first_) {
      has_first_ = true;
      first_centre_ = prior.translation;
    } else if ((prior.translation - first_centre_).norm() < init_min_baseline_m_) {
      if (note) *note = "baseline too short";
      ms_ += MsSince(t0);
      return false;
    }
    priors_[static_cast<int64_t>(frame.index)] = prior;
    // The dead-reckoned motion resolves a planar scene's two homography
    // decompositions (the lab's walls: "ambiguous" from 0.4 m to 1.3 m).
    MotionOnlyPosePrior init_prior;
    init_prior.cam_from_world = prior.Inverse();
    const auto log = Process(frame, init_prior);
    // A first frame with too few features is no reference; the SLAM takes
    // the next one, and the baseline counts from there.
    if (log.note == "reference frame") first_centre_ = prior.translation;
    bool ok = false;
    if (log.initialised_here) {
      const auto summary = slam_->Summary();
      const auto ref = priors_.find(summary.init_reference_frame);
      const Map m = slam_->MapCopy();
      if (ref == priors_.end() || m.keyframes().size() < 2) {
        if (note) *note = "no prior for the reference frame";
      } else {
        auto it = m.keyframes().begin();
        const Eigen::Vector3d c0 = (it++)->second.Centre();
        const Eigen::Vector3d c1 = it->second.Centre();
        const double slam_baseline = (c1 - c0).norm();
        const double dr_baseline = (prior.translation - ref->second.translation).norm();
        if (slam_baseline > 0 && dr_baseline > 0) {
          world_from_slam_.scale = dr_baseline / slam_baseline;
          world_from_slam_.rotation = ref->second.rotation;
          world_from_slam_.translation = ref->second.translation;
          ok = true;
          initialised_ = true;
          ++version_;
          if (note) *note = log.note;
        } else if (note) {
          *note = "zero baseline";
        }
      }
    } else if (note) {
      *note = log.note.empty() ? "not initialised yet" : log.note;
    }
    ms_ += MsSince(t0);
    return ok;
  }
  bool initialised() const override { return initialised_; }

  FeatureTrackResult Track(const LinkFrame& frame, const std::optional<Rigid3d>& prior,
                           const WorldOdometry* odometry) override {
    const auto t0 = std::chrono::steady_clock::now();
    // The IMU-propagated pose as a soft prior in the SLAM's frame: the
    // rotation sigma is isotropic there (the SLAM's axes are not the
    // world's), the centre's in the SLAM's units.
    std::optional<MotionOnlyPosePrior> slam_prior;
    if (motion_prior_ && prior) {
      MotionOnlyPosePrior p;
      p.cam_from_world = world_from_slam_.SlamCamFromWorld(*prior);
      p.sigma_tilt_rad = p.sigma_yaw_rad = prior_sigma_rot_rad_;
      p.sigma_centre_m = prior_sigma_centre_m_ / world_from_slam_.scale;
      slam_prior = p;
    }
    const auto log = Process(frame, slam_prior, SlamOdometry(odometry));
    FeatureTrackResult r;
    r.state = log.state;
    r.has_pose = log.has_pose;
    if (log.has_pose) r.world_from_cam = world_from_slam_.Pose(log.cam_from_world);
    if (log.has_pose && log.has_covariance) {
      const Eigen::Matrix3d rot = world_from_slam_.rotation.toRotationMatrix();
      const double s2 = world_from_slam_.scale * world_from_slam_.scale;
      r.has_covariance = true;
      r.position_covariance =
          s2 * rot * log.pose_covariance.bottomRightCorner<3, 3>() * rot.transpose();
    }
    r.attempted = log.attempted;
    r.found = log.tracked;
    r.ratio = log.attempted > 0 ? static_cast<double>(log.tracked) / log.attempted : 0.0;
    r.keyframe = log.keyframe;
    r.relocalised = log.relocalised;
    if (log.keyframe) ++version_;
    if (log.state == slam::TrackingState::kLost && last_state_ != slam::TrackingState::kLost)
      ++losses_;
    last_state_ = log.state;
    ms_ += MsSince(t0);
    return r;
  }
  uint64_t map_version() const override { return version_; }
  void Invalidate() override { slam_->ForceLost(); }
  // world_from_slam becomes the scaling about `centre` after it.
  void Rescale(double s, const Eigen::Vector3d& centre) override {
    world_from_slam_.scale *= s;
    ++rescales_;
    world_from_slam_.translation = centre + s * (world_from_slam_.translation - centre);
    ++version_;
  }
  Map MapSnapshot() const override {
    Map m = slam_->MapCopy();
    for (auto& [id, kf] : m.mutable_keyframes())
      kf.cam_from_world = world_from_slam_.Pose(kf.cam_from_world).Inverse();
    for (auto& [id, p] : m.mutable_points()) {
      p.xyz = world_from_slam_.Point(p.xyz);
      p.covariance.reset();
    }
    m.metadata().up = Eigen::Vector3d::UnitZ();
    m.metadata().metric_scale = true;
    m.metadata().source = "online orb slam (IMU-scaled)";
    return m;
  }
  LocalizerStats Stats() const override {
    const auto s = slam_->Summary();
    LocalizerStats o;
    o.frames = s.frames;
    o.good = s.frames_good;
    o.poor = s.frames_poor;
    o.lost = s.frames_lost;
    o.keyframes = s.keyframes;
    o.points = s.points;
    o.relocalisations = s.relocalisations;
    o.losses = losses_;
    o.ba_runs = s.ba_runs;
    o.ba_centre_priors = s.ba_centre_priors;
    o.ms_total = ms_;
    return o;
  }

 private:
  // A WorldOdometry in the SLAM's frame and units: world_from_slam maps
  // c to s R c + t, so a world displacement d along world axis e is
  // (R^T e) . dc = d / s, and the world height z is (R^T z) . c = (z - t_z) / s.
  std::optional<slam::FrameOdometry> SlamOdometry(const WorldOdometry* w) const {
    if (!w) return std::nullopt;
    const double s = world_from_slam_.scale;
    const Eigen::Matrix3d rt = world_from_slam_.rotation.conjugate().toRotationMatrix();
    slam::FrameOdometry o;
    // A rescaled map's units differ from before: a new segment.
    o.segment = w->segment + rescales_ * (int64_t{1} << 40);
    o.has_displacement = w->has_horizontal;
    o.axes.row(0) = rt.col(0).transpose();
    o.axes.row(1) = rt.col(1).transpose();
    const Eigen::Vector3d t = world_from_slam_.translation;
    o.centre = rt * (Eigen::Vector3d(w->horizontal.x(), w->horizontal.y(), t.z()) - t) / s;
    o.cumulative_variance = w->cumulative_variance / (s * s);
    o.noise_variance = w->noise_variance / (s * s);
    o.has_height = w->has_height;
    o.up = rt.col(2);
    o.height = (w->height - t.z()) / s;
    o.height_sigma = w->height_sigma / s;
    return o;
  }

  slam::FrameLog Process(const LinkFrame& frame,
                         const std::optional<MotionOnlyPosePrior>& prior = std::nullopt,
                         const std::optional<slam::FrameOdometry>& odometry = std::nullopt) {
    if (frame.gray.empty())
      throw InputError("--slam orb", "", "frames", "the link delivers no images");
    const auto t = static_cast<timestamp_t>(std::llround(frame.capture_time * 1e9));
    if (t <= last_t_) return slam::FrameLog{};  // out of order: skipped
    last_t_ = t;
    return slam_->ProcessFrame(frame.gray, t, static_cast<int64_t>(frame.index),
                               "frame_" + std::to_string(frame.index), prior, odometry);
  }

  double init_min_baseline_m_;
  bool motion_prior_;
  double prior_sigma_rot_rad_, prior_sigma_centre_m_;
  bool has_first_ = false;
  Eigen::Vector3d first_centre_ = Eigen::Vector3d::Zero();
  std::unique_ptr<slam::SlamSystem> slam_;
  std::map<int64_t, Rigid3d> priors_;
  Similarity world_from_slam_;
  bool initialised_ = false;
  uint64_t version_ = 0;
  int64_t losses_ = 0;
  int64_t rescales_ = 0;
  slam::TrackingState last_state_ = slam::TrackingState::kGood;
  timestamp_t last_t_ = -1;
  double ms_ = 0.0;
};

}  // namespace

std::unique_ptr<Localizer> MakeLocalizer(const Camera& camera, const LocalizerOptions& options) {
  if (options.kind == "features") return std::make_unique<FeatureLocalizer>(camera, options);
  if (options.kind == "orb") return std::make_unique<OrbLocalizer>(camera, options);
  throw InputError("--slam", "", "slam", "unknown back end '" + options.kind +
                                             "' (features, orb)");
}

}  // namespace amloc::online
