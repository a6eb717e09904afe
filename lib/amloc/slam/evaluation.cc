#include "amloc/slam/evaluation.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include "amloc/core/check.h"
#include "amloc/core/error.h"

namespace amloc::slam {

std::string EvalOptions::Check() const {
  if (!(max_dt_s >= 0) || !(max_gap_s >= 0)) return "max_dt_s and max_gap_s must be >= 0";
  if (rpe_delta < 1) return "rpe_delta must be >= 1";
  return "";
}

std::optional<Sim3d> UmeyamaAlignment(const std::vector<Eigen::Vector3d>& src,
                                      const std::vector<Eigen::Vector3d>& dst, bool with_scale) {
  THROW_CHECK_EQ(src.size(), dst.size());
  const size_t n = src.size();
  if (n < 3) return std::nullopt;
  Eigen::Vector3d mu_p = Eigen::Vector3d::Zero(), mu_q = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    mu_p += src[i];
    mu_q += dst[i];
  }
  mu_p /= static_cast<double>(n);
  mu_q /= static_cast<double>(n);
  Eigen::Matrix3d sigma = Eigen::Matrix3d::Zero();
  double var_p = 0;
  for (size_t i = 0; i < n; ++i) {
    sigma += (dst[i] - mu_q) * (src[i] - mu_p).transpose();
    var_p += (src[i] - mu_p).squaredNorm();
  }
  sigma /= static_cast<double>(n);
  var_p /= static_cast<double>(n);
  if (!(var_p > 1e-20 * (1.0 + mu_p.squaredNorm()))) return std::nullopt;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(sigma, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) S(2, 2) = -1;
  Sim3d out;
  out.rotation = svd.matrixU() * S * svd.matrixV().transpose();
  out.scale = with_scale ? (svd.singularValues().asDiagonal() * S).trace() / var_p : 1.0;
  out.translation = mu_q - out.scale * out.rotation * mu_p;
  return out;
}

namespace {

// Ground truth at time t (see header), or nullopt.
std::optional<Rigid3d> TruthAt(const std::vector<TimedPose>& gt, timestamp_t t,
                               const EvalOptions& o) {
  auto it = std::lower_bound(gt.begin(), gt.end(), t,
                             [](const TimedPose& p, timestamp_t x) { return p.timestamp_ns < x; });
  const double max_dt = o.max_dt_s * 1e9, max_gap = o.max_gap_s * 1e9;
  if (it != gt.end() && it->timestamp_ns == t) return it->world_from_cam;
  if (it != gt.end() && it != gt.begin()) {
    const auto& b = *it;
    const auto& a = *(it - 1);
    if (static_cast<double>(b.timestamp_ns - a.timestamp_ns) <= max_gap) {
      const double u = static_cast<double>(t - a.timestamp_ns) /
                       static_cast<double>(b.timestamp_ns - a.timestamp_ns);
      Rigid3d r;
      r.translation = (1 - u) * a.world_from_cam.translation + u * b.world_from_cam.translation;
      r.rotation = a.world_from_cam.rotation.slerp(u, b.world_from_cam.rotation);
      return r;
    }
  }
  const TimedPose* nearest = nullptr;
  double best = max_dt;
  for (auto j : {it, it == gt.begin() ? gt.end() : it - 1}) {
    if (j == gt.end()) continue;
    const double dt = std::abs(static_cast<double>(j->timestamp_ns - t));
    if (dt <= best) {
      best = dt;
      nearest = &*j;
    }
  }
  if (nearest) return nearest->world_from_cam;
  return std::nullopt;
}

double Rmse(const std::vector<double>& v) {
  if (v.empty()) return 0;
  double s = 0;
  for (double x : v) s += x * x;
  return std::sqrt(s / static_cast<double>(v.size()));
}

}  // namespace

TrajectoryErrors EvaluateTrajectory(const std::vector<TimedPose>& estimate,
                                    const std::vector<TimedPose>& truth, const EvalOptions& o) {
  THROW_CHECK_MSG(o.Check().empty(), o.Check());
  TrajectoryErrors e;
  e.with_scale = o.with_scale;
  e.num_estimated = static_cast<int>(estimate.size());
  std::vector<Rigid3d> est, gt;
  std::vector<Eigen::Vector3d> p, q;
  for (const auto& pose : estimate) {
    const auto t = TruthAt(truth, pose.timestamp_ns, o);
    if (!t) continue;
    est.push_back(pose.world_from_cam);
    gt.push_back(*t);
    p.push_back(pose.world_from_cam.translation);
    q.push_back(t->translation);
    e.timestamps.push_back(pose.timestamp_ns);
  }
  e.num_poses = static_cast<int>(est.size());
  const auto align = UmeyamaAlignment(p, q, o.with_scale);
  if (!align) {
    throw InputError("trajectory", "", "timestamps",
                     std::to_string(e.num_poses) +
                         " poses associate with the ground truth (need >= 3 distinct)");
  }
  e.alignment = *align;
  const Eigen::Quaterniond rot(align->rotation);
  std::vector<Rigid3d> aligned;
  for (size_t i = 0; i < est.size(); ++i) {
    Rigid3d a(rot * est[i].rotation, *align * est[i].translation);
    aligned.push_back(a);
    e.estimated_aligned.push_back(a.translation);
    e.truth.push_back(q[i]);
    e.ate.push_back((a.translation - q[i]).norm());
    if (i > 0) e.truth_length_m += (q[i] - q[i - 1]).norm();
  }
  e.ate_rmse = Rmse(e.ate);
  double sum = 0;
  for (double x : e.ate) sum += x;
  e.ate_mean = sum / static_cast<double>(e.ate.size());
  std::vector<double> sorted = e.ate;
  std::sort(sorted.begin(), sorted.end());
  e.ate_median = sorted[sorted.size() / 2];
  e.ate_max = sorted.back();
  std::vector<double> rt, rr;
  for (size_t i = 0; i + o.rpe_delta < aligned.size(); ++i) {
    const size_t j = i + o.rpe_delta;
    const Rigid3d dq = gt[i].Inverse() * gt[j];
    const Rigid3d dp = aligned[i].Inverse() * aligned[j];
    const Rigid3d err = dq.Inverse() * dp;
    rt.push_back(err.translation.norm());
    rr.push_back(Eigen::AngleAxisd(err.rotation.normalized()).angle() * 180.0 / M_PI);
  }
  e.rpe_pairs = static_cast<int>(rt.size());
  e.rpe_trans_rmse = Rmse(rt);
  e.rpe_rot_rmse_deg = Rmse(rr);
  return e;
}

}  // namespace amloc::slam
