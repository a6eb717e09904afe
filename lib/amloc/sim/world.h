// Simulated worlds: textured rectangles and axis-aligned boxes.
//
// Frame conventions: the world frame is z up with the floor at z = 0, units
// are metres. Every surface is a rectangle
//
//   X(a, b) = origin + a * u_hat + b * v_hat,   a in [0, size_u], b in [0, size_v]
//
// with orthonormal in-plane axes u_hat, v_hat and normal n = u_hat x v_hat.
// Surfaces are two-sided for rendering, ray casting and collisions; the normal
// only orients texture coordinates and the landmarks' viewing angle (the
// feature-level mode takes |cos|). A box (min, max corners) becomes its six
// faces with outward normals; a `room` becomes six faces with inward normals
// (floor, ceiling, four walls).
//
// Textures (texture coordinates (a, b) in metres on the surface):
//   uniform  constant grey `base`
//   blobs    `density` random marks per m^2 (discs and rotated squares, radius
//            uniform in [radius_min, radius_max]) of intensity base +/- u *
//            contrast with u uniform in [0.5, 1] and a random sign, on base;
//            seeded by `seed` (and the surface index, so every surface differs)
//   checker  squares of side `cell` alternating base +/- contrast
//   noise    fractal value noise: octaves of cell sizes cell, cell/2, ... down
//            to two texels, amplitudes halving, total amplitude `contrast`
//   marks    explicit discs [a, b, radius] (metres) of intensity base+contrast
//   image    a grey image file stretched over the surface (or tiled every
//            `tile` metres)
// Grey levels are in [0, 1] (rendered as 0..255).
//
// Landmarks (the feature-level mode and `amloc sim features`): the centres of
// blobs and marks, the inner corners of checkers, and for the other textures
// `feature_density` uniformly sampled points per m^2.
//
// YAML world file (`datasets/worlds/*.yaml`):
//   format: amloc-world          # required
//   version: 1                   # required
//   name: lab                    # required
//   description: "free text"     # optional
//   texel_size: 0.005            # optional, m per texel of baked textures
//   start: {position: [x, y, z], yaw_deg: 0}   # optional (default 0,0,1.2, 0)
//   textures:                    # named textures
//     wall: {type: blobs, base: 0.55, contrast: 0.35, density: 1.5,
//            radius: [0.03, 0.10], shapes: mixed, seed: 1}
//   surfaces:
//     - {type: room, min: [..], max: [..], texture: wall,
//        floor_texture: floor, ceiling_texture: ceil}
//     - {type: plane, name: poster, origin: [..], u: [..], v: [..], texture: t}
//     - {type: box, name: table, min: [..], max: [..], texture: t}
//   generator: {type: random, seed: 1, ...}    # alternative to surfaces
// A plane's `u` and `v` are its edge vectors (m), which must be orthogonal and
// non-zero. Unknown keys, missing keys, wrong types and bad numbers raise
// InputError(path, "key <path>", field, message).
//
// Limits (InputError(path, "surface '<name>'", field, message) beyond them):
// every corner and the start within +-kMaxWorldExtent (m) of the origin; at
// most 2^22 texels per side of a textured surface (the renderer's bake);
// at most kMaxWorldLandmarks landmarks the feature-level mode could sample
// (blobs: 5 x density x area, the corners of square marks included; marks: 5
// per mark; checker: (size / cell + 1)^2; the others: feature_density x
// area); a generator's room and obstacle sizes within kMaxWorldExtent and at
// most kMaxRandomObstacles obstacles. Without them (found while writing
// fuzz/fuzz_world.cc) a file could ask for 10^10 landmarks, or an obstacle
// count beyond int's range.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace amloc::sim {

// World limits (see "Limits" above).
constexpr double kMaxWorldExtent = 10000.0;   // m
constexpr double kMaxWorldLandmarks = 2e7;
constexpr double kMaxTexelsPerSide = 4194304.0;  // 2^22
constexpr int kMaxRandomObstacles = 1000;

