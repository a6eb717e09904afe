#include "amloc/occupancy/occupancy_map.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iomanip>
#include <limits>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

#include <octomap/OcTree.h>
#include <octomap/octomap.h>

#include "amloc/core/atomic_file.h"
#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"

namespace amloc {

namespace {

constexpr int kKeyOffset = 32768;  // OctoMap's tree_max_val for depth 16

double Logit(double p) { return std::log(p / (1.0 - p)); }

// Squared distance from p to the axis-aligned box [lo, lo + size]^3.
double SquaredDistanceToCell(const Eigen::Vector3d& p, const Eigen::Vector3d& lo, double size) {
  double d2 = 0.0;
  for (int a = 0; a < 3; ++a) {
    const double hi = lo[a] + size;
    const double d = p[a] < lo[a] ? lo[a] - p[a] : (p[a] > hi ? p[a] - hi : 0.0);
    d2 += d * d;
  }
  return d2;
}

// --- Sub-cell masks (OccupancyOptions::free_subcells): 4 x 4 x 4 sub-cells,
// bit sx * 16 + sy * 4 + sz.

constexpr int kSub = 4;
constexpr uint64_t kAllSubcells = ~uint64_t(0);

int FloorDiv(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

// The sub-cells on the face, edge or corner a cell shares with its neighbour
// at offset (dx, dy, dz), each in {-1, 0, 1}.
uint64_t BoundarySubcells(int dx, int dy, int dz) {
  const uint64_t x = dx < 0 ? 0x000000000000FFFFULL : (dx > 0 ? 0xFFFF000000000000ULL : kAllSubcells);
  const uint64_t y = dy < 0 ? 0x000F000F000F000FULL : (dy > 0 ? 0xF000F000F000F000ULL : kAllSubcells);
  const uint64_t z = dz < 0 ? 0x1111111111111111ULL : (dz > 0 ? 0x8888888888888888ULL : kAllSubcells);
  return x & y & z;
}

// The sub-cells of `open` that 6-connected paths inside `open` join to `seeds`.
uint64_t FloodSubcells(uint64_t seeds, uint64_t open) {
  uint64_t reach = seeds & open;
  while (true) {
    uint64_t grown = reach | ((reach & 0x7777777777777777ULL) << 1) |
                     ((reach & 0xEEEEEEEEEEEEEEEEULL) >> 1) |
                     ((reach & 0x0FFF0FFF0FFF0FFFULL) << 4) |
                     ((reach & 0xFFF0FFF0FFF0FFF0ULL) >> 4) | (reach << 16) | (reach >> 16);
    grown &= open;
    if (grown == reach) return reach;
    reach = grown;
  }
}

// The unverified part of cell `idx` (probability p, sub-cell mask `verified`);
// `prob` gives a neighbour's probability.
template <typename ProbFn>
SubcellDanger ComputeDanger(const Eigen::Vector3i& idx, double p, uint64_t verified,
                            const ProbFn& prob) {
  SubcellDanger danger;
  if (!(p < 0.5) || verified == kAllSubcells) return danger;
  const uint64_t open = ~verified;
  uint64_t seeds = 0;
  for (int dx = -1; dx <= 1; ++dx)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dz = -1; dz <= 1; ++dz) {
        if (dx == 0 && dy == 0 && dz == 0) continue;
        const uint64_t boundary = BoundarySubcells(dx, dy, dz) & open;
        if (boundary == 0) continue;
        const double pn = prob(Eigen::Vector3i(idx.x() + dx, idx.y() + dy, idx.z() + dz));
        if (!(pn >= 0.5)) continue;
        seeds |= boundary;
        danger.value = std::max(danger.value, pn);
      }
  if (seeds != 0) danger.mask = FloodSubcells(seeds, open);
  return danger;
}

// Whether B(p, sqrt(r2)) intersects a sub-cell of `mask` of the cell at cell_lo.
bool BallHitsSubcells(const Eigen::Vector3d& p, double r2, const Eigen::Vector3d& cell_lo,
                      double res, uint64_t mask) {
  const double h = res / kSub;
  while (mask != 0) {
    const int b = __builtin_ctzll(mask);
    mask &= mask - 1;
    const Eigen::Vector3d lo = cell_lo + h * Eigen::Vector3d(b >> 4, (b >> 2) & 3, b & 3);
    if (SquaredDistanceToCell(p, lo, h) <= r2) return true;
  }
  return false;
}

// P_coll(p) = max occupancy over the cells whose box intersects B(p, r), and
// over the unverified part of each such free cell that the ball intersects;
// `cell` maps an index to its probability, `danger` an index and that
// probability to the cell's SubcellDanger.
template <typename CellFn, typename DangerFn>
double BallMax(const Eigen::Vector3d& p, double r, double res, const CellFn& cell,
               const DangerFn& danger) {
  // Cell index as OctoMap's coordToKey computes it: floor(x * (1 / res)).
  const double factor = 1.0 / res;
  const Eigen::Vector3d lo_p = p.array() - r, hi_p = p.array() + r;
  Eigen::Vector3i lo, hi;
  for (int a = 0; a < 3; ++a) {
    lo[a] = static_cast<int>(std::floor(lo_p[a] * factor));
    hi[a] = static_cast<int>(std::floor(hi_p[a] * factor));
  }
  double best = 0.0;
  const double r2 = r * r;
  for (int i = lo.x(); i <= hi.x(); ++i) {
    for (int j = lo.y(); j <= hi.y(); ++j) {
      for (int k = lo.z(); k <= hi.z(); ++k) {
        const Eigen::Vector3d cell_lo(i * res, j * res, k * res);
        if (SquaredDistanceToCell(p, cell_lo, res) > r2) continue;
        const Eigen::Vector3i idx(i, j, k);
        const double pc = cell(idx);
        best = std::max(best, pc);
        if (!(pc < 0.5)) continue;
        const SubcellDanger d = danger(idx, pc);
        if (d.mask != 0 && d.value > best && BallHitsSubcells(p, r2, cell_lo, res, d.mask))
          best = d.value;
      }
    }
  }
  return best;
}

// The cell test: no unverified parts.
template <typename CellFn>
double BallMax(const Eigen::Vector3d& p, double r, double res, const CellFn& cell) {
  return BallMax(p, r, res, cell,
                 [](const Eigen::Vector3i&, double) { return SubcellDanger(); });
}

template <typename PointFn>
double SegmentMax(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double res,
                  const PointFn& at) {
  const double len = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / (0.5 * res))));
  double best = 0.0;
  for (int i = 0; i <= n; ++i) {
    best = std::max(best, at(a + (double(i) / n) * (b - a)));
  }
  return best;
}

}  // namespace

