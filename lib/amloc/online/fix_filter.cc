#include "amloc/online/fix_filter.h"

#include <algorithm>
#include <cmath>

#include "amloc/core/check.h"

namespace amloc::online {

std::string FixFilterOptions::Check() const {
  if (!(accel_noise_density >= 0)) return "accel_noise_density must be >= 0";
  if (!(accel_bias_sigma >= 0)) return "accel_bias_sigma must be >= 0";
  if (!(initial_velocity_sigma > 0)) return "initial_velocity_sigma must be > 0";
  if (!(accel_bias_random_walk >= 0)) return "accel_bias_random_walk must be >= 0";
  if (!(max_accel_bias > 0)) return "max_accel_bias must be > 0";
  return "";
}

FixFilter::FixFilter(const FixFilterOptions& options) : options_(options) {
  const std::string problem = options_.Check();
  THROW_CHECK_MSG(problem.empty(), "FixFilterOptions: " + problem);
}

void FixFilter::Start(double t, double position_sigma) {
  THROW_CHECK_GT(position_sigma, 0.0);
  started_ = true;
  time_ = t;
  const double b = options_.estimate_accel_bias ? options_.accel_bias_sigma : 0.0;
  for (auto& c : covariance_)
    c = Eigen::Vector3d(position_sigma * position_sigma,
                        options_.initial_velocity_sigma * options_.initial_velocity_sigma, b * b)
            .asDiagonal();
  accel_bias_.setZero();
}

Eigen::Matrix3d FixFilter::Propagated(int axis, double t) const {
  const double tau = std::max(0.0, t - time_);
  const double t2 = tau * tau, t3 = t2 * tau, t4 = t3 * tau, t5 = t4 * tau;
  const double q2 = options_.accel_noise_density * options_.accel_noise_density;
  Eigen::Matrix3d f = Eigen::Matrix3d::Identity();
  f(0, 1) = tau;
  Eigen::Matrix3d noise = Eigen::Matrix3d::Zero();
  noise(0, 0) = q2 * t3 / 3.0;
  noise(0, 1) = noise(1, 0) = q2 * t2 / 2.0;
  noise(1, 1) = q2 * tau;
  if (options_.estimate_accel_bias) {
    f(0, 2) = -t2 / 2.0;
    f(1, 2) = -tau;
    const double w2 = options_.accel_bias_random_walk * options_.accel_bias_random_walk;
    Eigen::Matrix3d walk;
    walk << t5 / 20.0, t4 / 8.0, -t3 / 6.0,  //
        t4 / 8.0, t3 / 3.0, -t2 / 2.0,       //
        -t3 / 6.0, -t2 / 2.0, tau;
    noise += w2 * walk;
  } else {
    // A fresh bias of sigma_b held over the interval.
    const double b2 = options_.accel_bias_sigma * options_.accel_bias_sigma;
    noise(0, 0) += b2 * t4 / 4.0;
    noise(0, 1) += b2 * t3 / 2.0;
    noise(1, 0) += b2 * t3 / 2.0;
    noise(1, 1) += b2 * t2;
  }
  return f * covariance_[axis] * f.transpose() + noise;
}

Eigen::Matrix3d FixFilter::FullCovarianceAt(double t, int axis) const {
  THROW_CHECK(axis >= -1 && axis <= 2);
  if (axis >= 0) return Propagated(axis, t);
  Eigen::Matrix3d best = Propagated(0, t);
  for (int a = 1; a < 3; ++a) {
    const Eigen::Matrix3d c = Propagated(a, t);
    if (c(0, 0) > best(0, 0)) best = c;
  }
  return best;
}

Eigen::Matrix2d FixFilter::CovarianceAt(double t, int axis) const {
  return FullCovarianceAt(t, axis).topLeftCorner<2, 2>();
}

double FixFilter::PositionSigmaAt(double t) const { return std::sqrt(FullCovarianceAt(t)(0, 0)); }

double FixFilter::VelocitySigmaAt(double t) const {
  double worst = Propagated(0, t)(1, 1);
  for (int a = 1; a < 3; ++a) worst = std::max(worst, Propagated(a, t)(1, 1));
  return std::sqrt(std::max(worst, 0.0));
}

void FixFilter::PropagateTo(double t) {
  if (t <= time_) return;
  for (int a = 0; a < 3; ++a) covariance_[a] = Propagated(a, t);
  time_ = t;
}

void FixFilter::CorrectBias(const Eigen::Vector3d& world, double yaw) {
  if (!options_.estimate_accel_bias) return;
  // World correction -> body frame (level body: rotation about z by yaw).
  const double c = std::cos(yaw), sn = std::sin(yaw);
  accel_bias_ += Eigen::Vector3d(c * world.x() + sn * world.y(), -sn * world.x() + c * world.y(),
                                 world.z());
  const double n = accel_bias_.norm();
  if (n > options_.max_accel_bias) accel_bias_ *= options_.max_accel_bias / n;
}

void FixFilter::Update(double t, double fix_sigma, const Eigen::Vector3d& fix, double yaw,
                       Eigen::Vector3d* position, Eigen::Vector3d* velocity) {
  THROW_CHECK_MSG(started_, "FixFilter::Update before Start");
  THROW_CHECK_GT(fix_sigma, 0.0);
  const Eigen::Vector3d innovation = fix - *position;
  Eigen::Vector3d world = Eigen::Vector3d::Zero();
  for (int a = 0; a < 3; ++a) {
    const Eigen::Matrix3d p = Propagated(a, t);
    const double s = p(0, 0) + fix_sigma * fix_sigma;
    const Eigen::Vector3d k = p.col(0) / s;
    (*position)(a) += k(0) * innovation(a);
    (*velocity)(a) += k(1) * innovation(a);
    world(a) = k(2) * innovation(a);
    Eigen::Matrix3d i_kh = Eigen::Matrix3d::Identity();
    i_kh.col(0) -= k;
    covariance_[a] = i_kh * p;
    covariance_[a] = 0.5 * (covariance_[a] + covariance_[a].transpose()).eval();
  }
  CorrectBias(world, yaw);
  time_ = std::max(time_, t);
}

void FixFilter::UpdateAxis(double t, int axis, int row, double sigma, double measured, double yaw,
                           Eigen::Vector3d* position, Eigen::Vector3d* velocity) {
  THROW_CHECK_MSG(started_, "FixFilter::Update before Start");
  THROW_CHECK(axis >= 0 && axis <= 2);
  THROW_CHECK_GT(sigma, 0.0);
  PropagateTo(t);
  const Eigen::Matrix3d p = covariance_[axis];
  const double s = p(row, row) + sigma * sigma;
  const Eigen::Vector3d k = p.col(row) / s;
  const double innovation = measured - (row == 0 ? (*position)(axis) : (*velocity)(axis));
  (*position)(axis) += k(0) * innovation;
  (*velocity)(axis) += k(1) * innovation;
  Eigen::Vector3d world = Eigen::Vector3d::Zero();
  world(axis) = k(2) * innovation;
  CorrectBias(world, yaw);
  Eigen::Matrix3d i_kh = Eigen::Matrix3d::Identity();
  i_kh.col(row) -= k;
  covariance_[axis] = i_kh * p;
  covariance_[axis] = 0.5 * (covariance_[axis] + covariance_[axis].transpose()).eval();
}

void FixFilter::UpdateVelocity(double t, int axis, double sigma, double measured, double yaw,
                               Eigen::Vector3d* position, Eigen::Vector3d* velocity) {
  UpdateAxis(t, axis, 1, sigma, measured, yaw, position, velocity);
}

void FixFilter::UpdatePosition(double t, int axis, double sigma, double measured, double yaw,
                               Eigen::Vector3d* position, Eigen::Vector3d* velocity) {
  UpdateAxis(t, axis, 0, sigma, measured, yaw, position, velocity);
}

}  // namespace amloc::online
