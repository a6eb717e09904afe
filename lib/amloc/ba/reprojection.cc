#include "amloc/ba/reprojection.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>
#include <ceres/autodiff_cost_function.h>
#include <ceres/product_manifold.h>
#include <ceres/sized_cost_function.h>

#include "amloc/core/check.h"

namespace amloc {
namespace {

using M = CameraModelId;

template <M kModel>
struct ModelTraits;
template <>
struct ModelTraits<M::kSimplePinhole> {
  static constexpr int kNumParams = 3;
};
template <>
struct ModelTraits<M::kPinhole> {
  static constexpr int kNumParams = 4;
};
template <>
struct ModelTraits<M::kSimpleRadial> {
  static constexpr int kNumParams = 4;
};
template <>
struct ModelTraits<M::kRadial> {
  static constexpr int kNumParams = 5;
};
template <>
struct ModelTraits<M::kOpenCV> {
  static constexpr int kNumParams = 8;
};

// Pixel from normalised coordinates, generic in the scalar (autodiff).
template <M kModel, typename T>
void ImgFromCamT(const T* params, const T& u, const T& v, T* px) {
  if constexpr (kModel == M::kSimplePinhole) {
    px[0] = params[0] * u + params[1];
    px[1] = params[0] * v + params[2];
  } else if constexpr (kModel == M::kPinhole) {
    px[0] = params[0] * u + params[2];
    px[1] = params[1] * v + params[3];
  } else if constexpr (kModel == M::kSimpleRadial) {
    const T d = T(1) + params[3] * (u * u + v * v);
    px[0] = params[0] * d * u + params[1];
    px[1] = params[0] * d * v + params[2];
  } else if constexpr (kModel == M::kRadial) {
    const T r2 = u * u + v * v;
    const T d = T(1) + params[3] * r2 + params[4] * r2 * r2;
    px[0] = params[0] * d * u + params[1];
    px[1] = params[0] * d * v + params[2];
  } else {
    const T &k1 = params[4], &k2 = params[5], &p1 = params[6], &p2 = params[7];
    const T uu = u * u, vv = v * v, uv = u * v, r2 = uu + vv;
    const T radial = k1 * r2 + k2 * r2 * r2;
    const T ud = u + u * radial + T(2) * p1 * uv + p2 * (r2 + T(2) * uu);
    const T vd = v + v * radial + T(2) * p2 * uv + p1 * (r2 + T(2) * vv);
    px[0] = params[0] * ud + params[2];
    px[1] = params[1] * vd + params[3];
  }
}

// Point in the camera frame with Eigen's quaternion formula.
template <typename T>
void TransformPoint(const T* pose, const T* p, T* X) {
  const T &qx = pose[0], &qy = pose[1], &qz = pose[2], &qw = pose[3];
  // uv = 2 (v x p)
  const T uv0 = T(2) * (qy * p[2] - qz * p[1]);
  const T uv1 = T(2) * (qz * p[0] - qx * p[2]);
  const T uv2 = T(2) * (qx * p[1] - qy * p[0]);
  X[0] = p[0] + qw * uv0 + (qy * uv2 - qz * uv1) + pose[4];
  X[1] = p[1] + qw * uv1 + (qz * uv0 - qx * uv2) + pose[5];
  X[2] = p[2] + qw * uv2 + (qx * uv1 - qy * uv0) + pose[6];
}

template <M kModel>
struct ReprojectionFunctor {
  explicit ReprojectionFunctor(const Eigen::Vector2d& obs) : observed(obs) {}
  template <typename T>
  bool operator()(const T* pose, const T* point, const T* params, T* residual) const {
    T X[3];
    TransformPoint(pose, point, X);
    if (!(X[2] >= T(kBaMinDepth))) return false;
    const T u = X[0] / X[2], v = X[1] / X[2];
    T px[2];
    ImgFromCamT<kModel>(params, u, v, px);
    residual[0] = px[0] - observed.x();
    residual[1] = px[1] - observed.y();
    return true;
  }
  Eigen::Vector2d observed;
};

// Analytic evaluation. d_px_d_uv is the 2x2 Jacobian of the pixel wrt the
// normalised coordinates; d_px_d_params is 2xN row-major.
template <M kModel>
void ImgFromCamJacobian(const double* params, double u, double v, double* px,
                        Eigen::Matrix2d* d_px_d_uv, double* d_px_d_params) {
  constexpr int N = ModelTraits<kModel>::kNumParams;
  Eigen::Map<Eigen::Matrix<double, 2, N, Eigen::RowMajor>> dp(d_px_d_params, 2, N);
  if constexpr (kModel == M::kSimplePinhole) {
    const double f = params[0];
    px[0] = f * u + params[1];
    px[1] = f * v + params[2];
    *d_px_d_uv << f, 0, 0, f;
    if (d_px_d_params) dp << u, 1, 0, v, 0, 1;
  } else if constexpr (kModel == M::kPinhole) {
    px[0] = params[0] * u + params[2];
    px[1] = params[1] * v + params[3];
    *d_px_d_uv << params[0], 0, 0, params[1];
    if (d_px_d_params) dp << u, 0, 1, 0, 0, v, 0, 1;
  } else if constexpr (kModel == M::kSimpleRadial) {
    const double f = params[0], k = params[3];
    const double r2 = u * u + v * v, d = 1 + k * r2;
    px[0] = f * d * u + params[1];
    px[1] = f * d * v + params[2];
    // d(d u)/du = d + 2 k u^2, d(d u)/dv = 2 k u v, ...
    *d_px_d_uv << f * (d + 2 * k * u * u), f * 2 * k * u * v, f * 2 * k * u * v,
        f * (d + 2 * k * v * v);
    if (d_px_d_params) dp << d * u, 1, 0, f * u * r2, d * v, 0, 1, f * v * r2;
  } else if constexpr (kModel == M::kRadial) {
    const double f = params[0], k1 = params[3], k2 = params[4];
    const double r2 = u * u + v * v, d = 1 + k1 * r2 + k2 * r2 * r2;
    const double dd_dr2 = k1 + 2 * k2 * r2;  // dd/du = 2 u dd_dr2
    px[0] = f * d * u + params[1];
    px[1] = f * d * v + params[2];
    *d_px_d_uv << f * (d + 2 * u * u * dd_dr2), f * 2 * u * v * dd_dr2,
        f * 2 * u * v * dd_dr2, f * (d + 2 * v * v * dd_dr2);
    if (d_px_d_params) {
      dp << d * u, 1, 0, f * u * r2, f * u * r2 * r2,  //
          d * v, 0, 1, f * v * r2, f * v * r2 * r2;
    }
  } else {
    const double fx = params[0], fy = params[1];
    const double k1 = params[4], k2 = params[5], p1 = params[6], p2 = params[7];
    const double uu = u * u, vv = v * v, uv = u * v, r2 = uu + vv;
    const double radial = k1 * r2 + k2 * r2 * r2;
    const double dr_dr2 = k1 + 2 * k2 * r2;
    const double ud = u + u * radial + 2 * p1 * uv + p2 * (r2 + 2 * uu);
    const double vd = v + v * radial + 2 * p2 * uv + p1 * (r2 + 2 * vv);
    px[0] = fx * ud + params[2];
    px[1] = fy * vd + params[3];
    const double dud_du = 1 + radial + 2 * uu * dr_dr2 + 2 * p1 * v + 6 * p2 * u;
    const double dud_dv = 2 * uv * dr_dr2 + 2 * p1 * u + 2 * p2 * v;
    const double dvd_du = 2 * uv * dr_dr2 + 2 * p2 * v + 2 * p1 * u;
    const double dvd_dv = 1 + radial + 2 * vv * dr_dr2 + 2 * p2 * u + 6 * p1 * v;
    *d_px_d_uv << fx * dud_du, fx * dud_dv, fy * dvd_du, fy * dvd_dv;
    if (d_px_d_params) {
      dp << ud, 0, 1, 0, fx * u * r2, fx * u * r2 * r2, fx * 2 * uv, fx * (r2 + 2 * uu),
          0, vd, 0, 1, fy * v * r2, fy * v * r2 * r2, fy * (r2 + 2 * vv), fy * 2 * uv;
    }
  }
}

template <M kModel>
bool EvaluateReprojectionT(const double* pose, const double* point, const double* params,
                           const Eigen::Vector2d& observed, double* residual,
                           double* d_res_d_pose, double* d_res_d_point,
                           double* d_res_d_params) {
  double X[3];
  TransformPoint(pose, point, X);
  if (!(X[2] >= kBaMinDepth)) return false;
  const double inv_z = 1.0 / X[2];
  const double u = X[0] * inv_z, v = X[1] * inv_z;
  double px[2];
  Eigen::Matrix2d d_px_d_uv;
  ImgFromCamJacobian<kModel>(params, u, v, px, &d_px_d_uv, d_res_d_params);
  residual[0] = px[0] - observed.x();
  residual[1] = px[1] - observed.y();
  if (!d_res_d_pose && !d_res_d_point) return true;

  Eigen::Matrix<double, 2, 3> d_uv_d_X;
  d_uv_d_X << inv_z, 0, -u * inv_z, 0, inv_z, -v * inv_z;
  const Eigen::Matrix<double, 2, 3> d_res_d_X = d_px_d_uv * d_uv_d_X;

  const Eigen::Map<const Eigen::Quaterniond> q(pose);
  if (d_res_d_point) {
    Eigen::Map<Eigen::Matrix<double, 2, 3, Eigen::RowMajor>> J(d_res_d_point);
    J = d_res_d_X * q.toRotationMatrix();
  }
  if (d_res_d_pose) {
    const Eigen::Map<const Eigen::Vector3d> p(point);
    const Eigen::Vector3d qv = q.vec();
    const double w = q.w();
    Eigen::Matrix3d p_hat;
    p_hat << 0, -p.z(), p.y(), p.z(), 0, -p.x(), -p.y(), p.x(), 0;
    Eigen::Matrix<double, 3, 4> d_X_d_q;
    d_X_d_q.leftCols<3>() = 2.0 * (-w * p_hat + qv * p.transpose() +
                                   qv.dot(p) * Eigen::Matrix3d::Identity() -
                                   2.0 * p * qv.transpose());
    d_X_d_q.col(3) = 2.0 * qv.cross(p);
    Eigen::Map<Eigen::Matrix<double, 2, 7, Eigen::RowMajor>> J(d_res_d_pose);
    J.leftCols<4>() = d_res_d_X * d_X_d_q;
    J.rightCols<3>() = d_res_d_X;
  }
  return true;
}

template <M kModel>
class AnalyticReprojectionCost
    : public ceres::SizedCostFunction<2, 7, 3, ModelTraits<kModel>::kNumParams> {
 public:
  explicit AnalyticReprojectionCost(const Eigen::Vector2d& observed) : observed_(observed) {}
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    return EvaluateReprojectionT<kModel>(parameters[0], parameters[1], parameters[2],
                                         observed_, residuals,
                                         jacobians ? jacobians[0] : nullptr,
                                         jacobians ? jacobians[1] : nullptr,
                                         jacobians ? jacobians[2] : nullptr);
  }