std::string OccupancyOptions::Check() const {
  std::ostringstream s;
  if (!(resolution > 0.0)) s << "resolution must be > 0; ";
  if (!(vehicle_radius >= 0.0)) s << "vehicle_radius must be >= 0; ";
  if (!(prob_hit > 0.5 && prob_hit < 1.0)) s << "prob_hit must be in (0.5, 1); ";
  if (!(prob_miss > 0.0 && prob_miss < 0.5)) s << "prob_miss must be in (0, 0.5); ";
  if (!(clamp_min > 0.0 && clamp_min < 0.5)) s << "clamp_min must be in (0, 0.5); ";
  if (!(clamp_max > 0.5 && clamp_max < 1.0)) s << "clamp_max must be in (0.5, 1); ";
  if (!(occupancy_threshold > 0.0 && occupancy_threshold < 1.0))
    s << "occupancy_threshold must be in (0, 1); ";
  if (!(initial_free_size.minCoeff() >= 0.0)) s << "initial_free_size must be >= 0; ";
  if (!(initial_free_probability > 0.0 && initial_free_probability < 0.5))
    s << "initial_free_probability must be in (0, 0.5); ";
  if (!(keyframe_free_radius >= 0.0)) s << "keyframe_free_radius must be >= 0; ";
  if (!keyframe_free_centre_in_cam.allFinite()) s << "keyframe_free_centre_in_cam must be finite; ";
  if (view_carving) {
    const std::string v = view_carving_params.Check();
    if (!v.empty()) s << "view_carving_params: " << v;
  }
  return s.str();
}

struct OccupancyMap::Impl {
  explicit Impl(double res) : tree(res) {}
  octomap::OcTree tree;

  bool Key(const Eigen::Vector3d& p, octomap::OcTreeKey* key) const {
    return tree.coordToKeyChecked(p.x(), p.y(), p.z(), *key);
  }
  double Prob(const octomap::OcTreeKey& key) const {
    const octomap::OcTreeNode* node = tree.search(key);
    return node ? node->getOccupancy() : 0.5;
  }
  double ProbIndex(const Eigen::Vector3i& idx) const {
    const Eigen::Vector3i k = idx.array() + kKeyOffset;
    if ((k.array() < 0).any() || (k.array() >= 2 * kKeyOffset).any()) return 0.5;
    return Prob(octomap::OcTreeKey(k.x(), k.y(), k.z()));
  }

  // Sub-cell masks (OccupancyOptions::free_subcells), by packed cell key.
  std::unordered_map<uint64_t, uint64_t> masks;

