// The ray-casting camera of the simulator: grey and depth images of a World.
//
// Camera model: a pinhole Camera (geometry/camera.h; distortion is not
// supported by the renderer) with pose cam_from_world (x right, y down, z
// forward). The ray of pixel centre (x + 0.5, y + 0.5) in the world is
//
//   d(x, y) = R_wc [ (x + 0.5 - cx) / fx, (y + 0.5 - cy) / fy, 1 ]^T,
//   X(t) = c + t d,    c = camera centre, R_wc = world_from_cam rotation,
//
// so the ray parameter t of a hit is its depth z along the optical axis (the
// depth image stores that z, in metres; 0 where nothing is hit). A hit with
// surface s solves n_s . (c + t d - o_s) = 0; because d is affine in x along a
// row, n . d, u . d and v . d are stepped incrementally (one add each per
// pixel and surface), and each surface is only tested inside the pixel
// bounding box of its projection (clipped at the near plane).
//
// Anti-aliasing: every texture is baked once into a mip pyramid (level 0 at
// World::texel_size metres per texel, each further level halving the
// resolution with a 2x2 box filter, like OpenGL mipmaps); a pixel samples it
// at the level of its footprint on the surface,
//   w_minor = t |d| / f,  w_major = w_minor / |cos theta|,  cos theta = n.d/|d|,
//   lod = log2(min(w_major, 4 w_minor) / texel_size),
// bilinearly in levels floor(lod) and floor(lod) + 1, blended with weight
// clamp(2 frac(lod) - 0.5, 0, 1) ("brilinear": continuous in lod, one
// bilinear fetch for half of the lods),
// which keeps the texture band-limited at the pixel rate, so FAST/ORB
// responses change smoothly with the pose instead of flickering (aliasing).
// Procedural patterns are baked with 4x4 supersampling per texel.
//
// Image formation: intensity 255 * texture grey * shade, with the flat
// shading of a fixed distant light, shade = 1 - shading + shading |n . l|,
// l = (0.4, 0.3, 0.866) normalised (world; mostly from above), so that faces
// of one box with one texture still differ; optional motion blur (the
// mean of `motion_blur_samples` renders at poses interpolated between the
// shutter-open and shutter-close poses: linear in the centre, slerp in the
// rotation), then additive Gaussian noise of `noise_stddev` grey levels
// (seeded by options.seed and the frame index), clamped to [0, 255].
// Pixels that hit nothing get `background` (grey level 0..255).
//
// Implementation: when the CPU has AVX, each row runs three kernels over
// four pixels at a time (ray-surface tests per surface, mip level and weight
// selection, texel fetches and shading), else scalar kernels; both evaluate
// the formulas above in the same floating-point operation order as a plain
// per-pixel loop, so the images are bit-identical to it
// (tests/sim/render_test.cc compares both with such a reference).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "amloc/geometry/camera.h"
#include "amloc/geometry/rigid3.h"
#include "amloc/sim/world.h"

namespace amloc::sim {

// 8-bit grey image, row-major.
struct GrayImage {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> data;
  uint8_t At(int x, int y) const { return data[static_cast<size_t>(y) * width + x]; }
};
// Float depth image (z along the optical axis, m; 0 = no hit), row-major.
struct DepthImage {
  int width = 0;
  int height = 0;
  std::vector<float> data;
  float At(int x, int y) const { return data[static_cast<size_t>(y) * width + x]; }
};

// The AR.Drone 2.0 forward camera as used in the paper: 640 x 360 pixels,
// focal length 560 px, principal point at the image centre (pinhole), 10 fps.
Camera ArDroneFrontCamera();
inline constexpr double kArDroneFrameRate = 10.0;

struct RenderOptions {
  // Rays start at this depth (m); nearer surfaces are not seen.
  double near = 0.05;
  // Grey level (0..255) of pixels that hit no surface.
  double background = 0.0;
  // Strength of the flat shading in [0, 1] (0: texture grey only).
  double shading = 0.25;
  // Standard deviation of additive Gaussian pixel noise (grey levels, >= 0).
  double noise_stddev = 0.0;
  // Sub-frames averaged for motion blur (>= 1; 1 = no blur).
  int motion_blur_samples = 1;
  // Threads for rendering rows (>= 1; TBB over rows when > 1).
  int num_threads = 1;
  // Seed of the pixel noise (combined with the frame index).
  uint64_t seed = 1;
  // Render with the scalar per-pixel kernels even on a CPU with AVX (they
  // run where AVX is missing): the same image, about 2.5 times slower; for
  // tests and comparisons.
  bool scalar_kernels = false;

  void Check() const;
};

// Textures of a world baked into mip pyramids, ready for rendering. Build
// once per world (cost proportional to the textured area / texel_size^2).
class Renderer {
 public:
  // Bakes every surface's texture. Throws InputError for unreadable image
  // textures. The world must outlive the renderer.
  explicit Renderer(const World& world);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Renders the grey image (and, if `depth` is non-null, the depth image) of
  // `camera` at cam_from_world. No blur, no noise.
  void Render(const Camera& camera, const Rigid3d& cam_from_world, const RenderOptions& options,
              GrayImage* image, DepthImage* depth = nullptr) const;
  // The full image formation: motion blur between the two poses (use the same
  // pose twice for none), then noise seeded with (options.seed, frame_index).
  // The depth image (optional) is that of the shutter-close pose.
  void RenderFrame(const Camera& camera, const Rigid3d& cam_from_world_open,
                   const Rigid3d& cam_from_world_close, uint64_t frame_index,
                   const RenderOptions& options, GrayImage* image,
                   DepthImage* depth = nullptr) const;

  // Texture grey level in [0, 1] of surface `s` at (a, b) (m), sampled at
  // footprint `footprint` (m per pixel; 0 = finest level).
  double SampleTexture(int surface, double a, double b, double footprint) const;
  // Bytes used by the baked textures.
  size_t TextureBytes() const;
  const World& world() const { return world_; }

 private:
  struct Impl;
  const World& world_;
  std::unique_ptr<Impl> impl_;
};

// Writes an 8-bit grey PNG atomically. Throws InputError on failure.
void WritePng(const std::string& path, const GrayImage& image);
// Writes depth as a 16-bit PNG in millimetres (0 = no hit), atomically.
void WriteDepthPng(const std::string& path, const DepthImage& depth);
// Reads an 8-bit grey PNG (colour images are converted).
GrayImage ReadGrayImage(const std::string& path);

}  // namespace amloc::sim
