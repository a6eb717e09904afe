#include "amloc/occupancy/occupancy_map.h"

#include <cmath>
#include <set>
#include <sstream>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "amloc/core/rng.h"
#include "amloc/map/synthetic.h"
#include "common/test_util.h"

namespace amloc {
namespace {

// Log-odds sensor model, independently of OctoMap.
double Logit(double p) { return std::log(p / (1 - p)); }
double Prob(double l) { return 1.0 / (1.0 + std::exp(-l)); }

// Cell centres at 0.05 + 0.1 k for resolution 0.1.
Eigen::Vector3d C(int i, int j, int k) { return Eigen::Vector3d(i, j, k) * 0.1 + Eigen::Vector3d::Constant(0.05); }

TEST(GravityFrame, ZUpIsIdentityAndMatchesTheSyntheticCamera) {
  GravityFrame g;
  EXPECT_MATRIX_NEAR(g.world_from_gravity(), Eigen::Matrix3d::Identity(), 1e-12);
  const Rigid3d pose = g.HorizontalPose(Eigen::Vector3d(1, 2, 3), 0.0);
  const Eigen::Matrix3d r = pose.rotation.toRotationMatrix();
  // cam z = +x, cam x = -y, cam y = -z (synthetic.h's yaw-0 camera).
  EXPECT_MATRIX_NEAR(r.col(2), Eigen::Vector3d(1, 0, 0), 1e-12);
  EXPECT_MATRIX_NEAR(r.col(0), Eigen::Vector3d(0, -1, 0), 1e-12);
  EXPECT_MATRIX_NEAR(r.col(1), Eigen::Vector3d(0, 0, -1), 1e-12);
  EXPECT_MATRIX_NEAR(pose.translation, Eigen::Vector3d(1, 2, 3), 0.0);
}

TEST(GravityFrame, YawRoundTripsForATiltedUp) {
  const Eigen::Vector3d up = Eigen::Vector3d(0.1, -1.0, 0.3).normalized();
  GravityFrame g(up);
  const Eigen::Matrix3d w = g.world_from_gravity();
  EXPECT_MATRIX_NEAR((w.transpose() * w).eval(), Eigen::Matrix3d::Identity(), 1e-12);
  EXPECT_NEAR(w.determinant(), 1.0, 1e-12);
  EXPECT_MATRIX_NEAR(w.col(2), up, 1e-12);
  for (double yaw : {-3.0, -1.0, 0.0, 0.4, 2.5, M_PI}) {
    const Rigid3d pose = g.HorizontalPose(Eigen::Vector3d::Zero(), yaw);
    EXPECT_NEAR(WrapAngle(g.YawOf(pose) - yaw), 0.0, 1e-12);
    // The optical axis is horizontal and the image's down is -up.
    const Eigen::Matrix3d r = pose.rotation.toRotationMatrix();
    EXPECT_NEAR(r.col(2).dot(up), 0.0, 1e-12);
    EXPECT_MATRIX_NEAR(r.col(1), (-up).eval(), 1e-12);
  }
}

TEST(WrapAngle, WrapsIntoHalfOpenInterval) {
  EXPECT_NEAR(WrapAngle(3 * M_PI / 2), -M_PI / 2, 1e-12);
  EXPECT_NEAR(WrapAngle(-M_PI), M_PI, 1e-12);
  EXPECT_NEAR(WrapAngle(7.0), 7.0 - 2 * M_PI, 1e-12);
}

TEST(OccupancyMap, RayCarvesFreeCellsAndEndsInAnOccupiedCell) {
  OccupancyMap occ;
  occ.InsertRay(C(0, 0, 0), C(10, 0, 0));
  const double miss = Prob(Logit(0.4)), hit = Prob(Logit(0.7));
  for (int i = 0; i < 10; ++i) {
    EXPECT_NEAR(occ.Occupancy(C(i, 0, 0)), miss, 1e-6) << "cell " << i;
    EXPECT_FALSE(occ.IsOccupied(C(i, 0, 0)));
    EXPECT_TRUE(occ.IsKnown(C(i, 0, 0)));
  }
  EXPECT_NEAR(occ.Occupancy(C(10, 0, 0)), hit, 1e-6);
  EXPECT_TRUE(occ.IsOccupied(C(10, 0, 0)));
  // Unknown: the prior 0.5, neither free nor occupied.
  EXPECT_EQ(occ.Occupancy(C(0, 5, 0)), 0.5);
  EXPECT_FALSE(occ.IsKnown(C(0, 5, 0)));
  EXPECT_FALSE(occ.IsOccupied(C(0, 5, 0)));
  EXPECT_EQ(occ.Occupancy(C(11, 0, 0)), 0.5);  // behind the end point

  // A second ray to the same end: two hits, log-odds add up.
  occ.InsertRay(C(0, 0, 0), C(10, 0, 0));
  EXPECT_NEAR(occ.Occupancy(C(10, 0, 0)), Prob(2 * Logit(0.7)), 1e-6);
  // Many hits clamp at clamp_max.
  for (int n = 0; n < 20; ++n) occ.InsertRay(C(0, 0, 0), C(10, 0, 0));
  EXPECT_NEAR(occ.Occupancy(C(10, 0, 0)), 0.971, 1e-4);
  EXPECT_NEAR(occ.Occupancy(C(3, 0, 0)), 0.1192, 1e-4);
  EXPECT_EQ(occ.Stats().num_rays_inserted, 22u);
}

TEST(OccupancyMap, ScanOfOneKeyframeLikeOctomapRays) {
  OccupancyMap occ;
  occ.InsertScan(C(0, 0, 0), {C(5, 0, 0), C(0, 5, 0), C(0, 0, 5)});
  EXPECT_TRUE(occ.IsOccupied(C(5, 0, 0)));
  EXPECT_TRUE(occ.IsOccupied(C(0, 5, 0)));
  EXPECT_TRUE(occ.IsOccupied(C(0, 0, 5)));
  EXPECT_LT(occ.Occupancy(C(2, 0, 0)), 0.5);
  EXPECT_LT(occ.Occupancy(C(0, 3, 0)), 0.5);
  EXPECT_EQ(occ.Occupancy(C(2, 2, 2)), 0.5);
}

// A ray to a point outside the tree (+-2^15 cells: 3,276.8 m at 0.1 m; a
// point triangulated from almost no parallax) changes nothing and is not
// counted, as OctoMap drops it, but without OctoMap's warning on stderr for
// each (session 17: an ORB flight printed them by the hundred).
TEST(OccupancyMap, RaysEndingOutsideTheTreeAreDroppedSilently) {
  OccupancyMap occ;
  ::testing::internal::CaptureStderr();
  occ.InsertScan(C(0, 0, 0), {C(5, 0, 0), {7178.8, 2372.0, 243.3}});
  occ.InsertRay(C(0, 0, 0), {0.0, -4000.0, 0.0});
  const std::string err = ::testing::internal::GetCapturedStderr();
  EXPECT_EQ(err, "");
  EXPECT_EQ(occ.Stats().num_rays_inserted, 1u);
  EXPECT_TRUE(occ.IsOccupied(C(5, 0, 0)));
  EXPECT_FALSE(occ.IsKnown(C(0, -5, 0)));
  EXPECT_FALSE(occ.IsKnown(C(7, 2, 0)));
  // With max_range the ray is clipped first and carves up to it.
  OccupancyOptions o;
  o.max_range = 2.0;
  OccupancyMap clipped(o);
  clipped.InsertRay(C(0, 0, 0), {0.05, -4000.0, 0.05});
  EXPECT_EQ(clipped.Stats().num_rays_inserted, 1u);
  EXPECT_TRUE(clipped.IsKnown(C(0, -5, 0)));
  EXPECT_FALSE(clipped.IsOccupied(C(0, -5, 0)));
}

// A known free block with one occupied cell at index (10, 0, 0), i.e. the box
// [1.0, 1.1] x [0, 0.1] x [0, 0.1].
OccupancyMap FreeBlockWithOneObstacle() {
  OccupancyMap occ;
  Rigid3d start;  // identity: world_from_cam looking along +z
  start.translation = Eigen::Vector3d(0.5, 0.0, 0.0);
  occ.CarveFreeCuboid(GravityFrame().HorizontalPose(start.translation, 0.0), GravityFrame(),
                      Eigen::Vector3d(4.0, 4.0, 4.0));
  for (int n = 0; n < 8; ++n) occ.InsertRay(C(0, 0, 0), C(10, 0, 0));
  return occ;
}

TEST(OccupancyMap, CollisionIsTheMaxOverCellsTouchingTheVehicleBall) {
  const OccupancyMap occ = FreeBlockWithOneObstacle();
  const double obstacle = occ.Occupancy(C(10, 0, 0));
  const double free = 0.1192;
  EXPECT_GT(obstacle, 0.9);
  EXPECT_NEAR(occ.Occupancy(C(-5, 3, 2)), free, 1e-4);
  // Along x: the cell's face is at x = 1.0; the radius is 0.3.
  EXPECT_NEAR(occ.CollisionProbability(Eigen::Vector3d(0.71, 0.05, 0.05)), obstacle, 1e-9);
  EXPECT_NEAR(occ.CollisionProbability(Eigen::Vector3d(0.69, 0.05, 0.05)), free, 1e-4);
  // Diagonally from the cell's edge (x = 1.0, y = 0.0): a ball, not a cube.
  EXPECT_NEAR(occ.CollisionProbability(Eigen::Vector3d(0.8, -0.2, 0.05)), obstacle, 1e-9);  // 0.283
  EXPECT_NEAR(occ.CollisionProbability(Eigen::Vector3d(0.78, -0.22, 0.05)), free, 1e-4);    // 0.311
  // An explicit radius.
  EXPECT_NEAR(occ.CollisionProbability(Eigen::Vector3d(0.51, 0.05, 0.05), 0.5), obstacle, 1e-9);
  EXPECT_NEAR(occ.CollisionProbability(Eigen::Vector3d(0.95, 0.05, 0.05), 0.0), free, 1e-4);
  // Next to unknown space: the prior counts.
  EXPECT_NEAR(occ.CollisionProbability(Eigen::Vector3d(0.5, 1.9, 0.0)), 0.5, 1e-12);
}

TEST(OccupancyMap, TrajectoryCollisionSamplesAtHalfTheResolution) {
  const OccupancyMap occ = FreeBlockWithOneObstacle();
  const double obstacle = occ.Occupancy(C(10, 0, 0));
  // Passing 0.25 from the face: collides somewhere in the middle only.
  EXPECT_NEAR(occ.TrajectoryCollisionProbability({0.75, -1.0, 0.05}, {0.75, 1.0, 0.05}), obstacle,
              1e-9);
  EXPECT_NEAR(occ.CollisionProbability(Eigen::Vector3d(0.75, -1.0, 0.05)), 0.1192, 1e-4);
  // Passing 0.35 from the face: free all along.
  EXPECT_NEAR(occ.TrajectoryCollisionProbability({0.65, -1.0, 0.05}, {0.65, 1.0, 0.05}), 0.1192,
              1e-4);
  // A grazing pass 0.29 from the cell's edge, only at one point of a long
  // segment: x = 0.79, and y crossing 0 between samples would be missed by a
  // coarse spacing; with <= 0.05 m spacing the closest sample is <= 0.025 off.
  EXPECT_NEAR(occ.TrajectoryCollisionProbability({0.75, -2.0, 0.05}, {0.75, 1.973, 0.05}),
              obstacle, 1e-9);
}

TEST(OccupancyMap, InitialFreeCuboidFollowsTheStartYaw) {
  OccupancyOptions o;
  OccupancyMap occ(o);
  const GravityFrame g;
  const size_t n = occ.CarveFreeCuboid(g.HorizontalPose({0, 0, 1.2}, 0.0), g, o.initial_free_size);
  EXPECT_EQ(n, 12u * 16u * 20u);  // 1.2 x 1.6 x 2 m at 0.1 m, aligned to the cells
  EXPECT_NEAR(occ.Occupancy({0.55, 0.75, 2.15}), o.initial_free_probability, 1e-6);
  EXPECT_NEAR(occ.Occupancy({-0.55, -0.75, 0.25}), o.initial_free_probability, 1e-6);
  EXPECT_EQ(occ.Occupancy({0.65, 0.0, 1.25}), 0.5);
  EXPECT_EQ(occ.Occupancy({0.0, 0.85, 1.25}), 0.5);
  EXPECT_EQ(occ.Occupancy({0.0, 0.0, 2.25}), 0.5);
  EXPECT_NEAR(occ.Occupancy({0.05, 0.75, 1.25}), o.initial_free_probability, 1e-6);

  // Turned by 90 degrees: forward is +y, so y is limited to +-0.6.
  OccupancyMap turned(o);
  turned.CarveFreeCuboid(g.HorizontalPose({0, 0, 1.2}, M_PI / 2), g, o.initial_free_size);
  EXPECT_EQ(turned.Occupancy({0.05, 0.75, 1.25}), 0.5);
  EXPECT_NEAR(turned.Occupancy({0.75, 0.05, 1.25}), o.initial_free_probability, 1e-6);
}

// The synthetic room with sparse texture seen by 6 keyframes.
Map SparseRoomOfSixKeyframes() {
  SynthOptions so;
  so.texture = TextureDensity::kSparse;
  so.num_keyframes = 6;
  return SynthesizeRoom(so).map;
}

TEST(OccupancyMap, FromMapIsIncrementalAndEqualsAFullBuild) {
  const Map full = SparseRoomOfSixKeyframes();
  OccupancyOptions o;
  const OccupancyMap built = OccupancyMap::FromMap(full, o);
  EXPECT_EQ(built.Stats().num_keyframes_inserted, 6u);

  // Same snapshot grown in two steps.
  Map partial = full;
  std::vector<keyframe_t> ids;
  for (const auto& [id, kf] : full.keyframes()) ids.push_back(id);
  for (size_t i = 3; i < ids.size(); ++i) partial.DeleteKeyframe(ids[i]);
  OccupancyMap grown = OccupancyMap::FromMap(partial, o);
  EXPECT_EQ(grown.Stats().num_keyframes_inserted, 3u);
  EXPECT_EQ(grown.InsertKeyframes(full), 3u);
  EXPECT_EQ(grown.InsertKeyframes(full), 0u);  // nothing new
  // DeleteKeyframe keeps the other keyframes' features, so both trees
  // integrated the same scans in the same order.
  Rng rng(3);
  int known = 0;
  for (int n = 0; n < 2000; ++n) {
    const Eigen::Vector3d p(rng.Uniform(-4, 4), rng.Uniform(-3, 3), rng.Uniform(0, 3));
    ASSERT_NEAR(grown.Occupancy(p), built.Occupancy(p), 1e-6) << p.transpose();
    known += built.IsKnown(p);
  }
  EXPECT_GT(known, 100);  // the rays carved a real part of the room
  // The walls are occupied where points are, the keyframe centres are free.
  // The vehicle was at each keyframe: its ball is free.
  for (const auto& [id, kf] : full.keyframes()) {
    EXPECT_LE(built.CollisionProbability(kf.Centre()), 0.1193);
  }
  // Without the keyframe balls, unknown space behind the cameras is within
  // the vehicle radius of some keyframe.
  o.keyframe_free_radius = 0.0;
  const OccupancyMap rays_only = OccupancyMap::FromMap(full, o);
  double worst = 0;
  for (const auto& [id, kf] : full.keyframes()) {
    worst = std::max(worst, rays_only.CollisionProbability(kf.Centre()));
  }
  EXPECT_GE(worst, 0.5);
  int occupied = 0;
  for (const auto& [id, pt] : full.points()) occupied += built.IsOccupied(pt.xyz);
  EXPECT_GT(occupied, int(full.points().size() * 9 / 10));
}

// A SLAM triangulates a point between a keyframe already in the tree and a
// newer one: the old keyframe's ray to it comes with the next InsertKeyframes.
TEST(OccupancyMap, PointsTriangulatedLaterGetTheirRaysFromOlderKeyframes) {
  const Map full = SparseRoomOfSixKeyframes();
  OccupancyOptions o;
  const OccupancyMap built = OccupancyMap::FromMap(full, o);

  // The first snapshot: keyframes 1-3 without the points they share with
  // keyframes 4-6 (those come later, with the newer keyframes).
  std::vector<keyframe_t> ids;
  for (const auto& [id, kf] : full.keyframes()) ids.push_back(id);
  const std::set<keyframe_t> later(ids.begin() + 3, ids.end());
  Map partial = full;
  size_t shared_rays = 0;  // observations by keyframes 1-3 of the removed points
  std::vector<point3D_t> removed;
  for (const auto& [pid, pt] : full.points()) {
    bool seen_later = false;
    size_t early = 0;
    for (const TrackElement& e : pt.track) {
      if (later.count(e.keyframe_id)) seen_later = true; else ++early;
    }
    if (!seen_later || early == 0) continue;
    removed.push_back(pid);
    shared_rays += early;
  }
  for (const point3D_t pid : removed) partial.DeletePoint(pid);
  for (const keyframe_t id : later) partial.DeleteKeyframe(id);
  ASSERT_GT(shared_rays, 20u);

  OccupancyMap grown = OccupancyMap::FromMap(partial, o);
  EXPECT_EQ(grown.Stats().num_late_rays_inserted, 0u);
  EXPECT_EQ(grown.InsertKeyframes(full), 3u);
  EXPECT_EQ(grown.Stats().num_late_rays_inserted, shared_rays);
  EXPECT_EQ(grown.Stats().num_rays_inserted, built.Stats().num_rays_inserted);
  EXPECT_EQ(grown.InsertKeyframes(full), 0u);  // nothing new, no ray twice
  EXPECT_EQ(grown.Stats().num_rays_inserted, built.Stats().num_rays_inserted);

  // Every cell is known exactly when it is in the one-shot build, and free or
  // occupied as there (the order of the scans differs, so a cell's log-odds
  // may differ where clamping met it).
  Rng rng(5);
  int mismatched = 0, known = 0;
  for (int n = 0; n < 4000; ++n) {
    const Eigen::Vector3d p(rng.Uniform(-4, 4), rng.Uniform(-3, 3), rng.Uniform(0, 3));
    ASSERT_EQ(grown.IsKnown(p), built.IsKnown(p)) << p.transpose();
    mismatched += grown.IsOccupied(p) != built.IsOccupied(p);
    known += built.IsKnown(p);
  }
  EXPECT_GT(known, 100);
  EXPECT_LE(mismatched, 4000 / 100);
  // Without the late rays (each keyframe's scan only when it is new) the
  // tree misses cells that only the old keyframes' rays to the later points
  // cross.
  OccupancyMap keyframes_only = OccupancyMap::FromMap(partial, o);
  for (const keyframe_t id : later) keyframes_only.InsertKeyframe(full, id);
  int unknown_without = 0;
  Rng rng2(5);
  for (int n = 0; n < 4000; ++n) {
    const Eigen::Vector3d p(rng2.Uniform(-4, 4), rng2.Uniform(-3, 3), rng2.Uniform(0, 3));
    unknown_without += built.IsKnown(p) && !keyframes_only.IsKnown(p);
  }
  EXPECT_GT(unknown_without, 0);
}

TEST(OccupancyMap, KeyframeFreeBallSitsOnTheVehicleCentre) {
  // One keyframe without points at camera centre (0, 0, 1) looking along +x;
  // the vehicle centre 0.2 m behind the camera: (0, 0, -0.2) in the camera
  // frame (z forward), (-0.2, 0, 1) in the world.
  Map map;
  map.AddCamera(Camera::Pinhole(1, 640, 360, 500, 500, 320, 180));
  Keyframe kf;
  kf.id = 1;
  kf.camera_id = 1;
  kf.cam_from_world = GravityFrame().HorizontalPose(Eigen::Vector3d(0, 0, 1), 0.0).Inverse();
  map.AddKeyframe(kf);
  OccupancyOptions o;
  o.initial_free_space = false;
  const Eigen::Vector3d behind(-0.45, 0.0, 1.0);  // 0.25 m from the body, 0.45 m from the lens
  const Eigen::Vector3d ahead(0.25, 0.0, 1.0);    // 0.45 m from the body, 0.25 m from the lens
  const double free_p = o.initial_free_probability;
  {
    const OccupancyMap lens = OccupancyMap::FromMap(map, o);
    EXPECT_NEAR(lens.Occupancy(ahead), free_p, 1e-4);
    EXPECT_FALSE(lens.IsKnown(behind));
  }
  o.keyframe_free_centre_in_cam = Eigen::Vector3d(0, 0, -0.2);
  const OccupancyMap body = OccupancyMap::FromMap(map, o);
  EXPECT_NEAR(body.Occupancy(behind), free_p, 1e-4);
  EXPECT_FALSE(body.IsKnown(ahead));
  // The vehicle ball at its centre is free; at the lens it reaches unknown cells.
  EXPECT_LE(body.CollisionProbability(Eigen::Vector3d(-0.2, 0, 1)), free_p + 1e-4);
  EXPECT_EQ(body.CollisionProbability(Eigen::Vector3d(0, 0, 1)), 0.5);
  o.keyframe_free_centre_in_cam.x() = std::nan("");
  EXPECT_NE(o.Check().find("keyframe_free_centre_in_cam"), std::string::npos);
}

TEST(OccupancyMap, BinaryRoundTripKeepsTheMaximumLikelihoodState) {
  OccupancyMap occ;
  occ.InsertRay(C(0, 0, 0), C(10, 0, 0));
  std::stringstream s;
  occ.WriteBinary(s);
  const OccupancyMap back = OccupancyMap::ReadBinary(s, "memory");
  EXPECT_DOUBLE_EQ(back.options().resolution, 0.1);
  EXPECT_NEAR(back.Occupancy(C(10, 0, 0)), 0.971, 1e-4);
  EXPECT_NEAR(back.Occupancy(C(5, 0, 0)), 0.1192, 1e-4);
  EXPECT_EQ(back.Occupancy(C(5, 5, 0)), 0.5);
  EXPECT_EQ(back.Stats().num_leaves, occ.Stats().num_leaves);

  std::stringstream bad("# not an octomap\nres nope\n");
  EXPECT_THROW(OccupancyMap::ReadBinary(bad, "bad.bt"), InputError);
  amloc::testing::TempDir dir;
  occ.WriteBinary(dir.File("t.bt"));
  EXPECT_TRUE(OccupancyMap::ReadBinary(dir.File("t.bt")).IsOccupied(C(10, 0, 0)));
  EXPECT_THROW(OccupancyMap::ReadBinary(dir.File("missing.bt")), InputError);
}

// The InputError of reading `bytes` as a .bt file (fails the test if none).
InputError BtErrorOf(const std::string& bytes) {
  std::istringstream in(bytes);
  try {
    OccupancyMap::ReadBinary(in, "bad.bt");
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError";
  return InputError("", "", "", "");
}

// Found by fuzz/fuzz_octomap.cc: liboctomap's node reader recursed on the
// stale bits of a truncated stream until memory ran out. ReadBinary now
// checks the node stream against the tree's 16 levels and the header's node
// count before liboctomap reads it.
TEST(OccupancyMap, ReadBinaryRejectsTruncatedAndCorruptedTrees) {
  OccupancyMap occ;
  occ.InsertRay(C(0, 0, 0), C(10, 0, 0));
  occ.InsertRay(C(0, 0, 0), C(0, 3, 1));
  std::ostringstream out;
  occ.WriteBinary(out);
  const std::string good = out.str();
  const size_t data = good.find("\ndata\n") + 6;
  ASSERT_GT(good.size(), data + 4);
  {
    std::istringstream in(good);
    EXPECT_EQ(OccupancyMap::ReadBinary(in, "good.bt").Stats().num_nodes, occ.Stats().num_nodes);
  }
  // Cut inside the node stream.
  InputError e = BtErrorOf(good.substr(0, good.size() - 3));
  EXPECT_EQ(e.field(), "children");
  EXPECT_NE(e.message().find("truncated"), std::string::npos) << e.message();
  // Every child an inner node (0xff 0xff) for the whole stream: 8 children
  // per level, which liboctomap followed past the data's end.
  const std::string header = good.substr(0, data);
  e = BtErrorOf(header + std::string(64, '\xff'));
  EXPECT_EQ(e.field(), "size");
  // The same bytes with a node count that allows them: the data ends first.
  std::string big = header;
  big.replace(big.find("size "), big.find('\n', big.find("size ")) - big.find("size "),
              "size 100000000");
  e = BtErrorOf(big + std::string(64, '\xff'));
  EXPECT_EQ(e.field(), "children");
  // A deep chain: one inner child per node, 17 levels.
  std::string chain;
  for (int i = 0; i < 17; ++i) chain += std::string("\x03\x00", 2);
  big.replace(big.find("size "), big.find('\n', big.find("size ")) - big.find("size "),
              "size 18");
  e = BtErrorOf(big + chain);
  EXPECT_NE(e.message().find("16 levels"), std::string::npos) << e.message();
  // Header fields.
  std::string tiny = good;
  tiny.replace(tiny.find("res "), tiny.find('\n', tiny.find("res ")) - tiny.find("res "),
               "res 1e-300");
  EXPECT_EQ(BtErrorOf(tiny).field(), "res");
  EXPECT_EQ(BtErrorOf(good.substr(0, data - 6)).field(), "data");
  std::string other = good;
  other.replace(other.find("id OcTree"), 9, "id ColorOcTree");
  EXPECT_EQ(BtErrorOf(other).field(), "id");
}

// The second fuzz find: liboctomap's header parser splits tokens, ReadBinary's
// check reads lines, so a "data" token inside another line made liboctomap
// start on bytes the check had skipped as a header line. ReadBinary now
// hands liboctomap a canonical header and the checked nodes only.
TEST(OccupancyMap, ReadBinaryReadsTheNodesItChecked) {
  OccupancyMap occ;
  occ.InsertRay(C(0, 0, 0), C(10, 0, 0));
  std::ostringstream out;
  occ.WriteBinary(out);
  std::string file = out.str();
  const size_t res_end = file.find('\n', file.find("res "));
  // "res 0.1 data", then a line of bytes that claim inner nodes everywhere.
  file.insert(res_end, " data\n" + std::string(64, '\xff'));
  std::istringstream in(file);
  const OccupancyMap back = OccupancyMap::ReadBinary(in, "odd.bt");
  EXPECT_EQ(back.Stats().num_nodes, occ.Stats().num_nodes);
  EXPECT_TRUE(back.IsOccupied(C(10, 0, 0)));
  std::ostringstream again;
  back.WriteBinary(again);
  EXPECT_EQ(again.str(), out.str());
}

TEST(CollisionField, GivesExactlyTheTreeAnswers) {
  SynthOptions so;
  so.texture = TextureDensity::kSparse;
  const Map map = SynthesizeRoom(so).map;
  const OccupancyMap occ = OccupancyMap::FromMap(map, OccupancyOptions());
  const Eigen::Vector3d lo(-1.5, -1.5, 0.2), hi(1.5, 1.5, 2.2);
  const CollisionField field(occ, lo, hi);
  EXPECT_GT(field.NumCells(), 30u * 30u * 20u);
  Rng rng(5);
  for (int n = 0; n < 3000; ++n) {
    // Inside the box and some outside (falls back to the tree).
    const Eigen::Vector3d p(rng.Uniform(-2.5, 2.5), rng.Uniform(-2.5, 2.5), rng.Uniform(0, 3));
    ASSERT_EQ(field.CollisionProbability(p), occ.CollisionProbability(p)) << p.transpose();
    ASSERT_EQ(field.CellOccupancy(occ.CellIndex(p)), occ.Occupancy(p)) << p.transpose();
  }
  EXPECT_EQ(field.TrajectoryCollisionProbability({-1, -1, 1}, {1, 1, 1.5}),
            occ.TrajectoryCollisionProbability({-1, -1, 1}, {1, 1, 1.5}));
}

// A field built with a default radius answers the radius-less queries with
// that ball (the planner's narrow-margin cycle), the explicit ones as given;
// a smaller ball is never more likely to collide, and somewhere near the
// walls it is strictly less.
TEST(CollisionField, DefaultRadiusIsTheBallOfTheQueriesWithoutOne) {
  SynthOptions so;
  so.texture = TextureDensity::kSparse;
  const Map map = SynthesizeRoom(so).map;
  OccupancyOptions oo;
  oo.vehicle_radius = 0.4;
  const OccupancyMap occ = OccupancyMap::FromMap(map, oo);
  const Eigen::Vector3d lo(-1.5, -1.5, 0.2), hi(1.5, 1.5, 2.2);
  const CollisionField narrow(occ, lo, hi, 0.25);
  const CollisionField wide(occ, lo, hi);
  Rng rng(9);
  int strictly_less = 0;
  for (int n = 0; n < 2000; ++n) {
    const Eigen::Vector3d p(rng.Uniform(-2.5, 2.5), rng.Uniform(-2.5, 2.5), rng.Uniform(0, 3));
    const double pn = narrow.CollisionProbability(p);
    ASSERT_EQ(pn, occ.CollisionProbability(p, 0.25)) << p.transpose();
    ASSERT_EQ(narrow.CollisionProbability(p, 0.4), occ.CollisionProbability(p)) << p.transpose();
    ASSERT_LE(pn, wide.CollisionProbability(p)) << p.transpose();
    strictly_less += pn < wide.CollisionProbability(p);
  }
  EXPECT_GT(strictly_less, 20);
  EXPECT_EQ(narrow.TrajectoryCollisionProbability({-1, -1, 1}, {1, 1, 1.5}),
            occ.TrajectoryCollisionProbability({-1, -1, 1}, {1, 1, 1.5}, 0.25));
}

// --- Sub-cell free evidence (OccupancyOptions::free_subcells).

// Bit of sub-cell (sx, sy, sz) in a cell's 4 x 4 x 4 mask.
uint64_t Bit(int sx, int sy, int sz) { return uint64_t(1) << (sx * 16 + sy * 4 + sz); }

OccupancyOptions SubcellOptions() {
  OccupancyOptions oo;
  oo.free_subcells = true;
  return oo;
}

TEST(OccupancySubcells, OffMeansEveryFreeCellIsVerified) {
  OccupancyMap occ;  // free_subcells off
  occ.InsertRay({-1, 0.0375, 0.0875}, {1, 0.0375, 0.0875});
  EXPECT_EQ(occ.SubcellMask({0, 0, 0}), ~uint64_t(0));
  EXPECT_EQ(occ.CellDanger({0, 0, 0}).mask, 0u);
  EXPECT_EQ(occ.Stats().num_subcell_masks, 0u);
}

// A ray along x at y = 0.0375 (sub-cell row 1) and z = 0.0875 (row 3) passes
// through sub-cells (0..3, 1, 3) of every cell it crosses.
TEST(OccupancySubcells, ARayMarksTheSubcellsItPassesThrough) {
  OccupancyMap occ(SubcellOptions());
  occ.InsertRay({-1, 0.0375, 0.0875}, {1, 0.0375, 0.0875});
  const uint64_t row = Bit(0, 1, 3) | Bit(1, 1, 3) | Bit(2, 1, 3) | Bit(3, 1, 3);
  for (int i = -10; i <= 9; ++i) EXPECT_EQ(occ.SubcellMask({i, 0, 0}), row) << i;
  // The end point's cell: the ray reaches x = 1 (its first sub-cell).
  EXPECT_EQ(occ.SubcellMask({10, 0, 0}), Bit(0, 1, 3));
  EXPECT_EQ(occ.SubcellMask({0, 1, 0}), ~uint64_t(0)) << "no mask: never touched";
  // A diagonal ray in the x-y plane from the cell's corner region.
  OccupancyMap diag(SubcellOptions());
  diag.InsertRay({0.01, 0.01, 0.01}, {0.09, 0.09, 0.01});
  // It passes through the sub-cells (k, k, 0), k = 0..3, and through their
  // shared corners, where the DDA may step along x or y first: every marked
  // sub-cell is in z row 0 and at most one step off the diagonal.
  const uint64_t m = diag.SubcellMask({0, 0, 0});
  for (int k = 0; k < 4; ++k) EXPECT_TRUE(m & Bit(k, k, 0)) << k;
  for (int b = 0; b < 64; ++b) {
    if (!(m & (uint64_t(1) << b))) continue;
    EXPECT_EQ(b & 3, 0) << b;
    EXPECT_LE(std::abs((b >> 4) - ((b >> 2) & 3)), 1) << b;
  }
}

// A ray beyond the tree's range (+-3276.8 m at 0.1 m cells) is dropped, as
// OctoMap drops it; with max_range only its first max_range metres count.
TEST(OccupancySubcells, FarRaysAreDroppedAndLongOnesTruncated) {
  OccupancyMap occ(SubcellOptions());
  occ.InsertRay({0.01, 0.01, 0.01}, {1e6, 0.01, 0.01});
  occ.InsertScan({0.01, 0.01, 0.01}, {{-5000, 0.01, 0.01}});
  EXPECT_EQ(occ.Stats().num_subcell_masks, 0u);
  EXPECT_FALSE(occ.IsKnown({0.05, 0.05, 0.05}));
  OccupancyOptions oo = SubcellOptions();
  oo.max_range = 1.0;
  OccupancyMap truncated(oo);
  truncated.InsertRay({0.0125, 0.0125, 0.0125}, {5.0125, 0.0125, 0.0125});
  EXPECT_EQ(truncated.SubcellMask({9, 0, 0}), Bit(0, 0, 0) | Bit(1, 0, 0) | Bit(2, 0, 0) | Bit(3, 0, 0));
  EXPECT_EQ(truncated.SubcellMask({10, 0, 0}), Bit(0, 0, 0)) << "the ray ends at x = 1.0125";
  EXPECT_EQ(truncated.SubcellMask({11, 0, 0}), ~uint64_t(0)) << "no mask beyond max_range";
}

// The keyframe free ball marks the sub-cells whose box it intersects. Ball
// of 0.12 m at the origin, cell (1, 0, 0) = [0.1, 0.2] x [0, 0.1]^2: only
// sub-cells with sx = 0 (x from 0.1) qualify, and of those the (sy, sz)
// with 0.1^2 + y^2 + z^2 <= 0.12^2 for the sub-cell's nearest y, z in
// {0, 0.025, 0.05, 0.075}: y^2 + z^2 <= 0.0044.
TEST(OccupancySubcells, AFreeBallMarksTheSubcellsItIntersects) {
  OccupancyMap occ(SubcellOptions());
  occ.CarveFreeBall({0, 0, 0}, 0.12);
  const uint64_t expected = Bit(0, 0, 0) | Bit(0, 0, 1) | Bit(0, 0, 2) | Bit(0, 1, 0) |
                            Bit(0, 1, 1) | Bit(0, 1, 2) | Bit(0, 2, 0) | Bit(0, 2, 1);
  EXPECT_EQ(occ.SubcellMask({1, 0, 0}), expected);
  // Cell (0, 0, 0): every sub-cell but the far corner (3, 3, 3), whose
  // nearest point (0.075, 0.075, 0.075) is 0.130 m away.
  EXPECT_EQ(occ.SubcellMask({0, 0, 0}), ~Bit(3, 3, 3));
}

// Horizontal rays at every sub-cell height from z = 0.0875 up fill the space
// above z = 0.075; below z = 0 nothing was seen. The cells of layer z = 0
// are free, but only their top sub-layer was verified: a ball reaching into
// the lower three sub-layers meets the unknown space below.
TEST(OccupancySubcells, UnverifiedSubcellsNextToUnknownCellsCountAsUnknown) {
  OccupancyMap on(SubcellOptions());
  OccupancyMap off;
  for (double z = 0.0875; z < 1.0; z += 0.025)
    for (double y = -0.4875; y < 0.5; y += 0.025) {
      on.InsertRay({-1, y, z}, {1, y, z});
      off.InsertRay({-1, y, z}, {1, y, z});
    }
  // Layer 0: free, verified in its top sub-layer only, the rest unverified
  // with the probability of the unknown cell below.
  EXPECT_LT(on.CellOccupancy({0, 0, 0}), 0.5);
  const uint64_t top = 0x8888888888888888ULL;  // sz = 3
  EXPECT_EQ(on.SubcellMask({0, 0, 0}), top);
  const SubcellDanger d = on.CellDanger({0, 0, 0});
  EXPECT_EQ(d.mask, ~top);
  EXPECT_EQ(d.value, 0.5);
  EXPECT_EQ(on.CellDanger({0, 0, 1}).mask, 0u) << "fully verified";
  // The ball of 0.3 m at height 0.39 reaches down to 0.09 (the verified
  // sub-layer [0.075, 0.1]); at 0.36, to 0.06 (the unverified one).
  const Eigen::Vector3d high(0.05, 0.05, 0.39), low(0.05, 0.05, 0.36);
  EXPECT_LT(on.CollisionProbability(high), 0.5);
  EXPECT_EQ(on.CollisionProbability(high), off.CollisionProbability(high));
  EXPECT_LT(off.CollisionProbability(low), 0.5) << "the cell test sees a free cell";
  EXPECT_EQ(on.CollisionProbability(low), 0.5);
  // The dense copy answers the same.
  const CollisionField field(on, {-0.5, -0.5, 0.0}, {0.5, 0.5, 0.8});
  EXPECT_EQ(field.CollisionProbability(high), on.CollisionProbability(high));
  EXPECT_EQ(field.CollisionProbability(low), 0.5);
  EXPECT_EQ(field.CellDanger({0, 0, 0}).mask, d.mask);
}

// A verified sub-layer is a wall: with rays at z = 0.0625 (sub-layer 2)
// only in layer 0 and the space above filled, the unverified sub-layers 0-1
// connect to the unknown cells below, sub-layer 3 only to verified free
// space, so it is not part of the danger.
TEST(OccupancySubcells, VerifiedSubcellsSeparateTheUnverifiedPart) {
  OccupancyMap occ(SubcellOptions());
  for (double y = -0.4875; y < 0.5; y += 0.025) {
    occ.InsertRay({-1, y, 0.0625}, {1, y, 0.0625});
    for (double z = 0.1125; z < 1.0; z += 0.025) occ.InsertRay({-1, y, z}, {1, y, z});
  }
  EXPECT_EQ(occ.SubcellMask({0, 0, 0}), 0x4444444444444444ULL);  // sz = 2
  const SubcellDanger d = occ.CellDanger({0, 0, 0});
  EXPECT_EQ(d.mask, 0x3333333333333333ULL);  // sz = 0, 1
  EXPECT_EQ(d.value, 0.5);
  // An occupied neighbour gives its probability: end points in cell (0, 0, -1).
  OccupancyMap hit(SubcellOptions());
  for (double y = 0.0125; y < 0.1; y += 0.025) hit.InsertRay({0.05, y, 0.0875}, {0.05, y, -0.05});
  EXPECT_GT(hit.CellOccupancy({0, 0, -1}), 0.5);
  EXPECT_EQ(hit.CellDanger({0, 0, 0}).value, hit.CellOccupancy({0, 0, -1}));
}

TEST(CollisionField, GivesExactlyTheTreeAnswersWithSubcells) {
  SynthOptions so;
  so.texture = TextureDensity::kSparse;
  const Map map = SynthesizeRoom(so).map;
  const OccupancyMap occ = OccupancyMap::FromMap(map, SubcellOptions());
  const OccupancyMap cells = OccupancyMap::FromMap(map, OccupancyOptions());
  EXPECT_GT(occ.Stats().num_subcell_masks, 1000u);
  const Eigen::Vector3d lo(-1.5, -1.5, 0.2), hi(1.5, 1.5, 2.2);
  const CollisionField field(occ, lo, hi);
  Rng rng(5);
  std::vector<Eigen::Vector3d> centres;
  for (const auto& [id, kf] : map.keyframes()) centres.push_back(kf.Centre());
  int stricter = 0, free_by_cells = 0;
  for (int n = 0; n < 3000; ++n) {
    // Uniform in the room and near the keyframes, where the space is free.
    const Eigen::Vector3d p =
        n % 2 ? Eigen::Vector3d(rng.Uniform(-2.5, 2.5), rng.Uniform(-2.5, 2.5), rng.Uniform(0, 3))
              : Eigen::Vector3d(centres[n / 2 % centres.size()] +
                                Eigen::Vector3d(rng.Uniform(-0.6, 0.6), rng.Uniform(-0.6, 0.6),
                                                rng.Uniform(-0.6, 0.6)));
    const double c = occ.CollisionProbability(p);
    free_by_cells += cells.CollisionProbability(p) < 0.5;
    ASSERT_EQ(field.CollisionProbability(p), c) << p.transpose();
    ASSERT_EQ(field.CellDanger(occ.CellIndex(p)).mask, occ.CellDanger(occ.CellIndex(p)).mask);
    // Same tree, so never less likely to collide than the cell test.
    ASSERT_GE(c, cells.CollisionProbability(p)) << p.transpose();
    stricter += c > cells.CollisionProbability(p);
  }
  EXPECT_GE(stricter, 5) << "of " << free_by_cells << " free by the cell test";
  EXPECT_EQ(field.TrajectoryCollisionProbability({-1, -1, 1}, {1, 1, 1.5}),
            occ.TrajectoryCollisionProbability({-1, -1, 1}, {1, 1, 1.5}));
  // subcells = false: the cell test of the same tree, in the map and in a
  // field built without them.
  const CollisionField cell_field(occ, lo, hi, std::nullopt, /*subcells=*/false);
  for (int n = 0; n < 500; ++n) {
    const Eigen::Vector3d p =
        centres[n % centres.size()] +
        Eigen::Vector3d(rng.Uniform(-0.6, 0.6), rng.Uniform(-0.6, 0.6), rng.Uniform(-0.6, 0.6));
    ASSERT_EQ(occ.CollisionProbability(p, std::nullopt, false), cells.CollisionProbability(p));
    ASSERT_EQ(cell_field.CollisionProbability(p), cells.CollisionProbability(p));
    ASSERT_EQ(field.CollisionProbability(p, std::nullopt, false), cells.CollisionProbability(p));
    ASSERT_EQ(cell_field.CellDanger(occ.CellIndex(p)).mask, 0u);
  }
  EXPECT_EQ(occ.TrajectoryCollisionProbability({-1, -1, 1}, {1, 1, 1.5}, std::nullopt, false),
            cells.TrajectoryCollisionProbability({-1, -1, 1}, {1, 1, 1.5}));
}

TEST(OccupancyOptions, CheckNamesBadValues) {
  OccupancyOptions o;
  EXPECT_EQ(o.Check(), "");
  o.resolution = 0;
  o.prob_hit = 0.3;
  const std::string s = o.Check();
  EXPECT_NE(s.find("resolution"), std::string::npos);
  EXPECT_NE(s.find("prob_hit"), std::string::npos);
}

}  // namespace
}  // namespace amloc
