#include "amloc/online/scale_estimator.h"

#include <algorithm>
#include <cmath>
#include <vector>
#include <sstream>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <Eigen/Geometry>

namespace amloc::online {

std::string ScaleEstimatorOptions::Check() const {
  std::ostringstream e;
  if (!(window_s > 0)) e << "window_s must be > 0; ";
  if (!(velocity_halfwidth_s > 0)) e << "velocity_halfwidth_s must be > 0; ";
  if (min_fit_fixes < 3) e << "min_fit_fixes must be >= 3; ";
  if (!(gravity > 0)) e << "gravity must be > 0; ";
  if (min_windows < 2) e << "min_windows must be >= 2; ";
  if (!(max_relative_sigma > 0)) e << "max_relative_sigma must be > 0; ";
  if (!(min_correction >= 0)) e << "min_correction must be >= 0; ";
  if (!(min_correction_sigmas >= 0)) e << "min_correction_sigmas must be >= 0; ";
  if (!(max_sigma_per_correction >= 0)) e << "max_sigma_per_correction must be >= 0; ";
  std::string s = e.str();
  if (!s.empty()) s.resize(s.size() - 2);
  return s;
}

ScaleEstimator::ScaleEstimator(const ScaleEstimatorOptions& options) : options_(options) {}

void ScaleEstimator::AddImu(const sim::ImuSample& s, double yaw) {
  const Eigen::Matrix3d r = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  if (integrals_.empty()) {
    // The integrals start at the beginning of the first sample's step.
    total_.t = s.time - s.dt;
    integrals_.push_back(total_);
  }
  // Dead reckoning's discretisation: v <- v + a dt, p <- p + v dt.
  total_.t = s.time;
  total_.v += (r * s.accel + Eigen::Vector3d(0, 0, -options_.gravity)) * s.dt;
  total_.d += total_.v * s.dt;
  total_.r += r * s.dt;
  total_.e += total_.r * s.dt;
  integrals_.push_back(total_);
  while (integrals_.size() > 2 && integrals_[1].t < s.time - KeepSeconds()) integrals_.pop_front();
  TryAnchor();
}

double ScaleEstimator::KeepSeconds() const {
  return options_.window_s + 2.0 * options_.velocity_halfwidth_s + 5.0;
}

void ScaleEstimator::AddFix(double t, const Eigen::Vector3d& position) {
  if (!chain_open_) {
    chain_open_ = true;
    fixes_.clear();
    last_anchor_.reset();
    next_anchor_t_ = t + options_.velocity_halfwidth_s;
  }
  fixes_.push_back(Fix{t, position});
  TryAnchor();
}

void ScaleEstimator::Break() {
  chain_open_ = false;
  fixes_.clear();
  last_anchor_.reset();
}

void ScaleEstimator::AddInstrument(double t, const Eigen::Vector3d& u) {
  instruments_.push_back(Instrument{t, u});
  has_instrument_ = true;
  while (instruments_.size() > 2 && instruments_[1].t < t - KeepSeconds()) instruments_.pop_front();
}

Eigen::Vector3d ScaleEstimator::InstrumentMean(double t0, double t1) const {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double total = 0.0;
  for (size_t i = 0; i < instruments_.size(); ++i) {
    const double a = std::max(t0, instruments_[i].t);
    const double b = std::min(t1, i + 1 < instruments_.size() ? instruments_[i + 1].t : t1);
    if (b > a) {
      sum += (b - a) * instruments_[i].u;
      total += b - a;
    }
  }
  return total > 0 ? Eigen::Vector3d(sum / total) : Eigen::Vector3d::Zero();
}

void ScaleEstimator::Rescale(double s, const Eigen::Vector3d& centre) {
  // y = dv is in map units: every y-side sum scales (the instrument may be
  // in any units, old windows' included).
  for (Fix& f : fixes_) f.p = centre + s * (f.p - centre);
  if (last_anchor_) last_anchor_->v *= s;
  xty_ *= s;
  zty_ *= s;
  yty_ *= s * s;
}

bool ScaleEstimator::IntegralAt(double t, Eigen::Vector3d* d, Eigen::Matrix3d* e) const {
  if (integrals_.empty() || t < integrals_.front().t || t > integrals_.back().t) return false;
  const auto hi = std::lower_bound(integrals_.begin(), integrals_.end(), t,
                                   [](const Integral& i, double x) { return i.t < x; });
  if (hi == integrals_.begin()) {
    *d = hi->d;
    *e = hi->e;
    return true;
  }
  const Integral& p = *(hi - 1);
  const Integral& q = *hi;
  // Within a step the velocity is constant: D and E are linear there.
  const double w = q.t > p.t ? (t - p.t) / (q.t - p.t) : 1.0;
  *d = p.d + w * (q.d - p.d);
  *e = p.e + w * (q.e - p.e);
  return true;
}

int ScaleEstimator::AnchorAt(double t, Anchor* an) const {
  const double h = options_.velocity_halfwidth_s;
  struct Sample {
    double t;
    const Eigen::Vector3d* p;
    Eigen::Vector3d d;
    Eigen::Matrix3d e;
  };
  std::vector<Sample> in;
  int before = 0, after = 0;
  for (const Fix& f : fixes_) {
    if (f.t < t - h || f.t > t + h) continue;
    Sample x{f.t, &f.p, Eigen::Vector3d::Zero(), Eigen::Matrix3d::Zero()};
    if (!IntegralAt(f.t, &x.d, &x.e)) return integrals_.empty() || f.t > integrals_.back().t ? -1 : -2;
    in.push_back(x);
    if (f.t < t) ++before;
    if (f.t > t) ++after;
  }
  const int n = static_cast<int>(in.size());
  if (n < options_.min_fit_fixes || before == 0 || after == 0) return 0;
  double tm = 0.0;
  for (const Sample& x : in) tm += x.t;
  tm /= n;
  double stt = 0.0;
  for (const Sample& x : in) stt += (x.t - tm) * (x.t - tm);
  if (!(stt > 0)) return 0;
  // The slope of a least-squares line is sum (t_i - tm) y_i / stt.
  an->t = t;
  an->u = InstrumentMean(t - h, t + h);
  an->v.setZero();
  an->d.setZero();
  an->e.setZero();
  for (const Sample& x : in) {
    const double w = (x.t - tm) / stt;
    an->v += w * *x.p;
    an->d += w * x.d;
    an->e += w * x.e;
  }
  return 1;
}

void ScaleEstimator::TryAnchor() {
  const double h = options_.velocity_halfwidth_s;
  while (chain_open_ && !fixes_.empty() && fixes_.back().t >= next_anchor_t_ + h) {
    Anchor an;
    const int got = AnchorAt(next_anchor_t_, &an);
    if (got == -1) return;  // the IMU has not caught up with the fixes: later
    if (got != 1) {
      // Too few fixes around it (dropped frames), or no IMU for them: the
      // chain starts again at the newest fix.
      last_anchor_.reset();
      next_anchor_t_ = fixes_.back().t + h;
      continue;
    }
    if (last_anchor_) {
      Eigen::Matrix<double, 3, 4> rows;
      rows.col(0) = an.d - last_anchor_->d;
      rows.rightCols<3>() = -(an.e - last_anchor_->e);
      const Eigen::Vector3d y = an.v - last_anchor_->v;
      Eigen::Matrix<double, 3, 4> z = rows;
      z.col(0) = an.u - last_anchor_->u;
      xtx_ += rows.transpose() * rows;
      xty_ += rows.transpose() * y;
      yty_ += y.squaredNorm();
      ztx_ += z.transpose() * rows;
      ztz_ += z.transpose() * z;
      zty_ += z.transpose() * y;
      ++windows_;
    }
    last_anchor_ = an;
    next_anchor_t_ += options_.window_s;
    while (!fixes_.empty() && fixes_.front().t < next_anchor_t_ - h - 1e-9) fixes_.pop_front();
  }
}

std::optional<ScaleEstimate> ScaleEstimator::Estimate() const {
  if (windows_ < 2) return std::nullopt;
  Eigen::Vector4d theta;
  Eigen::Matrix4d cov_unit;  // the covariance over sigma^2
  if (has_instrument_) {
    const Eigen::FullPivLU<Eigen::Matrix4d> lu(ztx_);
    if (!lu.isInvertible() || lu.rcond() < 1e-12) return std::nullopt;
    theta = lu.solve(zty_);
    const Eigen::Matrix4d inv = lu.inverse();
    cov_unit = inv * ztz_ * inv.transpose();
  } else {
    const Eigen::LDLT<Eigen::Matrix4d> ldlt(xtx_);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 1e-12)) return std::nullopt;
    theta = ldlt.solve(xty_);
    cov_unit = ldlt.solve(Eigen::Matrix4d::Identity());
  }
  if (!theta.allFinite() || !(theta(0) > 0)) return std::nullopt;
  const double rss = std::max(0.0, yty_ - 2.0 * theta.dot(xty_) + theta.dot(xtx_ * theta));
  const double dof = 3.0 * windows_ - 4.0;
  ScaleEstimate e;
  e.lambda = theta(0);
  e.sigma = std::sqrt(rss / dof * std::max(0.0, cov_unit(0, 0)));
  e.accel_bias = theta.tail<3>() / theta(0);
  e.windows = windows_;
  if (has_instrument_ && ztz_(0, 0) > 0 && xtx_(0, 0) > 0)
    e.instrument_correlation = ztx_(0, 0) / std::sqrt(ztz_(0, 0) * xtx_(0, 0));
  return e;
}

bool ScaleEstimator::WantsCorrection(const ScaleEstimate& e) const {
  const double off = std::abs(e.lambda - 1.0);
  const bool precise = e.sigma <= options_.max_relative_sigma * e.lambda ||
                       e.sigma <= options_.max_sigma_per_correction * off;
  return e.windows >= options_.min_windows && precise && off >= options_.min_correction &&
         off >= options_.min_correction_sigmas * e.sigma;
}

}  // namespace amloc::online
