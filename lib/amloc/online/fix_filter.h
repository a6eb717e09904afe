// The flight loop's fusion of visual fixes with IMU dead reckoning, and the
// uncertainty of the dead-reckoned position while no fix arrives (issue 9:
// collisions in recovery).
//
// Model, per world axis (the three axes share one covariance: isotropic): the
// state x = (p, v) (m, m/s) is carried between fixes by sim::DeadReckoning,
// which integrates the IMU's specific force; the error of that acceleration is
// white noise of density q (m/s^2/sqrt(Hz)) plus a bias of standard deviation
// sigma_b (m/s^2) held over the interval. Over an interval tau without fix
//   P(t + tau) = F P F^T + q^2 [tau^3/3, tau^2/2; tau^2/2, tau]
//                        + sigma_b^2 [tau^4/4, tau^3/2; tau^3/2, tau^2],
//   F = [1, tau; 0, 1]
// (the bias term is the variance of the displacement b tau^2 / 2 and velocity
// b tau of a constant bias; between fixes 0.1 s apart it is negligible, over
// the seconds of a recovery it dominates). A fix z of the position with
// standard deviation r (m) at time t updates the dead-reckoned state (p, v)
// at t by the Kalman gain:
//   S = P00 + r^2,  K = P(:, 0) / S,  (p, v) <- (p, v) + K (z - p),
//   P <- (I - K [1 0]) P.
// So the velocity is corrected by K1 (z - p), a fraction of what a fix's
// innovation says, instead of being replaced by the difference of two noisy
// fixes; a fix after a long dead-reckoned stretch (P00 >> r^2) is taken
// nearly as it is.
//
// Accelerometer bias (estimate_accel_bias, default on since session 9): the
// state per axis is x = (p, v, b) with b the bias the dead reckoning
// subtracts from the accelerometer (it integrates accel - b), so
//   F = [1, tau, -tau^2/2; 0, 1, -tau; 0, 0, 1],
//   Q = q^2 [tau^3/3, tau^2/2, 0; tau^2/2, tau, 0; 0, 0, 0]
//     + w^2 [tau^5/20, tau^4/8, -tau^3/6; tau^4/8, tau^3/3, -tau^2/2;
//            -tau^3/6, -tau^2/2, tau]
// (w: the bias random walk, m/s^3/sqrt(Hz); the prior of b has standard
// deviation sigma_b and replaces the held-bias term above), H = [1, 0, 0].
// The bias is the IMU's, in the body frame: the update's world correction
// K2 (z - p) is rotated into the body by the fix's yaw (the body is level:
// body z = world z) and added to the body-frame estimate, whose norm is then
// clamped to max_accel_bias (a relocalisation's jump must not become a
// large bias). Each world axis has its own 3 x 3 covariance (session 18;
// before, one shared by the axes): position fixes update all three alike,
// so without other measurements they stay equal, and the navdata's
// velocity (x, y) and altitude (z) updates below tell them apart. The
// horizontal axes' rotation into each other by the yaw is not modelled in
// them (the p-b cross terms change under a rotation; the diagonal does
// not). Without the estimate, in session 8's random world 48 the
// dead-reckoned position of a hovering vehicle drifted 1 m in 5 s after
// tracking was lost.
//
// Navdata (session 18; drone_link.h LinkNavdata): a world velocity
// component v_a of standard deviation r is the update H = [0, 1, 0] of axis
// a's state (the body-frame flow velocity turned into the world by the yaw;
// isotropic noise stays isotropic under the turn); an altitude is H = [1, 0,
// 0] of the z axis alone.
#pragma once

#include <string>

#include <Eigen/Core>