enum class TextureType { kUniform, kBlobs, kChecker, kNoise, kMarks, kImage };
enum class BlobShapes { kDiscs, kSquares, kMixed };

std::string TextureTypeName(TextureType type);

struct TextureSpec {
  // Kind of procedural texture (see the header comment).
  TextureType type = TextureType::kUniform;
  // Background grey level in [0, 1].
  double base = 0.5;
  // Amplitude of the pattern in grey levels, in [0, 1].
  double contrast = 0.3;
  // kBlobs: marks per m^2 (>= 0). Barely textured ~ 1, richly textured ~ 30.
  double density = 2.0;
  // kBlobs: radius range (m), 0 < radius_min <= radius_max.
  double radius_min = 0.03;
  double radius_max = 0.10;
  // kBlobs: shape of the marks.
  BlobShapes shapes = BlobShapes::kMixed;
  // kChecker / kNoise: cell size (m), > 0.
  double cell = 0.25;
  // kMarks: discs (a, b, radius) in metres in the surface's texture frame.
  std::vector<Eigen::Vector3d> marks;
  // kImage: image file (grey; colour is converted), and the tile size (m); 0
  // stretches the image once over the whole surface.
  std::string image_path;
  double tile = 0.0;
  // Landmarks per m^2 for textures without natural landmarks (uniform, noise,
  // image); ignored for blobs, marks and checker.
  double feature_density = 0.0;
  // Seed of the random pattern (combined with the surface index).
  uint64_t seed = 1;
};

struct Surface {
  std::string name;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d u_axis = Eigen::Vector3d::UnitX();  // unit
  Eigen::Vector3d v_axis = Eigen::Vector3d::UnitY();  // unit
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // u_axis x v_axis
  double size_u = 1.0;  // m
  double size_v = 1.0;  // m
  int texture = 0;      // index into World::textures

  Eigen::Vector3d PointAt(double a, double b) const {
    return origin + a * u_axis + b * v_axis;
  }
  double Area() const { return size_u * size_v; }
  // Builds a surface from a corner and two orthogonal edge vectors.
  static Surface FromEdges(const std::string& name, const Eigen::Vector3d& origin,
                           const Eigen::Vector3d& edge_u, const Eigen::Vector3d& edge_v,
                           int texture);
};

struct NamedTexture {
  std::string name;
  TextureSpec spec;
};

struct World {
  std::string name;
  std::string description;
  // Baked-texture resolution (m per texel at mip level 0), > 0.
  double texel_size = 0.005;
  // Vehicle start (body origin, world frame) and yaw (rad, about +z, 0 = +x).
  Eigen::Vector3d start_position = Eigen::Vector3d(0, 0, 1.2);
  double start_yaw = 0.0;
  std::vector<NamedTexture> textures;
  std::vector<Surface> surfaces;

  // Adds a texture and returns its index.
  int AddTexture(const std::string& name, const TextureSpec& spec);
  // Adds one rectangle.
  void AddPlane(const std::string& name, const Eigen::Vector3d& origin,
                const Eigen::Vector3d& edge_u, const Eigen::Vector3d& edge_v, int texture);
  // Adds the six outward faces of the axis-aligned box [min, max].
  void AddBox(const std::string& name, const Eigen::Vector3d& min,
              const Eigen::Vector3d& max, int texture);
  // Adds the six inward faces of a room [min, max]: floor (z = min.z),
  // ceiling (z = max.z) and four walls.
  void AddRoom(const std::string& name, const Eigen::Vector3d& min,
               const Eigen::Vector3d& max, int wall_texture, int floor_texture,
               int ceiling_texture);

  // Axis-aligned bounding box of all surfaces.
  void Bounds(Eigen::Vector3d* min, Eigen::Vector3d* max) const;
  // Throws InternalError if an index or a size is out of range.
  void Check() const;
};

