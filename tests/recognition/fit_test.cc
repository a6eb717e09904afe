#include "amloc/recognition/fit.h"

#include <cmath>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/core/rng.h"
#include "amloc/measures/recognition_model.h"

namespace amloc::recognition {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(PScale, ClosedFormValues) {
  const Breakpoints S = {0.1, 0.2, 1.5, 2.5};
  EXPECT_EQ(PScale(0.05, S), 0.0);
  EXPECT_EQ(PScale(0.1, S), 0.0);
  EXPECT_NEAR(PScale(0.15, S), 0.5, 1e-12);
  EXPECT_EQ(PScale(1.0, S), 1.0);
  EXPECT_NEAR(PScale(2.0, S), 0.5, 1e-12);
  EXPECT_EQ(PScale(3.0, S), 0.0);
  // S_2 = S0 * 4 = [0.4, 0.8, 6, 10]: s = 0.6 is half-way up.
  EXPECT_NEAR(PScale(0.6, ScaleBreakpoints(S, 2)), 0.5, 1e-12);
}

TEST(PAngle, CosAndPower) {
  EXPECT_NEAR(PAngle(kPi / 3), 0.5, 1e-12);
  EXPECT_NEAR(PAngle(kPi / 3, 2.0), 0.25, 1e-12);
  EXPECT_EQ(PAngle(2.0), 0.0);
}

std::vector<ScalePoint> Synthetic(const Breakpoints& S, double noise, uint64_t seed) {
  Rng rng(seed);
  std::vector<ScalePoint> pts;
  for (int k = 0; k <= 48; ++k) {
    const double s = 0.05 * std::pow(120.0, k / 48.0);  // 0.05 .. 6
    pts.push_back({s, PScale(s, S) + rng.Normal(0, noise)});
  }
  return pts;
}

TEST(FitBreakpoints, RecoversKnownBreakpoints) {
  const Breakpoints truth = {0.13, 0.3, 1.2, 2.8};
  const BreakpointFit fit = FitBreakpoints(Synthetic(truth, 0.01, 7));
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(fit.S[k], truth[k], 0.05 * truth[k]) << "k = " << k;
  EXPECT_LT(fit.rms, 0.02);
  EXPECT_EQ(fit.num_points, 49);
}

TEST(FitCosExponent, RecoversPower) {
  std::vector<AnglePoint> pts;
  for (int d = 0; d <= 80; d += 5) pts.push_back({d * kPi / 180, std::pow(std::cos(d * kPi / 180), 1.7)});
  EXPECT_NEAR(FitCosExponent(pts), 1.7, 1e-3);
  EXPECT_NEAR(AngleRms(pts, 1.7), 0.0, 1e-4);
  EXPECT_GT(AngleRms(pts, 1.0), 0.05);
}

// Records as the planar protocol would write them, from a known model:
// S_l = S0 2^l (with S_1 8 <= 1, so p_s(1) = 1 at every level, as the
// identical-view normalisation assumes), p_alpha = cos^k, plateau 0.8 (the pipeline re-finds 80% of
// its features from the reference pose).
std::vector<MeasurementRecord> SyntheticRecords(const Breakpoints& s0, double k) {
  std::vector<MeasurementRecord> out;
  const int n = 1000;
  auto add = [&](const std::string& protocol, int view, double nominal, double s, double alpha_deg,
                 int level, double p) {
    MeasurementRecord r;
    r.pipeline = "ptam";
    r.protocol = protocol;
    r.texture = "synthetic";
    r.view = view;
    r.level = level;
    r.nominal = nominal;
    r.mean_s = s;
    r.mean_alpha_deg = alpha_deg;
    r.recognisable = n;
    r.recognised = static_cast<int>(std::lround(0.8 * p * n));
    out.push_back(r);
  };
  for (int l = 0; l < 4; ++l) {
    for (int v = 0; v <= 30; ++v) {  // s down to 0.03
      const double s = std::pow(2.0, -v / 6.0);
      add("closer", v, s, s, 0, l, PScale(s, ScaleBreakpoints(s0, l)));
    }
    for (int v = 0; v <= 12; ++v) {
      const double s = std::pow(2.0, v / 6.0);
      add("away", v, s, s, 0, l, PScale(s, ScaleBreakpoints(s0, l)));
    }
    for (int v = 0; v <= 16; ++v) {
      const double a = -80 + 10 * v;
      add("arc", v, a, 1.0, std::abs(a), l, std::pow(std::cos(a * kPi / 180), k));
    }
  }
  return out;
}

TEST(FitRecognitionModel, RecoversJointBreakpointsAndAnglePower) {
  const Breakpoints s0 = {0.05, 0.12, 1.6, 2.6};
  const auto records = SyntheticRecords(s0, 2.0);
  FitOptions opts;
  const FitSummary fit = FitRecognitionModel(records, opts);
  EXPECT_EQ(fit.pipeline, "ptam");
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(fit.joint.S[k], s0[k], 0.05 * s0[k]) << k;
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(fit.level0.S[k], s0[k], 0.05 * s0[k]) << k;
  for (const auto& lv : fit.levels) {
    EXPECT_NEAR(lv.plateau, 0.8, 1e-3);
    EXPECT_LT(lv.rms_level0_rule, 0.03);
  }
  // s spans 0.03..4: level 0's breakpoints are all inside it, level 3's
  // upper ones (12.8, 20.8) are not.
  for (int k = 0; k < 4; ++k) EXPECT_TRUE(fit.levels[0].identified[k]) << k;
  EXPECT_TRUE(fit.levels[3].identified[1]);
  EXPECT_FALSE(fit.levels[3].identified[2]);
  EXPECT_FALSE(fit.levels[3].identified[3]);
  // The paper's PTAM breakpoints are off this synthetic truth at level 0.
  EXPECT_GT(fit.levels[0].rms_paper, fit.levels[0].rms_level0_rule);
  EXPECT_EQ(fit.model.angle_model, "cos_power");
  EXPECT_NEAR(fit.model.angle_exponent, 2.0, 0.05);
  EXPECT_GT(fit.angle_rms_cos, 0.05);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(fit.model.s0[k], fit.joint.S[k]);
}

TEST(FitRecognitionModel, CosIsKeptWhenItFits) {
  const auto records = SyntheticRecords({0.05, 0.1, 1.5, 2.5}, 1.0);
  const FitSummary fit = FitRecognitionModel(records, FitOptions{});
  EXPECT_EQ(fit.model.angle_model, "cos");
  EXPECT_EQ(fit.model.angle_exponent, 1.0);
  EXPECT_LT(fit.angle_rms_cos, 0.01);
}

TEST(FitRecognitionModel, InputErrors) {
  EXPECT_THROW(FitRecognitionModel({}, FitOptions{}), InputError);
  auto records = SyntheticRecords({0.05, 0.1, 1.5, 2.5}, 1.0);
  records[0].pipeline = "orb";
  EXPECT_THROW(FitRecognitionModel(records, FitOptions{}), InputError);  // two pipelines
  FitOptions o;
  o.pipeline = "sift";
  EXPECT_THROW(FitRecognitionModel(records, o), InputError);
  o.pipeline = "ptam";
  o.s0_from = "median";
  EXPECT_THROW(FitRecognitionModel(records, o), InputError);
}

TEST(ModelFile, RoundTripAndTheMeasuresReaderAgrees) {
  RecognitionModel m;
  m.angle_model = "cos_power";
  m.angle_exponent = 1.5;
  m.s0 = {0.11, 0.23, 1.4, 2.7};
  m.levels = {{0.1, 0.2, 1.5, 2.5}};
  m.source = "test";
  m.fit_json = R"({"rms": 0.01})";
  const std::string text = ModelToJson(m);
  const RecognitionModel back = ModelFromJson(text, "mem");
  EXPECT_EQ(back.angle_model, "cos_power");
  EXPECT_EQ(back.s0, m.s0);
  EXPECT_EQ(back.levels, m.levels);
  EXPECT_EQ(back.fit_json, R"({"rms":0.01})");
  // The reader of `amloc quality --recognition-model`.
  const amloc::RecognitionModel q = amloc::RecognitionModel::FromJsonString(text, "mem");
  EXPECT_EQ(q.angle_model, amloc::RecognitionModel::AngleModel::kCosPower);
  EXPECT_EQ(q.AngleExponent(), 1.5);
  EXPECT_EQ(q.Breakpoints(0), m.levels[0]);
  EXPECT_EQ(q.Breakpoints(2), ScaleBreakpoints(m.s0, 2));
  for (double s : {0.05, 0.3, 0.5, 1.0, 3.0, 5.0, 9.0}) {
    for (int l = 0; l < 4; ++l) {
      EXPECT_DOUBLE_EQ(q.PScale(s, l), PScale(s, m.LevelBreakpoints(l)));
    }
  }
}

TEST(ModelFile, RejectsBadModels) {
  EXPECT_THROW(ModelFromJson("{", "mem"), InputError);
  EXPECT_THROW(ModelFromJson(R"({"format": "x", "version": 1})", "mem"), InputError);
  const std::string bad_order =
      R"({"format": "amloc-recognition-model", "version": 1, "angle_model": "cos",
          "s0": [0.2, 0.1, 1.5, 2.5]})";
  EXPECT_THROW(ModelFromJson(bad_order, "mem"), InputError);
  const std::string bad_angle =
      R"({"format": "amloc-recognition-model", "version": 1, "angle_model": "sin",
          "s0": [0.1, 0.2, 1.5, 2.5]})";
  EXPECT_THROW(ModelFromJson(bad_angle, "mem"), InputError);
}

}  // namespace
}  // namespace amloc::recognition
