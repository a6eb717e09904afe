#include "amloc/viz/scene.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>
#include <octomap/OcTree.h>

#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/parse.h"
#include "amloc/map/pose_io.h"
#include "amloc/planning/evaluator.h"

namespace amloc::viz {
namespace {

using nlohmann::json;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Rigid3d PoseFromJson(const json& j, const std::string& source, const std::string& record,
                     const std::string& field) {
  if (!j.is_array() || j.size() != 7) {
    throw InputError(source, record, field, "expected [tx, ty, tz, qw, qx, qy, qz]");
  }
  double v[7];
  for (int i = 0; i < 7; ++i) {
    if (!j[i].is_number() || !std::isfinite(j[i].get<double>())) {
      throw InputError(source, record, field, "expected 7 finite numbers");
    }
    v[i] = j[i].get<double>();
  }
  return Rigid3d(CheckedQuaternion(v[3], v[4], v[5], v[6], source, record),
                 Eigen::Vector3d(v[0], v[1], v[2]));
}

double NumberOrNaN(const json& j) {
  return j.is_number() ? j.get<double>() : kNaN;
}

json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

json PoseJson(const Rigid3d& p) {
  return json::array({p.translation.x(), p.translation.y(), p.translation.z(), p.rotation.w(),
                      p.rotation.x(), p.rotation.y(), p.rotation.z()});
}

json ColourJson(const Rgb& c) { return json::array({c[0], c[1], c[2]}); }

json ScoresJson(const std::map<std::string, double>& s) {
  json j = json::object();
  for (const auto& [k, v] : s) j[k] = std::isfinite(v) ? json(v) : json(nullptr);
  return j;
}

json ScoredPoseJson(const ScoredPose& p, const VizScene& scene) {
  json j;
  j["id"] = p.id;
  j["pose"] = PoseJson(p.world_from_cam);
  j["scores"] = ScoresJson(p.scores);
  // The colour by the chosen score; grey when the pose has no value.
  Rgb c = {128, 128, 128};
  if (!scene.score.empty()) {
    const auto it = p.scores.find(scene.score);
    if (it != p.scores.end() && std::isfinite(it->second)) {
      c = ScoreColour(scene.colour_map, it->second, scene.score_min, scene.score_max);
    }
  }
  j["colour"] = ColourJson(c);
  return j;
}

}  // namespace

std::array<Eigen::Vector3d, 5> Frustum(const Camera& camera, const Rigid3d& world_from_cam,
                                       double depth) {
  const double fx = camera.FocalX(), fy = camera.FocalY();
  const double cx = camera.PrincipalX(), cy = camera.PrincipalY();
  const double w = camera.width, h = camera.height;
  const double us[4] = {0, w, w, 0}, vs[4] = {0, 0, h, h};
  std::array<Eigen::Vector3d, 5> out;
  out[0] = world_from_cam.translation;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d in_cam(depth * (us[i] - cx) / fx, depth * (vs[i] - cy) / fy, depth);
    out[i + 1] = world_from_cam * in_cam;
  }
  return out;
}

VizScene SceneFromMap(const Map& map, const VizSceneOptions& options) {
  VizScene s;
  s.up = map.metadata().up;
  s.title = map.metadata().source;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  s.points.reserve(map.points().size());
  for (const auto& [id, p] : map.points()) {
    s.points.push_back(p.xyz);
    s.point_colours.push_back({p.color[0], p.color[1], p.color[2]});
    lo = lo.cwiseMin(p.xyz);
    hi = hi.cwiseMax(p.xyz);
  }
  for (const auto& [id, kf] : map.keyframes()) {
    const Eigen::Vector3d c = kf.Centre();
    lo = lo.cwiseMin(c);
    hi = hi.cwiseMax(c);
  }
  double depth = options.frustum_depth;
  if (!(depth > 0)) {
    depth = 0.05;
    if (lo.x() <= hi.x()) depth = std::max(0.05, 0.04 * (hi - lo).norm());
  }
  s.frustum_depth = depth;
  for (const auto& [id, kf] : map.keyframes()) {
    KeyframeView v;
    v.id = id;
    v.world_from_cam = kf.cam_from_world.Inverse();
    v.frustum = Frustum(map.camera(kf.camera_id), v.world_from_cam, depth);
    s.keyframes.push_back(v);
  }
  return s;
}

