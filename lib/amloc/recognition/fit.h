// Fitting the recognition model (Eqs. 5, 6) to measured curves.
//
// Aggregation: records of one pipeline are pooled over textures and seeds per
// (protocol, level, view) (per sequence too for "real"): ratio =
// sum recognised / sum recognisable, s and alpha = recognisable-weighted
// means, spread = standard deviation of the per-repeat ratios (repeats with
// >= 5 recognisable features). With `normalize`, each level's ratios are
// divided by its plateau: the pooled ratio of the identical views (closer and
// away at s = 1, arc at 0 deg: same pose as the reference, new noise), since
// Eq. (6) has p_s = 1 on its plateau while a pipeline re-finds only a fraction
// of its features even from the reference pose.
//
// Scale fit (Eq. 6): least squares over the closer/away points,
//   min_S sum_i (p_s(s_i; S) - p_i)^2,
// with S parameterised as S0 = e^y0, S_k = S_{k-1} (1 + e^yk) (ordered,
// positive), y box-bounded (S0 in [1e-3, 100], S_k / S_{k-1} in [1.01, 101]),
// solved by Ceres (trust region, automatic derivatives of the piecewise-linear
// p_s) from a fixed grid of starts; the lowest cost wins. A breakpoint beyond
// the measured range of s is not constrained by the data (LevelReport says
// which breakpoints are inside it).
// Because p_s(s; S0 * 2^l) = p_s(s / 2^l; S0), the rule S_l = S0 * 2^l is
// fitted jointly over all levels by rescaling s_i -> s_i / 2^l_i ("joint"),
// and tested by fitting level 0 alone and predicting levels 1..3 ("level0").
//
// Angle (Eq. 5): the normalised arc points against cos(alpha) (RMS residual),
// and cos(alpha)^k with k by a 1-D golden-section search on log k in
// [0.05, 20]; the model takes cos^k when it lowers the RMS by more than 0.02
// and by more than 20%, else cos.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "amloc/recognition/measurement.h"
#include "amloc/recognition/model.h"

namespace amloc::recognition {

struct ScalePoint {
  double s = 1.0;  // relative scale
  double p = 1.0;  // measured (normalised) recognition ratio
};

struct BreakpointFit {
  Breakpoints S = kPaperPtamS0;
  double rms = 0.0;  // RMS residual at the optimum
  int num_points = 0;
};
// Multi-start least-squares fit of Eq. (6) to the points (>= 4 points).
BreakpointFit FitBreakpoints(const std::vector<ScalePoint>& points);
// RMS of p_s(s; S) - p over the points.
double ScaleRms(const std::vector<ScalePoint>& points, const Breakpoints& S);

struct AnglePoint {
  double alpha_rad = 0.0;
  double p = 1.0;
};
// RMS of cos(alpha)^k - p.
double AngleRms(const std::vector<AnglePoint>& points, double exponent);
// Best k of cos(alpha)^k (golden section on log k in [0.05, 20]).
double FitCosExponent(const std::vector<AnglePoint>& points);

// One aggregated point of a measured curve.
struct CurvePoint {
  std::string protocol;
  std::string texture;  // sequence name for "real", else "" (pooled)
  int level = 0;
  int view = 0;
  double nominal = 0.0;
  double s = 0.0;
  double alpha_deg = 0.0;  // NaN if unknown
  double ratio = 0.0;      // pooled
  double spread = 0.0;     // std of the per-repeat ratios
  double normalized = 0.0; // ratio / plateau of the level (== ratio without normalisation)
  int repeats = 0;
  int recognisable = 0;
};
std::vector<CurvePoint> AggregateCurves(const std::vector<MeasurementRecord>& records,
                                        const std::string& pipeline, bool normalize,
                                        std::vector<double>* plateaus = nullptr);

struct FitOptions {
  // Pipeline whose records are fitted; "" = the only pipeline in the records.
  std::string pipeline;
  // Divide each level's ratios by its identical-view plateau (see above).
  bool normalize = true;
  // Curve points pooled from fewer recognisable features are left out.
  int min_recognisable = 20;
  // Level-0 breakpoints of the model: "joint" (all levels under S_l = S0 2^l)
  // or "level0" (level 0 alone).
  std::string s0_from = "joint";
  // Also write the free per-level fits as the model's explicit "levels".
  bool explicit_levels = false;
  void Check() const;
};

struct LevelReport {
  int level = 0;
  BreakpointFit fit;           // free fit of this level
  double s_min = 0, s_max = 0; // range of the measured s
  // identified[k]: S_k lies inside the measured range, [1.02 s_min,
  // s_max / 1.02], so data constrain it; outside it is an extrapolation of
  // the fitted ramp (or pushed to the edge of the data by a flat cost).
  std::array<bool, 4> identified = {false, false, false, false};
  double plateau = 1.0;
  double rms_level0_rule = 0.0;  // RMS of S_level0 * 2^l
  double rms_joint_rule = 0.0;   // RMS of S_joint * 2^l
  double rms_paper = 0.0;        // RMS of the paper's [0.1,0.2,1.5,2.5] * 2^l
};

struct FitSummary {
  std::string pipeline;
  std::vector<LevelReport> levels;
  BreakpointFit level0;  // level 0 alone
  BreakpointFit joint;   // all levels, S_l = S0 2^l
  int angle_points = 0;
  double angle_rms_cos = 0.0;
  double angle_exponent = 1.0;
  double angle_rms_cos_power = 0.0;
  int real_points = 0;
  double real_rms = 0.0;  // model (unnormalised) vs real-image ratios
  std::vector<CurvePoint> curves;
  RecognitionModel model;
  std::string BriefReport() const;
  // The "fit" object of the model file (JSON text).
  std::string ToJson() const;
};

// InputError if there are no records for the pipeline, several pipelines
// and none chosen, or too few scale points to fit.
FitSummary FitRecognitionModel(const std::vector<MeasurementRecord>& records,
                               const FitOptions& options);

}  // namespace amloc::recognition
