// BAL import: the camera convention mapping (checked against BAL residuals
// computed here from the raw numbers), header/body disagreements, duplicates.
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/map/map_io.h"
#include "common/test_util.h"

namespace amloc {
namespace {

template <typename F>
std::string ErrorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

Map Parse(const std::string& text) {
  std::istringstream in(text);
  return ReadBal(in, "p.txt");
}

// BAL's projection, written out by hand from the BAL page: Rodrigues
// R = cos(a) I + sin(a) [k]x + (1 - cos(a)) k k^T, P = R X + t,
// p = -P / P.z, p' = f (1 + k1 |p|^2 + k2 |p|^4) p. Returns p' - observed.
Eigen::Vector2d BalResidual(const double* cam, const double* X, double ox, double oy,
                            double* depth = nullptr) {
  const Eigen::Vector3d w(cam[0], cam[1], cam[2]);
  const double a = w.norm();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  if (a > 0) {
    const Eigen::Vector3d k = w / a;
    Eigen::Matrix3d K;
    K << 0, -k.z(), k.y(), k.z(), 0, -k.x(), -k.y(), k.x(), 0;
    R = std::cos(a) * Eigen::Matrix3d::Identity() + std::sin(a) * K +
        (1 - std::cos(a)) * k * k.transpose();
  }
  const Eigen::Vector3d P = R * Eigen::Vector3d(X[0], X[1], X[2]) + Eigen::Vector3d(cam[3], cam[4], cam[5]);
  if (depth) *depth = P.z();
  const Eigen::Vector2d p(-P.x() / P.z(), -P.y() / P.z());
  const double r2 = p.squaredNorm();
  const Eigen::Vector2d pp = cam[6] * (1 + cam[7] * r2 + cam[8] * r2 * r2) * p;
  return pp - Eigen::Vector2d(ox, oy);
}

const char* kTiny =
    "2 3 4\n"
    "0 0 -3.5e+01 2.0e+01\n"
    "1 0 1.2e+01 -7.25e+00\n"
    "0 1 4.0e+00 9.9e+01\n"
    "1 2 -100.5 0.5\n"
    // camera 0: r, t, f, k1, k2
    "0.01\n-0.02\n0.03\n0.1\n0.2\n-1.5\n400\n-1e-7\n1e-13\n"
    // camera 1
    "-0.3\n0.2\n0.1\n0.3\n0.1\n-1.4\n410\n-2e-7\n2e-13\n"
    // points
    "0.5\n-0.3\n-6.0\n1.0\n0.2\n-7.0\n-1\n1\n-5\n";

TEST(BalIo, TinyProblemMapsCamerasAndFeatures) {
  const Map map = Parse(kTiny);
  map.Validate();
  ASSERT_EQ(map.cameras().size(), 2u);
  ASSERT_EQ(map.keyframes().size(), 2u);
  ASSERT_EQ(map.points().size(), 3u);
  // Camera 0 observations: |x| <= 35, |y| <= 99 -> W = 2*35+2 = 72,
  // H = 2*99+2 = 200, cx = 36, cy = 100.
  const Camera& c0 = map.camera(0);
  EXPECT_EQ(c0.model, CameraModelId::kRadial);
  EXPECT_EQ(c0.width, 72);
  EXPECT_EQ(c0.height, 200);
  EXPECT_EQ(c0.params, (std::vector<double>{400, 36, 100, -1e-7, 1e-13}));
  // Camera 1: |x| <= 100.5 -> ceil 101 -> W = 204, |y| <= 7.25 -> 8 -> H = 18.
  EXPECT_EQ(map.camera(1).width, 204);
  EXPECT_EQ(map.camera(1).height, 18);
  // Features in file order, pixel = (x + cx, -y + cy).
  const Keyframe& k0 = map.keyframe(0);
  ASSERT_EQ(k0.features.size(), 2u);
  EXPECT_EQ(k0.features[0].xy, Eigen::Vector2d(-35 + 36, -20 + 100));
  EXPECT_EQ(k0.features[1].xy, Eigen::Vector2d(4 + 36, -99 + 100));
  EXPECT_EQ(k0.features[1].point3D_id, 1u);
  EXPECT_EQ(map.point(0).track.size(), 2u);
  EXPECT_EQ(map.point(0).xyz, Eigen::Vector3d(0.5, -0.3, -6.0));
  for (const auto& [id, kf] : map.keyframes()) {
    for (const Feature& f : kf.features) EXPECT_TRUE(map.camera(kf.camera_id).InImage(f.xy));
  }
  // cam_from_world = diag(1,-1,-1) [R | t]: translation (tx, -ty, -tz).
  EXPECT_EQ(k0.cam_from_world.translation, Eigen::Vector3d(0.1, -0.2, 1.5));
  EXPECT_NEAR(k0.cam_from_world.rotation.norm(), 1.0, 1e-15);
}

TEST(BalIo, ReprojectionErrorEqualsBalResidual) {
  const Map map = Parse(kTiny);
  const double cams[2][9] = {{0.01, -0.02, 0.03, 0.1, 0.2, -1.5, 400, -1e-7, 1e-13},
                             {-0.3, 0.2, 0.1, 0.3, 0.1, -1.4, 410, -2e-7, 2e-13}};
  const double pts[3][3] = {{0.5, -0.3, -6.0}, {1.0, 0.2, -7.0}, {-1, 1, -5}};
  struct O { int c, p; double x, y; feature_t f; };
  const O obs[] = {{0, 0, -35, 20, 0}, {1, 0, 12, -7.25, 0}, {0, 1, 4, 99, 1}, {1, 2, -100.5, 0.5, 1}};
  for (const O& o : obs) {
    const Eigen::Vector2d r = BalResidual(cams[o.c], pts[o.p], o.x, o.y);
    const auto e = map.ReprojectionError(map.point(o.p), {static_cast<keyframe_t>(o.c), o.f});
    ASSERT_TRUE(e.has_value());
    EXPECT_NEAR(*e, r.norm(), 1e-9 * (1 + r.norm()));
    // Component-wise: ours = (r_x, -r_y).
    const Keyframe& kf = map.keyframe(o.c);
    const auto px = map.camera(kf.camera_id).Project(kf.cam_from_world * map.point(o.p).xyz);
    ASSERT_TRUE(px.has_value());
    const Eigen::Vector2d ours = *px - kf.features[o.f].xy;
    EXPECT_NEAR(ours.x(), r.x(), 1e-9);
    EXPECT_NEAR(ours.y(), -r.y(), 1e-9);
  }
}

TEST(BalIo, RealLadybugResidualsMatchBal) {
  AMLOC_REQUIRE_DATASET(path, "bal/problem-49-7776-pre.txt");
  // Independent read of the raw numbers.
  std::ifstream in(path);
  size_t nc, np, no;
  in >> nc >> np >> no;
  ASSERT_EQ(nc, 49u);
  ASSERT_EQ(np, 7776u);
  std::vector<int> oc(no), op(no);
  std::vector<double> ox(no), oy(no);
  for (size_t i = 0; i < no; ++i) in >> oc[i] >> op[i] >> ox[i] >> oy[i];
  std::vector<double> cams(9 * nc), pts(3 * np);
  for (double& v : cams) in >> v;
  for (double& v : pts) in >> v;
  ASSERT_TRUE(static_cast<bool>(in));

  const Map map = ReadBal(path);
  ASSERT_EQ(map.keyframes().size(), nc);
  ASSERT_EQ(map.points().size(), np);
  ASSERT_EQ(map.NumObservations(), no);
  // Feature index of observation i = number of earlier observations of the
  // same camera (file order).
  std::vector<feature_t> feature_of(no);
  std::vector<feature_t> count(nc, 0);
  for (size_t i = 0; i < no; ++i) feature_of[i] = count[oc[i]]++;
  int checked = 0;
  for (size_t i = 0; i < no; i += no / 25) {
    double depth;
    const Eigen::Vector2d r = BalResidual(&cams[9 * oc[i]], &pts[3 * op[i]], ox[i], oy[i], &depth);
    const auto e = map.ReprojectionError(map.point(op[i]),
                                         {static_cast<keyframe_t>(oc[i]), feature_of[i]});
    if (depth >= 0) {
      // Behind the camera in BAL's convention (P.z < 0 is in front): ours too.
      EXPECT_FALSE(e.has_value()) << "observation " << i;
      continue;
    }
    ASSERT_TRUE(e.has_value()) << "observation " << i;
    EXPECT_NEAR(*e, r.norm(), 1e-7 * (1 + r.norm())) << "observation " << i;
    ++checked;
  }
  EXPECT_GE(checked, 20);
}

TEST(BalIo, HeaderCountsMustAgreeWithTheBody) {
  // Header says 5 observations, the body has 4 (then the cameras' numbers
  // are read as observations and the file runs out).
  std::string t = kTiny;
  t.replace(0, 5, "2 3 5");
  std::string msg = ErrorOf([&] { Parse(t); });
  EXPECT_NE(msg.find("p.txt: line"), std::string::npos) << msg;
  EXPECT_FALSE(msg.empty());
  // Header says fewer points than the body has.
  t = kTiny;
  t.replace(0, 5, "2 2 3");
  msg = ErrorOf([&] { Parse(t); });
  EXPECT_NE(msg.find("header counts disagree with the body"), std::string::npos) << msg;
  // Extra numbers after the last point.
  msg = ErrorOf([&] { Parse(std::string(kTiny) + "1.0\n"); });
  EXPECT_NE(msg.find("unexpected data after the last point"), std::string::npos) << msg;
  // Truncated body.
  const std::string tiny(kTiny);
  msg = ErrorOf([&] { Parse(tiny.substr(0, tiny.size() - 4)); });
  EXPECT_NE(msg.find("unexpected end of file"), std::string::npos) << msg;
  // Counts that the file cannot hold are rejected before allocating.
  msg = ErrorOf([&] { Parse("1 1 999999999999\n"); });
  EXPECT_NE(msg.find("exceed what the file can hold"), std::string::npos) << msg;
  EXPECT_NE(ErrorOf([&] { Parse(""); }).find("empty file"), std::string::npos);
}

TEST(BalIo, BadNumbersNameLineAndField) {
  std::string t = kTiny;
  t.replace(t.find("-3.5e+01"), 8, "nan     ");
  std::string msg = ErrorOf([&] { Parse(t); });
  EXPECT_NE(msg.find("p.txt: line 2: field 'x'"), std::string::npos) << msg;
  t = kTiny;
  t.replace(t.find("400"), 3, "0.0");
  msg = ErrorOf([&] { Parse(t); });
  EXPECT_NE(msg.find("field 'camera 0 f'"), std::string::npos) << msg;
  t = kTiny;
  t.replace(t.find("\n1 2 -100.5"), 2, "\n7");
  msg = ErrorOf([&] { Parse(t); });
  EXPECT_NE(msg.find("line 5: field 'camera_index'"), std::string::npos) << msg;
}

TEST(BalIo, DuplicateObservationsAndUnobservedPoints) {
  // Observation 2 repeats (camera 0, point 0); point 2 has no observation.
  const char* text =
      "1 3 3\n"
      "0 0 1 2\n"
      "0 1 3 4\n"
      "0 0 5 6\n"
      "0\n0\n0\n0\n0\n-5\n100\n0\n0\n"
      "0 0 -1\n1 0 -1\n2 2 -1\n";
  const Map map = Parse(text);
  map.Validate();
  EXPECT_EQ(map.points().size(), 2u);
  EXPECT_FALSE(map.HasPoint(2));
  EXPECT_EQ(map.NumObservations(), 2u);
  // The first of the duplicates is kept.
  EXPECT_EQ(map.keyframe(0).features.size(), 2u);
  EXPECT_EQ(map.keyframe(0).features[0].xy.x(), 1 + map.camera(0).PrincipalX());
}

}  // namespace
}  // namespace amloc
