// Occupancy of free space for planning (paper Sec. V-A), on OctoMap 1.9.
//
// Construction from a map snapshot: for every keyframe k, one ray from the
// keyframe centre c_k to every map point X it observes. OctoMap's ray
// insertion (OcTree::insertPointCloud with the keyframe's points as one scan)
// updates every cell a ray traverses with a miss (log-odds += logit(p_miss))
// and the cell holding X with a hit (log-odds += logit(p_hit)); within one
// scan a cell that is both hit and traversed counts as hit only. Log-odds are
// clamped to [logit(clamp_min), logit(clamp_max)]. A cell is
//   unknown   if no ray ever touched it (probability = the prior 0.5),
//   occupied  if its probability > occupancy_threshold (0.5),
//   free      otherwise.
// Keyframes are integrated incrementally, so a growing map updates the tree
// without a rebuild: InsertKeyframes adds the keyframes not yet inserted and,
// for those inserted before, the rays to the points they observe that had no
// ray from them yet (a point triangulated after its keyframe was inserted,
// e.g. between that keyframe and the next one). A map grown snapshot by
// snapshot so gets the rays of a one-shot build of its last snapshot (the
// earlier rays keep the point and centre estimates they were inserted with).
//
// Keyframe centres: the vehicle was there, so the cells touching a ball of
// keyframe_free_radius around each inserted keyframe's centre (or the
// vehicle centre, keyframe_free_centre_in_cam) get one confident free update
// (see OccupancyOptions).
//
// Initial free space (the paper: 1.2 x 1.6 x 2 m around the starting
// position): every cell whose centre lies inside a cuboid centred on the start
// camera centre, with axes (forward, left, up) = the start pose's horizontal
// heading, its left and the map's up direction (GravityFrame), is set to
// `initial_free_probability`.
//
// Collision probability of a vehicle position p (a sphere of radius r, the
// vehicle radius, default 0.3 m):
//   P_coll(p) = max { P_occ(cell) : cell box intersects the ball B(p, r) },
// i.e. over the cells whose closest point to p is within r (the cell holding
// p always counts), unknown cells counting as the prior 0.5. Of a straight
// trajectory a -> b: the maximum over samples p_i = a + (i / n)(b - a),
// i = 0..n, n = ceil(|b - a| / (resolution / 2)), so the spacing is at most
// half the resolution.
//
// Sub-cell free evidence (OccupancyOptions::free_subcells, our addition,
// session 13; off by default): a ray that carves a cell free shows only the
// line it passed along, and a cell straddling an obstacle's face (a box top
// in the cell's lower part, rays skimming above it) is then free as a whole.
// With the option on, each cell keeps a 4 x 4 x 4 bit mask of the sub-cells
// (edge resolution / 4) that a ray passed through or a free carving covered
// (a keyframe free ball: the sub-cells whose box intersects the ball; the
// initial cuboid: all of its cells). In a free cell (P < 0.5), the sub-cells
// no ray visited that connect (6-connectivity inside the cell) to a face,
// edge or corner shared with an unknown or occupied neighbour (P >= 0.5) are
// the cell's *unverified* part; it takes the highest probability of those
// neighbours. P_coll then reads
//   max over cells whose box intersects B(p, r) of P_occ(cell), and of the
//       unverified value of each such cell whose unverified sub-cells the
//       ball intersects,
// so an obstacle can reach at most one sub-cell (resolution / 4) into the
// space the ball may fill. Free cells without a mask (a tree read from a .bt
// file, which keeps no masks) count as fully verified. Left out: an
// unverified part that reaches an unknown cell only through a neighbour's
// unverified part (a chain), and the loop's brake, which reads cells.
//
// OctoMap itself stays behind a pimpl: this header has no OctoMap includes.
#pragma once

#include <cstdint>
#include <istream>
#include <map>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/geometry/rigid3.h"
#include "amloc/map/map.h"
#include "amloc/occupancy/gravity_frame.h"
#include "amloc/occupancy/view_carving.h"

