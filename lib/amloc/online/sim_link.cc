#include "amloc/online/sim_link.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "amloc/sim/vehicle.h"
#include "amloc/sim/world.h"

namespace amloc::online {
namespace {

// SplitMix64 step: independent streams from one flight seed.
uint64_t Mix(uint64_t seed, uint64_t stream) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ULL * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

// The height of the highest surface under a body at `position` with the
// horizontal footprint of radius `radius`: downward rays from the body
// origin and from 8 points on the footprint's rim (at the body's height);
// 0 (the floor of the world frame) if none hits.
double GroundBelow(const sim::World& world, const Eigen::Vector3d& position, double radius) {
  double ground = -1e30;
  for (int i = 0; i <= 8; ++i) {
    Eigen::Vector3d o = position;
    if (i > 0) {
      const double a = (i - 1) * M_PI / 4.0;
      o += radius * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0);
    }
    const auto hit = sim::CastRay(world, o, Eigen::Vector3d(0, 0, -1));
    if (hit) ground = std::max(ground, o.z() - hit->t);
  }
  return ground > -1e29 ? ground : 0.0;
}

}  // namespace

SimLinkOptions DefaultSimLinkOptions(uint64_t seed, bool feature_frames, bool render_images) {
  SimLinkOptions o;
  o.drone.feature_frames = feature_frames;
  o.drone.render_images = render_images;
  o.drone.features.seed = Mix(seed, 1);
  o.drone.imu.seed = Mix(seed, 2);
  o.drone.vehicle.seed = Mix(seed, 3);
  o.drone.faults.seed = Mix(seed, 4);
  o.drone.render.seed = Mix(seed, 5);
  o.drone.navdata.seed = Mix(seed, 6);
  return o;
}

SimDroneLink::SimDroneLink(const sim::World& world, const SimLinkOptions& options)
    : world_(world), options_(options) {
  drone_ = std::make_unique<sim::SimDrone>(world_, options_.drone);
}

SimDroneLink::~SimDroneLink() = default;

std::string SimDroneLink::Describe() const {
  std::ostringstream s;
  s << "sim: world '" << world_.name << "', "
    << (options_.drone.feature_frames ? "feature frames" : "")
    << (options_.drone.feature_frames && options_.drone.render_images ? " + " : "")
    << (options_.drone.render_images ? "rendered images" : "") << " at "
    << options_.drone.frame_rate << " fps";
  return s.str();
}

bool SimDroneLink::Connect(std::string* /*error*/) {
  connected_ = true;
  status_ = "connected";
  return true;
}

bool SimDroneLink::Takeoff(std::string* error) {
  if (!connected_) {
    if (error) *error = "not connected";
    return false;
  }
  if (stopped_) {
    if (error) *error = "emergency stop was triggered";
    return false;
  }
  if (drone_->LinkDown()) {
    if (error) *error = "takeoff command lost (link down)";
    return false;
  }
  flying_ = true;
  landing_ = false;
  status_ = "flying";
  return true;
}

bool SimDroneLink::Land(std::string* error) {
  if (!connected_) {
    if (error) *error = "not connected";
    return false;
  }
  if (!flying_) return true;
  landing_ = true;
  status_ = "landing";
  return true;
}

void SimDroneLink::EmergencyStop() {
  const auto& s = drone_->truth();
  drone_->SetSetpoint(s.position, s.yaw);
  flying_ = false;
  landing_ = false;
  stopped_ = true;
  status_ = "emergency stop";
}

bool SimDroneLink::SendVelocity(const VelocityCommand& command) {
  if (!connected_ || drone_->LinkDown()) return false;
  const auto& v = options_.drone.vehicle;
  bool clamped = false;
  command_ = ClampVelocity(command, v.max_speed, v.max_vertical_speed, v.max_yaw_rate, &clamped);
  command_time_ = Now();
  if (clamped) status_ = "command clamped to the vehicle's limits";
  return true;
}

