#include "amloc/sim/drone.h"

#include <algorithm>
#include <cmath>

#include "amloc/core/check.h"
#include "amloc/core/error.h"

namespace amloc::sim {

void SimDroneOptions::Check() const {
  vehicle.Check();
  imu.Check();
  faults.Check();
  render.Check();
  features.Check();
  auto bad = [](const std::string& field, const std::string& msg) {
    throw InputError("sim drone options", "", field, msg);
  };
  if (!(frame_rate > 0 && frame_rate <= 1.0 / vehicle.dt)) bad("frame_rate", "must be in (0, 1/dt]");
  if (!(exposure_s >= 0)) bad("exposure_s", "must be >= 0");
  if (const std::string p = navdata.Check(); !p.empty()) bad("navdata", p);
  if (!render_images && !feature_frames && !render_depth)
    bad("render_images", "enable images, depth or feature frames");
  if (camera.HasDistortion()) bad("camera", "the simulator renders pinhole cameras only");
}

SimDrone::SimDrone(const World& world, const SimDroneOptions& options)
    : world_(world),
      options_(options),
      vehicle_(options.vehicle, world.start_position, world.start_yaw),
      imu_(options.imu),
      navdata_(options.navdata, world.start_position.z()),
      faults_(options.faults) {
  options_.Check();
  if (options_.render_images || options_.render_depth) renderer_ = std::make_unique<Renderer>(world);
  if (options_.feature_frames) features_ = std::make_unique<FeatureSimulator>(world);
  history_.emplace_back(0.0, vehicle_.CamFromWorld());
  last_check_ = CheckCollision(world_, vehicle_.state().position, options_.vehicle.radius);
  in_collision_ = last_check_.collides;
  Capture();  // frame 0 at t = 0
}

SimDrone::~SimDrone() = default;

Rigid3d SimDrone::TrueCamFromWorld() const { return vehicle_.CamFromWorld(); }

bool SimDrone::SetSetpoint(const Eigen::Vector3d& position, double yaw) {
  if (faults_.LinkDown(time())) {
    ++stats_.setpoints_lost;
    return false;
  }
  vehicle_.SetSetpoint(position, yaw);
  return true;
}

Rigid3d SimDrone::CamFromWorldAt(double t) const {
  // The newest pose at or before t (history is sampled every vehicle step).
  for (auto it = history_.rbegin(); it != history_.rend(); ++it)
    if (it->first <= t + 1e-12) return it->second;
  return history_.front().second;
}

void SimDrone::Capture() {
  const uint64_t index = next_frame_++;
  ++stats_.frames_captured;
  const double t = time();
  const double arrival = t + faults_.FrameLatency(index);
  if (faults_.FrameDropped(index) || faults_.LinkDown(t) || faults_.LinkDown(arrival)) {
    ++stats_.frames_lost;
    return;
  }
  SimFrame f;
  f.index = index;
  f.capture_time = t;
  f.arrival_time = arrival;
  f.cam_from_world = vehicle_.CamFromWorld();
  f.truth = vehicle_.state();
  const auto occlusion = faults_.OcclusionAt(t);
  f.occluded = occlusion.has_value();
  if (f.occluded) ++stats_.frames_occluded;
  const Camera& cam = options_.camera;
  if (renderer_) {
    if (f.occluded) {
      f.image.width = cam.width;
      f.image.height = cam.height;
      f.image.data.assign(static_cast<size_t>(cam.width) * cam.height, *occlusion);
    } else {
      const Rigid3d open = options_.render.motion_blur_samples > 1
                               ? CamFromWorldAt(t - options_.exposure_s)
                               : f.cam_from_world;
      renderer_->RenderFrame(cam, open, f.cam_from_world, index, options_.render, &f.image,
                             options_.render_depth ? &f.depth : nullptr);
      if (!options_.render_images) f.image = GrayImage();
    }
  }
  if (features_ && !f.occluded)
    f.features = features_->Observe(cam, f.cam_from_world, index, options_.features);
  in_flight_.push_back(std::move(f));
}

void SimDrone::Advance(double duration) {
  THROW_CHECK_GE(duration, 0.0);
  const double dt = options_.vehicle.dt;
  const auto steps = static_cast<int64_t>(std::llround(duration / dt));
  const double frame_period = 1.0 / options_.frame_rate;
  const size_t history_len =
      static_cast<size_t>(std::ceil(options_.exposure_s / dt)) + 2;
  for (int64_t k = 0; k < steps; ++k) {
    vehicle_.SetExternalWind(faults_.GustAt(time()));
    vehicle_.Step();
    const double t = time();
    // Measured either way, so that the noise stream does not depend on lags.
    const ImuSample s = imu_.Measure(vehicle_);
    if (faults_.LinkDown(t))
      ++stats_.imu_samples_lost;
    else
      imu_samples_.push_back(s);
    // Navdata sample n at n / rate (its own noise stream, measured either way).
    if (options_.navdata.rate_hz > 0) {
      while (static_cast<double>(next_navdata_) / options_.navdata.rate_hz <= t + 1e-9) {
        ++next_navdata_;
        const NavdataSample nd = navdata_.Measure(vehicle_.state());
        if (faults_.LinkDown(t))
          ++stats_.navdata_samples_lost;
        else
          navdata_samples_.push_back(nd);
      }
    }
    history_.emplace_back(t, vehicle_.CamFromWorld());
    while (history_.size() > history_len) history_.pop_front();
    last_check_ = CheckCollision(world_, vehicle_.state().position, options_.vehicle.radius);
    if (last_check_.collides && !in_collision_) ++stats_.collisions;
    in_collision_ = last_check_.collides;
    // Frame n is captured at n * frame_period.
    while (static_cast<double>(next_frame_) * frame_period <= t + 1e-9) Capture();
    // Deliver what has arrived (in capture order).
    for (auto it = in_flight_.begin(); it != in_flight_.end();) {
      if (it->arrival_time <= t + 1e-12) {
        ++stats_.frames_delivered;
        arrived_.push_back(std::move(*it));
        it = in_flight_.erase(it);
      } else {
        ++it;
      }
    }
  }
}

std::vector<SimFrame> SimDrone::PollFrames() {
  std::vector<SimFrame> out;
  out.swap(arrived_);
  return out;
}

std::vector<ImuSample> SimDrone::PollImu() {
  std::vector<ImuSample> out;
  out.swap(imu_samples_);
  return out;
}

std::vector<NavdataSample> SimDrone::PollNavdata() {
  std::vector<NavdataSample> out;
  out.swap(navdata_samples_);
  return out;
}

}  // namespace amloc::sim
