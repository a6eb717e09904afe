#include "amloc/sim/world.h"

#include <cmath>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/sim/features.h"
#include "common/test_util.h"

namespace amloc::sim {
namespace {

TEST(IntersectSurface, PerpendicularAndObliqueRaysByHand) {
  // z = 0 rectangle [0, 2] x [0, 1].
  const Surface s = Surface::FromEdges("s", Eigen::Vector3d::Zero(), Eigen::Vector3d(2, 0, 0),
                                       Eigen::Vector3d(0, 1, 0), 0);
  EXPECT_MATRIX_NEAR(s.normal, Eigen::Vector3d(0, 0, 1), 1e-15);
  auto hit = IntersectSurface(s, Eigen::Vector3d(0.5, 0.5, 2.0), Eigen::Vector3d(0, 0, -1), 0, 1e9);
  ASSERT_TRUE(hit);
  EXPECT_DOUBLE_EQ(hit->t, 2.0);
  EXPECT_DOUBLE_EQ(hit->a, 0.5);
  EXPECT_DOUBLE_EQ(hit->b, 0.5);
  // From (0, 0, 1) along (1, 0.5, -1): reaches z = 0 at t = 1, at (1, 0.5, 0).
  hit = IntersectSurface(s, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0.5, -1), 0, 1e9);
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->t, 1.0, 1e-15);
  EXPECT_NEAR(hit->a, 1.0, 1e-15);
  EXPECT_NEAR(hit->b, 0.5, 1e-15);
  // Two-sided: from below too.
  EXPECT_TRUE(IntersectSurface(s, Eigen::Vector3d(1, 0.5, -1), Eigen::Vector3d(0, 0, 1), 0, 1e9));
  // Misses: outside the rectangle, parallel, beyond t_max, behind the origin.
  EXPECT_FALSE(IntersectSurface(s, Eigen::Vector3d(2.5, 0.5, 1), Eigen::Vector3d(0, 0, -1), 0, 1e9));
  EXPECT_FALSE(IntersectSurface(s, Eigen::Vector3d(0.5, 0.5, 1), Eigen::Vector3d(1, 0, 0), 0, 1e9));
  EXPECT_FALSE(IntersectSurface(s, Eigen::Vector3d(0.5, 0.5, 2), Eigen::Vector3d(0, 0, -1), 0, 1.5));
  EXPECT_FALSE(IntersectSurface(s, Eigen::Vector3d(0.5, 0.5, 2), Eigen::Vector3d(0, 0, 1), 0, 1e9));
}

TEST(World, BoxFacesPointOutwardAndRoomFacesInward) {
  World w;
  const int t = w.AddTexture("t", TextureSpec{});
  w.AddBox("box", Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(2, 4, 6), t);
  ASSERT_EQ(w.surfaces.size(), 6u);
  const Eigen::Vector3d centre(1.5, 3, 4.5);
  double area = 0;
  for (const Surface& s : w.surfaces) {
    const Eigen::Vector3d mid = s.PointAt(0.5 * s.size_u, 0.5 * s.size_v);
    // The face centre minus the box centre is parallel to the outward normal.
    EXPECT_GT(s.normal.dot(mid - centre), 0.0) << s.name;
    EXPECT_NEAR((mid - centre).cross(s.normal).norm(), 0.0, 1e-12) << s.name;
    area += s.Area();
  }
  EXPECT_NEAR(area, 2 * (1 * 2 + 1 * 3 + 2 * 3), 1e-12);
  World r;
  r.AddTexture("t", TextureSpec{});
  r.AddRoom("room", Eigen::Vector3d(-4, -3, 0), Eigen::Vector3d(4, 3, 3), 0, 0, 0);
  for (const Surface& s : r.surfaces) {
    const Eigen::Vector3d mid = s.PointAt(0.5 * s.size_u, 0.5 * s.size_v);
    EXPECT_LT(s.normal.dot(mid - Eigen::Vector3d(0, 0, 1.5)), 0.0) << s.name;
  }
  Eigen::Vector3d lo, hi;
  r.Bounds(&lo, &hi);
  EXPECT_MATRIX_NEAR(lo, Eigen::Vector3d(-4, -3, 0), 1e-12);
  EXPECT_MATRIX_NEAR(hi, Eigen::Vector3d(4, 3, 3), 1e-12);
}

