#include "amloc/geometry/camera.h"

#include <cmath>

#include <Eigen/LU>

#include "amloc/core/check.h"

namespace amloc {

int CameraModelColmapId(CameraModelId model) {
  switch (model) {
    case CameraModelId::kSimplePinhole: return 0;
    case CameraModelId::kPinhole: return 1;
    case CameraModelId::kSimpleRadial: return 2;
    case CameraModelId::kRadial: return 3;
    case CameraModelId::kOpenCV: return 4;
  }
  return -1;
}

std::optional<CameraModelId> CameraModelFromColmapId(int colmap_id) {
  if (colmap_id < 0 || colmap_id > 4) return std::nullopt;
  return static_cast<CameraModelId>(colmap_id);
}

std::string CameraModelName(CameraModelId model) {
  switch (model) {
    case CameraModelId::kSimplePinhole: return "SIMPLE_PINHOLE";
    case CameraModelId::kPinhole: return "PINHOLE";
    case CameraModelId::kSimpleRadial: return "SIMPLE_RADIAL";
    case CameraModelId::kRadial: return "RADIAL";
    case CameraModelId::kOpenCV: return "OPENCV";
  }
  return "UNKNOWN";
}

std::optional<CameraModelId> CameraModelFromName(const std::string& name) {
  for (int i = 0; i <= 4; ++i) {
    const auto m = static_cast<CameraModelId>(i);
    if (CameraModelName(m) == name) return m;
  }
  return std::nullopt;
}

size_t CameraModelNumParams(CameraModelId model) {
  switch (model) {
    case CameraModelId::kSimplePinhole: return 3;
    case CameraModelId::kPinhole: return 4;
    case CameraModelId::kSimpleRadial: return 4;
    case CameraModelId::kRadial: return 5;
    case CameraModelId::kOpenCV: return 8;
  }
  return 0;
}

Camera Camera::Pinhole(camera_t id, int width, int height, double fx, double fy,
                       double cx, double cy) {
  Camera c;
  c.id = id;
  c.model = CameraModelId::kPinhole;
  c.width = width;
  c.height = height;
  c.params = {fx, fy, cx, cy};
  return c;
}

namespace {
bool SingleFocal(CameraModelId m) {
  return m == CameraModelId::kSimplePinhole || m == CameraModelId::kSimpleRadial ||
         m == CameraModelId::kRadial;
}
}  // namespace

double Camera::FocalX() const { return params.at(0); }
double Camera::FocalY() const { return SingleFocal(model) ? params.at(0) : params.at(1); }
double Camera::PrincipalX() const { return SingleFocal(model) ? params.at(1) : params.at(2); }
double Camera::PrincipalY() const { return SingleFocal(model) ? params.at(2) : params.at(3); }

bool Camera::HasDistortion() const {
  const size_t first = SingleFocal(model) ? 3 : 4;
  for (size_t i = first; i < params.size(); ++i) {
    if (params[i] != 0.0) return true;
  }
  return false;
}

namespace {

// Distortion displacement (du, dv) of normalised coordinates.
Eigen::Vector2d Distortion(const Camera& c, const Eigen::Vector2d& n) {
  const double u = n.x(), v = n.y();
  const double r2 = u * u + v * v;
  switch (c.model) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kPinhole:
      return Eigen::Vector2d::Zero();
    case CameraModelId::kSimpleRadial: {
      const double d = c.params[3] * r2;
      return {d * u, d * v};
    }
    case CameraModelId::kRadial: {
      const double d = c.params[3] * r2 + c.params[4] * r2 * r2;
      return {d * u, d * v};
    }
    case CameraModelId::kOpenCV: {
      const double k1 = c.params[4], k2 = c.params[5], p1 = c.params[6], p2 = c.params[7];
      const double radial = k1 * r2 + k2 * r2 * r2;
      return {u * radial + 2 * p1 * u * v + p2 * (r2 + 2 * u * u),
              v * radial + 2 * p2 * u * v + p1 * (r2 + 2 * v * v)};
    }
  }
  return Eigen::Vector2d::Zero();
}

}  // namespace

Eigen::Vector2d Camera::ImgFromCam(const Eigen::Vector2d& normalized) const {
  const Eigen::Vector2d d = normalized + Distortion(*this, normalized);
  return {FocalX() * d.x() + PrincipalX(), FocalY() * d.y() + PrincipalY()};
}

Eigen::Vector2d Camera::CamFromImg(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d distorted((pixel.x() - PrincipalX()) / FocalX(),
                                  (pixel.y() - PrincipalY()) / FocalY());
  if (!HasDistortion()) return distorted;
  // Solve n + D(n) = distorted by Newton's method with a numerical Jacobian.
  Eigen::Vector2d n = distorted;
  for (int iter = 0; iter < 100; ++iter) {
    const Eigen::Vector2d f = n + Distortion(*this, n) - distorted;
    if (f.squaredNorm() < 1e-30) break;
    Eigen::Matrix2d J;
    constexpr double kEps = 1e-9;
    for (int k = 0; k < 2; ++k) {
      Eigen::Vector2d np = n, nm = n;
      np[k] += kEps;
      nm[k] -= kEps;
      J.col(k) = ((np + Distortion(*this, np)) - (nm + Distortion(*this, nm))) / (2 * kEps);
    }
    const Eigen::Vector2d step = J.inverse() * f;
    n -= step;
    if (step.squaredNorm() < 1e-30) break;
  }
  return n;
}

std::optional<Eigen::Vector2d> Camera::Project(const Eigen::Vector3d& p) const {
  if (!(p.z() > 0)) return std::nullopt;
  return ImgFromCam(Eigen::Vector2d(p.x() / p.z(), p.y() / p.z()));
}

std::string Camera::Check(std::string* field) const {
  auto fail = [&](const std::string& f, const std::string& why) {
    if (field) *field = f;
    return why;
  };
  if (params.size() != CameraModelNumParams(model)) {
    return fail("params", CameraModelName(model) + " takes " +
                              std::to_string(CameraModelNumParams(model)) +
                              " parameters, got " + std::to_string(params.size()));
  }
  for (double p : params) {
    if (!std::isfinite(p)) return fail("params", "not a finite number");
  }
  if (width <= 0) return fail("width", "image width must be positive");
  if (height <= 0) return fail("height", "image height must be positive");
  if (!(FocalX() > 0)) return fail("params", "focal length must be positive");
  if (!(FocalY() > 0)) return fail("params", "focal length must be positive");
  return "";
}

}  // namespace amloc
