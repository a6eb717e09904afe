// Camera models, following COLMAP's definitions and parameter orders:
//
//   SIMPLE_PINHOLE  f, cx, cy
//   PINHOLE         fx, fy, cx, cy
//   SIMPLE_RADIAL   f, cx, cy, k
//   RADIAL          f, cx, cy, k1, k2
//   OPENCV          fx, fy, cx, cy, k1, k2, p1, p2   (radial-tangential)
//
// With normalised image coordinates (u, v) = (x/z, y/z) of a point in the
// camera frame (x right, y down, z forward), distortion is
//   r2 = u^2 + v^2
//   SIMPLE_RADIAL: d = k r2;          (u, v) += d (u, v)
//   RADIAL:        d = k1 r2 + k2 r2^2
//   OPENCV:        radial = k1 r2 + k2 r2^2,
//                  du = u radial + 2 p1 u v + p2 (r2 + 2 u^2)
//                  dv = v radial + 2 p2 u v + p1 (r2 + 2 v^2)
// and the pixel is (fx (u + du) + cx, fy (v + dv) + cy). Pixel coordinates
// follow COLMAP: the image spans [0, W) x [0, H), the top-left corner of the
// top-left pixel is (0, 0) and its centre (0.5, 0.5), so COLMAP files need no
// shift.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/core/types.h"

namespace amloc {

enum class CameraModelId : int {
  kSimplePinhole = 0,
  kPinhole = 1,
  kSimpleRadial = 2,
  kRadial = 3,
  kOpenCV = 4,
};

// COLMAP's model ids (used by COLMAP's binary format) and names.
int CameraModelColmapId(CameraModelId model);
std::optional<CameraModelId> CameraModelFromColmapId(int colmap_id);
std::string CameraModelName(CameraModelId model);
std::optional<CameraModelId> CameraModelFromName(const std::string& name);
size_t CameraModelNumParams(CameraModelId model);

struct Camera {
  camera_t id = kInvalidCameraId;
  CameraModelId model = CameraModelId::kPinhole;
  int width = 0;
  int height = 0;
  std::vector<double> params;

  static Camera Pinhole(camera_t id, int width, int height, double fx, double fy,
                        double cx, double cy);

  double FocalX() const;
  double FocalY() const;
  double PrincipalX() const;
  double PrincipalY() const;
  // Whether the model has non-zero distortion parameters.
  bool HasDistortion() const;

  // Normalised image coordinates (x/z, y/z) -> pixel, with distortion.
  Eigen::Vector2d ImgFromCam(const Eigen::Vector2d& normalized) const;
  // Pixel -> normalised image coordinates; distortion is inverted by Newton
  // iterations (converges within the model's valid domain).
  Eigen::Vector2d CamFromImg(const Eigen::Vector2d& pixel) const;
  // Project a point in the camera frame. nullopt if z <= 0.
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& point_in_cam) const;
  // Whether a pixel lies in [0, W) x [0, H).
  bool InImage(const Eigen::Vector2d& pixel) const {
    return pixel.x() >= 0 && pixel.y() >= 0 && pixel.x() < width && pixel.y() < height;
  }
  // Empty string if valid; otherwise the name of the first bad field and why.
  // (Used by the readers to raise InputError.)
  std::string Check(std::string* field = nullptr) const;
};

}  // namespace amloc