 private:
  Eigen::Vector2d observed_;
};

template <M kModel>
struct CombinedReprojectionFunctor {
  explicit CombinedReprojectionFunctor(const Eigen::Vector2d& obs) : inner(obs) {}
  template <typename T>
  bool operator()(const T* pose_and_params, const T* point, T* residual) const {
    return inner(pose_and_params, point, pose_and_params + 7, residual);
  }
  ReprojectionFunctor<kModel> inner;
};

template <M kModel>
class AnalyticCombinedReprojectionCost
    : public ceres::SizedCostFunction<2, 7 + ModelTraits<kModel>::kNumParams, 3> {
 public:
  static constexpr int N = ModelTraits<kModel>::kNumParams;
  explicit AnalyticCombinedReprojectionCost(const Eigen::Vector2d& observed)
      : observed_(observed) {}
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const double* x = parameters[0];
    if (!jacobians || !jacobians[0]) {
      return EvaluateReprojectionT<kModel>(x, parameters[1], x + 7, observed_, residuals,
                                           nullptr, jacobians ? jacobians[1] : nullptr,
                                           nullptr);
    }
    double j_pose[14], j_params[2 * N];
    if (!EvaluateReprojectionT<kModel>(x, parameters[1], x + 7, observed_, residuals, j_pose,
                                       jacobians[1], j_params)) {
      return false;
    }
    // Row-major 2 x (7 + N): [d_pose | d_params].
    double* J = jacobians[0];
    for (int r = 0; r < 2; ++r) {
      for (int c = 0; c < 7; ++c) J[r * (7 + N) + c] = j_pose[r * 7 + c];
      for (int c = 0; c < N; ++c) J[r * (7 + N) + 7 + c] = j_params[r * N + c];
    }
    return true;
  }

