// The recognition-probability model of the paper (Sec. IV-B) and its file.
//
//   p_r(alpha, s, l) = p_alpha(alpha) * p_s(s, l)
//
// Eq. (5), viewing angle alpha = angle between the point's patch normal and
// the ray to the query camera; the measurements take the normal as the ray to
// the source camera (PTAM's convention):
//   "cos":       p_alpha = cos(alpha)        for alpha <= pi/2, else 0
//   "cos_power": p_alpha = cos(alpha)^k      for alpha <= pi/2, else 0
// Eq. (6), relative scale s = ||X - c_query|| / ||X - c_source|| and
// breakpoints S_0 < S_1 < S_2 < S_3 of level l (S_l = S0 * 2^l unless given
// explicitly per level):
//   p_s = 0                          s <= S_0 or s >= S_3
//         (s - S_0) / (S_1 - S_0)    S_0 < s < S_1
//         1                          S_1 <= s <= S_2
//         (S_3 - s) / (S_3 - S_2)    S_2 < s < S_3
// The paper fitted PTAM: S0 = [0.1, 0.2, 1.5, 2.5].
//
// File (JSON), the schema `amloc quality --recognition-model` reads:
//   {"format": "amloc-recognition-model", "version": 1,
//    "angle_model": "cos" | "cos_power", "angle_exponent": k,
//    "s0": [S0, S1, S2, S3], "levels": [[...4...], ...] (optional),
//    "source": "...", "fit": {...} (optional, free)}
#pragma once

#include <array>
#include <string>
#include <vector>

#include "amloc/measures/recognition_model.h"

namespace amloc::recognition {

using Breakpoints = std::array<double, 4>;

// The paper's PTAM fit (Sec. V-A).
inline constexpr Breakpoints kPaperPtamS0 = {0.1, 0.2, 1.5, 2.5};

// Eq. (6) for one set of breakpoints: delegates to the measures module's
// amloc::PiecewiseLinearScale, so the fit and the localization quality use
// the same formula.
double PScale(double s, const Breakpoints& S);

// Eq. (5): cos(alpha)^k for 0 <= alpha <= pi/2 (radians), else 0.
double PAngle(double alpha_rad, double exponent = 1.0);

// Breakpoints of level l from level-0 breakpoints: S0 * 2^l.
Breakpoints ScaleBreakpoints(const Breakpoints& s0, int level);

// The model as fitted and written by this module: the fields of the measures
// module's amloc::RecognitionModel (which reads the file) plus the "fit".
struct RecognitionModel {
  // "cos" (exponent 1) or "cos_power".
  std::string angle_model = "cos";
  double angle_exponent = 1.0;
  // Level-0 breakpoints; level l uses s0 * 2^l unless `levels` has it.
  Breakpoints s0 = kPaperPtamS0;
  // Optional explicit breakpoints per level (index = level).
  std::vector<Breakpoints> levels;
  std::string source;
  // The "fit" object as serialised JSON text ("" = none).
  std::string fit_json;

  Breakpoints LevelBreakpoints(int level) const;
  // p_r = p_alpha(alpha) * p_s(s, level).
  double Probability(double alpha_rad, double s, int level) const;
  // Throws InputError(source_name, "", field, ...) if breakpoints are not
  // strictly increasing and positive, or the angle model is unknown.
  void Check(const std::string& source_name = "recognition model") const;
  // The same model as the measures module's type (used by the quality).
  amloc::RecognitionModel ToMeasuresModel() const;
};

// JSON text of the model (the schema above).
std::string ModelToJson(const RecognitionModel& model);
// Parses and validates; InputError(source, "", field, ...) on any deviation.
RecognitionModel ModelFromJson(const std::string& text, const std::string& source);
void WriteModelFile(const RecognitionModel& model, const std::string& path);
RecognitionModel ReadModelFile(const std::string& path);

}  // namespace amloc::recognition
