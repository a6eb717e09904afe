#include "amloc/sim/render.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "amloc/sim/texture.h"
#include "amloc/sim/vehicle.h"
#include "common/test_util.h"

namespace amloc::sim {
namespace {

// A small camera keeps the tests fast; same focal length as the AR.Drone.
Camera SmallCamera() { return Camera::Pinhole(0, 160, 120, 140.0, 140.0, 80.0, 60.0); }

// A world with one wall at x = 5 facing -x (u = -y, v = +z), 6 x 6 m:
// y in [-3, 3], z in [-2, 4].
World WallWorld(const TextureSpec& spec, double texel = 0.01) {
  World w;
  w.texel_size = texel;
  const int t = w.AddTexture("t", spec);
  w.AddPlane("wall", Eigen::Vector3d(5, 3, -2), Eigen::Vector3d(0, -6, 0), Eigen::Vector3d(0, 0, 6),
             t);
  return w;
}

// Camera at the world origin looking along +x (a level body with yaw 0).
Rigid3d LookingPlusX(const Eigen::Vector3d& position = Eigen::Vector3d(0, 0, 1)) {
  return ForwardCamFromBody() * WorldFromBody(position, 0.0).Inverse();
}

// The renderer as it was before the row kernels (session 3), written out
// plainly as the independent reference: for every pixel and every surface
// (no culling, no bounding boxes) the scalar ray test, then the footprint
// and the mip-mapped sample of Renderer::SampleTexture (the scalar path that
// keeps its clamps) and the flat shading, with the same formulas in the
// same operation order, so the images must agree bit for bit.
GrayImage ReferenceRender(const Renderer& r, const Camera& camera, const Rigid3d& cam_from_world,
                          const RenderOptions& o, DepthImage* depth) {
  const World& world = r.world();
  const int W = camera.width, H = camera.height;
  const double fx = camera.FocalX(), fy = camera.FocalY();
  const double cx = camera.PrincipalX(), cy = camera.PrincipalY();
  const double f_mean = 0.5 * (fx + fy);
  const Eigen::Matrix3d R_wc = cam_from_world.rotation.inverse().toRotationMatrix();
  const Eigen::Vector3d c = cam_from_world.CentreOfCamFromWorld();
  const Eigen::Vector3d dx = R_wc.col(0) / fx;
  const Eigen::Vector3d light = Eigen::Vector3d(0.4, 0.3, 0.866).normalized();
  GrayImage img;
  img.width = W;
  img.height = H;
  img.data.assign(static_cast<size_t>(W) * H, 0);
  depth->width = W;
  depth->height = H;
  depth->data.assign(static_cast<size_t>(W) * H, 0.0f);
  for (int y = 0; y < H; ++y) {
    const double yn = (y + 0.5 - cy) / fy;
    const Eigen::Vector3d d0 = R_wc * Eigen::Vector3d((0.5 - cx) / fx, yn, 1.0);
    for (int x = 0; x < W; ++x) {
      double best_t = 1e300, best_a = 0, best_b = 0, best_nd = 0;
      int best = -1;
      for (size_t i = 0; i < world.surfaces.size(); ++i) {
        const Surface& s = world.surfaces[i];
        const double num = s.normal.dot(s.origin - c);
        const double nd = s.normal.dot(d0) + x * s.normal.dot(dx);
        const double t = num / nd;
        if (!(t > o.near && t < best_t)) continue;
        const double a = s.u_axis.dot(c - s.origin) + t * (s.u_axis.dot(d0) + x * s.u_axis.dot(dx));
        if (a < 0.0 || a > s.size_u) continue;
        const double b = s.v_axis.dot(c - s.origin) + t * (s.v_axis.dot(d0) + x * s.v_axis.dot(dx));
        if (b < 0.0 || b > s.size_v) continue;
        best_t = t;
        best_a = a;
        best_b = b;
        best_nd = nd;
        best = static_cast<int>(i);
      }
      uint8_t& out = img.data[static_cast<size_t>(y) * W + x];
      if (best < 0) {
        out = static_cast<uint8_t>(std::lround(o.background));
        continue;
      }
      const double xn = (x + 0.5 - cx) / fx;
      const double d2 = 1.0 + xn * xn + yn * yn;
      const double nd = std::abs(best_nd);
      const double w = d2 <= 16.0 * nd * nd ? best_t * d2 / (f_mean * nd)
                                            : 4.0 * best_t * std::sqrt(d2) / f_mean;
      const Surface& s = world.surfaces[static_cast<size_t>(best)];
      const float shade =
          static_cast<float>(1.0 - o.shading + o.shading * std::abs(s.normal.dot(light)));
      // SampleTexture returns the float sample / 255 as a double; * 255
      // recovers the float exactly (relative error 2^-52 << 2^-24).
      const float texture = static_cast<float>(r.SampleTexture(best, best_a, best_b, w) * 255.0);
      out = static_cast<uint8_t>(std::clamp(shade * texture, 0.0f, 255.0f) + 0.5f);
      depth->data[static_cast<size_t>(y) * W + x] = static_cast<float>(best_t);
    }
  }
  return img;
}

// Poses for the comparison: turning at the start, shifted, pitched, rolled.
std::vector<Rigid3d> ComparisonPoses(const World& w) {
  std::vector<Rigid3d> poses;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d p = w.start_position + Eigen::Vector3d(0.3 * i, -0.2 * i, 0.25 * i - 0.3);
    const Rigid3d level = ForwardCamFromBody() * WorldFromBody(p, w.start_yaw + 2.1 * i).Inverse();
    const Eigen::Quaterniond tilt(Eigen::AngleAxisd(0.35 * (i - 1), Eigen::Vector3d::UnitX()) *
                                  Eigen::AngleAxisd(0.2 * i, Eigen::Vector3d::UnitZ()));
    poses.push_back(Rigid3d(tilt, Eigen::Vector3d::Zero()) * level);
  }
  return poses;
}

void ExpectSameAsReference(const World& world, const RenderOptions& o,
                           const Camera& cam = ArDroneFrontCamera(),
                           const std::vector<Rigid3d>& poses = {}) {
  const Renderer r(world);
  for (const Rigid3d& pose : poses.empty() ? ComparisonPoses(world) : poses) {
    DepthImage ref_depth;
    const GrayImage ref = ReferenceRender(r, cam, pose, o, &ref_depth);
    // The vector kernels (on a CPU with AVX) and the scalar ones.
    for (const bool scalar : {false, true}) {
      RenderOptions ok = o;
      ok.scalar_kernels = scalar;
      GrayImage img;
      DepthImage depth;
      r.Render(cam, pose, ok, &img, &depth);
      size_t differ = 0, differ_depth = 0, hits = 0;
      for (size_t k = 0; k < img.data.size(); ++k) {
        differ += img.data[k] != ref.data[k] ? 1 : 0;
        differ_depth += depth.data[k] != ref_depth.data[k] ? 1 : 0;
        hits += ref_depth.data[k] > 0 ? 1 : 0;
      }
      EXPECT_EQ(differ, 0u) << world.name << (scalar ? " scalar" : " vector");
      EXPECT_EQ(differ_depth, 0u) << world.name << (scalar ? " scalar" : " vector");
      EXPECT_GT(hits, img.data.size() / 2) << world.name;  // the poses look at the world
    }
  }
}

TEST(Render, LabIsBitIdenticalToTheReferenceRenderer) {
  RenderOptions o;
  ExpectSameAsReference(LoadWorld("lab"), o);
}

TEST(Render, OddImageWidthTinyAndGrazingSurfacesMatchTheReference) {
  // 157 px per row (not a multiple of the kernels' 4 lanes), a surface of a
  // single texel, one of 3 x 1 texels, a strip seen at grazing incidence
  // (the 4:1 anisotropy cap) and a richly textured wall behind them.
  TextureSpec blobs;
  blobs.type = TextureType::kBlobs;
  blobs.density = 40;
  blobs.radius_min = 0.01;
  blobs.radius_max = 0.05;
  World w = WallWorld(blobs, 0.004);
  TextureSpec noise;
  noise.type = TextureType::kNoise;
  noise.cell = 0.05;
  const int tn = w.AddTexture("noise", noise);
  w.AddPlane("tiny", Eigen::Vector3d(2, 0.1, 1.0), Eigen::Vector3d(0, -0.003, 0),
             Eigen::Vector3d(0, 0, 0.002), tn);
  w.AddPlane("sliver", Eigen::Vector3d(2, -0.1, 1.05), Eigen::Vector3d(0, -0.011, 0),
             Eigen::Vector3d(0, 0, 0.003), tn);
  w.AddPlane("strip", Eigen::Vector3d(0.5, 0.6, 0.2), Eigen::Vector3d(4, 0, 0),
             Eigen::Vector3d(0, 0.3, 0.01), tn);
  const Camera cam = Camera::Pinhole(0, 157, 93, 140.0, 141.0, 77.3, 47.9);
  RenderOptions o;
  o.background = 9;
  ExpectSameAsReference(w, o, cam,
                        {LookingPlusX(), LookingPlusX(Eigen::Vector3d(0.3, 0.2, 0.9)),
                         LookingPlusX(Eigen::Vector3d(1.5, 0.05, 1.0))});
}

TEST(Render, StairsAndRandomWorldsAreBitIdenticalToTheReferenceRenderer) {
  RenderOptions o;
  o.shading = 0.6;
  o.background = 40;
  ExpectSameAsReference(LoadWorld("stairs"), o);
  ExpectSameAsReference(LoadWorld("random", 3), o);
}

TEST(Render, ArDroneCamera) {
  const Camera c = ArDroneFrontCamera();
  EXPECT_EQ(c.width, 640);
  EXPECT_EQ(c.height, 360);
  EXPECT_EQ(c.FocalX(), 560.0);
  EXPECT_EQ(kArDroneFrameRate, 10.0);
}

TEST(Render, DepthOfAFrontoParallelWallAndOfTheFloor) {
  TextureSpec spec;
  spec.base = 0.5;
  World w = WallWorld(spec);
  // Floor z = 0 in front of the camera, x in [0.2, 4.9] (the wall reaches
  // down to z = -2, behind the floor).
  w.AddPlane("floor", Eigen::Vector3d(0.2, -3, 0), Eigen::Vector3d(4.7, 0, 0),
             Eigen::Vector3d(0, 6, 0), 0);
  const Renderer r(w);
  const Camera cam = SmallCamera();
  GrayImage img;
  DepthImage depth;
  RenderOptions flat;
  flat.shading = 0;
  r.Render(cam, LookingPlusX(), flat, &img, &depth);
  // Upper half (above the horizon, rows y with y + 0.5 < cy): the wall, z = 5.
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 160; ++x) ASSERT_NEAR(depth.At(x, y), 5.0, 1e-5) << x << "," << y;
  // Row y below the horizon sees the floor 1 m down at z = f / (y + 0.5 - cy),
  // unless that is beyond the wall (z > 4.9 -> the wall at 5).
  for (int y = 61; y < 120; ++y) {
    const double z = 140.0 * 1.0 / (y + 0.5 - 60.0);
    const double expect = z < 4.9 ? z : 5.0;
    for (int x = 0; x < 160; x += 7) ASSERT_NEAR(depth.At(x, y), expect, 1e-4 * expect) << y;
  }
  EXPECT_EQ(img.At(10, 10), 128);  // 0.5 * 255 rounded
}

