#include "amloc/measures/recognition_model.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"

namespace amloc {

namespace {

void CheckBreakpoints(const std::array<double, 4>& S, const std::string& source,
                      const std::string& field) {
  for (double v : S) {
    if (!std::isfinite(v)) throw InputError(source, "", field, "breakpoint is not finite");
  }
  if (!(S[0] > 0)) throw InputError(source, "", field, "first breakpoint must be > 0");
  for (int i = 0; i + 1 < 4; ++i) {
    if (!(S[i] < S[i + 1])) {
      throw InputError(source, "", field, "breakpoints must be strictly increasing");
    }
  }
}

std::array<double, 4> BreakpointsFromJson(const nlohmann::json& j, const std::string& source,
                                          const std::string& field) {
  if (!j.is_array() || j.size() != 4) {
    throw InputError(source, "", field, "expected an array of 4 numbers");
  }
  std::array<double, 4> S;
  for (size_t i = 0; i < 4; ++i) {
    if (!j[i].is_number()) throw InputError(source, "", field, "expected an array of 4 numbers");
    S[i] = j[i].get<double>();
  }
  CheckBreakpoints(S, source, field);
  return S;
}

}  // namespace

double PiecewiseLinearScale(double s, const std::array<double, 4>& S) {
  // Eq. (6).
  if (s <= S[0] || s >= S[3]) return 0.0;
  if (s < S[1]) return (s - S[0]) / (S[1] - S[0]);
  if (s <= S[2]) return 1.0;
  return (S[3] - s) / (S[3] - S[2]);
}

void RecognitionModel::Check(const std::string& source_name) const {
  if (angle_model == AngleModel::kCosPower &&
      !(std::isfinite(angle_exponent) && angle_exponent > 0)) {
    throw InputError(source_name, "", "angle_exponent", "must be a finite number > 0");
  }
  CheckBreakpoints(s0, source_name, "s0");
  for (size_t l = 0; l < levels.size(); ++l) {
    CheckBreakpoints(levels[l], source_name, "levels[" + std::to_string(l) + "]");
  }
}

double RecognitionModel::PAlphaFromCos(double cos_alpha) const {
  // Eq. (5), angular part: cos(alpha)^k for alpha <= pi/2 (cos >= 0), else 0.
  if (!(cos_alpha >= 0)) return 0.0;
  if (angle_model == AngleModel::kCos) return cos_alpha;
  return std::pow(cos_alpha, angle_exponent);
}

double RecognitionModel::PAlpha(double alpha) const {
  if (!(alpha <= M_PI / 2)) return 0.0;
  return PAlphaFromCos(std::cos(alpha));
}

std::array<double, 4> RecognitionModel::Breakpoints(int level) const {
  if (level >= 0 && static_cast<size_t>(level) < levels.size()) return levels[level];
  const double f = std::ldexp(1.0, level);  // 2^l
  return {s0[0] * f, s0[1] * f, s0[2] * f, s0[3] * f};
}

double RecognitionModel::PScale(double s, int level) const {
  return PiecewiseLinearScale(s, Breakpoints(level));
}

RecognitionModel RecognitionModel::FromJsonString(const std::string& text,
                                                  const std::string& source) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(source, "byte " + std::to_string(e.byte), "", "invalid JSON");
  }
  if (!j.is_object()) throw InputError(source, "", "", "expected a JSON object");
  static const char* kKeys[] = {"format", "version", "angle_model", "angle_exponent",
                                "s0",     "levels",  "source",      "fit"};
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool known = false;
    for (const char* k : kKeys) known = known || it.key() == k;
    if (!known) throw InputError(source, "", it.key(), "unknown key");
  }
  if (!j.contains("format") || !j["format"].is_string() ||
      j["format"].get<std::string>() != "amloc-recognition-model") {
    throw InputError(source, "", "format", "expected \"amloc-recognition-model\"");
  }
  if (!j.contains("version") || !j["version"].is_number_integer() ||
      j["version"].get<int64_t>() != 1) {
    throw InputError(source, "", "version", "expected 1");
  }
  RecognitionModel m;
  if (j.contains("angle_model")) {
    const auto& a = j["angle_model"];
    if (!a.is_string()) throw InputError(source, "", "angle_model", "expected a string");
    const std::string name = a.get<std::string>();
    if (name == "cos") {
      m.angle_model = AngleModel::kCos;
    } else if (name == "cos_power") {
      m.angle_model = AngleModel::kCosPower;
    } else {
      throw InputError(source, "", "angle_model",
                       "expected \"cos\" or \"cos_power\", got \"" + name + "\"");
    }
  }
  if (j.contains("angle_exponent")) {
    const auto& e = j["angle_exponent"];
    if (!e.is_number()) throw InputError(source, "", "angle_exponent", "expected a number");
    m.angle_exponent = e.get<double>();
    if (!(std::isfinite(m.angle_exponent) && m.angle_exponent > 0)) {
      throw InputError(source, "", "angle_exponent", "must be a finite number > 0");
    }
  }
  if (j.contains("s0")) m.s0 = BreakpointsFromJson(j["s0"], source, "s0");
  if (j.contains("levels")) {
    const auto& lv = j["levels"];
    if (!lv.is_array()) throw InputError(source, "", "levels", "expected an array of arrays");
    for (size_t l = 0; l < lv.size(); ++l) {
      m.levels.push_back(
          BreakpointsFromJson(lv[l], source, "levels[" + std::to_string(l) + "]"));
    }
  }
  if (j.contains("source")) {
    if (!j["source"].is_string()) throw InputError(source, "", "source", "expected a string");
    m.source = j["source"].get<std::string>();
  }
  m.Check(source);
  return m;
}

RecognitionModel RecognitionModel::FromJsonFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "", "cannot open recognition model file");
  std::ostringstream s;
  s << in.rdbuf();
  return FromJsonString(s.str(), path);
}

std::string RecognitionModel::ToJson() const {
  nlohmann::json j;
  j["format"] = "amloc-recognition-model";
  j["version"] = 1;
  j["angle_model"] = angle_model == AngleModel::kCos ? "cos" : "cos_power";
  j["angle_exponent"] = AngleExponent();
  j["s0"] = s0;
  if (!levels.empty()) j["levels"] = levels;
  if (!source.empty()) j["source"] = source;
  return j.dump(2);
}

}  // namespace amloc
