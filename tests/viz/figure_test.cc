#include "amloc/viz/figure.h"

#include <cmath>
#include <cstdlib>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "common/test_util.h"

namespace amloc::viz {
namespace {

// Camera looking along world +x with z up (world_from_cam).
const Eigen::Quaterniond kLookX(0.5, -0.5, 0.5, -0.5);

ScoredPose Pose(double x, double y, double quality) {
  ScoredPose p;
  p.world_from_cam = Rigid3d(kLookX, Eigen::Vector3d(x, y, 1.2));
  p.scores["quality"] = quality;
  return p;
}

int MaxDiff(const Rgb& a, const Rgb& b) {
  int d = 0;
  for (int k = 0; k < 3; ++k) d = std::max(d, std::abs(int(a[k]) - int(b[k])));
  return d;
}

// Bounds [0, 10] x [0, 5], width 1000, no margin, no colour bar: 100 px per
// metre, 500 px high, world (x, y) at column 100 x, row 100 (5 - y).
FigureOptions HandOptions() {
  FigureOptions o;
  o.width_px = 1000;
  o.margin_px = 0;
  o.bar_px = 0;
  o.bounds = std::array<double, 4>{0, 10, 0, 5};
  return o;
}

VizScene HandScene() {
  VizScene s;
  s.points = {Eigen::Vector3d(1, 0.5, 2)};
  s.point_colours = {{1, 2, 3}};
  s.poses = {Pose(2, 3, 1.0), Pose(7, 1, 0.0), Pose(5, 4, 0.5)};
  s.score = "quality";
  s.trajectory = {Eigen::Vector3d(1, 2, 1), Eigen::Vector3d(4, 2, 1)};
  return s;
}

TEST(VizFigure, ColoursWhereExpected) {
  const RgbImage img = RenderTopView(HandScene(), HandOptions());
  ASSERT_EQ(img.width, 1000);
  ASSERT_EQ(img.height, 500);
  // Disc centres and their 3x3 neighbourhoods carry the exact colour-map
  // colours: quality 1 green, 0 red, 0.5 yellow.
  for (int dc = -1; dc <= 1; ++dc) {
    for (int dr = -1; dr <= 1; ++dr) {
      EXPECT_EQ(img.At(200 + dc, 200 + dr), (Rgb{0, 200, 0}));
      EXPECT_EQ(img.At(700 + dc, 400 + dr), (Rgb{255, 0, 0}));
      EXPECT_EQ(img.At(500 + dc, 100 + dr), (Rgb{255, 255, 0}));
    }
  }
  // The heading tick (black) points along +x: right of the disc, not left.
  EXPECT_LT(MaxDiff(img.At(210, 200), Rgb{0, 0, 0}), 60);
  EXPECT_EQ(img.At(190, 200), (Rgb{255, 255, 255}));
  // The map point, dark grey (90, 90, 90), at (100, 450).
  EXPECT_LT(MaxDiff(img.At(100, 450), Rgb{90, 90, 90}), 12);
  // The trajectory (orange 255, 128, 0) along row 300 from column 100 to 400.
  EXPECT_LT(MaxDiff(img.At(250, 300), Rgb{255, 128, 0}), 40);
  // Background elsewhere.
  EXPECT_EQ(img.At(900, 50), (Rgb{255, 255, 255}));
  EXPECT_EQ(img.At(250, 350), (Rgb{255, 255, 255}));
}

TEST(VizFigure, PlanRingAndPointColours) {
  VizScene s = HandScene();
  PlanView plan;
  plan.next_world_from_cam = Rigid3d(kLookX, Eigen::Vector3d(8, 4, 1.2));
  plan.start = Rigid3d(kLookX, Eigen::Vector3d(8, 1, 1.2));
  s.plan = plan;
  FigureOptions o = HandOptions();
  o.point_colours = true;
  const RgbImage img = RenderTopView(s, o);
  // The chosen pose: a magenta ring of radius 1.6 x 6 = 9.6 px around (800, 100).
  EXPECT_LT(MaxDiff(img.At(800, 100 + 10), Rgb{208, 0, 208}), 60);
  EXPECT_EQ(img.At(803, 97), (Rgb{255, 255, 255}));  // the ring is hollow
  // The path from the start (8, 1) -> row 400 up to row 100, column 800.
  EXPECT_LT(MaxDiff(img.At(800, 250), Rgb{208, 0, 208}), 60);
  // The point in its own colour.
  EXPECT_LT(MaxDiff(img.At(100, 450), Rgb{1, 2, 3}), 12);
}

TEST(VizFigure, DefaultBoundsAndSize) {
  VizScene s;
  s.points = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(10, 5, 0)};
  s.point_colours = {{0, 0, 0}, {0, 0, 0}};
  FigureOptions o;  // width 1200, margin 30, bar 110
  const RgbImage img = RenderTopView(s, o);
  // Padding 5% of 10 = 0.5 per side: 11 x 6 m; scale (1200 - 60 - 110) / 11.
  const double scale = (1200.0 - 60 - 110) / 11.0;
  EXPECT_EQ(img.width, 1200);
  EXPECT_EQ(img.height, 60 + static_cast<int>(std::ceil(6 * scale)));
  // Point (0, 0) at column 30 + 0.5 scale, row 30 + 5.5 scale.
  const int c = static_cast<int>(std::lround(30 + 0.5 * scale));
  const int r = static_cast<int>(std::lround(30 + 5.5 * scale));
  EXPECT_LT(MaxDiff(img.At(c, r), Rgb{90, 90, 90}), 12);
}

TEST(VizFigure, TopViewAxes) {
  const auto [a, b] = TopViewAxes(Eigen::Vector3d::UnitZ());
  EXPECT_TRUE(a.isApprox(Eigen::Vector3d::UnitX()));
  EXPECT_TRUE(b.isApprox(Eigen::Vector3d::UnitY()));
  // SLAM maps: up = -y (camera y down). a = x, b = (-y) x x = +z.
  const auto [a2, b2] = TopViewAxes(-Eigen::Vector3d::UnitY());
  EXPECT_TRUE(a2.isApprox(Eigen::Vector3d::UnitX()));
  EXPECT_TRUE(b2.isApprox(Eigen::Vector3d::UnitZ()));
}

TEST(VizFigure, PngRoundTripAndErrors) {
  amloc::testing::TempDir tmp;
  const RgbImage img = RenderTopView(HandScene(), HandOptions());
  WritePng(tmp.File("f.png"), img);
  const RgbImage back = ReadImage(tmp.File("f.png"));
  EXPECT_EQ(back.width, img.width);
  EXPECT_EQ(back.height, img.height);
  EXPECT_EQ(back.rgb, img.rgb);
  EXPECT_THROW(ReadImage(tmp.File("missing.png")), InputError);
  FigureOptions bad = HandOptions();
  bad.bounds = std::array<double, 4>{1, 0, 0, 1};
  EXPECT_THROW(RenderTopView(HandScene(), bad), InputError);
  EXPECT_THROW(RenderTopView(VizScene(), FigureOptions()), InputError);  // nothing to draw
}

}  // namespace
}  // namespace amloc::viz