namespace amloc {

struct OccupancyOptions {
  // Edge length of the finest cells (m).
  double resolution = 0.1;
  // Radius of the ball that models the vehicle (m), for collision queries.
  double vehicle_radius = 0.3;
  // Rays longer than this are truncated (only free space is carved up to
  // max_range, no hit is recorded); <= 0 means no limit.
  double max_range = -1.0;
  // Hit and miss probabilities of the inverse sensor model (OctoMap's
  // defaults).
  double prob_hit = 0.7;
  double prob_miss = 0.4;
  // Clamping of the cell probabilities (OctoMap's defaults).
  double clamp_min = 0.1192;
  double clamp_max = 0.971;
  // Probability above which a cell is occupied.
  double occupancy_threshold = 0.5;
  // Whether to carve the initial free cuboid around the start pose.
  bool initial_free_space = true;
  // Size of the initial free cuboid (m): forward, sideways, vertical.
  Eigen::Vector3d initial_free_size = Eigen::Vector3d(1.2, 1.6, 2.0);
  // Probability assigned to the initial free cells (OctoMap's clamp_min by
  // default: confidently free).
  double initial_free_probability = 0.1192;
  // The vehicle was at every keyframe centre, so the space it filled is free:
  // each inserted keyframe adds the log-odds logit(initial_free_probability)
  // to every cell whose box intersects the ball of this radius (m) around its
  // centre (our addition to the paper; 0 disables it). Default: the vehicle
  // radius, so a keyframe pose never collides by its own unknown surroundings.
  double keyframe_free_radius = 0.3;
  // Centre of that ball in the keyframe's camera frame (m). Zero (default):
  // the camera centre. A vehicle whose centre is off its camera (the flight
  // loop: the body origin, 0.2 m behind the camera) carves the space its body
  // filled, not a ball around the lens half of which lies ahead of the vehicle.
  Eigen::Vector3d keyframe_free_centre_in_cam = Eigen::Vector3d::Zero();
  // Keep the sub-cell masks of free evidence and check the unverified part of
  // free cells in collision queries (see the header; off: the paper's cell
  // test).
  bool free_subcells = false;
  // View carving (view_carving.h; our addition, session 22; off by default):
  // each inserted keyframe also carves the viewing cones of the Delaunay
  // triangles between its mapped observations, up to their planes minus a
  // margin (cells wholly inside, once per keyframe: logit(prob_miss), every
  // sub-cell; occupied cells keep their value; a triangle with a map point
  // more than the margin in front of its plane is dropped). Points a keyframe observes
  // later carve the triangles they are a vertex of. view_carving.max_range
  // is replaced by max_range.
  bool view_carving = false;
  ViewCarvingParams view_carving_params;

  // Human-readable problems ("" if fine).
  std::string Check() const;
};

struct OccupancyStats {
  double resolution = 0.0;
  size_t num_nodes = 0;       // all nodes of the tree
  size_t num_leaves = 0;      // leaves (after pruning)
  size_t num_occupied_leaves = 0;
  size_t num_free_leaves = 0;
  double occupied_volume = 0.0;  // m^3
  double free_volume = 0.0;      // m^3
  size_t memory_bytes = 0;
  Eigen::Vector3d bbox_min = Eigen::Vector3d::Zero();
  Eigen::Vector3d bbox_max = Eigen::Vector3d::Zero();
  size_t num_keyframes_inserted = 0;
  size_t num_rays_inserted = 0;
  // Of those, rays from a keyframe inserted before, to a point it observed
  // later (InsertKeyframes).
  size_t num_late_rays_inserted = 0;
  // Cells with a sub-cell mask (options.free_subcells; 0 when off).
  size_t num_subcell_masks = 0;
  // View carving (options.view_carving; 0 when off): triangles kept as seen
  // surface, and cell updates they made.
  size_t num_view_triangles = 0;
  size_t num_view_occluded_triangles = 0;  // dropped by the occlusion check
  size_t num_view_carved_cells = 0;
};

// The unverified part of a free cell (see the header): the sub-cells, bit
// (sx * 16 + sy * 4 + sz) for sub-cell indices in [0, 4), and the
// probability they take. mask == 0: none.
struct SubcellDanger {
  uint64_t mask = 0;
  double value = 0.0;
};

class OccupancyMap {
 public:
  explicit OccupancyMap(const OccupancyOptions& options = OccupancyOptions());
  ~OccupancyMap();
  OccupancyMap(OccupancyMap&&) noexcept;
  OccupancyMap& operator=(OccupancyMap&&) noexcept;
  OccupancyMap(const OccupancyMap&) = delete;
  OccupancyMap& operator=(const OccupancyMap&) = delete;

