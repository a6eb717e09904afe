#include "amloc/online/tello_protocol.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <vector>

namespace amloc::online {
namespace {

std::string Trim(const std::string& s) {
  size_t b = 0, e = s.size();
  while (b < e && (std::isspace(static_cast<unsigned char>(s[b])) || s[b] == '\0')) ++b;
  while (e > b && (std::isspace(static_cast<unsigned char>(s[e - 1])) || s[e - 1] == '\0')) --e;
  return s.substr(b, e - b);
}

bool ParseIntToken(const std::string& token, int* value) {
  if (token.empty()) return false;
  char* end = nullptr;
  const long v = std::strtol(token.c_str(), &end, 10);
  if (end == nullptr || *end != '\0' || v < -100000 || v > 100000) return false;
  *value = static_cast<int>(v);
  return true;
}

// Splits "word i1 i2 ..." and parses the integers; false on any bad token.
bool ParseWordInts(const std::string& text, const std::string& word, size_t count,
                   std::vector<int>* values) {
  std::istringstream in(Trim(text));
  std::string head;
  if (!(in >> head) || head != word) return false;
  values->clear();
  std::string token;
  while (in >> token) {
    int v;
    if (!ParseIntToken(token, &v)) return false;
    values->push_back(v);
  }
  return values->size() == count;
}

int ScaleToPercent(double value, double full, bool* clamped) {
  if (!std::isfinite(value) || !(full > 0)) {
    if (value != 0.0) *clamped = true;
    return 0;
  }
  double p = std::round(value / full * 100.0);
  if (p > 100.0 || p < -100.0) {
    *clamped = true;
    p = std::clamp(p, -100.0, 100.0);
  }
  return static_cast<int>(p);
}

}  // namespace

std::optional<double> TelloState::Number(const std::string& key) const {
  const auto it = fields.find(key);
  if (it == fields.end()) return std::nullopt;
  const std::string& s = it->second;
  if (s.empty()) return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end == nullptr || *end != '\0' || !std::isfinite(v)) return std::nullopt;
  return v;
}

bool ParseTelloState(const std::string& text, TelloState* state) {
  state->fields.clear();
  std::string item;
  std::istringstream in(text);
  while (std::getline(in, item, ';')) {
    const size_t colon = item.find(':');
    if (colon == std::string::npos) continue;
    const std::string key = Trim(item.substr(0, colon));
    if (key.empty()) continue;
    bool printable = true;
    for (char ch : key) {
      if (!std::isprint(static_cast<unsigned char>(ch))) printable = false;
    }
    if (!printable) continue;
    state->fields[key] = Trim(item.substr(colon + 1));
  }
  return !state->fields.empty();
}

TelloRc RcFromVelocity(const VelocityCommand& command, const TelloRcScale& scale, bool* clamped) {
  bool c = false;
  TelloRc rc;
  rc.a = ScaleToPercent(-command.velocity.y(), scale.full_speed_mps, &c);
  rc.b = ScaleToPercent(command.velocity.x(), scale.full_speed_mps, &c);
  rc.c = ScaleToPercent(command.velocity.z(), scale.full_vertical_mps, &c);
  rc.d = ScaleToPercent(-command.yaw_rate, scale.full_yaw_rate, &c);
  if (clamped != nullptr) *clamped = c;
  return rc;
}

VelocityCommand VelocityFromRc(const TelloRc& rc, const TelloRcScale& scale) {
  VelocityCommand v;
  v.velocity.x() = rc.b / 100.0 * scale.full_speed_mps;
  v.velocity.y() = -rc.a / 100.0 * scale.full_speed_mps;
  v.velocity.z() = rc.c / 100.0 * scale.full_vertical_mps;
  v.yaw_rate = -rc.d / 100.0 * scale.full_yaw_rate;
  return v;
}

std::string FormatRc(const TelloRc& rc) {
  return "rc " + std::to_string(rc.a) + " " + std::to_string(rc.b) + " " + std::to_string(rc.c) +
         " " + std::to_string(rc.d);
}

bool ParseRc(const std::string& text, TelloRc* rc) {
  std::vector<int> v;
  if (!ParseWordInts(text, "rc", 4, &v)) return false;
  for (int x : v) {
    if (x < -100 || x > 100) return false;
  }
  *rc = TelloRc{v[0], v[1], v[2], v[3]};
  return true;
}

namespace {
bool CheckGo(int x, int y, int z, int speed, std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error != nullptr) *error = why;
    return false;
  };
  for (int v : {x, y, z}) {
    if (v < -500 || v > 500) return fail("go: x, y, z must be in [-500, 500] cm");
  }
  if (std::abs(x) <= 20 && std::abs(y) <= 20 && std::abs(z) <= 20) {
    return fail("go: x, y, z must not all be within [-20, 20] cm");
  }
  if (speed < 10 || speed > 100) return fail("go: speed must be in [10, 100] cm/s");
  return true;
}
}  // namespace

std::string FormatGo(int x_cm, int y_cm, int z_cm, int speed_cm_s, std::string* error) {
  if (!CheckGo(x_cm, y_cm, z_cm, speed_cm_s, error)) return "";
  return "go " + std::to_string(x_cm) + " " + std::to_string(y_cm) + " " + std::to_string(z_cm) +
         " " + std::to_string(speed_cm_s);
}

bool ParseGo(const std::string& text, int* x_cm, int* y_cm, int* z_cm, int* speed_cm_s,
             std::string* error) {
  std::vector<int> v;
  if (!ParseWordInts(text, "go", 4, &v)) {
    if (error != nullptr) *error = "go: expected four integers";
    return false;
  }
  if (!CheckGo(v[0], v[1], v[2], v[3], error)) return false;
  *x_cm = v[0];
  *y_cm = v[1];
  *z_cm = v[2];
  *speed_cm_s = v[3];
  return true;
}

std::string TrimReply(const std::string& text) { return Trim(text); }

TelloReplyKind ClassifyReply(const std::string& reply) {
  std::string r = Trim(reply);
  std::transform(r.begin(), r.end(), r.begin(), [](unsigned char ch) { return std::tolower(ch); });
  if (r == "ok") return TelloReplyKind::kOk;
  if (r.rfind("error", 0) == 0) return TelloReplyKind::kError;
  return TelloReplyKind::kValue;
}

}  // namespace amloc::online
