#include "amloc/sim/world.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/parse.h"
#include "amloc/core/rng.h"

#ifndef AMLOC_WORLDS_DIR
#define AMLOC_WORLDS_DIR "datasets/worlds"
#endif

namespace amloc::sim {

std::string TextureTypeName(TextureType type) {
  switch (type) {
    case TextureType::kUniform: return "uniform";
    case TextureType::kBlobs: return "blobs";
    case TextureType::kChecker: return "checker";
    case TextureType::kNoise: return "noise";
    case TextureType::kMarks: return "marks";
    case TextureType::kImage: return "image";
  }
  return "?";
}

Surface Surface::FromEdges(const std::string& name, const Eigen::Vector3d& origin,
                           const Eigen::Vector3d& edge_u, const Eigen::Vector3d& edge_v,
                           int texture) {
  Surface s;
  s.name = name;
  s.origin = origin;
  s.size_u = edge_u.norm();
  s.size_v = edge_v.norm();
  THROW_CHECK_GT(s.size_u, 0.0);
  THROW_CHECK_GT(s.size_v, 0.0);
  s.u_axis = edge_u / s.size_u;
  s.v_axis = edge_v / s.size_v;
  THROW_CHECK_MSG(std::abs(s.u_axis.dot(s.v_axis)) < 1e-9, "edges of " << name
                                                                       << " not orthogonal");
  s.normal = s.u_axis.cross(s.v_axis);
  s.texture = texture;
  return s;
}

int World::AddTexture(const std::string& tex_name, const TextureSpec& spec) {
  textures.push_back({tex_name, spec});
  return static_cast<int>(textures.size()) - 1;
}

void World::AddPlane(const std::string& plane_name, const Eigen::Vector3d& origin,
                     const Eigen::Vector3d& edge_u, const Eigen::Vector3d& edge_v,
                     int texture) {
  surfaces.push_back(Surface::FromEdges(plane_name, origin, edge_u, edge_v, texture));
}

void World::AddBox(const std::string& box_name, const Eigen::Vector3d& lo,
                   const Eigen::Vector3d& hi, int texture) {
  const Eigen::Vector3d d = hi - lo;
  const Eigen::Vector3d ex(d.x(), 0, 0), ey(0, d.y(), 0), ez(0, 0, d.z());
  // Outward normals: u x v points away from the box.
  AddPlane(box_name + "/bottom", lo, ey, ex, texture);                          // -z
  AddPlane(box_name + "/top", lo + ez, ex, ey, texture);                        // +z
  AddPlane(box_name + "/-y", lo, ex, ez, texture);                              // -y
  AddPlane(box_name + "/+y", lo + ey + ex, -ex, ez, texture);                   // +y
  AddPlane(box_name + "/-x", lo + ey, -ey, ez, texture);                        // -x
  AddPlane(box_name + "/+x", lo + ex, ey, ez, texture);                         // +x
}

void World::AddRoom(const std::string& room_name, const Eigen::Vector3d& lo,
                    const Eigen::Vector3d& hi, int wall_texture, int floor_texture,
                    int ceiling_texture) {
  const Eigen::Vector3d d = hi - lo;
  const Eigen::Vector3d ex(d.x(), 0, 0), ey(0, d.y(), 0), ez(0, 0, d.z());
  // Inward normals; wall textures run horizontally along u with v up.
  AddPlane(room_name + "/floor", lo, ex, ey, floor_texture);            // +z
  AddPlane(room_name + "/ceiling", lo + ez, ey, ex, ceiling_texture);   // -z
  AddPlane(room_name + "/wall-y", lo + ex, -ex, ez, wall_texture);      // +y
  AddPlane(room_name + "/wall+y", lo + ey, ex, ez, wall_texture);       // -y
  AddPlane(room_name + "/wall-x", lo, ey, ez, wall_texture);            // +x
  AddPlane(room_name + "/wall+x", lo + ex + ey, -ey, ez, wall_texture); // -x
}

void World::Bounds(Eigen::Vector3d* lo, Eigen::Vector3d* hi) const {
  Eigen::Vector3d mn = Eigen::Vector3d::Constant(1e30), mx = Eigen::Vector3d::Constant(-1e30);
  for (const Surface& s : surfaces) {
    for (int i = 0; i < 4; ++i) {
      const Eigen::Vector3d p = s.PointAt((i & 1) ? s.size_u : 0.0, (i & 2) ? s.size_v : 0.0);
      mn = mn.cwiseMin(p);
      mx = mx.cwiseMax(p);
    }
  }
  if (surfaces.empty()) mn = mx = Eigen::Vector3d::Zero();
  *lo = mn;
  *hi = mx;
}

void World::Check() const {
  THROW_CHECK_GT(texel_size, 0.0);
  for (const Surface& s : surfaces) {
    THROW_CHECK_GE(s.texture, 0);
    THROW_CHECK_LT(s.texture, static_cast<int>(textures.size()));
    THROW_CHECK_GT(s.size_u, 0.0);
    THROW_CHECK_GT(s.size_v, 0.0);
  }
}

// ---- Geometry ----------------------------------------------------------------

std::optional<RayHit> IntersectSurface(const Surface& s, const Eigen::Vector3d& origin,
                                       const Eigen::Vector3d& direction, double t_min,
                                       double t_max) {
  const double nd = s.normal.dot(direction);
  if (std::abs(nd) < 1e-12) return std::nullopt;
  const Eigen::Vector3d rel = s.origin - origin;
  const double t = s.normal.dot(rel) / nd;
  if (!(t > t_min && t < t_max)) return std::nullopt;
  const Eigen::Vector3d q = origin + t * direction - s.origin;
  const double a = s.u_axis.dot(q), b = s.v_axis.dot(q);
  if (a < 0.0 || a > s.size_u || b < 0.0 || b > s.size_v) return std::nullopt;
  RayHit hit;
  hit.t = t;
  hit.a = a;
  hit.b = b;
  return hit;
}

std::optional<RayHit> CastRay(const World& world, const Eigen::Vector3d& origin,
                              const Eigen::Vector3d& direction, double t_min,
                              double t_max) {
  std::optional<RayHit> best;
  double limit = t_max;
  for (size_t i = 0; i < world.surfaces.size(); ++i) {
    auto hit = IntersectSurface(world.surfaces[i], origin, direction, t_min, limit);
    if (hit) {
      hit->surface = static_cast<int>(i);
      limit = hit->t;
      best = hit;
    }
  }
  return best;
}

bool SegmentBlocked(const World& world, const Eigen::Vector3d& from,
                    const Eigen::Vector3d& to, double tolerance) {
  const Eigen::Vector3d d = to - from;
  const double len = d.norm();
  if (len <= 2 * tolerance) return false;
  const Eigen::Vector3d dir = d / len;
  for (const Surface& s : world.surfaces) {
    if (IntersectSurface(s, from, dir, tolerance, len - tolerance)) return true;
  }
  return false;
}

double DistanceToSurface(const Surface& s, const Eigen::Vector3d& p,
                         Eigen::Vector3d* closest) {
  const Eigen::Vector3d q = p - s.origin;
  const double a = std::clamp(s.u_axis.dot(q), 0.0, s.size_u);
  const double b = std::clamp(s.v_axis.dot(q), 0.0, s.size_v);
  const Eigen::Vector3d x = s.PointAt(a, b);
  if (closest) *closest = x;
  return (p - x).norm();
}

CollisionResult CheckCollision(const World& world, const Eigen::Vector3d& centre,
                               double radius) {
  CollisionResult r;
  for (size_t i = 0; i < world.surfaces.size(); ++i) {
    const double d = DistanceToSurface(world.surfaces[i], centre);
    if (d < r.distance) {
      r.distance = d;
      r.surface = static_cast<int>(i);
    }
  }
  r.collides = r.surface >= 0 && r.distance < radius;
  return r;
}

// ---- Random worlds -------------------------------------------------------------

void RandomWorldOptions::Check() const {
  auto bad = [](const std::string& field, const std::string& msg) {
    throw InputError("random world options", "", field, msg);
  };
  const std::string extent = std::to_string(static_cast<int>(kMaxWorldExtent));
  if (!(min_size > 2.0 && max_size >= min_size && max_size <= kMaxWorldExtent))
    bad("size", "need 2 < min_size <= max_size <= " + extent);
  if (!(min_height > 1.5 && max_height >= min_height && max_height <= kMaxWorldExtent))
    bad("height", "need 1.5 < min_height <= max_height <= " + extent);
  if (!(min_obstacles >= 0 && max_obstacles >= min_obstacles &&
        max_obstacles <= kMaxRandomObstacles))
    bad("obstacles", "need 0 <= min_obstacles <= max_obstacles <= " +
                         std::to_string(kMaxRandomObstacles));
  if (!(max_obstacle_size >= 0.3 && max_obstacle_size <= kMaxWorldExtent))
    bad("max_obstacle_size", "must be in [0.3, " + extent + "]");
  if (!(start_clearance >= 0.0 && start_clearance <= kMaxWorldExtent))
    bad("start_clearance", "must be in [0, " + extent + "]");
  if (!(min_density >= 0.0 && max_density >= min_density && max_density <= 1e4))
    bad("density", "need 0 <= min_density <= max_density <= 1e4");
  if (!(texel_size > 0.0)) bad("texel_size", "must be > 0");
}

World GenerateRandomWorld(const RandomWorldOptions& o) {
  o.Check();
  Rng rng(o.seed);
  World w;
  w.name = "random-" + std::to_string(o.seed);
  w.description = "seeded random room with box obstacles";
  w.texel_size = o.texel_size;
  const double sx = rng.Uniform(o.min_size, o.max_size);
  const double sy = rng.Uniform(o.min_size, o.max_size);
  const double sz = rng.Uniform(o.min_height, o.max_height);
  // The start (0, 0, 1.2) sits off-centre inside the room.
  const double ox = rng.Uniform(0.3, 0.7) * sx, oy = rng.Uniform(0.3, 0.7) * sy;
  const Eigen::Vector3d lo(-ox, -oy, 0.0), hi(sx - ox, sy - oy, sz);
  w.start_position = Eigen::Vector3d(0, 0, std::min(1.2, 0.5 * sz));
  TextureSpec wall;
  wall.type = TextureType::kBlobs;
  wall.density = rng.Uniform(o.min_density, o.max_density);
  wall.base = rng.Uniform(0.35, 0.65);
  wall.contrast = rng.Uniform(0.2, 0.4);
  wall.seed = rng.UniformInt(1, 1 << 30);
  TextureSpec floor = wall;
  floor.density = 0.5 * wall.density;
  floor.seed = wall.seed + 1;
  TextureSpec ceiling;
  ceiling.type = TextureType::kNoise;
  ceiling.base = 0.8;
  ceiling.contrast = 0.05;
  ceiling.cell = 0.5;
  TextureSpec box = wall;
  box.density = rng.Uniform(o.min_density, o.max_density);
  box.base = rng.Uniform(0.2, 0.8);
  box.seed = wall.seed + 2;
  const int t_wall = w.AddTexture("wall", wall);
  const int t_floor = w.AddTexture("floor", floor);
  const int t_ceiling = w.AddTexture("ceiling", ceiling);
  const int t_box = w.AddTexture("box", box);
  w.AddRoom("room", lo, hi, t_wall, t_floor, t_ceiling);
  const int n = static_cast<int>(rng.UniformInt(o.min_obstacles, o.max_obstacles));
  int placed = 0;
  for (int attempt = 0; attempt < 50 * (n + 1) && placed < n; ++attempt) {
    const double fx = rng.Uniform(0.3, o.max_obstacle_size);
    const double fy = rng.Uniform(0.3, o.max_obstacle_size);
    const double h = rng.Uniform(0.3, sz);
    const double x0 = rng.Uniform(lo.x(), hi.x() - fx);
    const double y0 = rng.Uniform(lo.y(), hi.y() - fy);
    // Horizontal distance from the start to the footprint rectangle.
    const double dx = std::max({x0 - 0.0, 0.0 - (x0 + fx), 0.0});
    const double dy = std::max({y0 - 0.0, 0.0 - (y0 + fy), 0.0});
    if (std::hypot(dx, dy) < o.start_clearance) continue;
    w.AddBox("obstacle" + std::to_string(placed), Eigen::Vector3d(x0, y0, 0.0),
             Eigen::Vector3d(x0 + fx, y0 + fy, h), t_box);
    ++placed;
  }
  return w;
}

// ---- YAML ----------------------------------------------------------------------

namespace {

class YamlContext {
 public:
  explicit YamlContext(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void Fail(const std::string& key_path, const std::string& field,
                         const std::string& message) const {
    throw InputError(source_, "key " + key_path, field, message);
  }

  void CheckMap(const YAML::Node& node, const std::string& path) const {
    if (!node.IsMap()) Fail(path, path, "expected a mapping");
  }
  // Unknown keys are errors.
  void CheckKeys(const YAML::Node& node, const std::string& path,
                 const std::set<std::string>& allowed) const {
    CheckMap(node, path);
    for (const auto& kv : node) {
      const std::string key = kv.first.as<std::string>();
      if (!allowed.count(key)) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        Fail(Join(path, key), key, "unknown key (allowed: " + list + ")");
      }
    }
  }
  static std::string Join(const std::string& path, const std::string& key) {
    return path.empty() ? key : path + "." + key;
  }
  YAML::Node Required(const YAML::Node& node, const std::string& path,
                      const std::string& key) const {
    const YAML::Node v = node[key];
    if (!v) Fail(Join(path, key), key, "missing required key");
    return v;
  }
  std::string String(const YAML::Node& v, const std::string& path,
                     const std::string& key) const {
    if (!v.IsScalar()) Fail(Join(path, key), key, "expected a string");
    return v.Scalar();
  }
  double Double(const YAML::Node& v, const std::string& path, const std::string& key) const {
    if (!v.IsScalar()) Fail(Join(path, key), key, "expected a number");
    return ParseDouble(v.Scalar(), {source_, "key " + Join(path, key)}, key);
  }
  int64_t Int(const YAML::Node& v, const std::string& path, const std::string& key) const {
    if (!v.IsScalar()) Fail(Join(path, key), key, "expected an integer");
    return ParseInt(v.Scalar(), {source_, "key " + Join(path, key)}, key);
  }
  Eigen::Vector3d Vec3(const YAML::Node& v, const std::string& path,
                       const std::string& key) const {
    if (!v.IsSequence() || v.size() != 3)
      Fail(Join(path, key), key, "expected a list of 3 numbers");
    Eigen::Vector3d out;
    for (int i = 0; i < 3; ++i)
      out[i] = Double(v[i], Join(path, key) + "[" + std::to_string(i) + "]", key);
    return out;
  }
  double OptDouble(const YAML::Node& node, const std::string& path, const std::string& key,
                   double def) const {
    const YAML::Node v = node[key];
    return v ? Double(v, path, key) : def;
  }
  const std::string& source() const { return source_; }

