// One planning cycle of the paper's planner (Sec. V, Fig. 6) from Python:
// `amloc plan` with the same keywords and defaults, and a Planner object that
// builds the free space and the measures once for many cycles.
#include <memory>
#include <optional>
#include <string>

#include "amloc/core/error.h"
#include "amloc/occupancy/occupancy_map.h"
#include "amloc/planning/planner.h"
#include "common.h"

namespace amloc::python {
namespace {

py::object NumOrNone(double v) {
  if (v < 0) return py::none();
  return py::float_(v);
}

py::dict CandidateDict(const PlanCandidate& c) {
  py::dict d;
  d["pose"] = PoseToArray(c.world_from_cam);
  d["state"] = std::vector<double>(c.state.data(), c.state.data() + 4);
  d["quality"] = NumOrNone(c.quality);
  d["likelihood"] = NumOrNone(c.likelihood);
  d["collision"] = NumOrNone(c.collision);
  d["goal_distance"] = c.goal_distance;
  d["keyframe_id"] =
      c.keyframe_id == kInvalidKeyframeId ? py::object(py::none()) : py::int_(c.keyframe_id);
  d["rejection"] = c.rejection.empty() ? py::object(py::none()) : py::str(c.rejection);
  return d;
}

py::dict ResultDict(const PlanResult& r) {
  py::dict d;
  d["status"] = PlanStatusName(r.status);
  d["mode"] = PlanModeName(r.mode);
  d["reason"] = r.reason;
  d["pose"] = PoseToArray(r.world_from_cam);
  d["state"] = std::vector<double>(r.state.data(), r.state.data() + 4);
  d["quality"] = r.quality;
  d["likelihood"] = r.likelihood;
  d["collision"] = r.collision;
  d["goal_distance"] = r.goal_distance;
  d["refined_gain"] = r.refined_gain;
  d["refine_evaluations"] = r.refine_evaluations;
  d["current_quality"] = r.current_quality;
  d["current_collision"] = r.current_collision;
  d["current_goal_distance"] = r.current_goal_distance;
  d["candidates_evaluated"] = r.candidates_evaluated;
  d["quality_evaluations"] = r.quality_evaluations;
  d["trajectories_checked"] = r.trajectories_checked;
  d["mask_size"] = r.mask_size;
  d["goal_space_cells"] = r.goal_space_cells;
  d["goal_space_points"] = r.goal_space_points;
  d["time_ms"] = r.timings.total_ms;
  py::dict t;
  t["collision"] = r.timings.collision_ms;
  t["quality"] = r.timings.quality_ms;
  t["likelihood"] = r.timings.likelihood_ms;
  t["trajectory"] = r.timings.trajectory_ms;
  t["refine"] = r.timings.refine_ms;
  t["total"] = r.timings.total_ms;
  d["timings_ms"] = t;
  py::list top;
  for (const auto& c : r.top) top.append(CandidateDict(c));
  d["top"] = top;
  py::list rejected;
  for (const auto& c : r.rejected) rejected.append(CandidateDict(c));
  d["rejected"] = rejected;
  return d;
}

// The per-map state of `amloc plan`: map copy, free space, measures.
class PyPlanner {
 public:
  PyPlanner(const py::object& map_obj, const py::object& octomap, double resolution,
            double radius, uint64_t seed, bool free_subcells, bool view_carving) {
    Map holder;
    std::string name = "map";
    if (!py::isinstance<Map>(map_obj)) {
      name = py::str(py::module_::import("os").attr("fspath")(map_obj)).cast<std::string>();
    }
    const Map& map = MapFromObject(map_obj, &holder);
    if (map.keyframes().empty()) {
      throw InputError(name, "", "keyframes", "the map has no keyframes: nothing to plan on");
    }
    if (map.points().empty()) {
      throw InputError(name, "", "points", "the map has no points: nothing to plan on");
    }
    OccupancyOptions oo;
    oo.resolution = resolution;
    oo.vehicle_radius = radius;
    oo.keyframe_free_radius = radius;
    oo.free_subcells = free_subcells;
    oo.view_carving = view_carving;
    if (!oo.Check().empty()) throw InputError("amloc plan", "", "", oo.Check());
    if (view_carving && !octomap.is_none())
      throw InputError("--view-carving", "", "",
                       "carves while building the OctoMap from MAP: not with --octomap (a .bt "
                       "file is read as it is)");
    if (free_subcells && !octomap.is_none())
      throw InputError("--free-subcells", "", "",
                       "needs the OctoMap built from the map: a .bt file (--octomap) keeps no "
                       "sub-cell masks");
    std::string octomap_path;
    if (!octomap.is_none()) {
      octomap_path = py::str(py::module_::import("os").attr("fspath")(octomap)).cast<std::string>();
    }
    py::gil_scoped_release release;
    map_ = map;
    occupancy_ = std::make_unique<OccupancyMap>(octomap_path.empty()
                                                    ? OccupancyMap::FromMap(map_, oo)
                                                    : OccupancyMap::ReadBinary(octomap_path, oo));
    MeasuresEvaluatorOptions mo;
    mo.generation.seed = seed;
    evaluator_ = std::make_unique<MeasuresEvaluator>(map_, mo);
  }