  static bool Pack(const Eigen::Vector3i& idx, uint64_t* packed) {
    const Eigen::Vector3i k = idx.array() + kKeyOffset;
    if ((k.array() < 0).any() || (k.array() >= 2 * kKeyOffset).any()) return false;
    *packed = (uint64_t(k.x()) << 32) | (uint64_t(k.y()) << 16) | uint64_t(k.z());
    return true;
  }
  static Eigen::Vector3i Unpack(uint64_t packed) {
    return Eigen::Vector3i(int((packed >> 32) & 0xFFFF), int((packed >> 16) & 0xFFFF),
                           int(packed & 0xFFFF)).array() - kKeyOffset;
  }
  uint64_t Mask(const Eigen::Vector3i& idx) const {
    uint64_t packed;
    if (!Pack(idx, &packed)) return kAllSubcells;
    const auto it = masks.find(packed);
    return it == masks.end() ? kAllSubcells : it->second;
  }
  void OrMask(const Eigen::Vector3i& idx, uint64_t bits) {
    uint64_t packed;
    if (Pack(idx, &packed)) masks[packed] |= bits;
  }
  // Marks the sub-cells the segment a -> b passes through (a 3D DDA at
  // resolution / 4, Amanatides & Woo).
  void MarkSegment(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double res) {
    const double h = res / kSub;
    Eigen::Vector3i cur, last, step;
    Eigen::Vector3d t_max, t_delta;
    const Eigen::Vector3d d = b - a;
    for (int i = 0; i < 3; ++i) {
      cur[i] = static_cast<int>(std::floor(a[i] / h));
      last[i] = static_cast<int>(std::floor(b[i] / h));
      step[i] = d[i] > 0 ? 1 : (d[i] < 0 ? -1 : 0);
      if (step[i] == 0) {
        t_max[i] = t_delta[i] = std::numeric_limits<double>::infinity();
      } else {
        const double boundary = (cur[i] + (step[i] > 0 ? 1 : 0)) * h;
        t_max[i] = (boundary - a[i]) / d[i];
        t_delta[i] = h / std::abs(d[i]);
      }
    }
    const int64_t max_steps = int64_t((last - cur).cwiseAbs().sum()) + 3;
    uint64_t cached_key = ~uint64_t(0);
    uint64_t* cached = nullptr;
    for (int64_t n = 0; n <= max_steps; ++n) {
      const Eigen::Vector3i cell(FloorDiv(cur.x(), kSub), FloorDiv(cur.y(), kSub),
                                 FloorDiv(cur.z(), kSub));
      uint64_t packed;
      if (Pack(cell, &packed)) {
        if (packed != cached_key) {
          cached = &masks[packed];
          cached_key = packed;
        }
        const Eigen::Vector3i s = cur - kSub * cell;
        *cached |= uint64_t(1) << (s.x() * 16 + s.y() * 4 + s.z());
      }
      if (cur == last) break;
      int axis = 0;
      if (t_max[1] < t_max[axis]) axis = 1;
      if (t_max[2] < t_max[axis]) axis = 2;
      if (t_max[axis] > 1.0) break;
      cur[axis] += step[axis];
      t_max[axis] += t_delta[axis];
    }
  }
};

OccupancyMap::OccupancyMap(const OccupancyOptions& options) : options_(options) {
  const std::string problems = options.Check();
  THROW_CHECK_MSG(problems.empty(), problems);
  impl_ = std::make_unique<Impl>(options.resolution);
  auto& t = impl_->tree;
  t.setProbHit(options.prob_hit);
  t.setProbMiss(options.prob_miss);
  t.setClampingThresMin(options.clamp_min);
  t.setClampingThresMax(options.clamp_max);
  t.setOccupancyThres(options.occupancy_threshold);
}

OccupancyMap::~OccupancyMap() = default;
OccupancyMap::OccupancyMap(OccupancyMap&&) noexcept = default;
OccupancyMap& OccupancyMap::operator=(OccupancyMap&&) noexcept = default;

OccupancyMap OccupancyMap::FromMap(const Map& map, const OccupancyOptions& options,
                                   const std::optional<Rigid3d>& start_world_from_cam) {
  OccupancyMap occ(options);
  if (options.initial_free_space) {
    std::optional<Rigid3d> start = start_world_from_cam;
    if (!start && !map.keyframes().empty()) {
      start = map.keyframes().begin()->second.cam_from_world.Inverse();
    }
    if (start) {
      occ.CarveFreeCuboid(*start, GravityFrame(map.metadata().up), options.initial_free_size);
    }
  }
  occ.InsertKeyframes(map);
  return occ;
}

size_t OccupancyMap::CarveFreeCuboid(const Rigid3d& start_world_from_cam,
                                     const GravityFrame& gravity, const Eigen::Vector3d& size) {
  const double yaw = gravity.YawOf(start_world_from_cam);
  // Box axes in world: forward, left, up.
  Eigen::Matrix3d axes;
  axes.col(0) = gravity.ToWorld(Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0));
  axes.col(1) = gravity.ToWorld(Eigen::Vector3d(-std::sin(yaw), std::cos(yaw), 0));
  axes.col(2) = gravity.up();
  const Eigen::Vector3d c = start_world_from_cam.translation;
  const Eigen::Vector3d half = 0.5 * size;
  // World AABB of the oriented box.
  const Eigen::Vector3d extent = axes.cwiseAbs() * half;
  const Eigen::Vector3i lo = CellIndex(c - extent), hi = CellIndex(c + extent);
  const float value = static_cast<float>(Logit(options_.initial_free_probability));
  size_t n = 0;
  for (int i = lo.x(); i <= hi.x(); ++i) {
    for (int j = lo.y(); j <= hi.y(); ++j) {
      for (int k = lo.z(); k <= hi.z(); ++k) {
        const Eigen::Vector3i idx(i, j, k);
        const Eigen::Vector3d local = axes.transpose() * (CellCentre(idx) - c);
        if ((local.cwiseAbs().array() > half.array()).any()) continue;
        const Eigen::Vector3i key = idx.array() + kKeyOffset;
        impl_->tree.setNodeValue(octomap::OcTreeKey(key.x(), key.y(), key.z()), value, true);
        if (options_.free_subcells) impl_->OrMask(idx, kAllSubcells);
        ++n;
      }
    }
  }
  impl_->tree.updateInnerOccupancy();
  return n;
}