 private:
  std::string source_;
};

TextureSpec ParseTexture(const YamlContext& y, const YAML::Node& node, const std::string& path,
                         const std::string& base_dir) {
  y.CheckKeys(node, path,
              {"type", "base", "contrast", "density", "radius", "shapes", "cell", "marks",
               "path", "tile", "feature_density", "seed"});
  TextureSpec t;
  const std::string type = y.String(y.Required(node, path, "type"), path, "type");
  if (type == "uniform") t.type = TextureType::kUniform;
  else if (type == "blobs") t.type = TextureType::kBlobs;
  else if (type == "checker") t.type = TextureType::kChecker;
  else if (type == "noise") t.type = TextureType::kNoise;
  else if (type == "marks") t.type = TextureType::kMarks;
  else if (type == "image") t.type = TextureType::kImage;
  else
    y.Fail(YamlContext::Join(path, "type"), "type",
           "unknown texture type '" + type + "' (uniform, blobs, checker, noise, marks, image)");
  t.base = y.OptDouble(node, path, "base", t.base);
  t.contrast = y.OptDouble(node, path, "contrast", t.contrast);
  t.density = y.OptDouble(node, path, "density", t.density);
  t.cell = y.OptDouble(node, path, "cell", t.cell);
  t.tile = y.OptDouble(node, path, "tile", t.tile);
  t.feature_density = y.OptDouble(node, path, "feature_density", t.feature_density);
  if (node["seed"]) {
    const int64_t s = y.Int(node["seed"], path, "seed");
    if (s < 0) y.Fail(YamlContext::Join(path, "seed"), "seed", "must be >= 0");
    t.seed = static_cast<uint64_t>(s);
  }
  if (const YAML::Node r = node["radius"]) {
    const std::string rp = YamlContext::Join(path, "radius");
    if (!r.IsSequence() || r.size() != 2) y.Fail(rp, "radius", "expected [min, max] (m)");
    t.radius_min = y.Double(r[0], rp, "radius");
    t.radius_max = y.Double(r[1], rp, "radius");
    if (!(t.radius_min > 0 && t.radius_max >= t.radius_min))
      y.Fail(rp, "radius", "need 0 < min <= max");
  }
  if (const YAML::Node s = node["shapes"]) {
    const std::string v = y.String(s, path, "shapes");
    if (v == "discs") t.shapes = BlobShapes::kDiscs;
    else if (v == "squares") t.shapes = BlobShapes::kSquares;
    else if (v == "mixed") t.shapes = BlobShapes::kMixed;
    else y.Fail(YamlContext::Join(path, "shapes"), "shapes", "expected discs, squares or mixed");
  }
  if (const YAML::Node m = node["marks"]) {
    const std::string mp = YamlContext::Join(path, "marks");
    if (!m.IsSequence()) y.Fail(mp, "marks", "expected a list of [a, b, radius]");
    for (size_t i = 0; i < m.size(); ++i) {
      const Eigen::Vector3d v = y.Vec3(m[i], mp, "marks[" + std::to_string(i) + "]");
      if (!(v.z() > 0)) y.Fail(mp, "marks", "radius must be > 0");
      t.marks.push_back(v);
    }
  }
  if (const YAML::Node p = node["path"]) {
    std::filesystem::path ip(y.String(p, path, "path"));
    if (ip.is_relative()) ip = std::filesystem::path(base_dir) / ip;
    t.image_path = ip.string();
  }
  auto in01 = [&](double v, const char* key) {
    if (!(v >= 0.0 && v <= 1.0)) y.Fail(YamlContext::Join(path, key), key, "must be in [0, 1]");
  };
  in01(t.base, "base");
  in01(t.contrast, "contrast");
  auto nonneg = [&](double v, const char* key) {
    if (!(v >= 0.0)) y.Fail(YamlContext::Join(path, key), key, "must be >= 0");
  };
  nonneg(t.density, "density");
  nonneg(t.tile, "tile");
  nonneg(t.feature_density, "feature_density");
  if (!(t.cell > 0)) y.Fail(YamlContext::Join(path, "cell"), "cell", "must be > 0");
  if (t.density > 1e4) y.Fail(YamlContext::Join(path, "density"), "density", "must be <= 1e4");
  if (t.type == TextureType::kImage && t.image_path.empty())
    y.Fail(YamlContext::Join(path, "path"), "path", "an image texture needs 'path'");
  if (t.type == TextureType::kMarks && t.marks.empty())
    y.Fail(YamlContext::Join(path, "marks"), "marks", "a marks texture needs 'marks'");
  return t;
}

std::string Num(double v) {
  std::ostringstream o;
  o << std::setprecision(6) << v;
  return o.str();
}

// Upper bound of the landmarks the feature-level mode samples on `s`
// (sim/features.cc: a square blob adds up to four corners).
double LandmarkBound(const TextureSpec& spec, const Surface& s) {
  switch (spec.type) {
    case TextureType::kBlobs: return 5.0 * spec.density * s.Area();
    case TextureType::kMarks: return 5.0 * static_cast<double>(spec.marks.size());
    case TextureType::kChecker: return (s.size_u / spec.cell + 1) * (s.size_v / spec.cell + 1);
    default: return spec.feature_density * s.Area();
  }
}

// What a world file may ask of the simulator (world.h, "Limits"): beyond
// these a flight would exhaust memory or time sampling landmarks or baking
// textures instead of failing with one clear line.
void CheckWorldLimits(const World& w, const std::string& source) {
  auto fail = [&](const std::string& record, const std::string& field, const std::string& msg) {
    throw InputError(source, record, field, msg);
  };
  const std::string extent = std::to_string(static_cast<int>(kMaxWorldExtent));
  if (!(w.start_position.cwiseAbs().maxCoeff() <= kMaxWorldExtent))
    fail("key start", "position", "must lie within +-" + extent + " m");
  if (!std::isfinite(w.start_yaw)) fail("key start", "yaw_deg", "not a finite number");
  double landmarks = 0.0;
  for (const Surface& s : w.surfaces) {
    const std::string record = "surface '" + s.name + "'";
    for (const Eigen::Vector3d& corner : {s.PointAt(0, 0), s.PointAt(s.size_u, 0),
                                          s.PointAt(0, s.size_v), s.PointAt(s.size_u, s.size_v)})
      if (!(corner.cwiseAbs().maxCoeff() <= kMaxWorldExtent))
        fail(record, "corners", "must lie within +-" + extent + " m");
    const TextureSpec& spec = w.textures[static_cast<size_t>(s.texture)].spec;
    if (spec.type != TextureType::kUniform &&
        !(std::max(s.size_u, s.size_v) / w.texel_size < kMaxTexelsPerSide))
      fail(record, "texel_size",
           "the renderer bakes at most 2^22 texels per side (this surface at texel_size " +
               Num(w.texel_size) + " m needs " +
               Num(std::max(s.size_u, s.size_v) / w.texel_size) + ")");
    const double n = LandmarkBound(spec, s);
    landmarks += n;
    if (!(landmarks <= kMaxWorldLandmarks))
      fail(record, "texture",
           "texture '" + w.textures[static_cast<size_t>(s.texture)].name +
               "' asks for up to " + Num(n) + " landmarks here; a world may have " +
               Num(kMaxWorldLandmarks) + " in all");
  }
}

RandomWorldOptions ParseGenerator(const YamlContext& y, const YAML::Node& node,
                                  const std::string& path) {
  y.CheckKeys(node, path,
              {"type", "seed", "size", "height", "obstacles", "max_obstacle_size",
               "start_clearance", "density"});
  const std::string type = y.String(y.Required(node, path, "type"), path, "type");
  if (type != "random")
    y.Fail(YamlContext::Join(path, "type"), "type", "unknown generator '" + type + "'");
  RandomWorldOptions o;
  if (node["seed"]) {
    const int64_t s = y.Int(node["seed"], path, "seed");
    if (s < 0) y.Fail(YamlContext::Join(path, "seed"), "seed", "must be >= 0");
    o.seed = static_cast<uint64_t>(s);
  }
  auto range = [&](const char* key, double* lo, double* hi) {
    const YAML::Node r = node[key];
    if (!r) return;
    const std::string rp = YamlContext::Join(path, key);
    if (!r.IsSequence() || r.size() != 2) y.Fail(rp, key, "expected [min, max]");
    *lo = y.Double(r[0], rp, key);
    *hi = y.Double(r[1], rp, key);
  };
  range("size", &o.min_size, &o.max_size);
  range("height", &o.min_height, &o.max_height);
  range("density", &o.min_density, &o.max_density);
  double omin = o.min_obstacles, omax = o.max_obstacles;
  range("obstacles", &omin, &omax);
  if (omin != std::floor(omin) || omax != std::floor(omax))
    y.Fail(YamlContext::Join(path, "obstacles"), "obstacles", "expected integers");
  // Before the cast to int (a value beyond int's range is undefined there).
  if (!(omin >= 0 && omax >= omin && omax <= kMaxRandomObstacles))
    y.Fail(YamlContext::Join(path, "obstacles"), "obstacles",
           "need 0 <= min <= max <= " + std::to_string(kMaxRandomObstacles));
  o.min_obstacles = static_cast<int>(omin);
  o.max_obstacles = static_cast<int>(omax);
  o.max_obstacle_size = y.OptDouble(node, path, "max_obstacle_size", o.max_obstacle_size);
  o.start_clearance = y.OptDouble(node, path, "start_clearance", o.start_clearance);
  try {
    o.Check();
  } catch (const InputError& e) {
    y.Fail(YamlContext::Join(path, e.field()), e.field(), e.message());
  }
  return o;
}

}  // namespace

namespace {
World WorldFromYamlImpl(const std::string& text, const std::string& source) {
  YamlContext y(source);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(source, "line " + std::to_string(e.mark.line + 1), "",
                     "YAML syntax error: " + e.msg);
  }
  y.CheckKeys(root, "",
              {"format", "version", "name", "description", "texel_size", "start", "textures",
               "surfaces", "generator"});
  if (y.String(y.Required(root, "", "format"), "", "format") != "amloc-world")
    y.Fail("format", "format", "expected 'amloc-world'");
  if (y.Int(y.Required(root, "", "version"), "", "version") != 1)
    y.Fail("version", "version", "unsupported version (expected 1)");
  const std::string name = y.String(y.Required(root, "", "name"), "", "name");
  const std::string base_dir = std::filesystem::path(source).parent_path().string();