TEST(World, CastRayReturnsTheNearestSurface) {
  World w;
  w.AddTexture("t", TextureSpec{});
  w.AddRoom("room", Eigen::Vector3d(-4, -3, 0), Eigen::Vector3d(4, 3, 3), 0, 0, 0);
  w.AddBox("box", Eigen::Vector3d(2, -0.5, 0), Eigen::Vector3d(2.5, 0.5, 2), 0);
  // From (0, 0, 1) along +x: the box's -x face at x = 2 (t = 2), not the wall at 4.
  auto hit = CastRay(w, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, 0));
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->t, 2.0, 1e-12);
  EXPECT_EQ(w.surfaces[static_cast<size_t>(hit->surface)].name, "box/-x");
  // Along -x: the wall at x = -4.
  hit = CastRay(w, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(-2, 0, 0));
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->t, 2.0, 1e-12);  // direction has length 2
  EXPECT_EQ(w.surfaces[static_cast<size_t>(hit->surface)].name, "room/wall-x");
  // Down at 45 degrees: the floor at (1, 0, 0).
  hit = CastRay(w, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, -1));
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->t, 1.0, 1e-12);
  EXPECT_TRUE(SegmentBlocked(w, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(3, 0, 1)));
  EXPECT_FALSE(SegmentBlocked(w, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0, 2, 2.5)));
  // A segment ending on a surface is not blocked by it.
  EXPECT_FALSE(SegmentBlocked(w, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(2, 0, 1)));
}

TEST(World, CollisionOfTheVehicleSphere) {
  World w;
  w.AddTexture("t", TextureSpec{});
  w.AddBox("box", Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 1, 1), 0);
  // Facing the +x face at 0.5 m.
  CollisionResult c = CheckCollision(w, Eigen::Vector3d(1.5, 0.5, 0.5), 0.6);
  EXPECT_TRUE(c.collides);
  EXPECT_NEAR(c.distance, 0.5, 1e-12);
  c = CheckCollision(w, Eigen::Vector3d(1.5, 0.5, 0.5), 0.4);
  EXPECT_FALSE(c.collides);
  // Off the corner (1, 1, 1): distance sqrt(3) * 0.3.
  c = CheckCollision(w, Eigen::Vector3d(1.3, 1.3, 1.3), 0.5);
  EXPECT_NEAR(c.distance, std::sqrt(3.0) * 0.3, 1e-12);
  EXPECT_FALSE(c.collides);
  c = CheckCollision(w, Eigen::Vector3d(1.3, 1.3, 1.3), 0.6);
  EXPECT_TRUE(c.collides);
}

const char* kMinimalWorld = R"(
format: amloc-world
version: 1
name: tiny
texel_size: 0.01
start: {position: [0, 0, 1], yaw_deg: 90}
textures:
  t: {type: checker, cell: 0.5, base: 0.5, contrast: 0.4}
surfaces:
  - {type: plane, name: wall, origin: [3, 1, 0], u: [0, -2, 0], v: [0, 0, 2], texture: t}
  - {type: box, min: [1, 1, 0], max: [2, 2, 1], texture: t}
)";

TEST(WorldYaml, ParsesAMinimalWorld) {
  const World w = WorldFromYamlString(kMinimalWorld, "tiny.yaml");
  EXPECT_EQ(w.name, "tiny");
  EXPECT_EQ(w.texel_size, 0.01);
  EXPECT_NEAR(w.start_yaw, M_PI / 2, 1e-15);
  ASSERT_EQ(w.surfaces.size(), 7u);
  EXPECT_EQ(w.surfaces[0].name, "wall");
  EXPECT_MATRIX_NEAR(w.surfaces[0].normal, Eigen::Vector3d(-1, 0, 0), 1e-15);
  EXPECT_EQ(w.surfaces[0].size_u, 2.0);
  EXPECT_EQ(w.textures[0].spec.type, TextureType::kChecker);
  EXPECT_EQ(w.textures[0].spec.cell, 0.5);
}