TEST(Render, AMarkLandsWhereTheProjectionSays) {
  // A uniform bright 2 x 2 m wall (y in [-1.2, 0.8], z in [0, 2]) with one
  // dark disc of radius 3 cm at texture (a, b) = (1.0, 1.1), i.e. at world
  // X = (5, 0.8 - 1.0, 1.1).
  TextureSpec spec;
  spec.type = TextureType::kMarks;
  spec.base = 0.9;
  spec.contrast = 0.8;
  spec.marks = {Eigen::Vector3d(1.0, 1.1, 0.03)};
  World w;
  w.texel_size = 0.002;
  w.AddTexture("t", spec);
  w.AddPlane("wall", Eigen::Vector3d(5, 0.8, 0.0), Eigen::Vector3d(0, -2, 0),
             Eigen::Vector3d(0, 0, 2), 0);
  const Renderer r(w);
  const Camera cam = Camera::Pinhole(0, 320, 240, 560.0, 560.0, 160.0, 120.0);
  const Eigen::Vector3d X(5, -0.2, 1.1);
  for (const Eigen::Vector3d& eye :
       {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0.5, 1.2), Eigen::Vector3d(0.5, -0.3, 0.8)}) {
    const Rigid3d cam_from_world = LookingPlusX(eye);
    const auto expected = cam.Project(cam_from_world * X);
    ASSERT_TRUE(expected);
    GrayImage img;
    RenderOptions o;
    o.shading = 0;
    o.background = 229;  // as bright as the wall (0.9 * 255 = 229.5 - eps)
    r.Render(cam, cam_from_world, o, &img);
    // Darkness-weighted centroid of the pixel centres, counting only pixels
    // clearly darker than the wall (weights symmetric about the mark centre).
    double sw = 0, sx = 0, sy = 0;
    const double bright = 200;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        const double d = std::max(0.0, bright - img.At(x, y));
        sw += d;
        sx += d * (x + 0.5);
        sy += d * (y + 0.5);
      }
    ASSERT_GT(sw, 100.0);
    EXPECT_NEAR(sx / sw, expected->x(), 0.1) << eye.transpose();
    EXPECT_NEAR(sy / sw, expected->y(), 0.1) << eye.transpose();
    // And the pixel under the projection is dark.
    EXPECT_LT(img.At(static_cast<int>(expected->x()), static_cast<int>(expected->y())), 60);
  }
}