  World w;
  const bool has_generator = static_cast<bool>(root["generator"]);
  if (has_generator) {
    if (root["surfaces"] || root["textures"])
      y.Fail("generator", "generator", "a generator world has no 'surfaces' or 'textures'");
    RandomWorldOptions o = ParseGenerator(y, root["generator"], "generator");
    if (root["texel_size"]) o.texel_size = y.Double(root["texel_size"], "", "texel_size");
    if (!(o.texel_size > 0))
      y.Fail("texel_size", "texel_size", "must be > 0");
    w = GenerateRandomWorld(o);
  } else {
    w.name = name;
    w.texel_size = y.OptDouble(root, "", "texel_size", w.texel_size);
    if (!(w.texel_size >= 1e-4 && w.texel_size <= 1.0))
      y.Fail("texel_size", "texel_size", "must be in [1e-4, 1] m");
    const YAML::Node textures = y.Required(root, "", "textures");
    y.CheckMap(textures, "textures");
    for (const auto& kv : textures) {
      const std::string tname = kv.first.as<std::string>();
      w.AddTexture(tname, ParseTexture(y, kv.second, "textures." + tname, base_dir));
    }
    auto texture_index = [&](const YAML::Node& node, const std::string& path,
                             const std::string& key) {
      const std::string tname = y.String(y.Required(node, path, key), path, key);
      for (size_t i = 0; i < w.textures.size(); ++i)
        if (w.textures[i].name == tname) return static_cast<int>(i);
      y.Fail(YamlContext::Join(path, key), key, "unknown texture '" + tname + "'");
    };
    const YAML::Node surfaces = y.Required(root, "", "surfaces");
    if (!surfaces.IsSequence()) y.Fail("surfaces", "surfaces", "expected a list");
    for (size_t i = 0; i < surfaces.size(); ++i) {
      const std::string path = "surfaces[" + std::to_string(i) + "]";
      const YAML::Node s = surfaces[i];
      y.CheckMap(s, path);
      const std::string type = y.String(y.Required(s, path, "type"), path, "type");
      const std::string sname =
          s["name"] ? y.String(s["name"], path, "name") : type + std::to_string(i);
      if (type == "plane") {
        y.CheckKeys(s, path, {"type", "name", "origin", "u", "v", "texture"});
        const Eigen::Vector3d o = y.Vec3(y.Required(s, path, "origin"), path, "origin");
        const Eigen::Vector3d u = y.Vec3(y.Required(s, path, "u"), path, "u");
        const Eigen::Vector3d v = y.Vec3(y.Required(s, path, "v"), path, "v");
        if (!(u.norm() > 1e-6)) y.Fail(path + ".u", "u", "edge vector must be non-zero");
        if (!(v.norm() > 1e-6)) y.Fail(path + ".v", "v", "edge vector must be non-zero");
        if (std::abs(u.normalized().dot(v.normalized())) > 1e-9)
          y.Fail(path + ".v", "v", "edge vectors u and v must be orthogonal");
        w.AddPlane(sname, o, u, v, texture_index(s, path, "texture"));
      } else if (type == "box" || type == "room") {
        if (type == "box")
          y.CheckKeys(s, path, {"type", "name", "min", "max", "texture"});
        else
          y.CheckKeys(s, path,
                      {"type", "name", "min", "max", "texture", "floor_texture",
                       "ceiling_texture"});
        const Eigen::Vector3d lo = y.Vec3(y.Required(s, path, "min"), path, "min");
        const Eigen::Vector3d hi = y.Vec3(y.Required(s, path, "max"), path, "max");
        if (!((hi - lo).minCoeff() > 1e-6))
          y.Fail(path + ".max", "max", "max must exceed min in x, y and z");
        const int tex = texture_index(s, path, "texture");
        if (type == "box") {
          w.AddBox(sname, lo, hi, tex);
        } else {
          const int ft = s["floor_texture"] ? texture_index(s, path, "floor_texture") : tex;
          const int ct = s["ceiling_texture"] ? texture_index(s, path, "ceiling_texture") : tex;
          w.AddRoom(sname, lo, hi, tex, ft, ct);
        }
      } else {
        y.Fail(path + ".type", "type", "unknown surface type '" + type + "' (plane, box, room)");
      }
    }
  }
  w.name = has_generator ? name + "-" + w.name.substr(w.name.find('-') + 1) : name;
  if (root["description"]) w.description = y.String(root["description"], "", "description");
  if (const YAML::Node st = root["start"]) {
    y.CheckKeys(st, "start", {"position", "yaw_deg"});
    w.start_position = y.Vec3(y.Required(st, "start", "position"), "start", "position");
    w.start_yaw = y.OptDouble(st, "start", "yaw_deg", 0.0) * M_PI / 180.0;
  }
  CheckWorldLimits(w, source);
  w.Check();
  return w;
}
}  // namespace

