// Planar homographies: reading the Oxford ground-truth files, mapping points,
// and the local affine/scale change at a point.
//
// A homography `query_from_source` maps homogeneous pixel coordinates of the
// source image to the query image: x_q ~ H x_s (pixel convention of image.h).
#pragma once

#include <istream>
#include <string>

#include <Eigen/Core>

namespace amloc::recognition {

// Parses exactly nine whitespace-separated finite numbers (row-major 3x3, the
// Oxford affine benchmark's H1toNp format) and nothing else. H(2,2) must be
// non-zero; the result is normalised to H(2,2) = 1 and must be invertible.
// Throws InputError(source, "line N" / "value K", "homography", ...) otherwise.
Eigen::Matrix3d ParseHomography(std::istream& in, const std::string& source);
// ParseHomography on a file; InputError if it can't be opened.
Eigen::Matrix3d ReadHomography(const std::string& path);

// h(x) = (H [x; 1])_{0,1} / (H [x; 1])_2. `ok` (optional) is set to false when
// the point maps to or behind infinity (w <= 0, i.e. the point is not in front
// of the query camera for a homography induced by a plane).
Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& H, const Eigen::Vector2d& x,
                                bool* ok = nullptr);

// Jacobian d h / d x at x (2x2, query px per source px). With (u, v, w) =
// H [x; 1] and h = (u/w, v/w):
//   J = 1/w [[H00 - h0 H20, H01 - h0 H21], [H10 - h1 H20, H11 - h1 H21]].
Eigen::Matrix2d HomographyJacobian(const Eigen::Matrix3d& H, const Eigen::Vector2d& x);

// Local linear magnification at x: m = sqrt(|det J(x)|) (query px per source
// px, the geometric mean of J's singular values). For a plane seen
// fronto-parallel by both cameras, m = d_source / d_query, so the relative
// scale of Eq. (6), s = ||X - c_query|| / ||X - c_source||, is 1 / m; the
// real-image protocol uses s = 1 / m when only H is known.
double LocalMagnification(const Eigen::Matrix3d& H, const Eigen::Vector2d& x);

}  // namespace amloc::recognition
