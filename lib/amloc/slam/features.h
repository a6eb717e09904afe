// ORB features on an image pyramid, undistorted, with a grid for window
// searches.
//
// Detection: OpenCV's ORB (FAST-9 corners scored by Harris, oriented BRIEF,
// 256-bit descriptors) on a pyramid with `scale_factor` between levels. Each
// feature keeps its pyramid level l (Feature::level in the map); its scale is
// sigma_l = scale_factor^l, used as the measurement standard deviation
// (px, at level 0 resolution) in every reprojection residual, as in PTAM and
// ORB-SLAM. To spread features over the image, three times the budget is
// detected and then bucketed: each cell of a `grid_cols` x `grid_rows` grid
// keeps its strongest ceil(budget / cells) corners, the rest of the budget goes
// to the strongest remaining ones (cells without texture donate their share).
//
// Undistortion: keypoints are undistorted point-wise (not the image):
// pixel (amloc convention, = OpenCV keypoint + 0.5) -> normalised
// coordinates (x/z, y/z) by Camera::CamFromImg, and to an ideal pinhole
// pixel u = f_x x + c_x, v = f_y y + c_y with the camera's own f and c. All
// geometry (initialisation, tracking, triangulation, BA) uses the
// undistorted values; the map stores the measured (distorted) pixels with the
// camera model, which is self-consistent.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "amloc/geometry/camera.h"

namespace amloc::slam {

struct OrbOptions {
  // Total number of features wanted per frame.
  int num_features = 1500;
  // Pyramid scale factor between consecutive levels (> 1).
  double scale_factor = 1.2;
  // Number of pyramid levels (1..8; Feature::level is uint8).
  int num_levels = 8;
  // FAST threshold (intensity units); detection is redone with
  // `min_fast_threshold` when fewer than half the budget is found.
  int fast_threshold = 20;
  int min_fast_threshold = 7;
  // Bucketing grid (cells). 1x1 = plain cv::ORB ranking over the whole image.
  int grid_cols = 8;
  int grid_rows = 6;
  // Size of the search grid cells for window queries (px).
  double search_cell_px = 16.0;
  std::string Check() const;
};

struct FrameFeatures {
  std::vector<cv::KeyPoint> keypoints;        // OpenCV convention, level in .octave
  cv::Mat descriptors;                        // N x 32, CV_8U
  std::vector<Eigen::Vector2d> pixels;        // measured, amloc convention (distorted)
  std::vector<Eigen::Vector2d> normalized;    // undistorted (x/z, y/z)
  std::vector<Eigen::Vector2d> undistorted;   // ideal pinhole pixel f*n + c
  std::vector<uint8_t> levels;
  std::vector<uint8_t> intensity;             // grey value at the keypoint (map colour)
  std::vector<double> level_sigma;            // scale_factor^level per level
  double fx = 1, fy = 1, cx = 0, cy = 0;      // pinhole used for `undistorted`
  int width = 0, height = 0;

  // Search grid over `undistorted` positions.
  double cell_px = 16.0;
  int grid_cols = 0, grid_rows = 0;
  std::vector<std::vector<int>> grid;

  size_t size() const { return keypoints.size(); }
  // Indices of features whose undistorted position is within `radius` px
  // (square window) of `centre` and whose level is in [min_level, max_level].
  std::vector<int> InWindow(const Eigen::Vector2d& centre, double radius, int min_level = 0,
                            int max_level = 255) const;
  // Undistorted pinhole projection of normalised coordinates.
  Eigen::Vector2d ToPixel(const Eigen::Vector2d& n) const {
    return {fx * n.x() + cx, fy * n.y() + cy};
  }
};

// Extracts ORB features from an 8-bit grey image and undistorts them.
FrameFeatures ExtractOrb(const cv::Mat& gray, const Camera& camera, const OrbOptions& options);

// Hamming distance of two 32-byte ORB descriptors (rows of CV_8U matrices).
int DescriptorDistance(const cv::Mat& a, int row_a, const cv::Mat& b, int row_b);

struct DescriptorMatch {
  int query = -1;
  int train = -1;
  int distance = 0;
};

// Brute-force matching with Lowe's ratio test (best < ratio * second best) and
// an absolute Hamming bound, one-to-one (a train feature keeps its best query).
std::vector<DescriptorMatch> MatchDescriptors(const cv::Mat& query, const cv::Mat& train,
                                              int max_distance, double ratio);

// Like MatchDescriptors, but a query feature of `query_frame` is only compared
// with the features of `train_frame` whose undistorted position lies within
// `radius_px` (square window) of its own and whose pyramid level differs by at
// most one (ORB-SLAM's initialisation search).
std::vector<DescriptorMatch> MatchInWindow(const FrameFeatures& query_frame,
                                           const FrameFeatures& train_frame, double radius_px,
                                           int max_distance, double ratio);

}  // namespace amloc::slam
