// Colour maps of the viewer and the figures.
//
// kQuality (the default, for the localization quality and any score where
// high is good), on t = clamp((v - lo) / (hi - lo), 0, 1):
//   t = 0    red    (255,   0, 0)
//   t = 0.5  yellow (255, 255, 0)
//   t = 1    green  (  0, 200, 0)
// linear in RGB between the stops (each channel rounded to the nearest
// integer). kGrey maps t to (255 t, 255 t, 255 t) (dark = low).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace amloc::viz {

using Rgb = std::array<uint8_t, 3>;

enum class ColourMapId { kQuality, kGrey };
std::optional<ColourMapId> ColourMapFromName(const std::string& name);
std::string ColourMapName(ColourMapId id);

// Colour of t in [0, 1] (clamped; NaN gives t = 0).
Rgb MapColour(ColourMapId map, double t);

// Colour of v on [lo, hi] (lo == hi: t = 1 for v >= lo, else 0).
Rgb ScoreColour(ColourMapId map, double v, double lo, double hi);

// `n` >= 2 evenly spaced colours from t = 0 to t = 1 (the colour bar).
std::vector<Rgb> ColourBar(ColourMapId map, int n);

}  // namespace amloc::viz
