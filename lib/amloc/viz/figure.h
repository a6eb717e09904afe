// `amloc render-figure`: a top view of a map with candidate poses coloured by
// a score, like the paper's Fig. 1 and 9, drawn with OpenCV.
//
// Top view: looking down the map's up direction u. The image axes are
//   a (to the right) = the world x axis projected onto the plane normal to u,
//                      normalised (the y axis if x is parallel to u),
//   b (image up)     = u x a,
// so a z-up map is seen with x to the right and y up. A world point p lands
// at the pixel
//   col = margin + (p.a - a_min) * s,    row = margin + (b_max - p.b) * s,
//   s   = (width - 2 margin - bar) / (a_max - a_min),
// image height = 2 margin + (b_max - b_min) * s (rounded up), where
// [a_min, a_max] x [b_min, b_max] are FigureOptions::bounds, or by default the
// bounding box of everything drawn, padded by 5% of its larger side.
//
// What is drawn, bottom to top: occupied OctoMap cells (light grey squares),
// map points (dark grey dots, or their own colours), the trajectory (orange
// polyline), keyframe frustums (blue lines), candidate poses (discs of the
// score colour with a black outline and a black tick in the viewing
// direction, in increasing score order so the best are on top), the plan (its
// top candidates as smaller discs, the chosen pose as a magenta ring and tick, the path
// from the start as a magenta line, the goal as a cyan ring), the colour bar
// with its range on the right.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/viz/scene.h"

namespace amloc::viz {

struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;  // row-major, 3 bytes per pixel
  Rgb At(int col, int row) const {
    const size_t i = 3 * (static_cast<size_t>(row) * width + col);
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
};

struct FigureOptions {
  // Image width (px); the height follows from the bounds' aspect ratio.
  int width_px = 1200;
  int margin_px = 30;
  // Width of the colour-bar strip on the right (px); 0 = no colour bar.
  int bar_px = 110;
  // [a_min, a_max, b_min, b_max] of the top-view axes (m), see header.
  std::optional<std::array<double, 4>> bounds;
  double point_radius_px = 1.5;
  // Map points in their own colours instead of dark grey.
  bool point_colours = false;
  double pose_radius_px = 6.0;
  std::string title;  // drawn top left if not empty
  std::string Check() const;
};

// The top-view axes (a, b) of an up direction (see header).
std::pair<Eigen::Vector3d, Eigen::Vector3d> TopViewAxes(const Eigen::Vector3d& up);

RgbImage RenderTopView(const VizScene& scene, const FigureOptions& options = FigureOptions());

// PNG, written atomically.
void WritePng(const std::string& path, const RgbImage& image);
// Reads a PNG (or any image OpenCV reads) as RGB; throws InputError.
RgbImage ReadImage(const std::string& path);

}  // namespace amloc::viz