void OccupancyMap::InsertScan(const Eigen::Vector3d& origin,
                              const std::vector<Eigen::Vector3d>& ends) {
  octomap::Pointcloud cloud;
  cloud.reserve(ends.size());
  for (const auto& e : ends) {
    // OctoMap drops a ray whose (clipped) end lies outside the tree, with a
    // warning on stderr per ray (a point triangulated kilometres away); so
    // do we, silently.
    if (!InTree(origin, e)) continue;
    cloud.push_back(float(e.x()), float(e.y()), float(e.z()));
  }
  impl_->tree.insertPointCloud(cloud, octomap::point3d(origin.x(), origin.y(), origin.z()),
                               options_.max_range, /*lazy_eval=*/false, /*discretize=*/false);
  if (options_.free_subcells) {
    for (const auto& e : ends) MarkRaySubcells(origin, e);
  }
  num_rays_ += cloud.size();
}

bool OccupancyMap::InTree(const Eigen::Vector3d& origin, const Eigen::Vector3d& end) const {
  const Eigen::Vector3d o = origin.cast<float>().cast<double>();
  Eigen::Vector3d e = end.cast<float>().cast<double>();
  const double length = (e - o).norm();
  if (options_.max_range > 0.0 && length > options_.max_range)
    e = o + (e - o) * (options_.max_range / length);
  const double range = kKeyOffset * options_.resolution;
  return o.cwiseAbs().maxCoeff() < range && e.cwiseAbs().maxCoeff() < range;
}

void OccupancyMap::InsertRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& end) {
  if (!InTree(origin, end)) return;  // as OctoMap, without its warning
  impl_->tree.insertRay(octomap::point3d(origin.x(), origin.y(), origin.z()),
                        octomap::point3d(end.x(), end.y(), end.z()), options_.max_range);
  if (options_.free_subcells) MarkRaySubcells(origin, end);
  ++num_rays_;
}

void OccupancyMap::MarkRaySubcells(const Eigen::Vector3d& origin, const Eigen::Vector3d& end) {
  // As OctoMap: the points of the cloud are floats; a ray longer than
  // max_range carves free space up to max_range only.
  const Eigen::Vector3d o = origin.cast<float>().cast<double>();
  Eigen::Vector3d e = end.cast<float>().cast<double>();
  const double length = (e - o).norm();
  if (options_.max_range > 0.0 && length > options_.max_range)
    e = o + (e - o) * (options_.max_range / length);
  // OctoMap drops a ray with an end outside the tree's range (+-2^15 cells).
  if (!InTree(origin, end)) return;
  impl_->MarkSegment(o, e, options_.resolution);
}

void OccupancyMap::InsertKeyframe(const Map& map, keyframe_t keyframe_id) {
  std::vector<Eigen::Vector3d> blockers;
  InsertKeyframe(map, keyframe_id, &blockers);
}

void OccupancyMap::InsertKeyframe(const Map& map, keyframe_t keyframe_id,
                                  std::vector<Eigen::Vector3d>* blockers) {
  const Keyframe& kf = map.keyframe(keyframe_id);
  std::vector<point3D_t>& rays = inserted_keyframes_[keyframe_id];
  rays.assign(kf.features.size(), kInvalidPoint3DId);
  std::vector<Eigen::Vector3d> ends;
  for (size_t i = 0; i < kf.features.size(); ++i) {
    const Feature& f = kf.features[i];
    if (!f.IsMapped() || !map.HasPoint(f.point3D_id)) continue;
    ends.push_back(map.point(f.point3D_id).xyz);
    rays[i] = f.point3D_id;
  }
  if (!ends.empty()) InsertScan(kf.Centre(), ends);
  if (options_.view_carving) CarveView(map, kf, {}, blockers);
  if (options_.keyframe_free_radius > 0.0)
    CarveFreeBall(options_.keyframe_free_centre_in_cam.isZero()
                      ? kf.Centre()
                      : kf.cam_from_world.Inverse() * options_.keyframe_free_centre_in_cam,
                  options_.keyframe_free_radius);
}

