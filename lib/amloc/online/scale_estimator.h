// The metric scale of the visual map, estimated from the IMU during the
// flight (our extension, session 15; FlightOptions::scale_estimation).
//
// Why: the map's scale is fixed once, at initialisation, by the baseline the
// IMU dead-reckoned over the sideways manoeuvre (about 1.5 s), and the
// velocity and accelerometer bias that dead reckoning starts from are not
// known. In the batch's 100 random worlds (`paper-q-fa-subn`) the tracked
// trajectory is a scaled copy of the true one by a factor that is set in the
// first seconds and stays: |s - 1| has a median of 2.7 %, a 90th percentile
// of 7 % and a maximum of 11 % (seed 48: 1.11, so the estimate is 0.5 m off
// 4.5 m from the start, with tracking good; its contact came from it).
//
// Model. The visual fixes p_v (body positions in the map) are a scaled copy
// of the true positions about the start, p_v = c0 + lambda (p - c0), lambda
// the map units per metre. The true position is
//   p(t) = p(t_r) + v(t_r) (t - t_r) + D(t) - E(t) b,
//   D = the double integral of (R(yaw) f + g),  E = the double integral of R(yaw)
// from a reference time t_r (dead reckoning's discretisation, sim/vehicle.h),
// with f the accelerometer's specific force (body frame), b its bias (body
// frame, constant over the flight here), R(yaw) the level body's rotation at
// the dead-reckoned yaw, g = (0, 0, -gravity). The velocity the fixes show
// at an anchor time t is the slope of a straight-line fit to the fixes
// within +- velocity_halfwidth_s of t (at least min_fit_fixes, some on each
// side); the fit is linear in the positions, so with S the same fit's slope
// applied to D and E at the same fix times,
//   slope(p_v) = lambda (v(t_r) + S(D) - S(E) b),
// and between two anchors t0 < t1 the unknown v(t_r) drops out:
//   dv = slope_t1(p_v) - slope_t0(p_v) = lambda dS(D) - dS(E) c,  c = lambda b,
// exact for any trajectory (the fit's smoothing is on both sides). Each such
// window gives three linear equations y = X theta in theta = (lambda, c),
// X = [dS(D), -dS(E)].
//   Least squares is biased here: dS(D) carries the accelerometer's white
//   noise (a velocity random walk, q^2 window_s per axis), and noise in a
//   regressor pulls the slope toward zero: in the flight test of a map 6 %
//   too large least squares said 1.03 (random seed 48: 1.09 for 1.11). So
//   when the caller gives an instrument, a velocity it commanded
//   (AddInstrument: the reference's feed-forward velocity, which the vehicle
//   follows and which knows nothing of the IMU's or the camera's noise),
//   lambda is the instrumental-variables
//   estimate: Z = [dU, -dS(E)] with dU the change of the instrument's mean
//   over the same fit windows, theta = (Z^T X)^-1 Z^T y, covariance
//   sigma^2 (Z^T X)^-1 Z^T Z (X^T Z)^-1, sigma^2 the residual variance
//   (3 n - 4 degrees of freedom). Without instrument samples it is least
//   squares, covariance sigma^2 (X^T X)^-1.
//   Windows are window_s long and follow each other (the end of one is the
//   start of the next) as long as the fixes continue: Break() (tracking not
//   good, a relocalisation, a jump of the map) ends the chain, and no window
//   spans it.
//   Every window is kept: one without acceleration says little about
//     lambda and adds to the residual's degrees of freedom.
// Rescale(s) says that the map (and with it the fixes) was scaled by s about
// c0: the stored fixes are scaled, and the accumulated equations too (each
// dv_v is multiplied by s, so theta becomes s theta), so the estimate goes
// on in the new units and says lambda = s lambda_old.
//
// Left out: tilt (the simulated body stays level; a real quadrotor's
// accelerometer sees its tilt, which the level model would take for a
// horizontal acceleration), a scale that drifts during the flight (every
// window counts the same), and the correlation of neighbouring windows
// through their shared velocity fit (the standard deviation ignores it).
#pragma once

#include <deque>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "amloc/sim/vehicle.h"

