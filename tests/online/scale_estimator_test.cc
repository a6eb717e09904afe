// ScaleEstimator: the metric scale of a map from the IMU. A simulated vehicle
// (sim::Vehicle) flies setpoints while turning, its IMU (sim::Imu) measures,
// and the "visual" fixes are its true positions scaled by a known lambda about
// a known centre: the estimator must give that lambda back (exactly without
// noise, within its own standard deviation with noise), the bias the IMU was
// given, no window across a break, and after a rescale the scale in the new
// units.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "amloc/online/scale_estimator.h"
#include "amloc/sim/vehicle.h"

namespace amloc::online {
namespace {

struct Scenario {
  double lambda = 1.08;
  Eigen::Vector3d centre{0.3, -0.2, 1.2};
  Eigen::Vector3d accel_bias = Eigen::Vector3d::Zero();
  double accel_noise = 0.0;     // m/s^2/sqrt(Hz)
  double fix_noise_m = 0.0;     // per axis
  double duration_s = 120.0;
  double fix_period_s = 0.1;
  // Fixes in [break_from, break_to) are not given, and Break() is called at
  // break_from; fixes from break_to on carry `jump` added (a relocalisation
  // that moved the map).
  double break_from = -1.0, break_to = -1.0;
  Eigen::Vector3d jump = Eigen::Vector3d::Zero();
  // At rescale_at, Rescale(rescale_by) and the fixes from then on scaled.
  double rescale_at = -1.0, rescale_by = 1.0;
  // Feed the vehicle's true velocity as the instrument (every 0.1 s): it
  // knows nothing of the IMU's and the fixes' noise.
  bool instrument = false;
  uint64_t seed = 3;
};

// Flies a zigzag of setpoints 1.5 m apart every 4 s, turning by 0.7 rad at
// each, feeds the estimator, and returns it.
ScaleEstimator Fly(const Scenario& sc, ScaleEstimatorOptions eo = ScaleEstimatorOptions()) {
  sim::VehicleOptions vo;
  vo.wind_stddev = 0.0;
  sim::Vehicle vehicle(vo, Eigen::Vector3d(0, 0, 1.2), 0.0);
  sim::ImuOptions io = sim::ImuOptions::Perfect();
  io.initial_accel_bias = sc.accel_bias;
  io.accel_noise_density = sc.accel_noise;
  io.seed = sc.seed;
  sim::Imu imu(io);
  ScaleEstimator est(eo);
  std::mt19937_64 rng(sc.seed);
  std::normal_distribution<double> n01;
  double next_fix = 0.0;
  double next_setpoint = 0.0;
  int leg = 0;
  double scale = sc.lambda;
  bool broke = false, rescaled = false;
  while (vehicle.state().time < sc.duration_s) {
    if (vehicle.state().time >= next_setpoint) {
      const double x = (leg % 2 == 0) ? 1.5 : 0.0;
      const double y = 0.8 * ((leg / 2) % 3) - 0.8;
      const double z = 1.2 + 0.3 * ((leg % 3) - 1);
      vehicle.SetSetpoint(Eigen::Vector3d(x, y, z), 0.7 * leg);
      ++leg;
      next_setpoint += 4.0;
    }
    const double yaw0 = vehicle.state().yaw;
    vehicle.Step();
    est.AddImu(imu.Measure(vehicle), yaw0);
    const double t = vehicle.state().time;
    if (t + 1e-9 >= next_fix) {
      next_fix += sc.fix_period_s;
      if (sc.instrument) est.AddInstrument(t, vehicle.state().velocity);
      if (sc.break_from >= 0 && t >= sc.break_from && t < sc.break_to) {
        if (!broke) est.Break();
        broke = true;
        continue;
      }
      if (sc.rescale_at >= 0 && t >= sc.rescale_at && !rescaled) {
        est.Rescale(sc.rescale_by, sc.centre);
        scale *= sc.rescale_by;
        rescaled = true;
      }
      Eigen::Vector3d p = sc.centre + scale * (vehicle.state().position - sc.centre);
      if (sc.break_to >= 0 && t >= sc.break_to) p += sc.jump;
      if (sc.fix_noise_m > 0) p += sc.fix_noise_m * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
      est.AddFix(t, p);
    }
  }
  return est;
}

TEST(ScaleEstimator, ExactDataGiveTheScaleBack) {
  Scenario sc;
  const ScaleEstimator est = Fly(sc);
  const auto e = est.Estimate();
  ASSERT_TRUE(e.has_value());
  // 120 s of 2 s windows, the first anchor 0.3 s in: 59 windows.
  EXPECT_EQ(e->windows, 59);
  // The fixes are exact; the velocity fits are straight lines through a
  // curved trajectory, which is the only error.
  EXPECT_NEAR(e->lambda, 1.08, 0.002);
  EXPECT_NEAR(e->accel_bias.norm(), 0.0, 0.01);
  EXPECT_EQ(e->instrument_correlation, 0.0);  // no instrument: least squares
}

TEST(ScaleEstimator, EstimatesTheScaleAndTheBiasTogether) {
  Scenario sc;
  sc.lambda = 0.91;
  sc.accel_bias = Eigen::Vector3d(0.04, -0.03, 0.02);
  const auto e = Fly(sc).Estimate();
  ASSERT_TRUE(e.has_value());
  EXPECT_NEAR(e->lambda, 0.91, 0.002);
  EXPECT_NEAR(e->accel_bias.x(), 0.04, 0.005);
  EXPECT_NEAR(e->accel_bias.y(), -0.03, 0.005);
  EXPECT_NEAR(e->accel_bias.z(), 0.02, 0.005);
}

TEST(ScaleEstimator, NoisyDataStayWithinTheStatedSigma) {
  // The simulator's accelerometer noise and a centimetre of fix noise; the
  // instrument, as the flight loop gives it.
  Scenario sc;
  sc.instrument = true;
  sc.accel_noise = 0.02;
  sc.fix_noise_m = 0.01;
  sc.duration_s = 240.0;
  sc.accel_bias = Eigen::Vector3d(0.02, 0.01, -0.01);
  int within = 0;
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    sc.seed = seed;
    const auto e = Fly(sc).Estimate();
    ASSERT_TRUE(e.has_value());
    EXPECT_GT(e->sigma, 0.0);
    EXPECT_LT(e->sigma, 0.03);
    EXPECT_NEAR(e->lambda, 1.08, 4.0 * e->sigma) << "seed " << seed;
    // The true velocity is a strong instrument for the IMU's velocity change.
    EXPECT_GT(e->instrument_correlation, 0.9);
    EXPECT_LE(e->instrument_correlation, 1.0);
    if (std::abs(e->lambda - 1.08) <= 2.0 * e->sigma) ++within;
  }
  // About 95 % within 2 sigma if the sigma is honest: at least 7 of 10.
  EXPECT_GE(within, 7);
}

// Noise in the regressor (the IMU's velocity change) pulls least squares
// toward zero; the instrument does not care. A noisy accelerometer (0.05
// m/s^2/sqrt(Hz), 2.5 times the simulator's) over 10 flights.
TEST(ScaleEstimator, ImuNoiseBiasesLeastSquaresButNotTheInstrument) {
  Scenario sc;
  sc.accel_noise = 0.05;
  sc.fix_noise_m = 0.005;
  sc.duration_s = 240.0;
  double ls = 0.0, iv = 0.0;
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    sc.seed = seed;
    sc.instrument = false;
    const auto a = Fly(sc).Estimate();
    sc.instrument = true;
    const auto b = Fly(sc).Estimate();
    ASSERT_TRUE(a.has_value() && b.has_value());
    ls += a->lambda / 10.0;
    iv += b->lambda / 10.0;
  }
  EXPECT_LT(ls, 1.08 * 0.99) << ls;  // at least 1 % low (1.3 % here)
  EXPECT_NEAR(iv, 1.08, 0.006) << iv;
}