// ---- Geometry queries ------------------------------------------------------

struct RayHit {
  double t = 0.0;   // ray parameter: hit = origin + t * direction
  int surface = -1;
  double a = 0.0;   // texture coordinates of the hit (m)
  double b = 0.0;
};

// Intersection of the ray origin + t * direction (t in (t_min, t_max)) with
// the rectangle s: t = n . (o_s - origin) / (n . direction), then the hit's
// (a, b) = (u . (X - o_s), v . (X - o_s)) must lie in [0, size_u] x
// [0, size_v]. nullopt if parallel (|n . d| < 1e-12) or missed.
std::optional<RayHit> IntersectSurface(const Surface& s, const Eigen::Vector3d& origin,
                                       const Eigen::Vector3d& direction, double t_min,
                                       double t_max);
// Nearest hit over every surface of the world.
std::optional<RayHit> CastRay(const World& world, const Eigen::Vector3d& origin,
                              const Eigen::Vector3d& direction, double t_min = 1e-9,
                              double t_max = 1e30);
// Whether the open segment (from, to) is blocked by a surface, ignoring hits
// within `tolerance` (m) of either end.
bool SegmentBlocked(const World& world, const Eigen::Vector3d& from,
                    const Eigen::Vector3d& to, double tolerance = 1e-6);

// Euclidean distance from p to the rectangle s (clamp (a, b) to the
// rectangle, then |p - X(a, b)|). `closest` receives the nearest point.
double DistanceToSurface(const Surface& s, const Eigen::Vector3d& p,
                         Eigen::Vector3d* closest = nullptr);

struct CollisionResult {
  bool collides = false;
  // Distance from the sphere centre to the nearest surface (m), and that
  // surface (-1 for a world without surfaces).
  double distance = 1e30;
  int surface = -1;
};
// The vehicle sphere (centre, radius) against every surface: collides when
// the nearest surface is closer than `radius`.
CollisionResult CheckCollision(const World& world, const Eigen::Vector3d& centre,
                               double radius);

// ---- Loading -----------------------------------------------------------------

// Parses a YAML world description (see the header comment); `source` names it
// in errors and is the base for relative image paths.
World WorldFromYamlString(const std::string& text, const std::string& source);
World WorldFromYamlFile(const std::string& path);
// The folder of built-in worlds: $AMLOC_WORLDS if set, else the source tree's
// datasets/worlds.
std::string BuiltinWorldsDir();
// A world by name (`lab`, `stairs`, `random` -> BuiltinWorldsDir()/<name>.yaml)
// or by path to a YAML file. For a generator world, `seed_override` (if set)
// replaces the generator's seed. Throws InputError for unknown names.
World LoadWorld(const std::string& name_or_path,
                std::optional<uint64_t> seed_override = std::nullopt);

// ---- The random world generator --------------------------------------------

struct RandomWorldOptions {
  // Seed of every random choice (room size, obstacles, textures).
  uint64_t seed = 1;
  // Room extent ranges (m): x and y uniform in [min_size, max_size], height
  // uniform in [min_height, max_height].
  double min_size = 6.0;
  double max_size = 12.0;
  double min_height = 2.5;
  double max_height = 3.5;
  // Number of box obstacles, uniform in [min_obstacles, max_obstacles].
  int min_obstacles = 2;
  int max_obstacles = 8;
  // Obstacle footprint side (m) uniform in [0.3, max_obstacle_size]; height
  // uniform in [0.3, room height]; never within `start_clearance` (m) of the
  // start position (x = y = 0, z = 1.2) horizontally.
  double max_obstacle_size = 1.5;
  double start_clearance = 1.5;
  // Blob density range (marks / m^2) of walls, uniform per world.
  double min_density = 1.0;
  double max_density = 20.0;
  double texel_size = 0.005;

  void Check() const;
};
World GenerateRandomWorld(const RandomWorldOptions& options);

}  // namespace amloc::sim