// The InputError of parsing `text` (fails the test if none is thrown).
InputError ErrorOf(const std::string& text) {
  try {
    WorldFromYamlString(text, "bad.yaml");
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError for:\n" << text;
  return InputError("", "", "", "");
}

std::string Replace(std::string s, const std::string& from, const std::string& to) {
  const size_t p = s.find(from);
  EXPECT_NE(p, std::string::npos) << from;
  return s.replace(p, from.size(), to);
}

TEST(WorldYaml, ErrorsNameTheFileAndTheKey) {
  InputError e = ErrorOf(Replace(kMinimalWorld, "name: tiny", "name: tiny\ncolour: red"));
  EXPECT_EQ(e.source(), "bad.yaml");
  EXPECT_EQ(e.field(), "colour");
  EXPECT_NE(std::string(e.what()).find("unknown key"), std::string::npos);

  e = ErrorOf(Replace(kMinimalWorld, "name: tiny\n", ""));
  EXPECT_EQ(e.field(), "name");
  EXPECT_NE(e.message().find("missing"), std::string::npos);

  e = ErrorOf(Replace(kMinimalWorld, "cell: 0.5", "cell: 0.5x"));
  EXPECT_EQ(e.field(), "cell");
  EXPECT_NE(e.record().find("textures.t"), std::string::npos) << e.record();

  e = ErrorOf(Replace(kMinimalWorld, "v: [0, 0, 2]", "v: [0, 1, 2]"));
  EXPECT_EQ(e.field(), "v");
  EXPECT_NE(e.message().find("orthogonal"), std::string::npos);

  e = ErrorOf(Replace(kMinimalWorld, "texture: t}\n  - {type: box", "texture: nope}\n  - {type: box"));
  EXPECT_EQ(e.field(), "texture");
  EXPECT_NE(e.message().find("nope"), std::string::npos);

  e = ErrorOf(Replace(kMinimalWorld, "max: [2, 2, 1]", "max: [2, 0.5, 1]"));
  EXPECT_EQ(e.field(), "max");

  e = ErrorOf(Replace(kMinimalWorld, "type: checker", "type: plaid"));
  EXPECT_EQ(e.field(), "type");

  e = ErrorOf(Replace(kMinimalWorld, "contrast: 0.4", "contrast: 1.4"));
  EXPECT_EQ(e.field(), "contrast");

  e = ErrorOf(Replace(kMinimalWorld, "origin: [3, 1, 0]", "origin: [3, 1]"));
  EXPECT_EQ(e.field(), "origin");

  e = ErrorOf(Replace(kMinimalWorld, "version: 1", "version: 2"));
  EXPECT_EQ(e.field(), "version");

  e = ErrorOf(Replace(kMinimalWorld, "{type: box, min", "{type: box, height: 3, min"));
  EXPECT_EQ(e.field(), "height");

  e = ErrorOf("format: amloc-world\nversion: [1\n");
  EXPECT_NE(e.message().find("YAML"), std::string::npos);

  // A non-scalar key.
  e = ErrorOf("format: amloc-world\nversion: 1\nname: x\n? [1, 2]\n: 3\n");
  EXPECT_EQ(e.source(), "bad.yaml");
  EXPECT_NE(e.message().find("YAML"), std::string::npos);
}

// Limits on what a world may ask of the simulator (world.h, "Limits"). The
// first two generator inputs were undefined behaviour before (UBSan, found
// while writing fuzz/fuzz_world.cc): a float-to-int cast out of range, and
// an int overflow in the placement loop.
TEST(WorldYaml, LimitsAreInputErrors) {
  const std::string gen = "format: amloc-world\nversion: 1\nname: g\ngenerator: {type: random, ";
  InputError e = ErrorOf(gen + "obstacles: [0, 1e300]}\n");
  EXPECT_EQ(e.field(), "obstacles");
  EXPECT_NE(e.message().find("1000"), std::string::npos) << e.message();
  e = ErrorOf(gen + "obstacles: [0, 2000000000]}\n");
  EXPECT_EQ(e.field(), "obstacles");
  e = ErrorOf(gen + "size: [3, 1e300]}\n");
  EXPECT_EQ(e.field(), "size");
  e = ErrorOf(gen + "density: [1, 1e9]}\n");
  EXPECT_EQ(e.field(), "density");
  // The limits themselves are accepted.
  EXPECT_NO_THROW(WorldFromYamlString(gen + "seed: 2, obstacles: [0, 1000]}\n", "g.yaml"));

  e = ErrorOf(Replace(kMinimalWorld, "u: [0, -2, 0]", "u: [0, -20000, 0]"));
  EXPECT_EQ(e.record(), "surface 'wall'");
  EXPECT_EQ(e.field(), "corners");
  e = ErrorOf(Replace(kMinimalWorld, "position: [0, 0, 1]", "position: [0, 1e5, 1]"));
  EXPECT_EQ(e.field(), "position");
  // A checker of 0.1 mm cells on the 2 x 2 m wall: 4e8 landmarks.
  e = ErrorOf(Replace(kMinimalWorld, "cell: 0.5", "cell: 0.0001"));
  EXPECT_EQ(e.record(), "surface 'wall'");
  EXPECT_EQ(e.field(), "texture");
  EXPECT_NE(e.message().find("landmarks"), std::string::npos) << e.message();
  // Blobs at the maximum density on a 100 x 100 m wall: 5e8.
  e = ErrorOf(Replace(Replace(Replace(kMinimalWorld, "type: checker", "type: blobs, density: 1e4"),
                              "u: [0, -2, 0]", "u: [0, -100, 0]"),
                      "v: [0, 0, 2]", "v: [0, 0, 100]"));
  EXPECT_EQ(e.record(), "surface 'wall'");
  EXPECT_EQ(e.field(), "texture");
  // 5000 m at 1 mm texels: beyond the renderer's 2^22 texels per side.
  e = ErrorOf(Replace(Replace(kMinimalWorld, "texel_size: 0.01", "texel_size: 0.001"),
                      "u: [0, -2, 0]", "u: [0, -5000, 0]"));
  EXPECT_EQ(e.record(), "surface 'wall'");
  EXPECT_EQ(e.field(), "texel_size");
}

TEST(WorldYaml, BuiltinWorlds) {
  const World lab = LoadWorld("lab");
  EXPECT_EQ(lab.name, "lab");
  EXPECT_MATRIX_NEAR(lab.start_position, Eigen::Vector3d(0, 0, 1.2), 0);
  EXPECT_EQ(lab.start_yaw, 0.0);
  Eigen::Vector3d lo, hi;
  lab.Bounds(&lo, &hi);
  EXPECT_MATRIX_NEAR(hi - lo, Eigen::Vector3d(8, 6, 3), 1e-12);
  EXPECT_EQ(lo.z(), 0.0);
  // The start is collision-free.
  EXPECT_FALSE(CheckCollision(lab, lab.start_position, 0.3).collides);

  const World stairs = LoadWorld("stairs");
  stairs.Bounds(&lo, &hi);
  EXPECT_EQ(lo.z(), 0.0);
  // The upper level: a ray down at x = 8 hits z = 1.5; at x = 0 the floor.
  auto hit = CastRay(stairs, Eigen::Vector3d(8, 0, 3), Eigen::Vector3d(0, 0, -1));
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->t, 1.5, 1e-12);
  hit = CastRay(stairs, Eigen::Vector3d(0, 0, 3), Eigen::Vector3d(0, 0, -1));
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->t, 3.0, 1e-12);
  EXPECT_FALSE(CheckCollision(stairs, stairs.start_position, 0.3).collides);

  EXPECT_THROW(LoadWorld("no-such-world"), InputError);
}