namespace amloc::online {

struct ScaleEstimatorOptions {
  double window_s = 2.0;               // > 0
  double velocity_halfwidth_s = 0.3;   // > 0
  int min_fit_fixes = 4;               // >= 3
  double gravity = 9.81;               // m/s^2, > 0
  // When the flight loop applies a correction (FlightLoop): at least
  // min_windows windows, a relative standard deviation of lambda at most
  // max_relative_sigma, and |lambda - 1| at least min_correction and at
  // least min_correction_sigmas standard deviations. With 10 windows and
  // 1.5 % two flights of 100 ended further from scale 1 (random seed 74 by
  // 4.5 %, corrected after a link lag: the map grown after a lag need not
  // share one scale; docs/online.md, "Metric scale").
  int min_windows = 30;
  double max_relative_sigma = 0.01;
  double min_correction = 0.02;
  double min_correction_sigmas = 3.0;
  // A large correction need not be known to max_relative_sigma (session
  // 16): with max_sigma_per_correction f > 0 a sigma up to f |lambda - 1|
  // is precise enough too (random seed 59: 0.915 +- 0.014 over 130 windows
  // was never corrected under the 1 % rule). 0: the 1 % rule alone.
  double max_sigma_per_correction = 0.0;
  // "" if fine.
  std::string Check() const;
};

struct ScaleEstimate {
  double lambda = 1.0;  // map units per metre
  double sigma = 0.0;   // standard deviation of lambda
  Eigen::Vector3d accel_bias = Eigen::Vector3d::Zero();  // b = c / lambda (body, m/s^2)
  int windows = 0;
  // The instrument's strength: the correlation (about zero) of dU with dS(D)
  // over the windows' rows; 0 without an instrument.
  double instrument_correlation = 0.0;
};

class ScaleEstimator {
 public:
  explicit ScaleEstimator(const ScaleEstimatorOptions& options = ScaleEstimatorOptions());

  // One IMU sample (samples in time order, each once); yaw: the body's yaw at
  // the start of the sample's step (what dead reckoning rotates it by).
  void AddImu(const sim::ImuSample& sample, double yaw);
  // The instrument at time t (a velocity the caller commanded, any units;
  // in time order, e.g. once per control tick): held until the next sample.
  void AddInstrument(double t, const Eigen::Vector3d& u);
  // A visual fix of the body position (map units) at time t (fixes in time
  // order). Fixes may run ahead of the IMU samples (or behind them): an
  // anchor is taken once the IMU has reached every fix of its fit.
  void AddFix(double t, const Eigen::Vector3d& position);
  // No window spans the time up to the next fix.
  void Break();
  // The map was scaled by s about its centre: see the header.
  void Rescale(double s, const Eigen::Vector3d& centre);

  // nullopt until there are 2 windows (more than the 4 unknowns' worth).
  std::optional<ScaleEstimate> Estimate() const;
  // Whether `e` asks for a correction under the options' rules.
  bool WantsCorrection(const ScaleEstimate& e) const;
  int windows() const { return windows_; }

 private:
  struct Fix {
    double t;
    Eigen::Vector3d p;
  };
  struct Integral {  // cumulative up to the end of a sample
    double t;
    Eigen::Vector3d v;  // integral of R f + g
    Eigen::Vector3d d;  // its integral (D)
    Eigen::Matrix3d r;  // integral of R
    Eigen::Matrix3d e;  // its integral (E)
  };
  struct Anchor {
    double t;
    Eigen::Vector3d v;  // slope of the fixes
    Eigen::Vector3d d;  // the same slope of D
    Eigen::Matrix3d e;  // and of E
    Eigen::Vector3d u;  // mean of the instrument over the fit window
  };
  struct Instrument {
    double t;
    Eigen::Vector3d u;
  };
  // The time-weighted mean of the instrument over [t0, t1] (held values).
  Eigen::Vector3d InstrumentMean(double t0, double t1) const;
  // D and E at t, interpolated within the sample's step (linear there).
  bool IntegralAt(double t, Eigen::Vector3d* d, Eigen::Matrix3d* e) const;
  // 1: the anchor's slopes; 0: too few fixes; -1: the IMU has not reached
  // the fixes yet; -2: the fixes start before the IMU.
  int AnchorAt(double t, Anchor* anchor) const;
  void TryAnchor();
  // How far back (s) the IMU integrals and the instrument are kept: what the
  // open window and its velocity fits can still ask for.
  double KeepSeconds() const;

  ScaleEstimatorOptions options_;
  std::deque<Fix> fixes_;
  std::deque<Integral> integrals_;
  Integral total_{0.0, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Matrix3d::Zero(),
                  Eigen::Matrix3d::Zero()};
  std::optional<Anchor> last_anchor_;
  double next_anchor_t_ = 0.0;
  bool chain_open_ = false;
  std::deque<Instrument> instruments_;
  bool has_instrument_ = false;
  // Normal equations of theta = (lambda, c): X^T X, X^T y, y^T y, and with
  // the instrument Z^T X, Z^T Z, Z^T y.
  Eigen::Matrix4d xtx_ = Eigen::Matrix4d::Zero();
  Eigen::Vector4d xty_ = Eigen::Vector4d::Zero();
  double yty_ = 0.0;
  Eigen::Matrix4d ztx_ = Eigen::Matrix4d::Zero();
  Eigen::Matrix4d ztz_ = Eigen::Matrix4d::Zero();
  Eigen::Vector4d zty_ = Eigen::Vector4d::Zero();
  int windows_ = 0;
};

}  // namespace amloc::online