size_t OccupancyMap::CarveFreeBall(const Eigen::Vector3d& centre, double radius) {
  const double res = options_.resolution;
  // One cell more on each side than the ball's box (the distance test
  // decides): CellIndex (OctoMap's coordToKey) of centre +- radius on a cell
  // boundary can be one cell short of the box BallMax checks.
  const Eigen::Vector3i lo = CellIndex(centre.array() - radius).array() - 1;
  const Eigen::Vector3i hi = CellIndex(centre.array() + radius).array() + 1;
  const float delta = static_cast<float>(Logit(options_.initial_free_probability));
  // 1 nm more than the radius: the centre comes out of a pose product
  // (keyframe_free_centre_in_cam) a few ulps off the position the vehicle's
  // ball is later checked at, and a cell touching the ball exactly (a 0.4 m
  // ball around (2, 3, 1.2) at 0.1 m cells) must be carved for the check.
  const double carve2 = (radius + 1e-9) * (radius + 1e-9);
  size_t n = 0;
  for (int i = lo.x(); i <= hi.x(); ++i) {
    for (int j = lo.y(); j <= hi.y(); ++j) {
      for (int k = lo.z(); k <= hi.z(); ++k) {
        const Eigen::Vector3d cell_lo(i * res, j * res, k * res);
        if (SquaredDistanceToCell(centre, cell_lo, res) > carve2) continue;
        const Eigen::Vector3i key = Eigen::Vector3i(i, j, k).array() + kKeyOffset;
        impl_->tree.updateNode(octomap::OcTreeKey(key.x(), key.y(), key.z()), delta, true);
        if (options_.free_subcells) {
          // The sub-cells whose box the ball intersects.
          const double h = res / kSub;
          uint64_t bits = 0;
          for (int b = 0; b < 64; ++b) {
            const Eigen::Vector3d lo = cell_lo + h * Eigen::Vector3d(b >> 4, (b >> 2) & 3, b & 3);
            if (SquaredDistanceToCell(centre, lo, h) <= carve2) bits |= uint64_t(1) << b;
          }
          impl_->OrMask(Eigen::Vector3i(i, j, k), bits);
        }
        ++n;
      }
    }
  }
  impl_->tree.updateInnerOccupancy();
  return n;
}

void OccupancyMap::CarveView(const Map& map, const Keyframe& kf, const std::vector<char>& is_new,
                             std::vector<Eigen::Vector3d>* blockers) {
  const auto cam = map.cameras().find(kf.camera_id);
  if (cam == map.cameras().end()) return;
  std::vector<ViewVertex> vertices;
  for (size_t i = 0; i < kf.features.size(); ++i) {
    const Feature& f = kf.features[i];
    if (!f.IsMapped() || !map.HasPoint(f.point3D_id)) continue;
    vertices.push_back({f.xy, map.point(f.point3D_id).xyz, is_new.empty() || is_new[i] != 0});
  }
  ViewCarvingParams params = options_.view_carving_params;
  params.max_range = options_.max_range;
  // Every map point for the occlusion check (view_carving.h), collected once
  // per insertion call.
  if (blockers->empty()) {
    blockers->reserve(map.points().size());
    for (const auto& [pid, pt] : map.points()) blockers->push_back(pt.xyz);
  }
  const ViewCarvingResult carved = ViewCarvingCells(cam->second, kf.cam_from_world, vertices,
                                                    params, options_.resolution, blockers);
  num_view_triangles_ += carved.triangles_kept - carved.triangles_occluded;
  num_view_occluded_ += carved.triangles_occluded;
  if (carved.cells.empty()) return;
  auto& tree = impl_->tree;
  const float delta = static_cast<float>(Logit(options_.prob_miss));
  for (const Eigen::Vector3i& idx : carved.cells) {
    const Eigen::Vector3i k = idx.array() + kKeyOffset;
    if ((k.array() < 0).any() || (k.array() >= 2 * kKeyOffset).any()) continue;
    const octomap::OcTreeKey key(k.x(), k.y(), k.z());
    const octomap::OcTreeNode* node = tree.search(key);
    if (node && node->getOccupancy() > options_.occupancy_threshold) continue;
    tree.updateNode(key, delta, /*lazy_eval=*/true);
    if (options_.free_subcells) impl_->OrMask(idx, kAllSubcells);
    ++num_view_cells_;
  }
  tree.updateInnerOccupancy();
}

size_t OccupancyMap::InsertKeyframes(const Map& map) {
  size_t n = 0, late = 0;
  std::vector<Eigen::Vector3d> ends, blockers;
  for (const auto& [id, kf] : map.keyframes()) {
    const auto it = inserted_keyframes_.find(id);
    if (it == inserted_keyframes_.end()) {
      InsertKeyframe(map, id, &blockers);
      ++n;
      continue;
    }
    // Observations added since: one scan from the keyframe's centre.
    ends.clear();
    std::vector<point3D_t>& rays = it->second;
    if (rays.size() < kf.features.size()) rays.resize(kf.features.size(), kInvalidPoint3DId);
    std::vector<char> is_new;
    if (options_.view_carving) is_new.assign(kf.features.size(), 0);
    for (size_t i = 0; i < kf.features.size(); ++i) {
      const Feature& f = kf.features[i];
      if (!f.IsMapped() || rays[i] == f.point3D_id || !map.HasPoint(f.point3D_id)) continue;
      rays[i] = f.point3D_id;
      ends.push_back(map.point(f.point3D_id).xyz);
      if (options_.view_carving) is_new[i] = 1;
    }
    if (ends.empty()) continue;
    InsertScan(kf.Centre(), ends);
    if (options_.view_carving) CarveView(map, kf, is_new, &blockers);
    late += ends.size();
  }
  num_late_rays_ += late;
  VLOG(1) << "occupancy: inserted " << n << " keyframes, " << late
          << " rays from keyframes inserted before";
  return n;
}

