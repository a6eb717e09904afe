// The recognition model of the localization quality (paper Sec. III-B): the
// probability p_f = p_alpha(alpha) * p_s(s, l) (Eq. 5) that a map point is
// re-recognised from a query view, given the viewing angle alpha between the
// point's patch normal and the ray to the query camera, and the relative scale
// s = ||X - c_query|| / ||X - c_k|| against its source keyframe k, whose
// observation of the point was extracted at pyramid level l.
//
//   p_alpha(alpha) = cos(alpha)^k   for alpha <= pi/2, else 0
//                   (k = 1: the paper's "cos" model; k = angle_exponent for
//                    "cos_power")
//   p_s(s, l), Eq. (6), piecewise linear in s with the level-l breakpoints
//   S_l = [a, b, c, d]:
//        0                  s <= a
//        (s - a) / (b - a)  a < s < b
//        1                  b <= s <= c
//        (d - s) / (d - c)  c < s < d
//        0                  s >= d
//   with S_l = S_0 * 2^l by default, S_0 = [0.1, 0.2, 1.5, 2.5] (PTAM's
//   values used in the paper), unless the model lists explicit breakpoints
//   for level l.
//
// JSON model file (written by the recognition fitter, read here):
//   {"format": "amloc-recognition-model", "version": 1,
//    "angle_model": "cos" | "cos_power", "angle_exponent": 1.0,
//    "s0": [0.1, 0.2, 1.5, 2.5],            // strictly increasing, > 0
//    "levels": [[a, b, c, d], ...],         // optional, level l = index l;
//                                           // overrides s0 * 2^l there
//    "source": "free text", "fit": {...}}   // optional, ignored
// "format" and "version" are required; every other key is optional and takes
// the default. Any other top-level key is an InputError naming the key; wrong
// types or values are InputErrors naming the field.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace amloc {

struct RecognitionModel {
  enum class AngleModel { kCos, kCosPower };

  // Shape of p_alpha: kCos = cos(alpha); kCosPower = cos(alpha)^angle_exponent.
  AngleModel angle_model = AngleModel::kCos;
  // Exponent k of kCosPower (> 0). Ignored for kCos (which is k = 1).
  double angle_exponent = 1.0;
  // Level-0 relative-scale breakpoints [a, b, c, d], strictly increasing, a > 0.
  std::array<double, 4> s0 = {0.1, 0.2, 1.5, 2.5};
  // Optional explicit breakpoints for levels 0, 1, ...; entry l overrides
  // s0 * 2^l for level l. Levels beyond the list use s0 * 2^l.
  std::vector<std::array<double, 4>> levels;
  // Free-text provenance (JSON "source"), informational only.
  std::string source;

  // Throws InputError(source_name, "", field, ...) if a value is out of domain.
  void Check(const std::string& source_name = "recognition model") const;

  // The effective exponent k (1 for kCos).
  double AngleExponent() const {
    return angle_model == AngleModel::kCos ? 1.0 : angle_exponent;
  }
  // p_alpha (Eq. 5) from the angle alpha in radians [0, pi].
  double PAlpha(double alpha) const;
  // p_alpha from cos(alpha) directly (the fast path used by the evaluator):
  // cos^k if cos_alpha >= 0, else 0.
  double PAlphaFromCos(double cos_alpha) const;
  // Breakpoints S_l of pyramid level `level` (>= 0).
  std::array<double, 4> Breakpoints(int level) const;
  // p_s (Eq. 6) of the relative scale s (>= 0) at pyramid level `level`.
  double PScale(double s, int level) const;

  // Parses the JSON text of a model file; `source_name` names it in errors.
  static RecognitionModel FromJsonString(const std::string& text,
                                         const std::string& source_name);
  // Reads a JSON model file (throws InputError naming the path).
  static RecognitionModel FromJsonFile(const std::string& path);
  // The JSON text of this model in the file format above (without "fit").
  std::string ToJson() const;
};

// Eq. (6) for explicit breakpoints [a, b, c, d] (a < b <= c < d).
double PiecewiseLinearScale(double s, const std::array<double, 4>& S);

}  // namespace amloc