TEST(Render, FarTexturesAreFilteredToTheirMean) {
  // A fine checker (2 cm cells) seen from far away: every pixel covers many
  // cells, so a correctly filtered render is uniform at the base level,
  // while point sampling would alias into a high-contrast moire.
  TextureSpec spec;
  spec.type = TextureType::kChecker;
  spec.cell = 0.02;
  spec.base = 0.5;
  spec.contrast = 0.5;
  World w;
  w.texel_size = 0.01;
  w.AddTexture("t", spec);
  // At 10 m a pixel covers 10 / 140 m = 3.5 cells.
  w.AddPlane("wall", Eigen::Vector3d(10, 6, -5), Eigen::Vector3d(0, -12, 0),
             Eigen::Vector3d(0, 0, 12), 0);
  const Renderer r(w);
  GrayImage img;
  RenderOptions flat;
  flat.shading = 0;
  r.Render(SmallCamera(), LookingPlusX(), flat, &img);
  int lo = 255, hi = 0;
  for (uint8_t p : img.data) {
    lo = std::min<int>(lo, p);
    hi = std::max<int>(hi, p);
  }
  EXPECT_GE(lo, 120);
  EXPECT_LE(hi, 136);
}

TEST(Render, SamplingAtTheFinestLevelReproducesThePattern) {
  TextureSpec spec;
  spec.type = TextureType::kChecker;
  spec.cell = 0.25;
  spec.base = 0.5;
  spec.contrast = 0.4;
  const World w = WallWorld(spec, 0.01);
  const Renderer r(w);
  // Inside cell (0, 0): sq * sq = +1 -> 0.9; cell (1, 0): -1 -> 0.1.
  EXPECT_NEAR(r.SampleTexture(0, 0.12, 0.12, 0.0), 0.9, 0.005);
  EXPECT_NEAR(r.SampleTexture(0, 0.37, 0.12, 0.0), 0.1, 0.005);
  EXPECT_NEAR(r.SampleTexture(0, 0.37, 0.37, 0.0), 0.9, 0.005);
  // A footprint much larger than the cells: the mean 0.5.
  EXPECT_NEAR(r.SampleTexture(0, 2.0, 2.0, 2.0), 0.5, 0.01);
}