TEST(ScaleEstimator, NoWindowSpansABreak) {
  Scenario whole;
  const int all = Fly(whole).windows();
  Scenario sc;
  sc.break_from = 50.0;
  sc.break_to = 60.0;
  // A jump of the map at the break: a window across it would see a
  // velocity change of about 0.5 m/s that the IMU did not.
  sc.jump = Eigen::Vector3d(1.0, 0.0, 0.0);
  const ScaleEstimator est = Fly(sc);
  EXPECT_LT(est.windows(), all - 4);
  const auto e = est.Estimate();
  ASSERT_TRUE(e.has_value());
  EXPECT_NEAR(e->lambda, 1.08, 0.002);
}

TEST(ScaleEstimator, AfterARescaleTheEstimateIsInTheNewUnits) {
  Scenario sc;
  sc.rescale_at = 60.0;
  sc.rescale_by = 1.0 / 1.08;
  const auto e = Fly(sc).Estimate();
  ASSERT_TRUE(e.has_value());
  EXPECT_NEAR(e->lambda, 1.0, 0.002);
  EXPECT_GE(e->windows, 57);
}

TEST(ScaleEstimator, CorrectionRules) {
  ScaleEstimatorOptions o;  // 30 windows, 1 %, 2 %, 3 sigma
  ScaleEstimator est(o);
  ScaleEstimate e;
  e.lambda = 1.05;
  e.sigma = 0.005;
  e.windows = 30;
  EXPECT_TRUE(est.WantsCorrection(e));
  e.windows = 29;
  EXPECT_FALSE(est.WantsCorrection(e));  // too few windows
  e.windows = 30;
  e.sigma = 0.011;
  EXPECT_FALSE(est.WantsCorrection(e));  // not precise enough
  e.sigma = 0.005;
  e.lambda = 1.015;
  EXPECT_FALSE(est.WantsCorrection(e));  // off by less than 2 %
  e.lambda = 0.975;
  e.sigma = 0.009;
  EXPECT_FALSE(est.WantsCorrection(e));  // 2.5 % is under 3 sigma
  e.sigma = 0.008;
  EXPECT_TRUE(est.WantsCorrection(e));   // 2.5 % > 2.4 %
  EXPECT_FALSE(ScaleEstimator().Estimate().has_value());
  // A large correction known to 1.4 %: only with max_sigma_per_correction.
  e.lambda = 0.915;
  e.sigma = 0.014;
  EXPECT_FALSE(est.WantsCorrection(e));
  o.max_sigma_per_correction = 0.25;
  const ScaleEstimator relaxed(o);
  EXPECT_TRUE(relaxed.WantsCorrection(e));  // 0.014 <= 0.25 x 0.085
  e.sigma = 0.022;
  EXPECT_FALSE(relaxed.WantsCorrection(e));  // 0.022 > 0.02125
  e.lambda = 1.05;
  e.sigma = 0.013;
  EXPECT_FALSE(relaxed.WantsCorrection(e));  // 0.013 > 1.05 % and > 0.25 x 0.05
  e.sigma = 0.012;
  EXPECT_TRUE(relaxed.WantsCorrection(e));   // 0.012 <= 0.25 x 0.05
}

TEST(ScaleEstimator, OptionsCheck) {
  EXPECT_EQ(ScaleEstimatorOptions().Check(), "");
  ScaleEstimatorOptions o;
  o.window_s = 0;
  o.min_fit_fixes = 2;
  EXPECT_EQ(o.Check(), "window_s must be > 0; min_fit_fixes must be >= 3");
  o = ScaleEstimatorOptions();
  o.max_relative_sigma = std::nan("");
  EXPECT_EQ(o.Check(), "max_relative_sigma must be > 0");
  o = ScaleEstimatorOptions();
  o.max_sigma_per_correction = -0.1;
  EXPECT_EQ(o.Check(), "max_sigma_per_correction must be >= 0");
}

}  // namespace
}  // namespace amloc::online
