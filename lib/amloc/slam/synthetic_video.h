// Synthetic image sequences with exact ground truth: the scene generator's
// box room (map/synthetic.h's world frame: z up, floor at z = 0,
// x in [-size.x/2, size.x/2], y in [-size.y/2, size.y/2], z in [0, size.z])
// with every wall, the floor and the ceiling carrying a procedural texture,
// rendered by ray casting.
//
// Rendering: for pixel (u, v) (amloc convention, centre at +0.5) the ray
// through the normalised point ((u - cx) / f, (v - cy) / f, 1) is cast from the
// camera centre in world coordinates, d = R^T n; the box is hit at
//   t* = min_k t_k,  t_k = (bound_k - o_k) / d_k  (bound = max if d_k > 0, min if < 0),
// on the face of the minimising axis. Texture coordinates are the two other
// world coordinates (a, b) of the hit; the grey value is
//   g = 40 + 175 * (0.6 h(face, floor(a / c), floor(b / c))
//                   + 0.4 h(face, floor(a / 2.7c), floor(b / 2.7c)))
// with h a seeded hash in [0, 1) and c = `texture_cell_m`: a blocky two-scale
// noise with corners everywhere. Each pixel averages 2x2 sub-pixel rays
// (anti-aliasing), then optional Gaussian noise is added (seeded).
//
// Trajectory: frame k has the camera centre start + k * velocity and looks
// horizontally at yaw yaw0 + k * yaw_rate (x right, y down; world up +z).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "amloc/core/types.h"
#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"

namespace amloc::slam {

struct SyntheticVideoOptions {
  uint64_t seed = 1;
  Eigen::Vector3d room_size = Eigen::Vector3d(8.0, 6.0, 3.0);
  int width = 640;
  int height = 480;
  double focal = 420.0;
  int num_frames = 40;
  double fps = 20.0;
  Eigen::Vector3d start = Eigen::Vector3d(-1.5, -0.6, 1.4);
  Eigen::Vector3d velocity = Eigen::Vector3d(0.0, 0.03, 0.0);  // m per frame
  double yaw0 = 0.0;       // rad, 0 = looking along +x
  double yaw_rate = 0.004; // rad per frame
  double texture_cell_m = 0.08;
  double noise_sigma = 0.0;  // grey levels
  std::string Check() const;
};

struct SyntheticVideo {
  SyntheticVideoOptions options;
  Camera camera;                         // PINHOLE, cx = W/2, cy = H/2
  std::vector<Rigid3d> cams_from_world;  // exact
  std::vector<timestamp_t> timestamps_ns;
};

SyntheticVideo MakeSyntheticVideo(const SyntheticVideoOptions& options);

// The camera pose (cam_from_world) of a centre and yaw.
Rigid3d SyntheticCameraPose(const Eigen::Vector3d& centre, double yaw);

// Renders one 8-bit grey frame. `noise_seed` seeds the pixel noise.
cv::Mat RenderSyntheticFrame(const SyntheticVideoOptions& options, const Camera& camera,
                             const Rigid3d& cam_from_world, uint64_t noise_seed = 0);

// Writes the sequence as a TUM-style folder: images/frame_NNNN.png, rgb.txt,
// camera.yaml (amloc keys) and groundtruth.txt (TUM, world_from_cam).
void WriteSyntheticSequence(const SyntheticVideo& video, const std::string& dir);

}  // namespace amloc::slam