World WorldFromYamlString(const std::string& text, const std::string& source) {
  try {
    return WorldFromYamlImpl(text, source);
  } catch (const YAML::Exception& e) {
    // E.g. a non-scalar mapping key: still one clear input error.
    throw InputError(source, "line " + std::to_string(e.mark.line + 1), "",
                     "unexpected YAML structure: " + e.msg);
  }
}

World WorldFromYamlFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "", "cannot open world file");
  std::stringstream ss;
  ss << in.rdbuf();
  return WorldFromYamlString(ss.str(), path);
}

std::string BuiltinWorldsDir() {
  if (const char* env = std::getenv("AMLOC_WORLDS"); env && *env) return env;
  return AMLOC_WORLDS_DIR;
}

World LoadWorld(const std::string& name_or_path, std::optional<uint64_t> seed_override) {
  namespace fs = std::filesystem;
  std::string path = name_or_path;
  if (!fs::is_regular_file(path)) {
    const fs::path p = fs::path(BuiltinWorldsDir()) / (name_or_path + ".yaml");
    if (name_or_path.find('/') != std::string::npos || !fs::is_regular_file(p))
      throw InputError(name_or_path, "", "world",
                       "neither a world file nor a built-in world in " + BuiltinWorldsDir());
    path = p.string();
  }
  if (!seed_override) return WorldFromYamlFile(path);
  // Re-run the generator with the new seed.
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  YAML::Node root;
  try {
    root = YAML::Load(ss.str());
  } catch (const YAML::Exception&) {
    return WorldFromYamlFile(path);  // reports the syntax error
  }
  if (root.IsMap() && root["generator"] && root["generator"].IsMap()) {
    root["generator"]["seed"] = *seed_override;
    YAML::Emitter e;
    e << root;
    World w = WorldFromYamlString(e.c_str(), path);
    return w;
  }
  return WorldFromYamlFile(path);
}

}  // namespace amloc::sim