TEST(Texture, FilteredCheckerClosedForms) {
  EXPECT_EQ(FilteredChecker(0.1, 0.1, 1.0, 0.0), 1.0);
  EXPECT_EQ(FilteredChecker(1.1, 0.1, 1.0, 0.0), -1.0);
  // A box of two cells' width averages to zero; one cell straddling an edge
  // evenly averages to zero too; a quarter-cell box inside a cell is exact.
  EXPECT_NEAR(FilteredChecker(0.3, 0.5, 1.0, 2.0), 0.0, 1e-12);
  EXPECT_NEAR(FilteredChecker(1.0, 0.5, 1.0, 1.0), 0.0, 1e-12);
  EXPECT_NEAR(FilteredChecker(0.5, 0.5, 1.0, 0.25), 1.0, 1e-12);
  // Straddling the edge at a = 1 with 3/4 of the box on the + side
  // ([0.25, 1.25]): 0.75 - 0.25 = 0.5 (b's box [0, 1] is all +).
  EXPECT_NEAR(FilteredChecker(0.75, 0.5, 1.0, 1.0), 0.5, 1e-12);
  // 5/8 on the + side: 0.25.
  EXPECT_NEAR(FilteredChecker(0.875, 0.5, 1.0, 1.0), 0.25, 1e-12);
}