PlanView ReadPlanJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "", "cannot open file");
  json j;
  try {
    j = json::parse(in);
  } catch (const json::exception& e) {
    throw InputError(path, "", "", std::string("not JSON: ") + e.what());
  }
  if (!j.is_object()) throw InputError(path, "", "", "expected a JSON object (amloc plan --json)");
  if (!j.contains("pose")) throw InputError(path, "", "pose", "missing (amloc plan --json)");
  PlanView p;
  p.next_world_from_cam = PoseFromJson(j["pose"], path, "", "pose");
  if (j.contains("mode") && j["mode"].is_string()) p.mode = j["mode"].get<std::string>();
  for (const char* k : {"quality", "likelihood", "collision", "goal_distance"}) {
    if (j.contains(k)) p.scores[k] = NumberOrNaN(j[k]);
  }
  for (const char* k : {"start", "current"}) {
    if (j.contains(k) && !p.start) p.start = PoseFromJson(j[k], path, "", k);
  }
  if (j.contains("goal")) p.goal = PoseFromJson(j["goal"], path, "", "goal");
  if (j.contains("top")) {
    if (!j["top"].is_array()) throw InputError(path, "", "top", "expected an array");
    int64_t rank = 0;
    for (const auto& c : j["top"]) {
      const std::string rec = "top[" + std::to_string(rank) + "]";
      if (!c.is_object() || !c.contains("pose")) throw InputError(path, rec, "pose", "missing");
      ScoredPose sp;
      sp.id = rank++;
      sp.world_from_cam = PoseFromJson(c["pose"], path, rec, "pose");
      for (const char* k : {"quality", "likelihood", "collision", "goal_distance"}) {
        if (c.contains(k)) sp.scores[k] = NumberOrNaN(c[k]);
      }
      p.top.push_back(sp);
    }
  }
  return p;
}

std::map<int64_t, std::map<std::string, double>> ReadScores(const std::string& path,
                                                            std::vector<ScoredPose>* poses_out) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "", "cannot open file");
  std::stringstream buf;
  buf << in.rdbuf();
  const std::string text = buf.str();
  std::map<int64_t, std::map<std::string, double>> out;
  const size_t first = text.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) throw InputError(path, "", "", "empty file");
  if (text[first] == '{') {
    json j;
    try {
      j = json::parse(text);
    } catch (const json::exception& e) {
      throw InputError(path, "", "", std::string("not JSON: ") + e.what());
    }
    if (!j.contains("poses") || !j["poses"].is_array()) {
      throw InputError(path, "", "poses", "expected an array (amloc criteria --json)");
    }
    size_t i = 0;
    for (const auto& p : j["poses"]) {
      const std::string rec = "poses[" + std::to_string(i++) + "]";
      if (!p.is_object() || !p.contains("id") || !p["id"].is_number_integer()) {
        throw InputError(path, rec, "id", "expected an integer");
      }
      const int64_t id = p["id"].get<int64_t>();
      auto& scores = out[id];
      for (const auto& [k, v] : p.items()) {
        if (k == "id") continue;
        if (v.is_number()) scores[k] = v.get<double>();
        else if (v.is_null()) scores[k] = kNaN;
      }
      if (poses_out && p.contains("pose")) {
        ScoredPose sp;
        sp.id = id;
        sp.world_from_cam = PoseFromJson(p["pose"], path, rec, "pose");
        sp.scores = scores;
        poses_out->push_back(sp);
      }
    }
    return out;
  }
  // CSV with an id column.
  std::istringstream lines(text);
  std::string line;
  std::vector<std::string> header;
  int id_col = -1;
  size_t line_no = 0;
  while (std::getline(lines, line)) {
    ++line_no;
    if (Trim(line).empty() || Trim(line)[0] == '#') continue;
    const auto fields = SplitDelimited(line, ',');
    const std::string rec = "line " + std::to_string(line_no);
    if (header.empty()) {
      for (size_t i = 0; i < fields.size(); ++i) {
        header.emplace_back(fields[i]);
        if (fields[i] == "id") id_col = static_cast<int>(i);
      }
      if (id_col < 0) throw InputError(path, rec, "id", "the CSV header has no id column");
      continue;
    }
    if (fields.size() != header.size()) {
      throw InputError(path, rec, "", "expected " + std::to_string(header.size()) + " fields");
    }
    const ParseContext ctx{path, rec};
    const int64_t id = ParseInt(fields[id_col], ctx, "id");
    auto& scores = out[id];
    for (size_t i = 0; i < fields.size(); ++i) {
      if (static_cast<int>(i) == id_col) continue;
      scores[header[i]] = fields[i].empty() ? kNaN : ParseDouble(fields[i], ctx, header[i]);
    }
  }
  if (header.empty()) throw InputError(path, "", "", "empty file");
  return out;
}

void ComputeMeasures(const Map& map, std::vector<ScoredPose>* poses, uint64_t seed,
                     int num_threads) {
  if (poses->empty()) return;
  MeasuresEvaluatorOptions mo;
  mo.generation.seed = seed;
  const MeasuresEvaluator evaluator(map, mo);
  std::vector<Rigid3d> cams;
  cams.reserve(poses->size());
  for (const auto& p : *poses) cams.push_back(p.world_from_cam.Inverse());
  const auto q = evaluator.QualityMany(cams, num_threads);
  const auto l = evaluator.LikelihoodMany(cams, nullptr, num_threads);
  for (size_t i = 0; i < poses->size(); ++i) {
    (*poses)[i].scores["quality"] = q[i];
    (*poses)[i].scores["likelihood"] = l[i];
  }
}