  py::dict Plan(const py::object& pose, const py::object& goal, const std::string& mode_name,
                const std::string& refine_name, int top, double step, double range,
                double yaw_step, double yaw_range, double min_quality, double max_collision,
                double avoid_collision, double improve_quality, double goal_tolerance,
                int refine_evaluations, int threads, bool explain,
                const std::string& quality_source_name, bool goal_space_exploration,
                double goal_space_distance) const {
    const Rigid3d current = PoseFromObject(pose, "--pose");
    const Rigid3d goal_pose = PoseFromObject(goal, "--goal");
    const auto mode = PlanModeFromName(mode_name);
    if (!mode) throw InputError("--mode", "", "", "expected auto, goal, explore, improve or avoid");
    const auto refine = RefineAlgorithmFromName(refine_name);
    if (!refine) {
      throw InputError("--refine", "", "", "expected none, cobyla, bobyqa, neldermead or sbplx");
    }
    const auto quality_source = QualitySourceFromName(quality_source_name);
    if (!quality_source) {
      throw InputError("--quality-source", "", "quality-source",
                       "expected paper, d-opt, e-opt or t-opt, got '" + quality_source_name + "'");
    }
    PlannerOptions po;
    po.quality_source = *quality_source;
    po.grid.step_xyz = step;
    po.grid.range_xyz = range;
    po.grid.step_yaw = yaw_step;
    po.grid.range_yaw = yaw_range;
    po.min_quality = min_quality;
    po.max_collision = max_collision;
    po.avoidance_collision = avoid_collision;
    po.improvement_quality = improve_quality;
    po.goal_tolerance = goal_tolerance;
    po.refine_max_evaluations = refine_evaluations;
    po.refine = *refine;
    po.top_k = top;
    po.num_threads = threads;
    po.record_rejections = explain;
    po.goal_space_exploration = goal_space_exploration;
    po.goal_space_distance = goal_space_distance;
    PlanResult r;
    {
      py::gil_scoped_release release;
      const Planner planner(map_, *evaluator_, *occupancy_, po);
      r = planner.Plan(current, goal_pose, *mode);
    }
    return ResultDict(r);
  }

  py::array_t<double> Collision(const py::object& positions) const {
    const DoubleArray a = AsDoubleArray(positions, "positions");
    if (a.ndim() != 2 || a.shape(1) != 3) {
      throw InputError("positions", "", "shape", "expected (N, 3) positions");
    }
    const auto n = a.shape(0);
    py::array_t<double> out(n);
    const double* p = a.data();
    double* o = out.mutable_data();
    py::gil_scoped_release release;
    for (py::ssize_t i = 0; i < n; ++i) {
      o[i] = occupancy_->CollisionProbability(Eigen::Vector3d(p[3 * i], p[3 * i + 1], p[3 * i + 2]));
    }
    return out;
  }

  const MeasuresEvaluator& evaluator() const { return *evaluator_; }

