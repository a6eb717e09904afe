#include "amloc/viz/colormap.h"

#include <algorithm>
#include <cmath>

#include "amloc/core/check.h"

namespace amloc::viz {
namespace {

uint8_t Lerp(double a, double b, double s) {
  return static_cast<uint8_t>(std::lround(a + (b - a) * s));
}

}  // namespace

std::optional<ColourMapId> ColourMapFromName(const std::string& name) {
  if (name == "quality") return ColourMapId::kQuality;
  if (name == "grey" || name == "gray") return ColourMapId::kGrey;
  return std::nullopt;
}

std::string ColourMapName(ColourMapId id) {
  return id == ColourMapId::kQuality ? "quality" : "grey";
}

Rgb MapColour(ColourMapId map, double t) {
  if (!(t >= 0)) t = 0;  // also NaN
  t = std::min(t, 1.0);
  if (map == ColourMapId::kGrey) {
    const uint8_t g = Lerp(0, 255, t);
    return {g, g, g};
  }
  if (t <= 0.5) {
    const double s = t / 0.5;
    return {255, Lerp(0, 255, s), 0};
  }
  const double s = (t - 0.5) / 0.5;
  return {Lerp(255, 0, s), Lerp(255, 200, s), 0};
}

Rgb ScoreColour(ColourMapId map, double v, double lo, double hi) {
  if (!(hi > lo)) return MapColour(map, v >= lo ? 1.0 : 0.0);
  return MapColour(map, (v - lo) / (hi - lo));
}

std::vector<Rgb> ColourBar(ColourMapId map, int n) {
  THROW_CHECK_MSG(n >= 2, "colour bar needs >= 2 stops, got " << n);
  std::vector<Rgb> out;
  for (int i = 0; i < n; ++i) out.push_back(MapColour(map, static_cast<double>(i) / (n - 1)));
  return out;
}

}  // namespace amloc::viz