TEST(Render, NoiseIsSeededAndHasTheRequestedSpread) {
  TextureSpec spec;
  spec.base = 0.5;
  const World w = WallWorld(spec);
  const Renderer r(w);
  RenderOptions o;
  o.shading = 0;
  o.noise_stddev = 4.0;
  o.seed = 3;
  GrayImage a, b, c;
  r.RenderFrame(SmallCamera(), LookingPlusX(), LookingPlusX(), 7, o, &a);
  r.RenderFrame(SmallCamera(), LookingPlusX(), LookingPlusX(), 7, o, &b);
  r.RenderFrame(SmallCamera(), LookingPlusX(), LookingPlusX(), 8, o, &c);
  EXPECT_EQ(a.data, b.data);
  EXPECT_NE(a.data, c.data);
  double s = 0, s2 = 0;
  for (uint8_t p : a.data) {
    s += p - 127.5;
    s2 += (p - 127.5) * (p - 127.5);
  }
  const double n = static_cast<double>(a.data.size());
  // Rounding adds 1/12 grey^2 of variance; the base is 127.5 exactly.
  EXPECT_NEAR(std::sqrt(s2 / n - (s / n) * (s / n)), std::sqrt(16.0 + 1.0 / 12), 0.15);
}

TEST(Render, MotionBlurAveragesAlongTheMotion) {
  TextureSpec spec;
  spec.type = TextureType::kChecker;
  spec.cell = 0.5;
  const World w = WallWorld(spec);
  const Renderer r(w);
  RenderOptions o;
  o.shading = 0;
  GrayImage sharp, same, blurred;
  r.Render(SmallCamera(), LookingPlusX(), o, &sharp);
  o.motion_blur_samples = 5;
  r.RenderFrame(SmallCamera(), LookingPlusX(), LookingPlusX(), 0, o, &same);
  EXPECT_EQ(sharp.data, same.data);  // no motion -> no blur
  r.RenderFrame(SmallCamera(), LookingPlusX(Eigen::Vector3d(0, 0.5, 1)), LookingPlusX(), 0, o,
                &blurred);
  // Blur lowers the contrast: fewer pixels near the extremes.
  auto extremes = [](const GrayImage& im) {
    int n = 0;
    for (uint8_t p : im.data) n += (p < 60 || p > 195) ? 1 : 0;
    return n;
  };
  EXPECT_LT(extremes(blurred), extremes(sharp) / 2);
}

TEST(Render, BackgroundAndThreadsAgree) {
  TextureSpec spec;
  spec.type = TextureType::kBlobs;
  spec.density = 30;
  const World w = WallWorld(spec);
  const Renderer r(w);
  RenderOptions o;
  o.background = 17;
  GrayImage one, two;
  // Looking at the wall from its edge region: part of the image misses it.
  const Rigid3d pose = LookingPlusX(Eigen::Vector3d(0, 2.5, 1));
  r.Render(SmallCamera(), pose, o, &one);
  o.num_threads = 2;
  r.Render(SmallCamera(), pose, o, &two);
  EXPECT_EQ(one.data, two.data);
  EXPECT_EQ(one.At(0, 60), 17);    // left edge: beyond the wall's +y end
  EXPECT_NE(one.At(159, 60), 17);  // right: the wall
}

TEST(Render, FlatShadingScalesByTheLightAngle) {
  TextureSpec spec;
  spec.base = 0.8;
  const World w = WallWorld(spec);
  const Renderer r(w);
  RenderOptions o;
  o.shading = 0.5;
  GrayImage img;
  r.Render(SmallCamera(), LookingPlusX(), o, &img);
  // Wall normal (-1, 0, 0), l = (0.4, 0.3, 0.866) / |.|: |n . l| = 0.4 / |l|.
  const double nl = 0.4 / std::sqrt(0.16 + 0.09 + 0.866 * 0.866);
  EXPECT_NEAR(img.At(80, 60), std::round(204 * (0.5 + 0.5 * nl)), 1.0);
}

}  // namespace
}  // namespace amloc::sim
