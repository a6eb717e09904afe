#include "amloc/online/fix_filter.h"

#include <algorithm>
#include <cmath>

#include "amloc/core/check.h"

namespace amloc::online {

std::string FixFilterOptions::Check() const {
  if (!(accel_noise_density >= 0)) return "accel_noise_density must be >= 0";
  if (!(accel_bias_sigma >= 0)) return "accel_bias_sigma must be >= 0";
  if (!(initial_velocity_sigma > 0)) return "initial_velocity_sigma must be > 0";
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
  covariance_ = Eigen::Vector2d(position_sigma * position_sigma,
                                options_.initial_velocity_sigma * options_.initial_velocity_sigma)
                    .asDiagonal();
}

Eigen::Matrix2d FixFilter::CovarianceAt(double t) const {
  const double tau = std::max(0.0, t - time_);
  Eigen::Matrix2d f;
  f << 1.0, tau, 0.0, 1.0;
  const double q2 = options_.accel_noise_density * options_.accel_noise_density;
  const double b2 = options_.accel_bias_sigma * options_.accel_bias_sigma;
  const double t2 = tau * tau, t3 = t2 * tau, t4 = t3 * tau;
  Eigen::Matrix2d noise;
  noise << q2 * t3 / 3.0 + b2 * t4 / 4.0, q2 * t2 / 2.0 + b2 * t3 / 2.0,
      q2 * t2 / 2.0 + b2 * t3 / 2.0, q2 * tau + b2 * t2;
  return f * covariance_ * f.transpose() + noise;
}

double FixFilter::PositionSigmaAt(double t) const { return std::sqrt(CovarianceAt(t)(0, 0)); }

void FixFilter::Update(double t, double fix_sigma, const Eigen::Vector3d& fix,
                       Eigen::Vector3d* position, Eigen::Vector3d* velocity) {
  THROW_CHECK_MSG(started_, "FixFilter::Update before Start");
  THROW_CHECK_GT(fix_sigma, 0.0);
  const Eigen::Matrix2d p = CovarianceAt(t);
  const double s = p(0, 0) + fix_sigma * fix_sigma;
  const Eigen::Vector2d k = p.col(0) / s;
  const Eigen::Vector3d innovation = fix - *position;
  *position += k(0) * innovation;
  *velocity += k(1) * innovation;
  Eigen::Matrix2d i_kh = Eigen::Matrix2d::Identity();
  i_kh(0, 0) -= k(0);
  i_kh(1, 0) -= k(1);
  covariance_ = i_kh * p;
  covariance_ = 0.5 * (covariance_ + covariance_.transpose()).eval();
  time_ = std::max(time_, t);
}

}  // namespace amloc::online
