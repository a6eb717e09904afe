// The renderer's anti-aliasing keeps detector responses stable: FAST corners
// and ORB keypoints of a rendered frame reappear, after a small camera
// motion, where the first frame's depth says they must.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include "amloc/sim/render.h"
#include "amloc/sim/vehicle.h"
#include "amloc/sim/world.h"

namespace amloc::sim {
namespace {

cv::Mat ToMat(const GrayImage& img) {
  return cv::Mat(img.height, img.width, CV_8UC1, const_cast<uint8_t*>(img.data.data())).clone();
}

// Fraction of keypoints of frame A (with depth) whose predicted position in
// frame B has a keypoint of B within `radius` px.
double Repeatability(const std::vector<cv::KeyPoint>& ka, const std::vector<cv::KeyPoint>& kb,
                     const DepthImage& depth_a, const Camera& cam, const Rigid3d& a_from_world,
                     const Rigid3d& b_from_world, double radius, int* used) {
  const Rigid3d b_from_a = b_from_world * a_from_world.Inverse();
  int n = 0, hit = 0;
  for (const cv::KeyPoint& k : ka) {
    const int x = static_cast<int>(k.pt.x), y = static_cast<int>(k.pt.y);
    const double z = depth_a.At(x, y);
    if (z <= 0) continue;
    // OpenCV's pixel (x, y) is the centre of pixel x, i.e. our x + 0.5.
    const Eigen::Vector2d n_img = cam.CamFromImg(Eigen::Vector2d(k.pt.x + 0.5, k.pt.y + 0.5));
    const Eigen::Vector3d pa(n_img.x() * z, n_img.y() * z, z);
    const auto pb = cam.Project(b_from_a * pa);
    if (!pb || pb->x() < 20 || pb->y() < 20 || pb->x() > cam.width - 20 ||
        pb->y() > cam.height - 20)
      continue;
    ++n;
    for (const cv::KeyPoint& q : kb) {
      const double dx = q.pt.x + 0.5 - pb->x(), dy = q.pt.y + 0.5 - pb->y();
      if (dx * dx + dy * dy <= radius * radius) {
        ++hit;
        break;
      }
    }
  }
  *used = n;
  return n ? static_cast<double>(hit) / n : 0.0;
}

TEST(FeatureStability, FastAndOrbRepeatUnderSmallMotion) {
  // A richly textured room.
  World w;
  w.texel_size = 0.01;
  TextureSpec t;
  t.type = TextureType::kBlobs;
  t.density = 25;
  t.radius_min = 0.02;
  t.radius_max = 0.06;
  w.AddTexture("t", t);
  w.AddRoom("room", Eigen::Vector3d(-2, -2, 0), Eigen::Vector3d(3, 2, 3), 0, 0, 0);
  const Renderer r(w);
  const Camera cam = ArDroneFrontCamera();
  const Rigid3d a = ForwardCamFromBody() * WorldFromBody(Eigen::Vector3d(0, 0, 1.2), 0.3).Inverse();
  // 3 cm sideways, 1 cm forward, 1 degree of yaw.
  const Rigid3d b = ForwardCamFromBody() *
                    WorldFromBody(Eigen::Vector3d(0.01, 0.03, 1.2), 0.3 + M_PI / 180).Inverse();
  GrayImage ia, ib;
  DepthImage da;
  r.Render(cam, a, RenderOptions{}, &ia, &da);
  r.Render(cam, b, RenderOptions{}, &ib);
  const cv::Mat ma = ToMat(ia), mb = ToMat(ib);

  auto fast = cv::FastFeatureDetector::create(20, true);
  std::vector<cv::KeyPoint> fa, fb;
  fast->detect(ma, fa);
  fast->detect(mb, fb);
  int used = 0;
  const double rep_fast = Repeatability(fa, fb, da, cam, a, b, 1.5, &used);
  EXPECT_GT(used, 100);
  EXPECT_GT(rep_fast, 0.75) << used << " FAST corners";

  auto orb = cv::ORB::create(500);
  std::vector<cv::KeyPoint> oa, ob;
  orb->detect(ma, oa);
  orb->detect(mb, ob);
  const double rep_orb = Repeatability(oa, ob, da, cam, a, b, 2.0, &used);
  EXPECT_GT(used, 100);
  EXPECT_GT(rep_orb, 0.8) << used << " ORB keypoints";
  RecordProperty("fast_repeatability", std::to_string(rep_fast));
  RecordProperty("orb_repeatability", std::to_string(rep_orb));
  std::printf("FAST repeatability %.3f, ORB %.3f\n", rep_fast, rep_orb);
}

}  // namespace
}  // namespace amloc::sim
