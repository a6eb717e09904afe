// Internal: the COLMAP camera models of geometry/camera.h written as a
// template, so that Ceres can differentiate them (ceres::Jet) in the
// motion-only cost and in the Fisher information of distorted cameras.
// Formulas and parameter orders are exactly those of geometry/camera.h:
//
//   SIMPLE_PINHOLE  f, cx, cy
//   PINHOLE         fx, fy, cx, cy
//   SIMPLE_RADIAL   f, cx, cy, k          (u, v) += k r2 (u, v)
//   RADIAL          f, cx, cy, k1, k2     (u, v) += (k1 r2 + k2 r2^2) (u, v)
//   OPENCV          fx, fy, cx, cy, k1, k2, p1, p2 (radial-tangential)
//
// Not part of the public API (no header outside criteria includes it).
#pragma once

#include <vector>

#include "amloc/geometry/camera.h"

namespace amloc::criteria_internal {

// Normalised image coordinates (u, v) = (x/z, y/z) -> pixel (px, py).
template <typename T>
void ImgFromCamT(CameraModelId model, const double* p, const T& u, const T& v, T* px,
                 T* py) {
  switch (model) {
    case CameraModelId::kSimplePinhole:
      *px = p[0] * u + p[1];
      *py = p[0] * v + p[2];
      return;
    case CameraModelId::kPinhole:
      *px = p[0] * u + p[2];
      *py = p[1] * v + p[3];
      return;
    case CameraModelId::kSimpleRadial: {
      const T r2 = u * u + v * v;
      const T d = p[3] * r2;
      *px = p[0] * (u + d * u) + p[1];
      *py = p[0] * (v + d * v) + p[2];
      return;
    }
    case CameraModelId::kRadial: {
      const T r2 = u * u + v * v;
      const T d = p[3] * r2 + p[4] * r2 * r2;
      *px = p[0] * (u + d * u) + p[1];
      *py = p[0] * (v + d * v) + p[2];
      return;
    }
    case CameraModelId::kOpenCV: {
      const T r2 = u * u + v * v;
      const T radial = p[4] * r2 + p[5] * r2 * r2;
      const T du = u * radial + 2.0 * p[6] * u * v + p[7] * (r2 + 2.0 * u * u);
      const T dv = v * radial + 2.0 * p[7] * u * v + p[6] * (r2 + 2.0 * v * v);
      *px = p[0] * (u + du) + p[2];
      *py = p[1] * (v + dv) + p[3];
      return;
    }
  }
  *px = u;
  *py = v;
}

}  // namespace amloc::criteria_internal
