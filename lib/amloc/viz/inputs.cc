#include "amloc/viz/inputs.h"

#include <cmath>

#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/map/pose_io.h"
#include "amloc/slam/sequence.h"

namespace amloc::viz {

VizScene AssembleScene(const Map& map, const SceneInputs& in) {
  VizSceneOptions so;
  so.frustum_depth = in.frustum_depth;
  VizScene scene = SceneFromMap(map, so);
  if (!in.map_source.empty()) scene.title = in.map_source;
  const auto cmap = ColourMapFromName(in.colour_map);
  if (!cmap) throw InputError("--colour-map", "", "", "expected quality or grey");
  scene.colour_map = *cmap;
  std::optional<Rigid3d> start, goal;
  if (!in.start_pose.empty()) start = ParsePoseString(in.start_pose, "--start");
  if (!in.goal_pose.empty()) goal = ParsePoseString(in.goal_pose, "--goal");

  std::map<int64_t, std::map<std::string, double>> scores;
  std::vector<ScoredPose> scored_poses;
  if (!in.scores_file.empty()) scores = ReadScores(in.scores_file, &scored_poses);
  if (!in.poses_file.empty()) {
    for (const PoseRecord& r : ReadPosesCsv(in.poses_file)) {
      ScoredPose p;
      p.id = r.id;
      p.world_from_cam = r.world_from_cam;
      const auto it = scores.find(r.id);
      if (it != scores.end()) p.scores = it->second;
      scene.poses.push_back(p);
    }
  } else {
    scene.poses = scored_poses;  // the criteria JSON carries its poses
  }
  if (!in.plan_file.empty()) {
    scene.plan = ReadPlanJson(in.plan_file);
    if (start) scene.plan->start = start;
    if (goal) scene.plan->goal = goal;
  } else if (start || goal) {
    throw InputError("--start/--goal", "", "", "need --plan (they mark the planned path)");
  }
  // The measures, when asked for and not given.
  if (in.score == "quality" || in.score == "likelihood") {
    std::vector<ScoredPose*> missing;
    for (auto& p : scene.poses) {
      if (!p.scores.count(in.score)) missing.push_back(&p);
    }
    if (!missing.empty()) {
      std::vector<ScoredPose> tmp;
      for (auto* p : missing) tmp.push_back(*p);
      LOG(INFO) << "computing quality and likelihood of " << tmp.size() << " poses";
      ComputeMeasures(map, &tmp, in.seed, in.num_threads);
      for (size_t i = 0; i < tmp.size(); ++i) {
        for (const auto& [k, v] : tmp[i].scores) missing[i]->scores.emplace(k, v);
      }
    }
  }
  if (!scene.poses.empty() || (scene.plan && !scene.plan->top.empty())) {
    ChooseScore(&scene, in.score, in.score_min, in.score_max);
  }
  if (!in.trajectory_file.empty()) {
    for (const auto& r : slam::ReadTrajectoryFile(in.trajectory_file)) {
      scene.trajectory.push_back(r.world_from_cam.translation);
    }
  }
  if (!in.octomap_file.empty()) {
    scene.occupied_cells =
        ReadOccupiedCells(in.octomap_file, in.max_cells, &scene.octomap_resolution);
  }
  return scene;
}

}  // namespace amloc::viz
