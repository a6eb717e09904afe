// Two-view initialisation of a monocular map (ORB-SLAM's model selection on
// top of OpenCV's five-point and homography RANSAC).
//
// Given matches between a reference frame 1 and the current frame 2 in
// undistorted normalised coordinates x1, x2:
//   1. Essential matrix E (five-point RANSAC, threshold `ransac_px` / f) and
//      homography H (four-point RANSAC, same threshold) are estimated.
//   2. Each is scored on all matches with the truncated chi-square score of
//      ORB-SLAM (Mur-Artal et al., T-RO 2015, Sec. IV):
//        S_M = sum_i rho_M(d^2(x1, x2)) + rho_M(d^2(x2, x1)),
//        rho_M(d^2) = Gamma - d^2 / sigma^2 if d^2 / sigma^2 < T_M else 0,
//      with d the pixel distance to the epipolar line (E, T_E = 3.84) or the
//      transfer error (H, T_H = 5.99), Gamma = 5.99, sigma = the feature's
//      level scale. H is chosen when R_H = S_H / (S_H + S_E) > `homography_ratio`.
//   3. The chosen model is decomposed (recoverPose for E; the up to four
//      solutions of decomposeHomographyMat for H, keeping the one with most
//      points in front and a clear margin over the second); inliers are
//      triangulated (DLT), and kept if in front of both cameras, reprojected
//      within sqrt(5.99) sigma in both images and seen under a parallax angle
//      >= `min_point_parallax_deg`.
//      With `motion_prior` instead: every pose of both models (E's, H's
//      decompositions) is triangulated on its model's inliers, and of those
//      explaining at least 75 % as many points as the best, the nearest to
//      the prior is taken (a plane makes E degenerate and H two-fold).
//      It must agree with the prior within prior_max_deg.
//   4. Success needs >= `min_triangulated` points AND a median parallax angle
//      (over the triangulated inliers, before the angle filter) >=
//      `min_parallax_deg`. A camera at rest gives a median parallax of
//      noise/f radians: the failure says "no parallax".
//
// The result is cam2_from_cam1 with |t| = 1 (the scale is fixed by the caller:
// arbitrary or from a known baseline) and the points in frame 1.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/geometry/rigid3.h"
#include "amloc/slam/features.h"

namespace amloc::slam {

struct TwoViewOptions {
  // RANSAC inlier threshold (px at level 0).
  double ransac_px = 2.0;
  // Model selection threshold on R_H = S_H / (S_H + S_E) (ORB-SLAM: 0.45).
  double homography_ratio = 0.45;
  // Minimum median parallax angle of the inliers (deg) to accept the pair.
  double min_parallax_deg = 1.0;
  // Minimum parallax of an individual triangulated point (deg).
  double min_point_parallax_deg = 0.5;
  // Minimum number of matches to try, and of triangulated points to accept.
  int min_matches = 80;
  int min_triangulated = 60;
  // Seed for OpenCV's RANSAC (cv::theRNG is reseeded before each estimate).
  uint64_t seed = 1;
  // Optional: the relative motion cam2_from_cam1 known from elsewhere (an
  // IMU; the translation's direction counts, not its length). A planar
  // scene's homography has two decompositions that explain the points
  // about equally (the "ambiguous" failure of step 3), and its essential
  // matrix is degenerate: with a prior, the candidate pose nearest to it is
  // taken (step 3). It must agree with the prior: rotation angle between
  // them plus the angle between the translation directions <=
  // prior_max_deg, else "disagrees with the motion prior".
  std::optional<Rigid3d> motion_prior;
  double prior_max_deg = 30.0;
  std::string Check() const;
};

struct TwoViewResult {
  bool success = false;
  // Why not (empty on success): "too few matches", "no parallax",
  // "too few triangulated points", "ambiguous homography decomposition",
  // "model estimation failed".
  std::string failure;
  bool used_homography = false;
  double homography_ratio = 0;   // R_H
  double median_parallax_deg = 0;
  int num_inliers = 0;
  Rigid3d cam2_from_cam1;        // |translation| = 1
  // Triangulated points (frame-1 coordinates) and the match index each
  // comes from.
  std::vector<Eigen::Vector3d> points;
  std::vector<int> point_match;
};

// `matches[i]` = (feature in f1, feature in f2).
TwoViewResult InitializeTwoView(const FrameFeatures& f1, const FrameFeatures& f2,
                                const std::vector<std::pair<int, int>>& matches,
                                const TwoViewOptions& options);

}  // namespace amloc::slam
