#include "amloc/criteria/fisher.h"

#include <cmath>
#include <sstream>

#include <ceres/jet.h>
#include <Eigen/Eigenvalues>

#include "amloc/core/check.h"
#include "amloc/criteria/camera_model_t.h"

namespace amloc {
namespace {

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

// d pixel / d (u, v) of the camera model at normalised coordinates (u, v).
Eigen::Matrix2d PixelFromNormalizedJacobian(const Camera& camera, double u, double v) {
  Eigen::Matrix2d d;
  if (!camera.HasDistortion()) {
    d << camera.FocalX(), 0, 0, camera.FocalY();
    return d;
  }
  using Jet = ceres::Jet<double, 2>;
  const Jet ju(u, 0), jv(v, 1);
  Jet px, py;
  criteria_internal::ImgFromCamT(camera.model, camera.params.data(), ju, jv, &px, &py);
  d.row(0) = px.v.transpose();
  d.row(1) = py.v.transpose();
  return d;
}

}  // namespace

std::optional<Eigen::Vector2d> ProjectWithJacobians(const Camera& camera,
                                                    const Rigid3d& world_from_cam,
                                                    const Eigen::Vector3d& point_in_world,
                                                    Matrix26d* d_pixel_d_pose,
                                                    Matrix23d* d_pixel_d_point,
                                                    double min_depth) {
  const Eigen::Matrix3d R = world_from_cam.rotation.toRotationMatrix();
  const Eigen::Vector3d diff = point_in_world - world_from_cam.translation;
  const Eigen::Vector3d p = R.transpose() * diff;
  if (!(p.z() > min_depth)) return std::nullopt;
  const double inv_z = 1.0 / p.z();
  const double u = p.x() * inv_z, v = p.y() * inv_z;
  const Eigen::Vector2d pixel = camera.ImgFromCam(Eigen::Vector2d(u, v));
  if (d_pixel_d_pose || d_pixel_d_point) {
    Matrix23d d_uv_d_p;
    d_uv_d_p << inv_z, 0, -u * inv_z, 0, inv_z, -v * inv_z;
    const Matrix23d d_pix_d_p = PixelFromNormalizedJacobian(camera, u, v) * d_uv_d_p;
    const Matrix23d d_pix_d_x = d_pix_d_p * R.transpose();
    if (d_pixel_d_point) *d_pixel_d_point = d_pix_d_x;
    if (d_pixel_d_pose) {
      // d p / d theta = R^T [X - c]_x, d p / d c = -R^T.
      d_pixel_d_pose->leftCols<3>() = d_pix_d_x * Skew(diff);
      d_pixel_d_pose->rightCols<3>() = -d_pix_d_x;
    }
  }
  return pixel;
}

Rigid3d PerturbWorldFromCam(const Rigid3d& world_from_cam,
                            const Eigen::Matrix<double, 6, 1>& xi) {
  const Eigen::Vector3d w = xi.head<3>();
  const double angle = w.norm();
  Eigen::Quaterniond dq = Eigen::Quaterniond::Identity();
  if (angle > 0) dq = Eigen::Quaterniond(Eigen::AngleAxisd(angle, w / angle));
  return Rigid3d((dq * world_from_cam.rotation).normalized(),
                 world_from_cam.translation + xi.tail<3>());
}

std::string FisherOptions::Check() const {
  std::ostringstream s;
  if (!(pixel_sigma > 0) || !std::isfinite(pixel_sigma)) s << "pixel_sigma must be > 0; ";
  if (!(min_depth >= 0)) s << "min_depth must be >= 0; ";
  if (!(max_depth >= 0)) s << "max_depth must be >= 0 (0 = unlimited); ";
  if (!(singular_tolerance > 0 && singular_tolerance < 1))
    s << "singular_tolerance must be in (0, 1); ";
  return s.str();
}

std::string FisherStatusName(FisherStatus status) {
  return status == FisherStatus::kOk ? "ok" : "singular";
}

Matrix6d FisherInformation(const Map& map, const Camera& camera,
                           const Rigid3d& world_from_cam, const FisherOptions& options,
                           const PointWeightFn& weight, size_t* visible_points) {
  const std::string problems = options.Check();
  THROW_CHECK_MSG(problems.empty(), problems);
  Matrix6d info = Matrix6d::Zero();
  size_t visible = 0;
  const double sigma2 = options.pixel_sigma * options.pixel_sigma;
  const double inv_sigma2 = 1.0 / sigma2;
  const Eigen::Matrix3d R = world_from_cam.rotation.toRotationMatrix();
  Matrix26d J;
  Matrix23d Jp;
  for (const auto& [id, point] : map.points()) {
    if (options.max_depth > 0) {
      const double z = R.col(2).dot(point.xyz - world_from_cam.translation);
      if (z > options.max_depth) continue;
    }
    const auto pixel =
        ProjectWithJacobians(camera, world_from_cam, point.xyz, &J, &Jp, options.min_depth);
    if (!pixel || !camera.InImage(*pixel)) continue;
    const double w = weight ? weight(point) : 1.0;
    ++visible;
    if (!(w > 0)) continue;
    if (options.use_point_covariance && point.covariance) {
      const Eigen::Matrix2d sigma_f =
          sigma2 * Eigen::Matrix2d::Identity() + Jp * (*point.covariance) * Jp.transpose();
      info.noalias() += w * J.transpose() * sigma_f.inverse() * J;
    } else {
      info.noalias() += (w * inv_sigma2) * J.transpose() * J;
    }
  }
  if (visible_points) *visible_points = visible;
  return info;
}

FisherCriteria CriteriaFromInformation(const Matrix6d& information, size_t visible_points,
                                       const FisherOptions& options) {
  FisherCriteria c;
  c.information = 0.5 * (information + information.transpose());
  c.visible_points = visible_points;
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(c.information);
  const Eigen::Matrix<double, 6, 1> lambda = eig.eigenvalues();  // ascending
  c.e_opt = lambda(0);
  const double lmax = lambda(5);
  if (!(lmax > 0) || !(lambda(0) > options.singular_tolerance * lmax)) {
    c.status = FisherStatus::kSingular;
    return c;
  }
  c.status = FisherStatus::kOk;
  c.d_opt = lambda.array().log().sum();
  const Eigen::Matrix<double, 6, 1> inv_lambda = lambda.cwiseInverse();
  const Matrix6d cov = eig.eigenvectors() * inv_lambda.asDiagonal() *
                       eig.eigenvectors().transpose();
  c.covariance = cov;
  c.t_opt = inv_lambda.sum();
  c.t_opt_rotation = cov.topLeftCorner<3, 3>().trace();
  c.t_opt_position = cov.bottomRightCorner<3, 3>().trace();
  return c;
}

FisherCriteria ComputeFisherCriteria(const Map& map, const Camera& camera,
                                     const Rigid3d& world_from_cam,
                                     const FisherOptions& options,
                                     const PointWeightFn& weight) {
  size_t visible = 0;
  const Matrix6d info =
      FisherInformation(map, camera, world_from_cam, options, weight, &visible);
  return CriteriaFromInformation(info, visible, options);
}

}  // namespace amloc