 private:
  Eigen::Vector2d observed_;
};

template <M kModel>
std::unique_ptr<ceres::CostFunction> MakeCombinedCost(const Eigen::Vector2d& observed,
                                                      bool analytic) {
  constexpr int N = ModelTraits<kModel>::kNumParams;
  if (analytic) return std::make_unique<AnalyticCombinedReprojectionCost<kModel>>(observed);
  return std::make_unique<
      ceres::AutoDiffCostFunction<CombinedReprojectionFunctor<kModel>, 2, 7 + N, 3>>(
      new CombinedReprojectionFunctor<kModel>(observed));
}

template <M kModel>
std::unique_ptr<ceres::CostFunction> MakeCost(const Eigen::Vector2d& observed,
                                              bool analytic) {
  if (analytic) return std::make_unique<AnalyticReprojectionCost<kModel>>(observed);
  return std::make_unique<ceres::AutoDiffCostFunction<ReprojectionFunctor<kModel>, 2, 7, 3,
                                                      ModelTraits<kModel>::kNumParams>>(
      new ReprojectionFunctor<kModel>(observed));
}

}  // namespace

bool EvaluateReprojection(CameraModelId model, const double* pose, const double* point,
                          const double* params, const Eigen::Vector2d& observed,
                          double* residual, double* d_res_d_pose, double* d_res_d_point,
                          double* d_res_d_params) {
  switch (model) {
    case M::kSimplePinhole:
      return EvaluateReprojectionT<M::kSimplePinhole>(pose, point, params, observed, residual,
                                                      d_res_d_pose, d_res_d_point,
                                                      d_res_d_params);
    case M::kPinhole:
      return EvaluateReprojectionT<M::kPinhole>(pose, point, params, observed, residual,
                                                d_res_d_pose, d_res_d_point, d_res_d_params);
    case M::kSimpleRadial:
      return EvaluateReprojectionT<M::kSimpleRadial>(pose, point, params, observed, residual,
                                                     d_res_d_pose, d_res_d_point,
                                                     d_res_d_params);
    case M::kRadial:
      return EvaluateReprojectionT<M::kRadial>(pose, point, params, observed, residual,
                                               d_res_d_pose, d_res_d_point, d_res_d_params);
    case M::kOpenCV:
      return EvaluateReprojectionT<M::kOpenCV>(pose, point, params, observed, residual,
                                               d_res_d_pose, d_res_d_point, d_res_d_params);
  }
  THROW_CHECK_MSG(false, "unknown camera model " << static_cast<int>(model));
  return false;
}