  // Builds from a snapshot: the initial free cuboid around `start_world_from_cam`
  // (if options.initial_free_space; default: the pose of the keyframe with the
  // smallest id) with the map's up direction, then every keyframe's rays.
  static OccupancyMap FromMap(const Map& map, const OccupancyOptions& options,
                              const std::optional<Rigid3d>& start_world_from_cam = std::nullopt);

  const OccupancyOptions& options() const { return options_; }

  // Sets the cells inside the cuboid (see header) to initial_free_probability.
  // Returns the number of cells set.
  size_t CarveFreeCuboid(const Rigid3d& start_world_from_cam, const GravityFrame& gravity,
                         const Eigen::Vector3d& size);

  // Inserts the keyframes of `map` that have not been inserted yet (by id),
  // and for each keyframe inserted before one scan from its centre to the
  // points it now observes that had no ray from it yet; returns how many
  // keyframes were new. Keyframes without observed points count as inserted
  // (they carve nothing).
  size_t InsertKeyframes(const Map& map);
  // Inserts one keyframe's rays (again, if it was inserted before), then the
  // free ball of keyframe_free_radius around its centre.
  void InsertKeyframe(const Map& map, keyframe_t keyframe_id);
  // Adds logit(initial_free_probability) to the cells whose box intersects
  // the ball B(centre, radius); returns the number of cells updated.
  size_t CarveFreeBall(const Eigen::Vector3d& centre, double radius);
  // One scan: rays from `origin` to each end point (OctoMap insertPointCloud).
  void InsertScan(const Eigen::Vector3d& origin, const std::vector<Eigen::Vector3d>& ends);
  // One ray (OctoMap insertRay semantics: free cells along it, hit at the end).
  void InsertRay(const Eigen::Vector3d& origin, const Eigen::Vector3d& end);
  bool HasKeyframe(keyframe_t id) const { return inserted_keyframes_.count(id) > 0; }

  // Occupancy probability of the cell holding `point` (0.5 if unknown or
  // outside the tree's range).
  double Occupancy(const Eigen::Vector3d& point) const;
  // Whether the cell holding `point` is known and occupied (> threshold).
  bool IsOccupied(const Eigen::Vector3d& point) const;
  // Whether the cell was ever observed.
  bool IsKnown(const Eigen::Vector3d& point) const;
  // P_coll(p) with radius `radius` (default: options.vehicle_radius);
  // subcells = false: the cell test even with options.free_subcells.
  double CollisionProbability(const Eigen::Vector3d& position,
                              std::optional<double> radius = std::nullopt,
                              bool subcells = true) const;
  // Max of P_coll over the samples of the straight segment a -> b.
  double TrajectoryCollisionProbability(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                        std::optional<double> radius = std::nullopt,
                                        bool subcells = true) const;

  OccupancyStats Stats() const;

  // OctoMap's binary format (.bt, viewable in octovis): only the maximum-
  // likelihood state of each cell is kept, so after reading, occupied cells
  // have probability clamp_max and free cells clamp_min of the file's tree.
  void WriteBinary(std::ostream& out) const;
  void WriteBinary(const std::string& path) const;  // atomic
  // Reads a .bt tree; its resolution replaces options.resolution. Throws
  // InputError naming `source` on a malformed stream.
  static OccupancyMap ReadBinary(std::istream& in, const std::string& source,
                                 OccupancyOptions options = OccupancyOptions());
  static OccupancyMap ReadBinary(const std::string& path,
                                 OccupancyOptions options = OccupancyOptions());