void SimDroneLink::Advance(double dt) {
  const auto& v = options_.drone.vehicle;
  const auto steps = static_cast<int64_t>(std::llround(dt / v.dt));
  for (int64_t k = 0; k < steps; ++k) {
    const auto& s = drone_->truth();
    if (!drone_->LinkDown()) {
      if (landing_) {
        hold_valid_ = false;
        // 0.1 m above the surface under the body (the upper level of the
        // stairs, an obstacle's top), not above z = 0.
        const double floor_z = GroundBelow(world_, s.position, v.radius) + 0.1;
        Eigen::Vector3d target = s.position;
        target.z() = std::max(floor_z, s.position.z() - v.max_vertical_speed * v.position_time_constant);
        drone_->SetSetpoint(target, s.yaw);
        if (s.position.z() <= floor_z + 0.02) {
          landing_ = false;
          flying_ = false;
          status_ = "landed";
        }
      } else if (flying_ && !stopped_) {
        VelocityCommand c = command_;
        if (Now() - command_time_ > options_.command_timeout_s) c = VelocityCommand();
        const Eigen::Vector3d world_v = sim::WorldFromBody(Eigen::Vector3d::Zero(), s.yaw).rotation *
                                        c.velocity;
        if (!options_.onboard_hold || !hold_valid_) {
          hold_point_ = s.position;
          hold_valid_ = options_.onboard_hold;
        } else {
          hold_point_ += world_v * v.dt;
          const Eigen::Vector3d lead = hold_point_ - s.position;
          if (lead.norm() > options_.hold_max_offset_m)
            hold_point_ = s.position + lead * (options_.hold_max_offset_m / lead.norm());
        }
        drone_->SetSetpoint(hold_point_ + world_v * v.position_time_constant,
                            s.yaw + c.yaw_rate * v.yaw_time_constant);
      }
    }
    drone_->Advance(v.dt);
  }
}

double SimDroneLink::Now() const { return drone_->time(); }

std::vector<LinkFrame> SimDroneLink::PollFrames() {
  std::vector<LinkFrame> out;
  for (auto& f : drone_->PollFrames()) {
    LinkFrame l;
    l.index = f.index;
    l.capture_time = f.capture_time;
    l.arrival_time = f.arrival_time;
    if (f.image.width > 0) {
      l.gray = cv::Mat(f.image.height, f.image.width, CV_8UC1);
      std::copy(f.image.data.begin(), f.image.data.end(), l.gray.data);
    }
    l.features.reserve(f.features.features.size());
    for (const auto& sf : f.features.features)
      l.features.push_back(LinkFeature{sf.landmark_id, sf.xy, sf.level});
    l.has_truth = true;
    l.true_cam_from_world = f.cam_from_world;
    out.push_back(std::move(l));
  }
  return out;
}

std::vector<LinkImu> SimDroneLink::PollImu() {
  std::vector<LinkImu> out;
  for (const auto& s : drone_->PollImu()) out.push_back(LinkImu{s.time, s.dt, s.accel, s.gyro});
  return out;
}

std::vector<LinkNavdata> SimDroneLink::PollNavdata() {
  std::vector<LinkNavdata> out;
  for (const auto& s : drone_->PollNavdata())
    out.push_back(LinkNavdata{s.time, true, s.velocity, true, s.altitude});
  return out;
}

LinkState SimDroneLink::State() const {
  LinkState st;
  st.time = Now();
  st.connected = connected_ && !drone_->LinkDown();
  st.flying = flying_;
  st.armed = flying_;
  st.battery = -1.0;
  st.has_position = false;
  st.has_truth = true;
  st.true_position = drone_->truth().position;
  st.true_yaw = drone_->truth().yaw;
  st.collisions = drone_->stats().collisions;
  st.status = status_;
  return st;
}

}  // namespace amloc::online
