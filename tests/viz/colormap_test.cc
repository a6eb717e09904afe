#include "amloc/viz/colormap.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace amloc::viz {
namespace {

TEST(ColourMap, QualityStops) {
  // The documented stops: red, yellow, green.
  EXPECT_EQ(MapColour(ColourMapId::kQuality, 0.0), (Rgb{255, 0, 0}));
  EXPECT_EQ(MapColour(ColourMapId::kQuality, 0.5), (Rgb{255, 255, 0}));
  EXPECT_EQ(MapColour(ColourMapId::kQuality, 1.0), (Rgb{0, 200, 0}));
  // Halfway between the stops: green 127.5 -> 128; (127.5, 227.5) -> (128, 228).
  EXPECT_EQ(MapColour(ColourMapId::kQuality, 0.25), (Rgb{255, 128, 0}));
  EXPECT_EQ(MapColour(ColourMapId::kQuality, 0.75), (Rgb{128, 228, 0}));
}

TEST(ColourMap, ClampsAndNaN) {
  EXPECT_EQ(MapColour(ColourMapId::kQuality, -3.0), (Rgb{255, 0, 0}));
  EXPECT_EQ(MapColour(ColourMapId::kQuality, 7.0), (Rgb{0, 200, 0}));
  EXPECT_EQ(MapColour(ColourMapId::kQuality, std::numeric_limits<double>::quiet_NaN()),
            (Rgb{255, 0, 0}));
  EXPECT_EQ(MapColour(ColourMapId::kGrey, 0.2), (Rgb{51, 51, 51}));
}

TEST(ColourMap, ScoreRange) {
  // 3 on [2, 4] is t = 0.5.
  EXPECT_EQ(ScoreColour(ColourMapId::kQuality, 3.0, 2.0, 4.0), (Rgb{255, 255, 0}));
  // A degenerate range: at or above lo is the top colour.
  EXPECT_EQ(ScoreColour(ColourMapId::kQuality, 2.0, 2.0, 2.0), (Rgb{0, 200, 0}));
  EXPECT_EQ(ScoreColour(ColourMapId::kQuality, 1.0, 2.0, 2.0), (Rgb{255, 0, 0}));
}

TEST(ColourMap, BarAndNames) {
  const auto bar = ColourBar(ColourMapId::kQuality, 3);
  ASSERT_EQ(bar.size(), 3u);
  EXPECT_EQ(bar[0], (Rgb{255, 0, 0}));
  EXPECT_EQ(bar[1], (Rgb{255, 255, 0}));
  EXPECT_EQ(bar[2], (Rgb{0, 200, 0}));
  EXPECT_EQ(ColourMapFromName("grey"), ColourMapId::kGrey);
  EXPECT_FALSE(ColourMapFromName("jet").has_value());
}

}  // namespace
}  // namespace amloc::viz
