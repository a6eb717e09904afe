// The files `amloc view` and `amloc render-figure` read, put together into a
// VizScene (shared by both commands).
#pragma once

#include <optional>
#include <string>

#include "amloc/map/map.h"
#include "amloc/viz/scene.h"

namespace amloc::viz {

struct SceneInputs {
  std::string map_source;      // name shown as the title
  std::string poses_file;      // pose CSV (id,tx,ty,tz,qw,qx,qy,qz)
  std::string scores_file;     // CSV with an id column, or amloc criteria --json
  std::string plan_file;       // amloc plan --json output
  std::string trajectory_file; // TUM, KITTI or pose CSV (slam::ReadTrajectoryFile)
  std::string octomap_file;    // .bt
  // Start and goal of the plan as "tx,ty,tz,qw,qx,qy,qz" (world_from_cam);
  // they override the plan file's "start"/"goal" ("" = none).
  std::string start_pose, goal_pose;
  // Score that colours the poses: "quality" and "likelihood" are computed on
  // the map when the scores file does not give them; any other name must be a
  // column of the scores file or a plan field (collision, goal_distance).
  std::string score = "quality";
  std::optional<double> score_min, score_max;
  std::string colour_map = "quality";  // ColourMapFromName
  double frustum_depth = 0.0;
  size_t max_cells = 200000;
  uint64_t seed = 1;
  int num_threads = 0;
};

// Throws InputError on any bad file or a score no pose has.
VizScene AssembleScene(const Map& map, const SceneInputs& inputs);

}  // namespace amloc::viz
