#include "amloc/recognition/model.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "amloc/core/atomic_file.h"
#include "amloc/core/error.h"

namespace amloc::recognition {

double PScale(double s, const Breakpoints& S) { return amloc::PiecewiseLinearScale(s, S); }

double PAngle(double alpha_rad, double exponent) {
  const double a = std::abs(alpha_rad);
  if (a > M_PI / 2) return 0.0;
  return std::pow(std::cos(a), exponent);
}

Breakpoints ScaleBreakpoints(const Breakpoints& s0, int level) {
  Breakpoints out;
  for (int k = 0; k < 4; ++k) out[k] = std::ldexp(s0[k], level);
  return out;
}

Breakpoints RecognitionModel::LevelBreakpoints(int level) const {
  if (level >= 0 && static_cast<size_t>(level) < levels.size()) return levels[level];
  return ScaleBreakpoints(s0, level);
}

double RecognitionModel::Probability(double alpha_rad, double s, int level) const {
  return PAngle(alpha_rad, angle_model == "cos" ? 1.0 : angle_exponent) *
         PScale(s, LevelBreakpoints(level));
}

namespace {
void CheckBreakpoints(const Breakpoints& b, const std::string& src, const std::string& field) {
  for (int k = 0; k < 4; ++k) {
    if (!std::isfinite(b[k]) || !(b[k] > 0)) {
      throw InputError(src, "", field, "breakpoints must be positive finite numbers");
    }
    if (k > 0 && !(b[k] > b[k - 1])) {
      throw InputError(src, "", field, "breakpoints must be strictly increasing");
    }
  }
}
}  // namespace

void RecognitionModel::Check(const std::string& src) const {
  if (angle_model != "cos" && angle_model != "cos_power") {
    throw InputError(src, "", "angle_model", "must be \"cos\" or \"cos_power\", got \"" + angle_model + "\"");
  }
  if (!std::isfinite(angle_exponent) || !(angle_exponent > 0)) {
    throw InputError(src, "", "angle_exponent", "must be a positive number");
  }
  if (angle_model == "cos" && angle_exponent != 1.0) {
    throw InputError(src, "", "angle_exponent", "must be 1 for angle_model \"cos\"");
  }
  CheckBreakpoints(s0, src, "s0");
  for (size_t l = 0; l < levels.size(); ++l) {
    CheckBreakpoints(levels[l], src, "levels[" + std::to_string(l) + "]");
  }
}

amloc::RecognitionModel RecognitionModel::ToMeasuresModel() const {
  amloc::RecognitionModel m;
  m.angle_model = angle_model == "cos" ? amloc::RecognitionModel::AngleModel::kCos
                                       : amloc::RecognitionModel::AngleModel::kCosPower;
  m.angle_exponent = angle_exponent;
  m.s0 = s0;
  m.levels = levels;
  m.source = source;
  return m;
}

std::string ModelToJson(const RecognitionModel& model) {
  model.Check();
  nlohmann::ordered_json j;
  j["format"] = "amloc-recognition-model";
  j["version"] = 1;
  j["angle_model"] = model.angle_model;
  j["angle_exponent"] = model.angle_exponent;
  j["s0"] = model.s0;
  if (!model.levels.empty()) j["levels"] = model.levels;
  if (!model.source.empty()) j["source"] = model.source;
  if (!model.fit_json.empty()) j["fit"] = nlohmann::ordered_json::parse(model.fit_json);
  return j.dump(2) + "\n";
}

namespace {
Breakpoints ParseBreakpoints(const nlohmann::json& v, const std::string& src,
                             const std::string& field) {
  if (!v.is_array() || v.size() != 4) {
    throw InputError(src, "", field, "expected an array of 4 numbers");
  }
  Breakpoints b;
  for (int k = 0; k < 4; ++k) {
    if (!v[k].is_number()) throw InputError(src, "", field, "expected numbers");
    b[k] = v[k].get<double>();
  }
  return b;
}
}  // namespace

RecognitionModel ModelFromJson(const std::string& text, const std::string& src) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(src, "byte " + std::to_string(e.byte), "json", "not valid JSON");
  }
  if (!j.is_object()) throw InputError(src, "", "json", "expected a JSON object");
  if (!j.contains("format") || j["format"] != "amloc-recognition-model") {
    throw InputError(src, "", "format", "expected \"amloc-recognition-model\"");
  }
  if (!j.contains("version") || !j["version"].is_number_integer() || j["version"] != 1) {
    throw InputError(src, "", "version", "expected version 1");
  }
  RecognitionModel m;
  if (!j.contains("angle_model") || !j["angle_model"].is_string()) {
    throw InputError(src, "", "angle_model", "missing or not a string");
  }
  m.angle_model = j["angle_model"].get<std::string>();
  if (j.contains("angle_exponent")) {
    if (!j["angle_exponent"].is_number()) throw InputError(src, "", "angle_exponent", "not a number");
    m.angle_exponent = j["angle_exponent"].get<double>();
  }
  if (!j.contains("s0")) throw InputError(src, "", "s0", "missing");
  m.s0 = ParseBreakpoints(j["s0"], src, "s0");
  if (j.contains("levels")) {
    if (!j["levels"].is_array()) throw InputError(src, "", "levels", "expected an array");
    for (size_t l = 0; l < j["levels"].size(); ++l) {
      m.levels.push_back(ParseBreakpoints(j["levels"][l], src, "levels[" + std::to_string(l) + "]"));
    }
  }
  if (j.contains("source") && j["source"].is_string()) m.source = j["source"].get<std::string>();
  if (j.contains("fit")) m.fit_json = j["fit"].dump();
  m.Check(src);
  return m;
}

void WriteModelFile(const RecognitionModel& model, const std::string& path) {
  WriteFileAtomically(path, ModelToJson(model));
}

RecognitionModel ReadModelFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "model", "cannot open file");
  std::ostringstream s;
  s << in.rdbuf();
  return ModelFromJson(s.str(), path);
}

}  // namespace amloc::recognition
