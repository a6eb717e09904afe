// Renders a page written by WriteViewerHtml in headless Chromium (Debian's
// `chromium`, software WebGL through SwiftShader) and looks at the screenshot.
// Skips with a message when chromium or libjs-three is absent.
#include <cstdlib>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "amloc/map/synthetic.h"
#include "amloc/viz/figure.h"
#include "amloc/viz/viewer.h"
#include "common/test_util.h"

namespace amloc::viz {
namespace {

namespace fs = std::filesystem;

std::string FindChromium() {
  for (const char* c : {"/usr/bin/chromium", "/usr/bin/chromium-browser"}) {
    if (fs::exists(c)) return c;
  }
  return "";
}

bool Near(const Rgb& a, const Rgb& b, int tol) {
  for (int k = 0; k < 3; ++k) {
    if (std::abs(int(a[k]) - int(b[k])) > tol) return false;
  }
  return true;
}

// Screenshot of `html` at 800 x 600; empty image when chromium failed.
RgbImage Screenshot(const std::string& chromium, const std::string& html,
                    const std::string& png) {
  const std::string cmd =
      chromium +
      " --headless --no-sandbox --disable-gpu-sandbox --use-gl=swiftshader "
      "--enable-unsafe-swiftshader --ignore-gpu-blocklist --hide-scrollbars "
      "--disable-dev-shm-usage --no-first-run --window-size=800,600 "
      "--virtual-time-budget=4000 --screenshot=" + png + " file://" + html +
      " >" + png + ".log 2>&1";
  const int rc = std::system(cmd.c_str());
  if (rc != 0 || !fs::exists(png)) return RgbImage();
  return ReadImage(png);
}

TEST(VizViewerChromium, ScreenshotShowsColouredPoints) {
  const std::string chromium = FindChromium();
  if (chromium.empty()) GTEST_SKIP() << "chromium not installed: the page is not rendered";
  const ViewerOptions vo;
  if (!fs::exists(vo.three_js) || !fs::exists(vo.orbit_controls_js)) {
    GTEST_SKIP() << "libjs-three not installed (" << vo.three_js << ")";
  }
  amloc::testing::TempDir tmp;
  SynthOptions so;
  so.num_landmarks = 3000;
  Map map = SynthesizeRoom(so).map;
  // Every point magenta (230, 20, 210), a colour nothing else in the page has.
  for (auto& [id, p] : map.mutable_points()) p.color << 230, 20, 210;
  VizScene scene = SceneFromMap(map);
  ViewerOptions big = vo;
  big.point_size_px = 4;
  WriteViewerHtml(tmp.File("view.html"), scene, big);
  const RgbImage img = Screenshot(chromium, tmp.File("view.html"), tmp.File("shot.png"));
  ASSERT_GT(img.width, 0) << "chromium produced no screenshot; log: "
                          << amloc::testing::ReadFile(tmp.File("shot.png.log"));
  EXPECT_EQ(img.width, 800);
  size_t magenta = 0, not_white = 0, blue = 0;
  for (int r = 0; r < img.height; ++r) {
    for (int c = 0; c < img.width; ++c) {
      const Rgb p = img.At(c, r);
      if (Near(p, {230, 20, 210}, 40)) ++magenta;
      if (Near(p, {31, 79, 255}, 50)) ++blue;
      if (!Near(p, {255, 255, 255}, 8)) ++not_white;
    }
  }
  // Not blank, and the points are drawn in their colour: 3000 points of
  // 4 x 4 px give thousands of magenta pixels (many overlap or hide). Nothing
  // else on the page is near this magenta (white background, blue frustums,
  // black and grey panel text), so the count is the points'.
  EXPECT_GT(not_white, 2000u);
  EXPECT_GT(magenta, 1000u) << "magenta " << magenta << ", not white " << not_white;
  EXPECT_GT(blue, 20u) << "keyframe frustums";

}

}  // namespace
}  // namespace amloc::viz
