// The fast feature-level mode of the simulator: instead of rendering images
// and running a detector, world landmarks are projected into the camera and
// "recognised" with a probability, giving features with ground-truth ids.
//
// Landmarks (SampleLandmarks): the marks of blobs/marks textures (centre,
// size = radius) and, for a square mark, its four corners (those inside the
// surface; size = radius / 2: a corner detector fires at a square's corners,
// and they separate from the centre's blob response only once the square is
// twice as large in the image), the inner corners of checkers (size =
// cell / 2), and
// feature_density points per m^2 on the other textures (size = cell / 4 for
// noise, 0.05 m otherwise), each with its surface's normal. Ids are
// consecutive from 0 in surface order, deterministic for a world.
//
// Per frame (FeatureSimulator::Observe), a landmark X with normal n and size
// r seen from the camera centre c (cam_from_world) is a feature when
//   1. it is in front (z > near) and projects inside the image (border
//      `border_px`): pixel p = Camera::Project(cam_from_world * X);
//   2. it is not occluded: the segment c -> X crosses no surface (ray cast;
//      hits within max(1e-6, 1e-4 |X - c|) m of X are ignored: X's own
//      surface and surfaces meeting at X);
//   3. a seeded Bernoulli draw with the recognition probability succeeds,
//        p_f = |cos alpha|^k * p_s(s)       (paper Eq. 5 and 6)
//      with alpha the angle between n and the ray X -> c (surfaces are
//      two-sided, hence |cos|), k = angle_exponent (1: the paper's cos model),
//      s = |X - c| / d_ref the relative scale against the landmark's natural
//      distance d_ref = r f / reference_radius_px (where it appears with
//      reference_radius_px pixels radius), and p_s the piecewise-linear scale
//      term with breakpoints [a, b, c, d] (0 below a, rising to 1 at b, 1 up
//      to c, falling to 0 at d). These are the formulas of the measures
//      module's RecognitionModel (Eq. 5, 6), parameterised here by the mark's
//      physical size instead of a source keyframe.
// The reported pixel is p + N(0, pixel_noise^2 I); the pyramid level is
// clamp(round(log2(rho / reference_radius_px)), 0, max_level) for the
// apparent radius rho = r f / z.
//
// What it leaves out (compared with rendering + detection): appearance and
// texture contrast (every mark is equally detectable), image noise, motion
// blur, exposure, descriptor ambiguity and wrong matches (ids are exact),
// detector non-maximum suppression and feature budgets, and features that a
// detector would find on surface edges or texture that is not a landmark.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "amloc/core/types.h"
#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"
#include "amloc/sim/world.h"

namespace amloc::sim {

struct Landmark {
  point3D_t id = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // world frame (m)
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();   // unit, world frame
  double size = 0.05;                                  // physical radius (m)
  int surface = -1;
};

// All landmarks of the world's textures (see the header comment).
std::vector<Landmark> SampleLandmarks(const World& world);

struct FeatureOptions {
  // Seed of the recognition draws and the pixel noise (combined with the
  // frame index).
  uint64_t seed = 1;
  // Landmarks nearer than this (m, along z) are not seen.
  double near = 0.05;
  // Margin (px) at the image border where nothing is detected (>= 0).
  double border_px = 0.0;
  // Whether to ray-cast for occlusion (false: every landmark in the frustum
  // counts as visible).
  bool check_occlusion = true;
  // Exponent k of the angle term |cos alpha|^k (> 0).
  double angle_exponent = 1.0;
  // Apparent radius (px) at which a landmark has relative scale s = 1 (> 0).
  double reference_radius_px = 4.0;
  // Breakpoints [a, b, c, d] of the scale term p_s(s), strictly increasing,
  // a > 0. Default: full recognition while the mark appears with 2..16 px
  // radius, none below 1 px or above 32 px.
  Eigen::Vector4d scale_breakpoints = Eigen::Vector4d(0.125, 0.25, 2.0, 4.0);
  // Standard deviation (px) of the Gaussian noise added to each pixel (>= 0).
  double pixel_noise = 0.5;
  // If false, every visible landmark is detected (p_f ignored).
  bool use_recognition = true;
  // Largest pyramid level reported.
  int max_level = 3;

  void Check() const;
};

struct SimFeature {
  point3D_t landmark_id = 0;
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();       // noisy pixel
  Eigen::Vector2d xy_true = Eigen::Vector2d::Zero();  // exact projection
  double depth = 0.0;        // z in the camera frame (m)
  double probability = 1.0;  // p_f used for the draw
  uint8_t level = 0;
};

struct FeatureFrameSummary {
  size_t num_landmarks = 0;   // landmarks of the world
  size_t num_in_image = 0;    // in front and inside the image
  size_t num_occluded = 0;    // of those, hidden by a surface
  size_t num_rejected = 0;    // visible but not recognised
  size_t num_detected = 0;    // features returned
};

struct FeatureFrame {
  std::vector<SimFeature> features;  // in increasing landmark id
  FeatureFrameSummary summary;
};

// p_s(s) of the breakpoints (paper Eq. 6).
double ScaleTerm(double s, const Eigen::Vector4d& breakpoints);

class FeatureSimulator {
 public:
  // Samples the world's landmarks. The world must outlive the simulator.
  explicit FeatureSimulator(const World& world);

  // The features of one frame (see the header comment). Deterministic for
  // (options.seed, frame_index, pose).
  FeatureFrame Observe(const Camera& camera, const Rigid3d& cam_from_world,
                       uint64_t frame_index, const FeatureOptions& options) const;

  const std::vector<Landmark>& landmarks() const { return landmarks_; }

 private:
  const World& world_;
  std::vector<Landmark> landmarks_;
};

}  // namespace amloc::sim
