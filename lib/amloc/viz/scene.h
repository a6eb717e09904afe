// What the viewer and the figures show, gathered from the files the other
// commands write: a map snapshot, candidate poses with scores, an `amloc plan
// --json` result, a trajectory, an OctoMap.
//
// Frames: everything is in the map's world frame; poses are world_from_cam
// (camera centre and camera-to-world rotation), the CLI's convention. The
// camera looks along its +z, x right, y down.
//
// Keyframe frustums: the camera centre c and the four image corners
// (0, 0), (W, 0), (W, H), (0, H) back-projected (pinhole part of the camera:
// x = (u - cx) / fx, y = (v - cy) / fy) to depth d along the optical axis,
//   corner_i = c + R (d x_i, d y_i, d),
// with d = VizSceneOptions::frustum_depth, or when <= 0, 4% of the diagonal
// of the bounding box of the points and keyframe centres (at least 0.05).
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/geometry/rigid3.h"
#include "amloc/map/map.h"
#include "amloc/occupancy/occupancy_map.h"
#include "amloc/viz/colormap.h"

namespace amloc::viz {

struct ScoredPose {
  int64_t id = 0;
  Rigid3d world_from_cam;
  // Score name -> value; NaN = not evaluated.
  std::map<std::string, double> scores;
};

// An occupied OctoMap leaf: centre and edge length (m).
struct OccupiedCell {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double size = 0.0;
};

struct KeyframeView {
  keyframe_t id = kInvalidKeyframeId;
  Rigid3d world_from_cam;
  // centre, then the corners of (0,0), (W,0), (W,H), (0,H) at the depth.
  std::array<Eigen::Vector3d, 5> frustum;
};

// The part of `amloc plan --json` that is drawn.
struct PlanView {
  std::string mode;           // "" if absent
  Rigid3d next_world_from_cam;  // "pose"
  std::map<std::string, double> scores;  // quality, likelihood, collision, goal_distance
  std::vector<ScoredPose> top;  // "top" candidates (id = rank)
  // Start of the planned straight path ("start" / "current" key, or --start).
  std::optional<Rigid3d> start;
  std::optional<Rigid3d> goal;  // "goal" key or --goal
};

struct VizScene {
  std::string title;
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  std::vector<Eigen::Vector3d> points;
  std::vector<Rgb> point_colours;
  std::vector<KeyframeView> keyframes;
  double frustum_depth = 0.0;
  // Candidate poses and the score that colours them.
  std::vector<ScoredPose> poses;
  std::string score;  // name in ScoredPose::scores ("" = no colouring)
  ColourMapId colour_map = ColourMapId::kQuality;
  double score_min = 0.0, score_max = 1.0;
  std::optional<PlanView> plan;
  std::vector<Eigen::Vector3d> trajectory;  // camera centres in order
  double octomap_resolution = 0.0;
  std::vector<OccupiedCell> occupied_cells;
};

struct VizSceneOptions {
  // Depth of the drawn keyframe frustums (m); <= 0: automatic (see header).
  double frustum_depth = 0.0;
};

// Points, colours and keyframe frustums of a map.
VizScene SceneFromMap(const Map& map, const VizSceneOptions& options = VizSceneOptions());

// Frustum of a keyframe view at `depth` (see header).
std::array<Eigen::Vector3d, 5> Frustum(const Camera& camera, const Rigid3d& world_from_cam,
                                       double depth);

// Reads `amloc plan --json` output. Throws InputError naming `path` on bad
// JSON or a missing / malformed "pose".
PlanView ReadPlanJson(const std::string& path);

// Reads scores per pose id: a CSV with a header that has an `id` column and
// numeric columns (empty cells = not evaluated), or an `amloc criteria --json`
// document ({"poses": [{"id", "pose", <score>...}]}; its poses are returned in
// `poses_out` when non-null). Throws InputError on malformed input.
std::map<int64_t, std::map<std::string, double>> ReadScores(
    const std::string& path, std::vector<ScoredPose>* poses_out = nullptr);

// Fills scores["quality"] and scores["likelihood"] of each pose with the
// paper's measures on `map` (planning's MeasuresEvaluator, default options,
// likelihood seed `seed`).
void ComputeMeasures(const Map& map, std::vector<ScoredPose>* poses, uint64_t seed = 1,
                     int num_threads = 0);

// Sets scene->score and its range: [0, 1] for "quality" and "collision"
// unless `lo`/`hi` are given, otherwise the finite minimum and maximum over
// the poses (and the plan's top candidates). Throws InputError if no pose has
// the score or max < min (the scene is then unchanged).
void ChooseScore(VizScene* scene, const std::string& score, std::optional<double> lo = std::nullopt,
                 std::optional<double> hi = std::nullopt);

// The occupied leaves (probability > 0.5) of an OctoMap .bt file (as
// `amloc octomap` and OccupancyMap::WriteBinary write them), in OctoMap's leaf
// order: centre and edge length (the resolution, or a multiple after
// pruning). At most `max_cells` (a warning is logged when cut). The file is
// validated with OccupancyMap::ReadBinary first (InputError on a bad file);
// `resolution` (if non-null) receives the tree's resolution.
std::vector<OccupiedCell> ReadOccupiedCells(const std::string& bt_path, size_t max_cells = 200000,
                                            double* resolution = nullptr);

// The scene as one JSON document (the format is in docs/viz.md).
std::string SceneToJson(const VizScene& scene);

}  // namespace amloc::viz