std::unique_ptr<ceres::CostFunction> CreateReprojectionCost(CameraModelId model,
                                                            const Eigen::Vector2d& observed,
                                                            bool analytic) {
  switch (model) {
    case M::kSimplePinhole: return MakeCost<M::kSimplePinhole>(observed, analytic);
    case M::kPinhole: return MakeCost<M::kPinhole>(observed, analytic);
    case M::kSimpleRadial: return MakeCost<M::kSimpleRadial>(observed, analytic);
    case M::kRadial: return MakeCost<M::kRadial>(observed, analytic);
    case M::kOpenCV: return MakeCost<M::kOpenCV>(observed, analytic);
  }
  THROW_CHECK_MSG(false, "unknown camera model " << static_cast<int>(model));
  return nullptr;
}

std::unique_ptr<ceres::CostFunction> CreateReprojectionCostWithIntrinsics(
    CameraModelId model, const Eigen::Vector2d& observed, bool analytic) {
  switch (model) {
    case M::kSimplePinhole: return MakeCombinedCost<M::kSimplePinhole>(observed, analytic);
    case M::kPinhole: return MakeCombinedCost<M::kPinhole>(observed, analytic);
    case M::kSimpleRadial: return MakeCombinedCost<M::kSimpleRadial>(observed, analytic);
    case M::kRadial: return MakeCombinedCost<M::kRadial>(observed, analytic);
    case M::kOpenCV: return MakeCombinedCost<M::kOpenCV>(observed, analytic);
  }
  THROW_CHECK_MSG(false, "unknown camera model " << static_cast<int>(model));
  return nullptr;
}