// The texture-sensitivity variants of the flight experiments (lab_rich,
// stairs_rich) are their base worlds with the same surfaces and about four
// times the marks on the surfaces named in their headers.
TEST(WorldYaml, RichVariantsKeepTheGeometryAndMultiplyTheMarks) {
  struct Case {
    std::string base, rich;
    std::vector<std::string> multiplied;  // surfaces whose marks are 4x
  };
  for (const Case& c : {Case{"lab", "lab_rich", {"room"}},
                        Case{"stairs", "stairs_rich", {"frame", "step05", "upper_level"}}}) {
    SCOPED_TRACE(c.rich);
    const World base = LoadWorld(c.base);
    const World rich = LoadWorld(BuiltinWorldsDir() + "/" + c.rich + ".yaml");
    EXPECT_EQ(rich.name, c.rich);
    ASSERT_EQ(rich.surfaces.size(), base.surfaces.size());
    for (size_t i = 0; i < base.surfaces.size(); ++i) {
      EXPECT_EQ(rich.surfaces[i].name, base.surfaces[i].name);
      EXPECT_MATRIX_NEAR(rich.surfaces[i].origin, base.surfaces[i].origin, 0);
      EXPECT_EQ(rich.surfaces[i].size_u, base.surfaces[i].size_u);
      EXPECT_EQ(rich.surfaces[i].size_v, base.surfaces[i].size_v);
    }
    EXPECT_MATRIX_NEAR(rich.start_position, base.start_position, 0);
    const auto count = [](const World& w, const std::string& prefix) {
      size_t n = 0;
      for (const Landmark& l : SampleLandmarks(w))
        if (w.surfaces[l.surface].name.rfind(prefix, 0) == 0) ++n;
      return n;
    };
    for (const std::string& name : c.multiplied) {
      SCOPED_TRACE(name);
      const double nb = static_cast<double>(count(base, name));
      const double nr = static_cast<double>(count(rich, name));
      ASSERT_GT(nb, 10);
      EXPECT_GT(nr / nb, 3.0);
      EXPECT_LT(nr / nb, 5.0);
    }
  }
}

