#include "amloc/recognition/homography.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "amloc/core/error.h"
#include "amloc/core/parse.h"

namespace amloc::recognition {

Eigen::Matrix3d ParseHomography(std::istream& in, const std::string& source) {
  std::vector<double> values;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string record = "line " + std::to_string(line_no);
    for (const auto token : SplitWhitespace(line)) {
      if (values.size() == 9) {
        throw InputError(source, record, "homography",
                         "more than 9 numbers (expected a 3x3 matrix), extra '" +
                             std::string(token) + "'");
      }
      values.push_back(ParseDouble(token, {source, record},
                                   "homography[" + std::to_string(values.size()) + "]"));
    }
  }
  if (values.size() != 9) {
    throw InputError(source, "end of file", "homography",
                     "expected 9 numbers (a 3x3 matrix), got " + std::to_string(values.size()));
  }
  Eigen::Matrix3d H;
  for (int i = 0; i < 9; ++i) H(i / 3, i % 3) = values[i];
  if (H(2, 2) == 0.0) {
    throw InputError(source, "value 9", "homography", "H(2,2) is zero; cannot normalise");
  }
  H /= H(2, 2);
  if (!std::isfinite(H.determinant()) || std::abs(H.determinant()) < 1e-12) {
    throw InputError(source, "", "homography", "matrix is singular");
  }
  return H;
}

Eigen::Matrix3d ReadHomography(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "homography", "cannot open file");
  return ParseHomography(in, path);
}

Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& H, const Eigen::Vector2d& x,
                                bool* ok) {
  const Eigen::Vector3d p = H * x.homogeneous();
  if (ok) *ok = p.z() > 1e-12;
  return p.head<2>() / p.z();
}

Eigen::Matrix2d HomographyJacobian(const Eigen::Matrix3d& H, const Eigen::Vector2d& x) {
  const Eigen::Vector3d p = H * x.homogeneous();
  const double w = p.z();
  const double h0 = p.x() / w, h1 = p.y() / w;
  Eigen::Matrix2d J;
  J << H(0, 0) - h0 * H(2, 0), H(0, 1) - h0 * H(2, 1),  //
      H(1, 0) - h1 * H(2, 0), H(1, 1) - h1 * H(2, 1);
  return J / w;
}

double LocalMagnification(const Eigen::Matrix3d& H, const Eigen::Vector2d& x) {
  return std::sqrt(std::abs(HomographyJacobian(H, x).determinant()));
}

}  // namespace amloc::recognition