std::unique_ptr<ceres::Manifold> CreatePoseManifold() {
  return std::make_unique<
      ceres::ProductManifold<ceres::EigenQuaternionManifold, ceres::EuclideanManifold<3>>>();
}

std::vector<int> FocalParamIndices(CameraModelId model) {
  if (model == M::kPinhole || model == M::kOpenCV) return {0, 1};
  return {0};
}
std::vector<int> PrincipalPointParamIndices(CameraModelId model) {
  if (model == M::kPinhole || model == M::kOpenCV) return {2, 3};
  return {1, 2};
}
std::vector<int> DistortionParamIndices(CameraModelId model) {
  switch (model) {
    case M::kSimplePinhole:
    case M::kPinhole: return {};
    case M::kSimpleRadial: return {3};
    case M::kRadial: return {3, 4};
    case M::kOpenCV: return {4, 5, 6, 7};
  }
  return {};
}

// ------------------------------------------------------ rotation-vector block

void So3ExpAndLeftJacobian(const double* w, Eigen::Matrix3d* rotation,
                           Eigen::Matrix3d* left_jacobian) {
  const Eigen::Map<const Eigen::Vector3d> v(w);
  Eigen::Matrix3d W;
  W << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  const Eigen::Matrix3d W2 = W * W;
  const double a2 = v.squaredNorm();
  double s, c, j;  // R = I + s W + c W^2,  J_l = I + c W + j W^2
  if (a2 < 1e-12) {
    s = 1.0 - a2 / 6.0;
    c = 0.5 - a2 / 24.0;
    j = 1.0 / 6.0 - a2 / 120.0;
  } else {
    const double a = std::sqrt(a2);
    const double sin_a = std::sin(a), cos_a = std::cos(a);
    s = sin_a / a;
    c = (1.0 - cos_a) / a2;
    j = (a - sin_a) / (a2 * a);
  }
  *rotation = Eigen::Matrix3d::Identity() + s * W + c * W2;
  if (left_jacobian) *left_jacobian = Eigen::Matrix3d::Identity() + c * W + j * W2;
}

void RotationVectorCamera::UpdateCache(const double* block) {
  std::copy(block, block + 3, cached_w);
  Eigen::Matrix3d exp_w;
  So3ExpAndLeftJacobian(block, &exp_w, &cached_left_jacobian);
  cached_rotation = exp_w * rotation0;
}

std::vector<double> RotationVectorCamera::InitialBlock(const Eigen::Vector3d& translation) const {
  std::vector<double> x = {0, 0, 0, translation.x(), translation.y(), translation.z()};
  for (int i : varying) x.push_back(params.at(i));
  return x;
}

Eigen::Matrix3d RotationVectorCamera::Rotation(const double* block) const {
  Eigen::Matrix3d exp_w;
  So3ExpAndLeftJacobian(block, &exp_w);
  return exp_w * rotation0;
}

std::vector<double> RotationVectorCamera::Params(const double* block) const {
  std::vector<double> p = params;
  for (size_t i = 0; i < varying.size(); ++i) p[varying[i]] = block[6 + i];
  return p;
}

void RotationVectorCache::PrepareForEvaluation(bool /*evaluate_jacobians*/,
                                               bool new_evaluation_point) {
  if (new_evaluation_point) UpdateAll();
}

