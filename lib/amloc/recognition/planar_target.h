// The planar-target protocol's geometry and renderer (paper Sec. V-A, Fig. 7):
// a textured plane seen by a virtual pinhole camera, rendered by homography.
//
// Target frame: origin at the target centre, x to the right along the width,
// y down along the height, z = 0 on the plane; the textured side faces -z, so
// a camera at (0, 0, -d) with identity rotation (camera z forward, x right,
// y down) sees it fronto-parallel at distance d, upright.
// Texture pixel (u, v) (centre convention of image.h) lies at
//   x = (u + 0.5) * w / W - w / 2,  y = (v + 0.5) * h / H - h / 2
// (W x H texels on w x h metres).
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "amloc/geometry/rigid3.h"
#include "amloc/recognition/image.h"

namespace amloc::recognition {

struct PlanarTarget {
  // Width (x extent) of the target, metres. The paper's target is 1 m x 0.5 m.
  double width_m = 1.0;
  // Height (y extent), metres.
  double height_m = 0.5;
  void Check() const;
};

// Pinhole camera without distortion, in the pixel convention of image.h.
struct VirtualCamera {
  // Image size in pixels (the AR.Drone front camera's video is 640 x 360).
  int width = 640;
  int height = 360;
  // Focal length in pixels (~560 for the AR.Drone 2.0 front camera).
  double focal = 560.0;
  // K = [[f, 0, (W-1)/2], [0, f, (H-1)/2], [0, 0, 1]] (centred principal point).
  Eigen::Matrix3d K() const;
  void Check() const;
};

struct RenderOptions {
  // Grey level outside the target.
  double background = 128.0;
  // Standard deviation of additive Gaussian pixel noise, grey levels (the
  // seed decides the noise; 0 disables it).
  double noise_sigma = 2.0;
  // Pick the texture pyramid level from the smallest singular value of the
  // texture-to-image Jacobian at the target centre (nearest mip level, as a
  // GPU would), so minified textures don't alias.
  bool mipmap = true;
  void Check() const;
};

// Homography from target-plane metric coordinates (x, y) to image pixels:
//   H = K [r1 r2 t], with cam_from_target = [R | t] and r_i R's columns.
Eigen::Matrix3d ImageFromTargetPlane(const VirtualCamera& camera,
                                     const Rigid3d& cam_from_target);
// Homography from texture pixels to target-plane metres (see the header).
Eigen::Matrix3d TargetPlaneFromTexture(const PlanarTarget& target, int texture_width,
                                       int texture_height);

// Camera on the optical axis through the target centre, at distance d
// (centre (0, 0, -d), identity rotation).
Rigid3d AxisView(double distance);
// Camera on an arc of radius r in the x-z plane around the target centre,
// looking at the centre: centre c = (r sin a, 0, -r cos a); camera axes
// x = (cos a, 0, sin a), y = (0, 1, 0), z = (-sin a, 0, cos a) in the target
// frame. a is the viewing angle in radians (a = 0: AxisView(r)).
Rigid3d ArcView(double angle_rad, double radius);

// Renders the textured target seen by `camera` at `cam_from_target`, by
// cv::warpPerspective (bilinear) of the (mip-mapped) texture, then adds
// seeded Gaussian noise. `visible_fraction` (optional) receives the fraction
// of the target area (sampled on a 41 x 21 grid) that projects inside the
// image in front of the camera.
GrayImage RenderTarget(const GrayImage& texture, const PlanarTarget& target,
                       const VirtualCamera& camera, const Rigid3d& cam_from_target,
                       const RenderOptions& options, uint64_t seed,
                       double* visible_fraction = nullptr);

// Fraction of the target area (41 x 21 grid) projecting inside the image.
double TargetVisibleFraction(const PlanarTarget& target, const VirtualCamera& camera,
                             const Rigid3d& cam_from_target);

// Central crop of `image` to the target's aspect ratio (w / h), so a photo is
// mapped onto the target without distortion.
GrayImage CropToAspect(const GrayImage& image, double aspect);

}  // namespace amloc::recognition