Eigen::Vector3i OccupancyMap::CellIndex(const Eigen::Vector3d& p) const {
  const auto& t = impl_->tree;
  return Eigen::Vector3i(int(t.coordToKey(p.x())) - kKeyOffset,
                         int(t.coordToKey(p.y())) - kKeyOffset,
                         int(t.coordToKey(p.z())) - kKeyOffset);
}

Eigen::Vector3d OccupancyMap::CellCentre(const Eigen::Vector3i& index) const {
  return (index.cast<double>().array() + 0.5) * options_.resolution;
}

double OccupancyMap::CellOccupancy(const Eigen::Vector3i& index) const {
  return impl_->ProbIndex(index);
}

double OccupancyMap::Occupancy(const Eigen::Vector3d& point) const {
  octomap::OcTreeKey key;
  if (!impl_->Key(point, &key)) return 0.5;
  return impl_->Prob(key);
}

bool OccupancyMap::IsKnown(const Eigen::Vector3d& point) const {
  octomap::OcTreeKey key;
  return impl_->Key(point, &key) && impl_->tree.search(key) != nullptr;
}

bool OccupancyMap::IsOccupied(const Eigen::Vector3d& point) const {
  return IsKnown(point) && Occupancy(point) > options_.occupancy_threshold;
}

uint64_t OccupancyMap::SubcellMask(const Eigen::Vector3i& index) const {
  return options_.free_subcells ? impl_->Mask(index) : kAllSubcells;
}

SubcellDanger OccupancyMap::CellDanger(const Eigen::Vector3i& index) const {
  if (!options_.free_subcells) return SubcellDanger();
  return ComputeDanger(index, impl_->ProbIndex(index), impl_->Mask(index),
                       [this](const Eigen::Vector3i& i) { return impl_->ProbIndex(i); });
}

double OccupancyMap::CollisionProbability(const Eigen::Vector3d& position,
                                          std::optional<double> radius, bool subcells) const {
  const double r = radius.value_or(options_.vehicle_radius);
  const double res = options_.resolution;
  const auto prob = [this](const Eigen::Vector3i& i) { return impl_->ProbIndex(i); };
  if (subcells && options_.free_subcells) {
    // The cell's probability is known here: no second lookup for it.
    return BallMax(position, r, res, prob, [&](const Eigen::Vector3i& i, double pc) {
      return ComputeDanger(i, pc, impl_->Mask(i), prob);
    });
  }
  return BallMax(position, r, res, prob);
}

double OccupancyMap::TrajectoryCollisionProbability(const Eigen::Vector3d& a,
                                                    const Eigen::Vector3d& b,
                                                    std::optional<double> radius,
                                                    bool subcells) const {
  return SegmentMax(a, b, options_.resolution, [&](const Eigen::Vector3d& p) {
    return CollisionProbability(p, radius, subcells);
  });
}

OccupancyStats OccupancyMap::Stats() const {
  const auto& t = impl_->tree;
  OccupancyStats s;
  s.resolution = t.getResolution();
  s.num_nodes = t.size();
  s.num_leaves = t.getNumLeafNodes();
  for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) {
    const double side = it.getSize();
    if (t.isNodeOccupied(*it)) {
      ++s.num_occupied_leaves;
      s.occupied_volume += side * side * side;
    } else {
      ++s.num_free_leaves;
      s.free_volume += side * side * side;
    }
  }
  s.memory_bytes = t.memoryUsage();
  if (t.size() > 0) {
    double x0, y0, z0, x1, y1, z1;
    t.getMetricMin(x0, y0, z0);
    t.getMetricMax(x1, y1, z1);
    s.bbox_min = Eigen::Vector3d(x0, y0, z0);
    s.bbox_max = Eigen::Vector3d(x1, y1, z1);
  }
  s.num_keyframes_inserted = inserted_keyframes_.size();
  s.num_rays_inserted = num_rays_;
  s.num_late_rays_inserted = num_late_rays_;
  s.num_subcell_masks = impl_->masks.size();
  s.num_view_triangles = num_view_triangles_;
  s.num_view_occluded_triangles = num_view_occluded_;
  s.num_view_carved_cells = num_view_cells_;
  return s;
}

void OccupancyMap::WriteBinary(std::ostream& out) const {
  if (!impl_->tree.writeBinaryConst(out)) {
    throw InputError("octomap", "", "", "writing the binary tree failed");
  }
}

void OccupancyMap::WriteBinary(const std::string& path) const {
  AtomicFileWriter writer(path);
  WriteBinary(writer.stream());
  writer.Commit();
}