void RotationVectorCache::UpdateAll() {
  for (const Entry& e : entries_) e.camera->UpdateCache(e.block);
}

namespace {

// Residual and Jacobians for model kModel with V refined intrinsics.
template <M kModel, int V>
bool EvaluateRotationVectorT(const RotationVectorCamera& cam, const double* x,
                             const double* point, const Eigen::Vector2d& observed,
                             double* residual, double* d_res_d_block, double* d_res_d_point) {
  constexpr int N = ModelTraits<kModel>::kNumParams;
  const bool jacobians = d_res_d_block || d_res_d_point;
  Eigen::Matrix3d local_rotation, local_left_jacobian;
  const Eigen::Matrix3d* R = &cam.cached_rotation;
  const Eigen::Matrix3d* Jl = &cam.cached_left_jacobian;
  if (x[0] != cam.cached_w[0] || x[1] != cam.cached_w[1] || x[2] != cam.cached_w[2]) {
    Eigen::Matrix3d exp_w;
    So3ExpAndLeftJacobian(x, &exp_w, jacobians ? &local_left_jacobian : nullptr);
    local_rotation = exp_w * cam.rotation0;
    R = &local_rotation;
    Jl = &local_left_jacobian;
  }
  const Eigen::Map<const Eigen::Vector3d> p(point);
  const Eigen::Vector3d Rp = *R * p;
  const Eigen::Vector3d X = Rp + Eigen::Map<const Eigen::Vector3d>(x + 3);
  if (!(X.z() >= kBaMinDepth)) return false;
  const double inv_z = 1.0 / X.z();
  const double u = X.x() * inv_z, v = X.y() * inv_z;
  double params[N];
  std::copy(cam.params.begin(), cam.params.end(), params);
  for (int i = 0; i < V; ++i) params[cam.varying[i]] = x[6 + i];
  double px[2];
  Eigen::Matrix2d d_px_d_uv;
  double d_px_d_params[2 * N];
  ImgFromCamJacobian<kModel>(params, u, v, px, &d_px_d_uv,
                             d_res_d_block ? d_px_d_params : nullptr);
  residual[0] = px[0] - observed.x();
  residual[1] = px[1] - observed.y();
  if (!jacobians) return true;

  Eigen::Matrix<double, 2, 3> d_uv_d_X;
  d_uv_d_X << inv_z, 0, -u * inv_z, 0, inv_z, -v * inv_z;
  const Eigen::Matrix<double, 2, 3> d_res_d_X = d_px_d_uv * d_uv_d_X;
  if (d_res_d_point) {
    Eigen::Map<Eigen::Matrix<double, 2, 3, Eigen::RowMajor>> J(d_res_d_point);
    J = d_res_d_X * *R;
  }
  if (d_res_d_block) {
    // d_res_d_X * (-[Rp]x): row i is Rp x d_res_d_X.row(i).
    Eigen::Matrix<double, 2, 3> d_res_d_rot;
    d_res_d_rot.row(0) = Rp.cross(d_res_d_X.row(0).transpose()).transpose();
    d_res_d_rot.row(1) = Rp.cross(d_res_d_X.row(1).transpose()).transpose();
    Eigen::Map<Eigen::Matrix<double, 2, 6 + V, Eigen::RowMajor>> J(d_res_d_block);
    J.template leftCols<3>() = d_res_d_rot * *Jl;
    J.template middleCols<3>(3) = d_res_d_X;
    for (int i = 0; i < V; ++i) {
      J(0, 6 + i) = d_px_d_params[cam.varying[i]];
      J(1, 6 + i) = d_px_d_params[N + cam.varying[i]];
    }
  }
  return true;
}

template <M kModel, int V>
class RotationVectorReprojectionCost : public ceres::SizedCostFunction<2, 6 + V, 3> {
 public:
  RotationVectorReprojectionCost(const RotationVectorCamera* camera, const Eigen::Vector2d& observed)
      : camera_(camera), observed_(observed) {}
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    return EvaluateRotationVectorT<kModel, V>(*camera_, parameters[0], parameters[1], observed_,
                                              residuals, jacobians ? jacobians[0] : nullptr,
                                              jacobians ? jacobians[1] : nullptr);
  }