 private:
  Map map_;
  std::unique_ptr<OccupancyMap> occupancy_;
  std::unique_ptr<MeasuresEvaluator> evaluator_;
};

}  // namespace

void BindPlanning(py::module_& m) {
  py::class_<PyPlanner>(
      m, "Planner",
      "`amloc plan`'s per-map state (free space from the keyframe rays or a .bt file, the "
      "measures), built once; plan() runs one planning cycle (paper Sec. V, Fig. 6).")
      .def(py::init<const py::object&, const py::object&, double, double, uint64_t, bool, bool>(),
           py::arg("map"), py::kw_only(), py::arg("octomap") = py::none(),
           py::arg("resolution") = 0.1, py::arg("radius") = 0.3, py::arg("seed") = 1,
           py::arg("free_subcells") = false, py::arg("view_carving") = false)
      .def("plan", &PyPlanner::Plan, py::arg("pose"), py::arg("goal"), py::kw_only(),
           py::arg("mode") = "auto", py::arg("refine") = "none", py::arg("top") = 5,
           py::arg("step") = 0.3, py::arg("range") = 1.2, py::arg("yaw_step") = 0.2,
           py::arg("yaw_range") = 0.6, py::arg("min_quality") = 0.35,
           py::arg("max_collision") = 0.4, py::arg("avoid_collision") = 0.3,
           py::arg("improve_quality") = 0.4, py::arg("goal_tolerance") = 0.1,
           py::arg("refine_evaluations") = 100, py::arg("threads") = 0,
           py::arg("explain") = false, py::arg("quality_source") = "paper",
           py::arg("goal_space_exploration") = false, py::arg("goal_space_distance") = 1.0,
           "One cycle from world_from_cam `pose` towards `goal` ((7,), (4, 4) or "
           "'tx,ty,tz,qw,qx,qy,qz'). Returns a dict: status (ok, goal_reached, no_safe_pose; "
           "the CLI exits 4 on no_safe_pose), mode, reason, pose (7,), quality, likelihood, "
           "collision, goal_distance, refined_gain, candidates_evaluated, mask_size, "
           "goal_space_cells, goal_space_points, time_ms, top (list "
           "of candidates), and with explain=True every rejected candidate in `rejected`.")
      .def("collision", &PyPlanner::Collision, py::arg("positions"),
           "Collision probability (N,) of vehicle positions (N, 3) (ball of the radius).")
      .def(
          "quality",
          [](const PyPlanner& p, const py::object& poses, int threads) {
            std::vector<Rigid3d> cams = PosesFromObject(poses, "poses");
            for (Rigid3d& c : cams) c = c.Inverse();
            std::vector<double> q;
            {
              py::gil_scoped_release release;
              q = p.evaluator().QualityMany(cams, threads);
            }
            return py::array_t<double>(static_cast<py::ssize_t>(q.size()), q.data());
          },
          py::arg("poses"), py::kw_only(), py::arg("threads") = 0,
          "The planner's localization quality (N,) of world_from_cam poses.");

  m.def(
      "plan",
      [](const py::object& map, const py::object& pose, const py::object& goal,
         const std::string& mode, const py::object& octomap, const std::string& refine,
         double resolution, double radius, int top, double step, double range, double yaw_step,
         double yaw_range, double min_quality, double max_collision, double avoid_collision,
         double improve_quality, double goal_tolerance, int refine_evaluations, int threads,
         uint64_t seed, bool explain, const std::string& quality_source,
         bool goal_space_exploration, double goal_space_distance, bool free_subcells,
         bool view_carving) {
        // The CLI parses the poses and names before building anything.
        PoseFromObject(pose, "--pose");
        PoseFromObject(goal, "--goal");
        if (!PlanModeFromName(mode)) {
          throw InputError("--mode", "", "", "expected auto, goal, explore, improve or avoid");
        }
        if (!RefineAlgorithmFromName(refine)) {
          throw InputError("--refine", "", "", "expected none, cobyla, bobyqa, neldermead or sbplx");
        }
        if (!QualitySourceFromName(quality_source)) {
          throw InputError("--quality-source", "", "quality-source",
                           "expected paper, d-opt, e-opt or t-opt, got '" + quality_source + "'");
        }
        const PyPlanner planner(map, octomap, resolution, radius, seed, free_subcells,
                                view_carving);
        return planner.Plan(pose, goal, mode, refine, top, step, range, yaw_step, yaw_range,
                            min_quality, max_collision, avoid_collision, improve_quality,
                            goal_tolerance, refine_evaluations, threads, explain,
                            quality_source, goal_space_exploration, goal_space_distance);
      },
      py::arg("map"), py::arg("pose"), py::arg("goal"), py::kw_only(), py::arg("mode") = "auto",
      py::arg("octomap") = py::none(), py::arg("refine") = "none", py::arg("resolution") = 0.1,
      py::arg("radius") = 0.3, py::arg("top") = 5, py::arg("step") = 0.3, py::arg("range") = 1.2,
      py::arg("yaw_step") = 0.2, py::arg("yaw_range") = 0.6, py::arg("min_quality") = 0.35,
      py::arg("max_collision") = 0.4, py::arg("avoid_collision") = 0.3,
      py::arg("improve_quality") = 0.4, py::arg("goal_tolerance") = 0.1,
      py::arg("refine_evaluations") = 100, py::arg("threads") = 0, py::arg("seed") = 1,
      py::arg("explain") = false, py::arg("quality_source") = "paper",
      py::arg("goal_space_exploration") = false, py::arg("goal_space_distance") = 1.0,
      py::arg("free_subcells") = false, py::arg("view_carving") = false,
      "`amloc plan` from Python: one planning cycle on a map (see Planner.plan for the "
      "result). Keywords and defaults are the CLI's long options.");
}

}  // namespace amloc::python