namespace {

// Checks an OctoMap binary (.bt) stream before liboctomap reads it, and
// returns its resolution. liboctomap's reader trusts its input: its node
// reader recurses on whatever bits a truncated or corrupted stream leaves in
// its buffer, without a depth limit, until memory runs out (found by
// fuzz/fuzz_octomap.cc). The format (OctoMap 1.9, OcTree):
//   "# Octomap OcTree binary file", then lines "id OcTree", "size N" (the
//   number of nodes), "res R" (comment lines "#..." and other keywords
//   anywhere), "data", then
//   the nodes depth first from the root: per node two bytes, two bits per
//   child i = 0..7 (byte 0: children 0-3, byte 1: 4-7, child i at bits 2i and
//   2i+1 of its byte, bit 0 the lowest): 00 none, 01 occupied leaf, 10 free
//   leaf, 11 inner node, whose own two bytes follow in order.
// Here the nodes must fit within the tree's 16 levels, the stream must hold
// every node's bytes, and their count must be N. Returns the file rebuilt
// with a canonical header (the one liboctomap writes, without comments) and
// the checked nodes only, so that liboctomap's own header parser, which
// splits tokens where this one reads lines, reads exactly what was checked
// (a second fuzz find: a header the two parsers read differently).
std::string CheckOctoMapBinary(const std::string& bytes, const std::string& source,
                               double* resolution) {
  const auto bad = [&](const std::string& record, const std::string& field,
                       const std::string& message) -> void {
    throw InputError(source, record, field, message);
  };
  size_t pos = 0;
  auto next_line = [&](std::string* line) {
    if (pos >= bytes.size()) return false;
    size_t end = bytes.find('\n', pos);
    if (end == std::string::npos) end = bytes.size();
    *line = bytes.substr(pos, end - pos);
    if (!line->empty() && line->back() == '\r') line->pop_back();
    pos = std::min(bytes.size(), end + 1);
    return true;
  };
  std::string line;
  if (!next_line(&line) || line.rfind("# Octomap OcTree binary file", 0) != 0)
    bad("header", "", "not an OctoMap binary (.bt) file (first line)");
  std::string id;
  double res = std::numeric_limits<double>::quiet_NaN();
  int64_t size = -1;
  bool data = false;
  while (next_line(&line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key == "data") {
      data = true;
      break;
    }
    if (key == "id") {
      ls >> id;
    } else if (key == "res") {
      if (!(ls >> res)) bad("header", "res", "not a number");
    } else if (key == "size") {
      if (!(ls >> size) || size < 0) bad("header", "size", "not a node count");
    }  // other keywords: skipped, as liboctomap skips them
  }
  if (!data) bad("header", "data", "no 'data' line: truncated header");
  if (id != "OcTree") bad("header", "id", "tree type '" + id + "', expected OcTree");
  if (size < 0) bad("header", "size", "missing");
  if (!(res >= 1e-4 && res <= 1e3)) bad("header", "res", "must be in [1e-4, 1000] m");
  *resolution = res;
  const size_t data_begin = pos;
  std::ostringstream header;
  header << "# Octomap OcTree binary file\nid OcTree\nsize " << size << "\nres "
         << std::setprecision(17) << res << "\ndata\n";
  if (size == 0) return header.str();  // an empty tree: liboctomap reads no nodes
  // Depth-first over the inner nodes, as liboctomap reads them.
  constexpr int kTreeDepth = 16;
  std::vector<int> stack = {0};  // depths of the inner nodes still to read
  int64_t nodes = 1;             // the root
  int64_t record = 0;
  while (!stack.empty()) {
    const int depth = stack.back();
    stack.pop_back();
    if (pos + 2 > bytes.size())
      bad("node " + std::to_string(record) + " (byte " + std::to_string(pos) + ")", "children",
          "the data ends inside the tree: truncated file");
    const uint8_t b[2] = {static_cast<uint8_t>(bytes[pos]), static_cast<uint8_t>(bytes[pos + 1])};
    pos += 2;
    ++record;
    std::vector<int> inner;
    for (int i = 0; i < 8; ++i) {
      const uint8_t code = (b[i / 4] >> (2 * (i % 4))) & 3;
      if (code == 0) continue;
      ++nodes;
      if (code == 3) inner.push_back(depth + 1);
    }
    if (!inner.empty() && depth + 1 >= kTreeDepth)
      bad("node " + std::to_string(record - 1) + " (byte " + std::to_string(pos - 2) + ")",
          "children", "an inner node below the tree's 16 levels: corrupted data");
    stack.insert(stack.end(), inner.rbegin(), inner.rend());
    if (nodes > size)
      bad("header", "size", "the data holds more than the " + std::to_string(size) + " nodes");
  }
  if (nodes != size)
    bad("header", "size",
        std::to_string(size) + " nodes, the data holds " + std::to_string(nodes));
  return header.str() + bytes.substr(data_begin, pos - data_begin);
}

}  // namespace

OccupancyMap OccupancyMap::ReadBinary(std::istream& in, const std::string& source,
                                      OccupancyOptions options) {
  std::ostringstream buffer;
  buffer << in.rdbuf();
  const std::string bytes = buffer.str();
  std::istringstream checked(CheckOctoMapBinary(bytes, source, &options.resolution));
  OccupancyMap occ(options);
  if (!occ.impl_->tree.readBinary(checked)) {
    throw InputError(source, "", "", "malformed OctoMap binary (.bt) data");
  }
  return occ;
}

OccupancyMap OccupancyMap::ReadBinary(const std::string& path, OccupancyOptions options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "", "cannot open OctoMap file");
  return ReadBinary(in, path, options);
}

// --- CollisionField

