// The seeded synthetic scene generator (COLMAP's scene/synthetic.h idea): a
// box-shaped room whose walls, floor and ceiling carry texture points, seen by
// a handful of keyframes. Used by tests, tools (`amloc map synth`, `amloc
// demo`), benchmarks and experiments alike.
//
// World frame: z up, floor at z = 0, the room spans
//   x in [-size.x/2, size.x/2], y in [-size.y/2, size.y/2], z in [0, size.z].
// Keyframes fly at `height` along a sideways baseline, turning in yaw; the
// camera's optical axis is horizontal (yaw only), x right, y down.
//
// Observations: a landmark is observed by a keyframe when it is in front of
// the camera, inside the image, closer than `max_depth`, and a seeded Bernoulli
// draw with `detection_probability` succeeds. Landmarks observed by two or more
// keyframes become map points (tracks); landmarks observed by exactly one
// keyframe become that keyframe's unmapped features (detected but never
// triangulated, as in a real front end). Each observation gets a pyramid level
// drawn from `level_probabilities` and a pixel perturbed by N(0, pixel_noise).
// Landmarks nobody observes are dropped.
//
// The map returned in `map` has its points and keyframe poses perturbed by
// `point_noise` (m, isotropic) and `pose_noise_translation` (m) /
// `pose_noise_rotation` (rad); `truth` holds the same topology with exact
// geometry (and exact pixels when pixel_noise_in_truth is false).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/map/map.h"

namespace amloc {

enum class TextureDensity { kSparse, kRich };

struct SynthOptions {
  uint64_t seed = 1;
  // Room extent (m): x, y, z.
  Eigen::Vector3d room_size = Eigen::Vector3d(8.0, 6.0, 3.0);
  // Texture: landmarks per square metre of wall. If `num_landmarks` > 0 it
  // overrides the density and exactly that many landmarks are sampled.
  TextureDensity texture = TextureDensity::kRich;
  double sparse_density = 4.0;  // landmarks / m^2 for kSparse
  double rich_density = 40.0;   // landmarks / m^2 for kRich
  int64_t num_landmarks = 0;
  bool floor_and_ceiling = true;

  // Keyframes.
  int num_keyframes = 6;
  double height = 1.2;           // m above the floor
  double baseline = 1.5;         // total sideways travel (m) along y
  double yaw_span = 1.0;         // total yaw change (rad) across keyframes
  double yaw_offset = 0.0;       // yaw of the middle keyframe (0 = facing +x)
  // If true, keyframes sit on a circle of radius `baseline`/2 and turn a full
  // 2*pi (the paper's 360 degree turn); yaw_span is ignored.
  bool full_turn = false;

  // Camera (AR.Drone 2.0-like defaults).
  int image_width = 640;
  int image_height = 360;
  double focal = 560.0;

  // Observation model.
  double max_depth = 12.0;
  double detection_probability = 0.9;
  std::array<double, 4> level_probabilities = {0.5, 0.25, 0.15, 0.10};

  // Noise.
  double pixel_noise = 0.0;  // px, applied to every feature
  double point_noise = 0.0;  // m, applied to map points (not truth)
  double pose_noise_translation = 0.0;  // m, keyframe centres (not truth)
  double pose_noise_rotation = 0.0;     // rad, keyframe rotations (not truth)
  bool pixel_noise_in_truth = true;     // truth shares the noisy pixels
  bool keep_truth = true;

  // Human-readable problems with the options ("" if fine).
  std::string Check() const;
};

struct SynthScene {
  Map map;
  Map truth;  // empty if !keep_truth
};

SynthScene SynthesizeRoom(const SynthOptions& options);

// The keyframe poses (world_from_cam) SynthesizeRoom would use, without
// building a map.
std::vector<Rigid3d> SynthKeyframePoses(const SynthOptions& options);

}  // namespace amloc
