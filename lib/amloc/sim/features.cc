#include "amloc/sim/features.h"

#include <algorithm>
#include <cmath>

#include "amloc/core/error.h"
#include "amloc/core/rng.h"
#include "amloc/measures/recognition_model.h"
#include "amloc/sim/texture.h"

namespace amloc::sim {

std::vector<Landmark> SampleLandmarks(const World& world) {
  constexpr double kCornerSizeRatio = 0.5;
  std::vector<Landmark> out;
  point3D_t next_id = 0;
  auto add = [&](const Surface& s, int si, double a, double b, double size) {
    Landmark l;
    l.id = next_id++;
    l.position = s.PointAt(a, b);
    l.normal = s.normal;
    l.size = size;
    l.surface = si;
    out.push_back(l);
  };
  for (size_t i = 0; i < world.surfaces.size(); ++i) {
    const Surface& s = world.surfaces[i];
    const TextureSpec& spec = world.textures[static_cast<size_t>(s.texture)].spec;
    const int si = static_cast<int>(i);
    switch (spec.type) {
      case TextureType::kBlobs:
      case TextureType::kMarks:
        for (const Blob& b : GenerateBlobs(spec, s, si)) {
          add(s, si, b.a, b.b, b.radius);
          if (!b.square) continue;
          // The four corners of a square mark (inside the surface), at half
          // the mark's radius: a corner detector's response there.
          const double c = std::cos(b.angle), sn = std::sin(b.angle);
          for (const auto& [x, y] : {std::pair{-1.0, -1.0}, std::pair{1.0, -1.0},
                                     std::pair{1.0, 1.0}, std::pair{-1.0, 1.0}}) {
            const double a = b.a + b.radius * (c * x - sn * y);
            const double bb = b.b + b.radius * (sn * x + c * y);
            if (a < 0 || bb < 0 || a > s.size_u || bb > s.size_v) continue;
            add(s, si, a, bb, kCornerSizeRatio * b.radius);
          }
        }
        break;
      case TextureType::kChecker: {
        const int nu = static_cast<int>(std::ceil(s.size_u / spec.cell - 1e-9)) - 1;
        const int nv = static_cast<int>(std::ceil(s.size_v / spec.cell - 1e-9)) - 1;
        for (int j = 1; j <= nv; ++j)
          for (int k = 1; k <= nu; ++k) add(s, si, k * spec.cell, j * spec.cell, 0.5 * spec.cell);
        break;
      }
      case TextureType::kUniform:
      case TextureType::kNoise:
      case TextureType::kImage: {
        if (spec.feature_density <= 0) break;
        Rng rng(HashSeed(spec.seed, static_cast<uint64_t>(si), 0x66656174ULL));
        const auto n = std::llround(spec.feature_density * s.Area());
        const double size = spec.type == TextureType::kNoise ? 0.25 * spec.cell : 0.05;
        for (long long k = 0; k < n; ++k) {
          const double a = rng.Uniform(0.0, s.size_u), b = rng.Uniform(0.0, s.size_v);
          add(s, si, a, b, size);
        }
        break;
      }
    }
  }
  return out;
}

void FeatureOptions::Check() const {
  auto bad = [](const std::string& field, const std::string& msg) {
    throw InputError("feature options", "", field, msg);
  };
  if (!(near > 0)) bad("near", "must be > 0");
  if (!(border_px >= 0)) bad("border_px", "must be >= 0");
  if (!(angle_exponent > 0)) bad("angle_exponent", "must be > 0");
  if (!(reference_radius_px > 0)) bad("reference_radius_px", "must be > 0");
  const Eigen::Vector4d& S = scale_breakpoints;
  if (!(S[0] > 0 && S[0] < S[1] && S[1] <= S[2] && S[2] < S[3]))
    bad("scale_breakpoints", "need 0 < a < b <= c < d");
  if (!(pixel_noise >= 0)) bad("pixel_noise", "must be >= 0");
  if (max_level < 0) bad("max_level", "must be >= 0");
}

double ScaleTerm(double s, const Eigen::Vector4d& S) {
  // The paper's Eq. (6), the same function the measures use.
  return PiecewiseLinearScale(s, {S[0], S[1], S[2], S[3]});
}

FeatureSimulator::FeatureSimulator(const World& world)
    : world_(world), landmarks_(SampleLandmarks(world)) {}

FeatureFrame FeatureSimulator::Observe(const Camera& camera, const Rigid3d& cam_from_world,
                                       uint64_t frame_index,
                                       const FeatureOptions& options) const {
  options.Check();
  FeatureFrame frame;
  frame.summary.num_landmarks = landmarks_.size();
  Rng rng(HashSeed(options.seed, frame_index, 0x66727ULL));
  const Eigen::Vector3d c = cam_from_world.CentreOfCamFromWorld();
  const Eigen::Matrix3d R = cam_from_world.rotation.toRotationMatrix();
  const Eigen::Vector3d t = cam_from_world.translation;
  const double f = 0.5 * (camera.FocalX() + camera.FocalY());
  const double bx = options.border_px;
  for (const Landmark& l : landmarks_) {
    const Eigen::Vector3d pc = R * l.position + t;
    if (pc.z() <= options.near) continue;
    const Eigen::Vector2d px = camera.ImgFromCam(Eigen::Vector2d(pc.x() / pc.z(), pc.y() / pc.z()));
    if (px.x() < bx || px.y() < bx || px.x() >= camera.width - bx ||
        px.y() >= camera.height - bx)
      continue;
    ++frame.summary.num_in_image;
    const Eigen::Vector3d ray = c - l.position;
    const double dist = ray.norm();
    if (options.check_occlusion &&
        SegmentBlocked(world_, c, l.position, std::max(1e-6, 1e-4 * dist))) {
      ++frame.summary.num_occluded;
      continue;
    }
    double p = 1.0;
    if (options.use_recognition) {
      const double cos_alpha = std::abs(l.normal.dot(ray)) / dist;
      const double d_ref = l.size * f / options.reference_radius_px;
      p = std::pow(cos_alpha, options.angle_exponent) *
          ScaleTerm(dist / d_ref, options.scale_breakpoints);
      // Always draw, so that the stream of draws does not depend on p.
      const double u = rng.Uniform();
      if (!(u < p)) {
        ++frame.summary.num_rejected;
        continue;
      }
    }
    SimFeature feat;
    feat.landmark_id = l.id;
    feat.xy_true = px;
    feat.xy = px + (options.pixel_noise > 0 ? rng.NormalVector2(options.pixel_noise)
                                            : Eigen::Vector2d::Zero());
    feat.depth = pc.z();
    feat.probability = p;
    const double rho = l.size * f / pc.z();
    feat.level = static_cast<uint8_t>(std::clamp(
        static_cast<int>(std::lround(std::log2(rho / options.reference_radius_px))), 0,
        options.max_level));
    frame.features.push_back(feat);
  }
  frame.summary.num_detected = frame.features.size();
  return frame;
}

}  // namespace amloc::sim