CollisionField::CollisionField(const OccupancyMap& map, const Eigen::Vector3d& lo,
                               const Eigen::Vector3d& hi, std::optional<double> default_radius,
                               bool subcells)
    : map_(&map),
      default_radius_(default_radius.value_or(map.options().vehicle_radius)),
      subcells_(subcells && map.options().free_subcells) {
  THROW_CHECK(std::isfinite(default_radius_) && default_radius_ >= 0.0);
  const double margin = std::max(default_radius_, map.options().vehicle_radius) +
                        map.options().resolution;
  min_index_ = map.CellIndex(lo.array() - margin);
  const Eigen::Vector3i max_index = map.CellIndex(hi.array() + margin);
  dims_ = (max_index - min_index_).array() + 1;
  THROW_CHECK((dims_.array() > 0).all());
  cells_.assign(size_t(dims_.x()) * dims_.y() * dims_.z(), 0.5);
  const auto& tree = map.impl_->tree;
  const double res = map.options().resolution;
  // Fill from the leaves in the box (pruned leaves cover several cells).
  const Eigen::Vector3i kmin = min_index_.array() + kKeyOffset;
  const Eigen::Vector3i kmax = max_index.array() + kKeyOffset;
  octomap::OcTreeKey bmin(kmin.x(), kmin.y(), kmin.z()), bmax(kmax.x(), kmax.y(), kmax.z());
  for (auto it = tree.begin_leafs_bbx(bmin, bmax), end = tree.end_leafs_bbx(); it != end; ++it) {
    const double p = it->getOccupancy();
    const int cells_per_side = std::max(1, int(std::lround(it.getSize() / res)));
    const octomap::OcTreeKey k = it.getIndexKey();  // the leaf's lowest-corner key
    for (int i = 0; i < cells_per_side; ++i) {
      for (int j = 0; j < cells_per_side; ++j) {
        for (int l = 0; l < cells_per_side; ++l) {
          const Eigen::Vector3i idx =
              Eigen::Vector3i(int(k[0]) + i, int(k[1]) + j, int(k[2]) + l).array() - kKeyOffset -
              min_index_.array();
          if ((idx.array() < 0).any() || (idx.array() >= dims_.array()).any()) continue;
          cells_[(size_t(idx.x()) * dims_.y() + idx.y()) * dims_.z() + idx.z()] = p;
        }
      }
    }
  }
  if (!subcells_) return;
  // The unverified parts of the free cells in the box, from the copied cells
  // (the same values the map's CellDanger reads).
  danger_index_.assign(cells_.size(), 0);
  for (const auto& [packed, verified] : map.impl_->masks) {
    const Eigen::Vector3i index = OccupancyMap::Impl::Unpack(packed);
    const Eigen::Vector3i idx = index - min_index_;
    if ((idx.array() < 0).any() || (idx.array() >= dims_.array()).any()) continue;
    const size_t lin = (size_t(idx.x()) * dims_.y() + idx.y()) * dims_.z() + idx.z();
    const SubcellDanger d = ComputeDanger(index, cells_[lin], verified,
                                          [this](const Eigen::Vector3i& i) { return CellOccupancy(i); });
    if (d.mask == 0) continue;
    dangers_.push_back(d);
    danger_index_[lin] = static_cast<uint32_t>(dangers_.size());
  }
}

SubcellDanger CollisionField::CellDanger(const Eigen::Vector3i& index) const {
  if (!subcells_) return SubcellDanger();
  const Eigen::Vector3i idx = index - min_index_;
  if ((idx.array() < 0).any() || (idx.array() >= dims_.array()).any()) {
    return map_->CellDanger(index);
  }
  const uint32_t k = danger_index_[(size_t(idx.x()) * dims_.y() + idx.y()) * dims_.z() + idx.z()];
  return k == 0 ? SubcellDanger() : dangers_[k - 1];
}

double CollisionField::CellOccupancy(const Eigen::Vector3i& index) const {
  const Eigen::Vector3i idx = index - min_index_;
  if ((idx.array() < 0).any() || (idx.array() >= dims_.array()).any()) {
    return map_->CellOccupancy(index);
  }
  return cells_[(size_t(idx.x()) * dims_.y() + idx.y()) * dims_.z() + idx.z()];
}

double CollisionField::CollisionProbability(const Eigen::Vector3d& position,
                                            std::optional<double> radius, bool subcells) const {
  const double r = radius.value_or(default_radius_);
  const auto prob = [this](const Eigen::Vector3i& i) { return CellOccupancy(i); };
  if (subcells && subcells_) {
    return BallMax(position, r, map_->options().resolution, prob,
                   [this](const Eigen::Vector3i& i, double) { return CellDanger(i); });
  }
  return BallMax(position, r, map_->options().resolution, prob);
}

double CollisionField::TrajectoryCollisionProbability(const Eigen::Vector3d& a,
                                                      const Eigen::Vector3d& b,
                                                      std::optional<double> radius) const {
  return SegmentMax(a, b, map_->options().resolution,
                    [&](const Eigen::Vector3d& p) { return CollisionProbability(p, radius); });
}

}  // namespace amloc