TEST(RandomWorld, SeededAndCollisionFreeStart) {
  RandomWorldOptions o;
  o.seed = 7;
  const World a = GenerateRandomWorld(o), b = GenerateRandomWorld(o);
  ASSERT_EQ(a.surfaces.size(), b.surfaces.size());
  for (size_t i = 0; i < a.surfaces.size(); ++i)
    EXPECT_EQ(a.surfaces[i].origin, b.surfaces[i].origin);
  o.seed = 8;
  const World c = GenerateRandomWorld(o);
  EXPECT_NE(a.surfaces[0].size_u, c.surfaces[0].size_u);
  for (uint64_t seed = 1; seed <= 30; ++seed) {
    o.seed = seed;
    const World w = GenerateRandomWorld(o);
    EXPECT_GE(w.surfaces.size(), 6u + 6u * static_cast<size_t>(o.min_obstacles));
    EXPECT_GT(CheckCollision(w, w.start_position, 0.3).distance, 0.5) << seed;
  }
  // Through the YAML generator with a seed override.
  const World r1 = LoadWorld("random", 5), r2 = LoadWorld("random", 5), r3 = LoadWorld("random", 6);
  EXPECT_EQ(r1.name, "random-5");
  EXPECT_EQ(r1.surfaces.size(), r2.surfaces.size());
  EXPECT_EQ(r1.surfaces[0].size_u, r2.surfaces[0].size_u);
  EXPECT_NE(r1.surfaces[0].size_u, r3.surfaces[0].size_u);
}

}  // namespace
}  // namespace amloc::sim