namespace amloc::online {

struct FixFilterOptions {
  // Density of the white acceleration error of the dead reckoning
  // (m/s^2/sqrt(Hz), >= 0). The simulator's accelerometer has 0.02; the
  // default leaves room for what a real IMU adds (tilt, vibration).
  double accel_noise_density = 0.05;
  // Standard deviation of the accelerometer bias (m/s^2, >= 0): the
  // simulator's bias random walk (0.002 m/s^3/sqrt(Hz)) reaches 0.035 m/s^2
  // after 300 s.
  double accel_bias_sigma = 0.03;
  // Velocity standard deviation at the start (m/s, > 0): the vehicle
  // hovers after take-off and settle.
  double initial_velocity_sigma = 0.1;
  // Estimate the accelerometer bias (above); off: the bias is a fresh one
  // of accel_bias_sigma held over every interval between fixes (before
  // session 9).
  bool estimate_accel_bias = true;
  // Random walk of the bias (m/s^3/sqrt(Hz), >= 0): the simulator's is
  // 0.002; the default leaves room for a real IMU's temperature drift.
  double accel_bias_random_walk = 0.005;
  // Upper bound on the norm of the bias estimate (m/s^2, > 0).
  double max_accel_bias = 0.2;
  // "" if fine.
  std::string Check() const;
};

class FixFilter {
 public:
  explicit FixFilter(const FixFilterOptions& options = FixFilterOptions());

  // Starts at time t: position standard deviation position_sigma (m),
  // velocity options.initial_velocity_sigma.
  void Start(double t, double position_sigma);
  bool started() const { return started_; }
  // Time of the last Start or Update (s).
  double time() const { return time_; }
  // The covariance (position, velocity) of world axis `axis` (0, 1, 2; -1:
  // the axis of the largest position variance, the first on a tie)
  // propagated to t (t before time() is taken as time()).
  Eigen::Matrix2d CovarianceAt(double t, int axis = -1) const;
  // The same with the bias (position, velocity, bias; the bias row and
  // column are zero without estimate_accel_bias).
  Eigen::Matrix3d FullCovarianceAt(double t, int axis = -1) const;
  // sqrt(P00) at t (m) of the axis of the largest: the standard deviation
  // of the dead-reckoned position per axis, at its worst.
  double PositionSigmaAt(double t) const;
  // sqrt(P11) at t (m/s) of the axis of the largest velocity variance.
  double VelocitySigmaAt(double t) const;
  // The Kalman update by a fix `fix` (m) of standard deviation fix_sigma (m,
  // > 0) at time t of a body with yaw `yaw` (rad; it turns the bias
  // correction into the body frame): *position and *velocity hold the
  // dead-reckoned state at t on input, the corrected state on output; the
  // bias estimate is corrected too. Needs started().
  void Update(double t, double fix_sigma, const Eigen::Vector3d& fix, double yaw,
              Eigen::Vector3d* position, Eigen::Vector3d* velocity);
  // The update by a measured world velocity component `measured` (m/s) of
  // axis `axis` (0, 1, 2) with standard deviation sigma (m/s, > 0) at t,
  // and by a measured position component of one axis (m): the same
  // in/out state as Update. Need started().
  void UpdateVelocity(double t, int axis, double sigma, double measured, double yaw,
                      Eigen::Vector3d* position, Eigen::Vector3d* velocity);
  void UpdatePosition(double t, int axis, double sigma, double measured, double yaw,
                      Eigen::Vector3d* position, Eigen::Vector3d* velocity);
  // The accelerometer bias estimate (body frame, m/s^2) to subtract from
  // the samples; zero without estimate_accel_bias.
  const Eigen::Vector3d& accel_bias() const { return accel_bias_; }

 private:
  FixFilterOptions options_;
  bool started_ = false;
  double time_ = 0.0;
  // Propagates every axis to t (t > time_) and sets time_.
  void PropagateTo(double t);
  // One axis's update by the component `row` (0: position, 1: velocity).
  void UpdateAxis(double t, int axis, int row, double sigma, double measured, double yaw,
                  Eigen::Vector3d* position, Eigen::Vector3d* velocity);
  // Adds a world-frame correction of the bias (turned into the body by the
  // yaw) and clamps the estimate.
  void CorrectBias(const Eigen::Vector3d& world, double yaw);
  Eigen::Matrix3d Propagated(int axis, double t) const;
  Eigen::Matrix3d covariance_[3] = {Eigen::Matrix3d::Zero(), Eigen::Matrix3d::Zero(),
                                    Eigen::Matrix3d::Zero()};
  Eigen::Vector3d accel_bias_ = Eigen::Vector3d::Zero();
};

}  // namespace amloc::online