  // Integer cell index of a point: floor(p / resolution), per axis (the
  // OctoMap key minus its offset 2^15).
  Eigen::Vector3i CellIndex(const Eigen::Vector3d& point) const;
  // Centre of a cell: (index + 0.5) * resolution.
  Eigen::Vector3d CellCentre(const Eigen::Vector3i& index) const;
  // Occupancy probability of a cell by index (0.5 if unknown).
  double CellOccupancy(const Eigen::Vector3i& index) const;
  // The sub-cells of a cell that free evidence covered (all 64 bits when
  // options.free_subcells is off or the cell has no mask).
  uint64_t SubcellMask(const Eigen::Vector3i& index) const;
  // The unverified part of a cell (mask 0 when the option is off, the cell is
  // not free or every sub-cell was verified).
  SubcellDanger CellDanger(const Eigen::Vector3i& index) const;

 private:
  friend class CollisionField;
  struct Impl;
  // options.free_subcells: marks the sub-cells of one ray (see InsertScan).
  void MarkRaySubcells(const Eigen::Vector3d& origin, const Eigen::Vector3d& end);
  // The ray's origin and end (clipped to max_range) lie inside the tree's
  // key range (+-2^15 cells), where OctoMap takes a ray.
  bool InTree(const Eigen::Vector3d& origin, const Eigen::Vector3d& end) const;
  // options.view_carving: carves keyframe `kf`'s view (see view_carving.h);
  // is_new (per feature index, empty: all) marks the observations not
  // carved from before. `blockers`: the map's points for the occlusion
  // check, filled on first use (empty: not yet collected).
  void CarveView(const Map& map, const Keyframe& kf, const std::vector<char>& is_new,
                 std::vector<Eigen::Vector3d>* blockers);
  // InsertKeyframe with the map points collected for CarveView.
  void InsertKeyframe(const Map& map, keyframe_t keyframe_id,
                      std::vector<Eigen::Vector3d>* blockers);
  std::unique_ptr<Impl> impl_;
  OccupancyOptions options_;
  // Keyframe id -> per feature index, the point its ray was inserted to
  // (kInvalidPoint3DId: none), so a refresh checks each feature in O(1).
  std::map<keyframe_t, std::vector<point3D_t>> inserted_keyframes_;
  size_t num_rays_ = 0;
  size_t num_late_rays_ = 0;
  size_t num_view_triangles_ = 0;
  size_t num_view_occluded_ = 0;
  size_t num_view_cells_ = 0;
};

// A dense copy of the cell probabilities inside an axis-aligned box of cells,
// for fast repeated collision queries (the planner's thousands of candidates).
// Queries give exactly OccupancyMap's answers: inside the box they read the
// copy; cells outside it are looked up in the tree.
class CollisionField {
 public:
  // Copies the cells covering [lo - margin, hi + margin] with margin =
  // max(vehicle_radius, default_radius) + resolution. `map` must outlive the
  // field. default_radius: the ball radius of the queries that give none
  // (unset: the map's vehicle_radius).
  // subcells = false: the cell test even when the map keeps sub-cell masks
  // (OccupancyOptions::free_subcells).
  CollisionField(const OccupancyMap& map, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                 std::optional<double> default_radius = std::nullopt, bool subcells = true);

  double CellOccupancy(const Eigen::Vector3i& index) const;
  SubcellDanger CellDanger(const Eigen::Vector3i& index) const;
  // subcells = false: the cell test even when the map keeps sub-cell masks.
  double CollisionProbability(const Eigen::Vector3d& position,
                              std::optional<double> radius = std::nullopt,
                              bool subcells = true) const;
  double TrajectoryCollisionProbability(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                        std::optional<double> radius = std::nullopt) const;
  size_t NumCells() const { return cells_.size(); }

 private:
  const OccupancyMap* map_;
  double default_radius_;
  bool subcells_ = false;
  Eigen::Vector3i min_index_, dims_;
  std::vector<double> cells_;
  // options.free_subcells: per cell, 0 or 1 + the index of its entry in
  // dangers_ (cells outside the box are asked of the map).
  std::vector<uint32_t> danger_index_;
  std::vector<SubcellDanger> dangers_;
};

}  // namespace amloc
