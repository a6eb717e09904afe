#include "amloc/recognition/planar_target.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/SVD>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/rng.h"
#include "amloc/recognition/cv_bridge.h"
#include "amloc/recognition/homography.h"

namespace amloc::recognition {

void PlanarTarget::Check() const {
  if (!(width_m > 0) || !(height_m > 0) || !std::isfinite(width_m) || !std::isfinite(height_m)) {
    throw InputError("target", "", "width_m/height_m", "target size must be positive");
  }
}

Eigen::Matrix3d VirtualCamera::K() const {
  Eigen::Matrix3d k;
  k << focal, 0, (width - 1) / 2.0, 0, focal, (height - 1) / 2.0, 0, 0, 1;
  return k;
}

void VirtualCamera::Check() const {
  if (width < 32 || height < 32) {
    throw InputError("camera", "", "width/height", "image must be at least 32 x 32 pixels");
  }
  if (!(focal > 0) || !std::isfinite(focal)) {
    throw InputError("camera", "", "focal", "focal length must be positive");
  }
}

void RenderOptions::Check() const {
  if (!(noise_sigma >= 0) || !std::isfinite(noise_sigma)) {
    throw InputError("render", "", "noise_sigma", "must be >= 0");
  }
  if (!(background >= 0 && background <= 255)) {
    throw InputError("render", "", "background", "must be in [0, 255]");
  }
}

Eigen::Matrix3d ImageFromTargetPlane(const VirtualCamera& camera,
                                     const Rigid3d& cam_from_target) {
  const Eigen::Matrix3d R = cam_from_target.rotation.toRotationMatrix();
  Eigen::Matrix3d M;
  M.col(0) = R.col(0);
  M.col(1) = R.col(1);
  M.col(2) = cam_from_target.translation;
  return camera.K() * M;
}

Eigen::Matrix3d TargetPlaneFromTexture(const PlanarTarget& target, int texture_width,
                                       int texture_height) {
  const double sx = target.width_m / texture_width;
  const double sy = target.height_m / texture_height;
  Eigen::Matrix3d T;
  T << sx, 0, 0.5 * sx - target.width_m / 2, 0, sy, 0.5 * sy - target.height_m / 2, 0, 0, 1;
  return T;
}

Rigid3d AxisView(double distance) {
  return Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, distance));
}

Rigid3d ArcView(double angle_rad, double radius) {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  Eigen::Matrix3d target_from_cam_rot;
  target_from_cam_rot.col(0) = Eigen::Vector3d(c, 0, s);
  target_from_cam_rot.col(1) = Eigen::Vector3d(0, 1, 0);
  target_from_cam_rot.col(2) = Eigen::Vector3d(-s, 0, c);
  const Eigen::Vector3d centre(radius * s, 0, -radius * c);
  const Eigen::Matrix3d R = target_from_cam_rot.transpose();
  return Rigid3d(Eigen::Quaterniond(R), -(R * centre));
}

double TargetVisibleFraction(const PlanarTarget& target, const VirtualCamera& camera,
                             const Rigid3d& cam_from_target) {
  int inside = 0, total = 0;
  for (int j = 0; j < 21; ++j) {
    for (int i = 0; i < 41; ++i) {
      ++total;
      const Eigen::Vector3d X((i / 40.0 - 0.5) * target.width_m,
                              (j / 20.0 - 0.5) * target.height_m, 0);
      const Eigen::Vector3d Xc = cam_from_target * X;
      if (Xc.z() <= 1e-9) continue;
      const Eigen::Vector3d p = camera.K() * Xc;
      const double u = p.x() / p.z(), v = p.y() / p.z();
      if (u >= -0.5 && v >= -0.5 && u < camera.width - 0.5 && v < camera.height - 0.5) ++inside;
    }
  }
  return static_cast<double>(inside) / total;
}

GrayImage RenderTarget(const GrayImage& texture, const PlanarTarget& target,
                       const VirtualCamera& camera, const Rigid3d& cam_from_target,
                       const RenderOptions& options, uint64_t seed,
                       double* visible_fraction) {
  THROW_CHECK(!texture.empty());
  const Eigen::Matrix3d image_from_texture =
      ImageFromTargetPlane(camera, cam_from_target) *
      TargetPlaneFromTexture(target, texture.width, texture.height);
  // Mip level from the most minified direction at the target centre.
  int level = 0;
  if (options.mipmap) {
    const Eigen::Vector2d centre((texture.width - 1) / 2.0, (texture.height - 1) / 2.0);
    const Eigen::Matrix2d J = HomographyJacobian(image_from_texture, centre);
    const double sigma_min = Eigen::JacobiSVD<Eigen::Matrix2d>(J).singularValues()(1);
    if (sigma_min > 0 && std::isfinite(sigma_min)) {
      level = std::max(0, static_cast<int>(std::lround(std::log2(1.0 / sigma_min))));
    }
  }
  cv::Mat tex = internal::AsMat(texture);
  cv::Mat mip = tex;
  int used = 0;
  while (used < level && std::min(mip.cols, mip.rows) >= 16) {
    cv::Mat down;
    cv::pyrDown(mip, down);
    mip = down;
    ++used;
  }
  // cv::pyrDown: level-L texel i is centred on level-0 texel 2^L i.
  Eigen::Matrix3d texture_from_mip = Eigen::Matrix3d::Identity();
  texture_from_mip(0, 0) = texture_from_mip(1, 1) = std::ldexp(1.0, used);
  const Eigen::Matrix3d image_from_mip = image_from_texture * texture_from_mip;
  cv::Mat H;
  cv::eigen2cv(image_from_mip, H);
  cv::Mat out;
  cv::warpPerspective(mip, out, H, cv::Size(camera.width, camera.height), cv::INTER_LINEAR,
                      cv::BORDER_CONSTANT, cv::Scalar(options.background));
  if (options.noise_sigma > 0) {
    Rng rng(seed);
    for (int y = 0; y < out.rows; ++y) {
      uint8_t* row = out.ptr<uint8_t>(y);
      for (int x = 0; x < out.cols; ++x) {
        row[x] = cv::saturate_cast<uint8_t>(row[x] + rng.Normal(0.0, options.noise_sigma));
      }
    }
  }
  if (visible_fraction) *visible_fraction = TargetVisibleFraction(target, camera, cam_from_target);
  return internal::FromMat(out);
}

GrayImage CropToAspect(const GrayImage& image, double aspect) {
  THROW_CHECK(!image.empty());
  THROW_CHECK_GT(aspect, 0.0);
  int w = image.width, h = image.height;
  if (static_cast<double>(w) / h > aspect) {
    w = std::max(1, static_cast<int>(std::lround(h * aspect)));
  } else {
    h = std::max(1, static_cast<int>(std::lround(w / aspect)));
  }
  const cv::Rect roi((image.width - w) / 2, (image.height - h) / 2, w, h);
  return internal::FromMat(internal::AsMat(image)(roi).clone());
}

}  // namespace amloc::recognition