 private:
  const RotationVectorCamera* camera_;
  Eigen::Vector2d observed_;
};

// Dispatch on the number of refined intrinsics V = 0..N.
template <M kModel, int V = 0>
bool DispatchRotationVectorEvaluate(const RotationVectorCamera& cam, const double* x,
                                    const double* point, const Eigen::Vector2d& observed,
                                    double* residual, double* d_block, double* d_point) {
  if constexpr (V > ModelTraits<kModel>::kNumParams) {
    THROW_CHECK_MSG(false, "too many refined intrinsics: " << cam.varying.size());
    return false;
  } else {
    if (static_cast<int>(cam.varying.size()) == V) {
      return EvaluateRotationVectorT<kModel, V>(cam, x, point, observed, residual, d_block,
                                                d_point);
    }
    return DispatchRotationVectorEvaluate<kModel, V + 1>(cam, x, point, observed, residual,
                                                         d_block, d_point);
  }
}

template <M kModel, int V = 0>
std::unique_ptr<ceres::CostFunction> MakeRotationVectorCost(const RotationVectorCamera* cam,
                                                            const Eigen::Vector2d& observed) {
  if constexpr (V > ModelTraits<kModel>::kNumParams) {
    THROW_CHECK_MSG(false, "too many refined intrinsics: " << cam->varying.size());
    return nullptr;
  } else {
    if (static_cast<int>(cam->varying.size()) == V) {
      return std::make_unique<RotationVectorReprojectionCost<kModel, V>>(cam, observed);
    }
    return MakeRotationVectorCost<kModel, V + 1>(cam, observed);
  }
}

}  // namespace

bool EvaluateRotationVectorReprojection(const RotationVectorCamera& camera, const double* block,
                                        const double* point, const Eigen::Vector2d& observed,
                                        double* residual, double* d_res_d_block,
                                        double* d_res_d_point) {
  THROW_CHECK_EQ(camera.params.size(), CameraModelNumParams(camera.model));
  switch (camera.model) {
    case M::kSimplePinhole:
      return DispatchRotationVectorEvaluate<M::kSimplePinhole>(camera, block, point, observed,
                                                               residual, d_res_d_block,
                                                               d_res_d_point);
    case M::kPinhole:
      return DispatchRotationVectorEvaluate<M::kPinhole>(camera, block, point, observed, residual,
                                                         d_res_d_block, d_res_d_point);
    case M::kSimpleRadial:
      return DispatchRotationVectorEvaluate<M::kSimpleRadial>(camera, block, point, observed,
                                                              residual, d_res_d_block,
                                                              d_res_d_point);
    case M::kRadial:
      return DispatchRotationVectorEvaluate<M::kRadial>(camera, block, point, observed, residual,
                                                        d_res_d_block, d_res_d_point);
    case M::kOpenCV:
      return DispatchRotationVectorEvaluate<M::kOpenCV>(camera, block, point, observed, residual,
                                                        d_res_d_block, d_res_d_point);
  }
  THROW_CHECK_MSG(false, "unknown camera model " << static_cast<int>(camera.model));
  return false;
}

std::unique_ptr<ceres::CostFunction> CreateRotationVectorReprojectionCost(
    const RotationVectorCamera* camera, const Eigen::Vector2d& observed) {
  THROW_CHECK(camera != nullptr);
  THROW_CHECK_EQ(camera->params.size(), CameraModelNumParams(camera->model));
  switch (camera->model) {
    case M::kSimplePinhole: return MakeRotationVectorCost<M::kSimplePinhole>(camera, observed);
    case M::kPinhole: return MakeRotationVectorCost<M::kPinhole>(camera, observed);
    case M::kSimpleRadial: return MakeRotationVectorCost<M::kSimpleRadial>(camera, observed);
    case M::kRadial: return MakeRotationVectorCost<M::kRadial>(camera, observed);
    case M::kOpenCV: return MakeRotationVectorCost<M::kOpenCV>(camera, observed);
  }
  THROW_CHECK_MSG(false, "unknown camera model " << static_cast<int>(camera->model));
  return nullptr;
}

}  // namespace amloc