void ChooseScore(VizScene* scene, const std::string& score, std::optional<double> lo,
                 std::optional<double> hi) {
  double mn = std::numeric_limits<double>::infinity(), mx = -mn;
  auto visit = [&](const std::vector<ScoredPose>& v) {
    for (const auto& p : v) {
      const auto it = p.scores.find(score);
      if (it == p.scores.end() || !std::isfinite(it->second)) continue;
      mn = std::min(mn, it->second);
      mx = std::max(mx, it->second);
    }
  };
  visit(scene->poses);
  if (scene->plan) visit(scene->plan->top);
  if (!(mn <= mx)) {
    throw InputError("--score", "", score, "no pose has a value for this score");
  }
  if (score == "quality" || score == "collision") {
    mn = 0.0;
    mx = 1.0;
  }
  const double score_min = lo.value_or(mn), score_max = hi.value_or(mx);
  if (!(score_max >= score_min)) {
    throw InputError("--score-max", "", score, "the maximum is below the minimum");
  }
  scene->score = score;
  scene->score_min = score_min;
  scene->score_max = score_max;
}

std::vector<OccupiedCell> ReadOccupiedCells(const std::string& bt_path, size_t max_cells,
                                            double* resolution) {
  // Validates the file (and reports a bad one as InputError) the way every
  // other command reads it; the leaves are then read with OctoMap directly,
  // which OccupancyMap does not expose.
  const OccupancyMap checked = OccupancyMap::ReadBinary(bt_path);
  if (resolution) *resolution = checked.options().resolution;
  std::ifstream in(bt_path, std::ios::binary);
  octomap::OcTree tree(checked.options().resolution);
  if (!in || !tree.readBinary(in)) throw InputError(bt_path, "", "", "cannot read the octree");
  std::vector<OccupiedCell> out;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (!tree.isNodeOccupied(*it)) continue;
    if (out.size() >= max_cells) {
      LOG(WARNING) << bt_path << ": more than " << max_cells
                   << " occupied cells; only the first are drawn";
      break;
    }
    const octomap::point3d c = it.getCoordinate();
    out.push_back({Eigen::Vector3d(c.x(), c.y(), c.z()), it.getSize()});
  }
  return out;
}

std::string SceneToJson(const VizScene& s) {
  json j;
  j["format"] = "amloc-viz-scene";
  j["version"] = 1;
  j["title"] = s.title;
  j["up"] = Vec(s.up);
  // Flat arrays keep the page small: x0, y0, z0, x1, ...
  std::vector<double> xyz;
  std::vector<int> rgb;
  xyz.reserve(3 * s.points.size());
  rgb.reserve(3 * s.points.size());
  for (size_t i = 0; i < s.points.size(); ++i) {
    for (int k = 0; k < 3; ++k) xyz.push_back(s.points[i][k]);
    for (int k = 0; k < 3; ++k) rgb.push_back(s.point_colours[i][k]);
  }
  j["points"] = {{"count", s.points.size()}, {"xyz", xyz}, {"rgb", rgb}};
  j["frustum_depth"] = s.frustum_depth;
  j["keyframes"] = json::array();
  for (const auto& k : s.keyframes) {
    json f = json::array();
    for (const auto& c : k.frustum) f.push_back(Vec(c));
    j["keyframes"].push_back({{"id", k.id}, {"pose", PoseJson(k.world_from_cam)}, {"frustum", f}});
  }
  j["score"] = {{"name", s.score},
                {"colour_map", ColourMapName(s.colour_map)},
                {"min", s.score_min},
                {"max", s.score_max}};
  json bar = json::array();
  for (const auto& c : ColourBar(s.colour_map, 11)) bar.push_back(ColourJson(c));
  j["score"]["bar"] = bar;
  j["poses"] = json::array();
  for (const auto& p : s.poses) j["poses"].push_back(ScoredPoseJson(p, s));
  if (s.plan) {
    json p;
    p["mode"] = s.plan->mode;
    p["pose"] = PoseJson(s.plan->next_world_from_cam);
    p["scores"] = ScoresJson(s.plan->scores);
    p["start"] = s.plan->start ? PoseJson(*s.plan->start) : json(nullptr);
    p["goal"] = s.plan->goal ? PoseJson(*s.plan->goal) : json(nullptr);
    p["top"] = json::array();
    for (const auto& c : s.plan->top) p["top"].push_back(ScoredPoseJson(c, s));
    j["plan"] = p;
  } else {
    j["plan"] = nullptr;
  }
  j["trajectory"] = json::array();
  for (const auto& c : s.trajectory) j["trajectory"].push_back(Vec(c));
  std::vector<double> cells, sizes;
  for (const auto& c : s.occupied_cells) {
    for (int k = 0; k < 3; ++k) cells.push_back(c.centre[k]);
    sizes.push_back(c.size);
  }
  j["octomap"] = {{"resolution", s.octomap_resolution},
                  {"count", s.occupied_cells.size()},
                  {"centres", cells},
                  {"sizes", sizes}};
  return j.dump();
}

}  // namespace amloc::viz
