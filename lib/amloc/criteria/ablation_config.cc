// YAML definition of the ablation: strict parsing (unknown keys, wrong types,
// missing files and empty query sets are InputErrors naming the key path).
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "amloc/core/error.h"
#include "amloc/criteria/ablation.h"

namespace amloc {
namespace {

namespace fs = std::filesystem;

struct Ctx {
  std::string path;  // YAML file
  std::string where; // key path, e.g. "scenes[1].synth"
  Ctx Sub(const std::string& key) const {
    return {path, where.empty() ? key : where + "." + key};
  }
  Ctx Index(size_t i) const { return {path, where + "[" + std::to_string(i) + "]"}; }
  [[noreturn]] void Fail(const std::string& field, const std::string& msg) const {
    throw InputError(path, where.empty() ? "top level" : where, field, msg);
  }
};

void CheckKeys(const YAML::Node& node, const std::set<std::string>& allowed, const Ctx& ctx) {
  if (!node.IsMap()) ctx.Fail("", "expected a mapping");
  for (const auto& kv : node) {
    const std::string key = kv.first.as<std::string>();
    if (!allowed.count(key)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      ctx.Fail(key, "unknown key (allowed: " + list + ")");
    }
  }
}

template <typename T>
T Get(const YAML::Node& node, const std::string& key, const Ctx& ctx, T fallback) {
  const YAML::Node v = node[key];
  if (!v) return fallback;
  try {
    return v.as<T>();
  } catch (const YAML::Exception&) {
    ctx.Fail(key, "wrong type or value");
  }
}

double GetFinite(const YAML::Node& node, const std::string& key, const Ctx& ctx,
                 double fallback) {
  const double v = Get<double>(node, key, ctx, fallback);
  if (!std::isfinite(v)) ctx.Fail(key, "not a finite number");
  return v;
}

std::string Resolve(const std::string& yaml_path, const std::string& p) {
  if (p.empty() || fs::path(p).is_absolute()) return p;
  const fs::path base = fs::path(yaml_path).parent_path();
  return (base / p).lexically_normal().string();
}

bool ValidName(const std::string& s) {
  if (s.empty()) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.'))
      return false;
  return true;
}

void ParseTrials(const YAML::Node& n, const Ctx& ctx, TrialOptions* t, bool top_level,
                 AblationConfig* config) {
  std::set<std::string> keys = {"repetitions",        "pixel_noise",
                                "outlier_share",      "min_inliers",
                                "max_position_error", "max_rotation_error_deg",
                                "start",              "prior_translation_sigma",
                                "prior_rotation_sigma", "ransac_px", "prior_loss_px",
                                "ransac_iterations",  "inlier_threshold_px",
                                "max_depth",          "seed"};
  if (top_level) keys.insert("true_recognition");
  CheckKeys(n, keys, ctx);
  t->repetitions = Get<int>(n, "repetitions", ctx, t->repetitions);
  t->pixel_noise = GetFinite(n, "pixel_noise", ctx, t->pixel_noise);
  t->outlier_share = GetFinite(n, "outlier_share", ctx, t->outlier_share);
  t->min_inliers = Get<int>(n, "min_inliers", ctx, t->min_inliers);
  t->max_position_error = GetFinite(n, "max_position_error", ctx, t->max_position_error);
  t->max_rotation_error_deg =
      GetFinite(n, "max_rotation_error_deg", ctx, t->max_rotation_error_deg);
  const std::string start = Get<std::string>(n, "start", ctx, t->use_motion_prior ? "prior" : "cold");
  if (start != "cold" && start != "prior") ctx.Fail("start", "must be 'cold' or 'prior'");
  t->use_motion_prior = start == "prior";
  t->prior_translation_sigma =
      GetFinite(n, "prior_translation_sigma", ctx, t->prior_translation_sigma);
  t->prior_rotation_sigma = GetFinite(n, "prior_rotation_sigma", ctx, t->prior_rotation_sigma);
  t->prior_loss_px = GetFinite(n, "prior_loss_px", ctx, t->prior_loss_px);
  t->ransac_px = GetFinite(n, "ransac_px", ctx, t->ransac_px);
  t->ransac_iterations = Get<int>(n, "ransac_iterations", ctx, t->ransac_iterations);
  t->inlier_threshold_px = GetFinite(n, "inlier_threshold_px", ctx, t->inlier_threshold_px);
  t->max_depth = GetFinite(n, "max_depth", ctx, t->max_depth);
  t->seed = Get<uint64_t>(n, "seed", ctx, t->seed);
  const std::string problems = t->Check();
  if (!problems.empty()) ctx.Fail("", problems);
  if (top_level && n["true_recognition"]) {
    const YAML::Node r = n["true_recognition"];
    const Ctx rc = ctx.Sub("true_recognition");
    if (r.IsScalar()) {
      const std::string v = r.as<std::string>();
      if (v == "default") {
        config->true_recognition = DefaultTrueRecognitionModel();
        config->true_recognition_source = "default";
      } else if (v == "paper") {
        config->true_recognition = RecognitionModel();
        config->true_recognition_source = "paper (same as the measure: circular)";
      } else {
        const std::string p = Resolve(ctx.path, v);
        if (!fs::exists(p)) rc.Fail("", "file not found: " + p);
        config->true_recognition = RecognitionModel::FromJsonFile(p);
        config->true_recognition_source = p;
      }
    } else {
      CheckKeys(r, {"angle_model", "angle_exponent", "s0"}, rc);
      RecognitionModel m;
      const std::string am = Get<std::string>(r, "angle_model", rc, "cos");
      if (am == "cos") {
        m.angle_model = RecognitionModel::AngleModel::kCos;
      } else if (am == "cos_power") {
        m.angle_model = RecognitionModel::AngleModel::kCosPower;
      } else {
        rc.Fail("angle_model", "must be 'cos' or 'cos_power'");
      }
      m.angle_exponent = GetFinite(r, "angle_exponent", rc, m.angle_exponent);
      if (r["s0"]) {
        std::vector<double> s0;
        try {
          s0 = r["s0"].as<std::vector<double>>();
        } catch (const YAML::Exception&) {
          rc.Fail("s0", "expected a list of 4 numbers");
        }
        if (s0.size() != 4) rc.Fail("s0", "expected a list of 4 numbers");
        for (int i = 0; i < 4; ++i) m.s0[i] = s0[i];
      }
      m.Check(ctx.path + ": " + rc.where);
      config->true_recognition = m;
      config->true_recognition_source = "inline";
    }
  }
}

SynthOptions ParseSynth(const YAML::Node& n, const Ctx& ctx) {
  CheckKeys(n,
            {"seed", "texture", "sparse_density", "rich_density", "num_landmarks", "room_size",
             "floor_and_ceiling", "num_keyframes", "height", "baseline", "yaw_span",
             "yaw_offset", "full_turn", "image_width", "image_height", "focal", "max_depth",
             "detection_probability", "pixel_noise", "point_noise", "pose_noise_translation",
             "pose_noise_rotation"},
            ctx);
  SynthOptions o;
  o.seed = Get<uint64_t>(n, "seed", ctx, o.seed);
  const std::string tex = Get<std::string>(n, "texture", ctx, "rich");
  if (tex == "rich") {
    o.texture = TextureDensity::kRich;
  } else if (tex == "sparse") {
    o.texture = TextureDensity::kSparse;
  } else {
    ctx.Fail("texture", "must be 'sparse' or 'rich'");
  }
  o.sparse_density = GetFinite(n, "sparse_density", ctx, o.sparse_density);
  o.rich_density = GetFinite(n, "rich_density", ctx, o.rich_density);
  o.num_landmarks = Get<int64_t>(n, "num_landmarks", ctx, o.num_landmarks);
  if (n["room_size"]) {
    std::vector<double> r;
    try {
      r = n["room_size"].as<std::vector<double>>();
    } catch (const YAML::Exception&) {
      ctx.Fail("room_size", "expected [x, y, z]");
    }
    if (r.size() != 3) ctx.Fail("room_size", "expected [x, y, z]");
    o.room_size = Eigen::Vector3d(r[0], r[1], r[2]);
  }
  o.floor_and_ceiling = Get<bool>(n, "floor_and_ceiling", ctx, o.floor_and_ceiling);
  o.num_keyframes = Get<int>(n, "num_keyframes", ctx, o.num_keyframes);
  o.height = GetFinite(n, "height", ctx, o.height);
  o.baseline = GetFinite(n, "baseline", ctx, o.baseline);
  o.yaw_span = GetFinite(n, "yaw_span", ctx, o.yaw_span);
  o.yaw_offset = GetFinite(n, "yaw_offset", ctx, o.yaw_offset);
  o.full_turn = Get<bool>(n, "full_turn", ctx, o.full_turn);
  o.image_width = Get<int>(n, "image_width", ctx, o.image_width);
  o.image_height = Get<int>(n, "image_height", ctx, o.image_height);
  o.focal = GetFinite(n, "focal", ctx, o.focal);
  o.max_depth = GetFinite(n, "max_depth", ctx, o.max_depth);
  o.detection_probability = GetFinite(n, "detection_probability", ctx, o.detection_probability);
  o.pixel_noise = GetFinite(n, "pixel_noise", ctx, o.pixel_noise);
  o.point_noise = GetFinite(n, "point_noise", ctx, o.point_noise);
  o.pose_noise_translation =
      GetFinite(n, "pose_noise_translation", ctx, o.pose_noise_translation);
  o.pose_noise_rotation = GetFinite(n, "pose_noise_rotation", ctx, o.pose_noise_rotation);
  const std::string problems = o.Check();
  if (!problems.empty()) ctx.Fail("", problems);
  return o;
}

void CheckKeyframeSpec(const std::string& spec, bool allow_all, const Ctx& ctx) {
  if (spec == "first" || spec == "middle" || spec == "last") return;
  if (allow_all && spec == "all") return;
  for (char c : spec)
    if (!std::isdigit(static_cast<unsigned char>(c)) || spec.empty())
      ctx.Fail("keyframe", "expected first, middle, last" + std::string(allow_all ? ", all" : "") +
                               " or a keyframe id, got '" + spec + "'");
  if (spec.empty()) ctx.Fail("keyframe", "empty");
}

AblationQuerySet ParseQuerySet(const YAML::Node& n, const Ctx& ctx) {
  if (!n.IsMap()) ctx.Fail("", "expected a mapping");
  AblationQuerySet q;
  q.name = Get<std::string>(n, "name", ctx, "");
  if (!ValidName(q.name)) ctx.Fail("name", "required; letters, digits, '-', '_', '.' only");
  const std::string type = Get<std::string>(n, "type", ctx, "");
  if (type == "around_keyframes") {
    q.type = AblationQuerySet::Type::kAroundKeyframes;
    CheckKeys(n, {"name", "type", "count", "translation_sigma", "rotation_sigma_deg"}, ctx);
    q.count = Get<int>(n, "count", ctx, 0);
    if (q.count <= 0) ctx.Fail("count", "empty query set: count must be >= 1");
    q.translation_sigma = GetFinite(n, "translation_sigma", ctx, q.translation_sigma);
    q.rotation_sigma_deg = GetFinite(n, "rotation_sigma_deg", ctx, q.rotation_sigma_deg);
    if (q.translation_sigma < 0 || q.rotation_sigma_deg < 0) ctx.Fail("", "sigmas must be >= 0");
  } else if (type == "candidate_grid") {
    q.type = AblationQuerySet::Type::kCandidateGrid;
    CheckKeys(n, {"name", "type", "keyframe", "xyz_step", "xyz_range", "yaw_step", "yaw_range"},
              ctx);
    q.keyframe = Get<std::string>(n, "keyframe", ctx, "last");
    CheckKeyframeSpec(q.keyframe, false, ctx);
    q.xyz_step = GetFinite(n, "xyz_step", ctx, q.xyz_step);
    q.xyz_range = GetFinite(n, "xyz_range", ctx, q.xyz_range);
    q.yaw_step = GetFinite(n, "yaw_step", ctx, q.yaw_step);
    q.yaw_range = GetFinite(n, "yaw_range", ctx, q.yaw_range);
    if (!(q.xyz_step > 0) || !(q.yaw_step > 0)) ctx.Fail("", "steps must be > 0");
    if (q.xyz_range < 0 || q.yaw_range < 0) ctx.Fail("", "ranges must be >= 0");
    const double n_pos = 2 * std::floor(q.xyz_range / q.xyz_step + 1e-9) + 1;
    const double n_yaw = 2 * std::floor(q.yaw_range / q.yaw_step + 1e-9) + 1;
    if (n_pos * n_pos * n_pos * n_yaw > 1e6) ctx.Fail("", "grid larger than 10^6 poses");
  } else if (type == "rotation_sweep") {
    q.type = AblationQuerySet::Type::kRotationSweep;
    CheckKeys(n, {"name", "type", "keyframe", "axis", "step_deg", "max_deg"}, ctx);
    q.keyframe = Get<std::string>(n, "keyframe", ctx, "middle");
    CheckKeyframeSpec(q.keyframe, false, ctx);
    q.axis = Get<std::string>(n, "axis", ctx, "yaw");
    if (q.axis != "yaw" && q.axis != "pitch" && q.axis != "roll")
      ctx.Fail("axis", "must be yaw, pitch or roll");
    q.step_deg = GetFinite(n, "step_deg", ctx, q.step_deg);
    q.max_deg = GetFinite(n, "max_deg", ctx, q.max_deg);
    if (!(q.step_deg > 0)) ctx.Fail("step_deg", "must be > 0");
    if (!(q.max_deg >= 0)) ctx.Fail("max_deg", "must be >= 0");
  } else if (type == "table1") {
    q.type = AblationQuerySet::Type::kTable1;
    CheckKeys(n,
              {"name", "type", "keyframe", "step_deg", "max_deg", "directions",
               "loss_success_rate"},
              ctx);
    q.keyframe = Get<std::string>(n, "keyframe", ctx, "middle");
    CheckKeyframeSpec(q.keyframe, true, ctx);
    q.step_deg = GetFinite(n, "step_deg", ctx, q.step_deg);
    q.max_deg = GetFinite(n, "max_deg", ctx, 90.0);
    q.directions = Get<int>(n, "directions", ctx, q.directions);
    q.loss_success_rate = GetFinite(n, "loss_success_rate", ctx, q.loss_success_rate);
    if (!(q.step_deg > 0)) ctx.Fail("step_deg", "must be > 0");
    if (!(q.max_deg >= q.step_deg)) ctx.Fail("max_deg", "empty query set: max_deg < step_deg");
    if (q.directions < 1 || q.directions > 8) ctx.Fail("directions", "must be in 1..8");
    if (!(q.loss_success_rate > 0 && q.loss_success_rate <= 1))
      ctx.Fail("loss_success_rate", "must be in (0, 1]");
  } else {
    ctx.Fail("type", "required: around_keyframes, candidate_grid, rotation_sweep or table1");
  }
  return q;
}

}  // namespace

AblationConfig ParseAblationConfig(const std::string& yaml_text, const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw InputError(path, "line " + std::to_string(e.mark.line + 1), "", e.msg);
  }
  const Ctx top{path, ""};
  if (!root.IsMap()) top.Fail("", "expected a mapping at the top level");
  CheckKeys(root,
            {"name", "seed", "scenes", "query_sets", "criteria", "trials", "fisher",
             "assumed_recognition"},
            top);
  AblationConfig c;
  c.path = path;
  c.name = Get<std::string>(root, "name", top, fs::path(path).stem().string());
  c.seed = Get<uint64_t>(root, "seed", top, c.seed);
  c.true_recognition = DefaultTrueRecognitionModel();
  c.true_recognition_source = "default";

  // fisher
  if (root["fisher"]) {
    const Ctx fc = top.Sub("fisher");
    const YAML::Node f = root["fisher"];
    CheckKeys(f, {"pixel_sigma", "use_point_covariance", "max_depth"}, fc);
    FisherOptions& fo = c.criteria_options.fisher;
    fo.pixel_sigma = GetFinite(f, "pixel_sigma", fc, fo.pixel_sigma);
    fo.use_point_covariance = Get<bool>(f, "use_point_covariance", fc, fo.use_point_covariance);
    fo.max_depth = GetFinite(f, "max_depth", fc, fo.max_depth);
    const std::string problems = fo.Check();
    if (!problems.empty()) fc.Fail("", problems);
  }
  if (root["assumed_recognition"]) {
    const std::string p =
        Resolve(path, Get<std::string>(root, "assumed_recognition", top, ""));
    if (!fs::exists(p)) top.Fail("assumed_recognition", "file not found: " + p);
    c.criteria_options.quality.recognition = RecognitionModel::FromJsonFile(p);
  }

  // trials (top level defaults)
  TrialOptions trials;
  if (root["trials"]) ParseTrials(root["trials"], top.Sub("trials"), &trials, true, &c);

  // criteria
  if (root["criteria"]) {
    const Ctx cc = top.Sub("criteria");
    if (!root["criteria"].IsSequence()) cc.Fail("", "expected a list of criterion names");
    std::set<std::string> seen;
    for (size_t i = 0; i < root["criteria"].size(); ++i) {
      const std::string name = root["criteria"][i].as<std::string>();
      if (CriterionGroup(name).empty()) {
        std::string list;
        for (const auto& a : AllCriterionNames()) list += (list.empty() ? "" : ", ") + a;
        cc.Index(i).Fail(name, "unknown criterion (known: " + list + ")");
      }
      if (seen.insert(name).second) c.criteria.push_back(name);
    }
    if (c.criteria.empty()) cc.Fail("", "no criteria listed");
  } else {
    for (const auto& n : AllCriterionNames())
      if (n != "t_opt_ceres") c.criteria.push_back(n);
  }
  std::set<std::string> groups;
  for (const auto& n : c.criteria) groups.insert(CriterionGroup(n));
  c.criteria_options.groups.clear();
  for (const auto& g : CriterionTimingGroups())
    if (groups.count(g)) c.criteria_options.groups.push_back(g);

  // scenes
  const Ctx sc = top.Sub("scenes");
  if (!root["scenes"] || !root["scenes"].IsSequence() || root["scenes"].size() == 0)
    sc.Fail("", "required: a non-empty list of scenes");
  std::set<std::string> scene_names;
  for (size_t i = 0; i < root["scenes"].size(); ++i) {
    const YAML::Node s = root["scenes"][i];
    const Ctx ctx = sc.Index(i);
    CheckKeys(s, {"name", "kind", "synth", "map", "trials"}, ctx);
    AblationScene scene;
    scene.name = Get<std::string>(s, "name", ctx, "");
    if (!ValidName(scene.name)) ctx.Fail("name", "required; letters, digits, '-', '_', '.' only");
    if (!scene_names.insert(scene.name).second) ctx.Fail("name", "duplicate scene name");
    if (s["synth"] && s["map"]) ctx.Fail("synth", "give either synth or map, not both");
    if (s["synth"]) {
      scene.synth = ParseSynth(s["synth"].IsNull() ? YAML::Node(YAML::NodeType::Map) : s["synth"],
                               ctx.Sub("synth"));
      scene.kind = scene.synth->texture == TextureDensity::kSparse ? "sparse" : "rich";
    } else if (s["map"]) {
      scene.map_path = Resolve(path, Get<std::string>(s, "map", ctx, ""));
      if (scene.map_path.empty() || !fs::exists(scene.map_path))
        ctx.Fail("map", "not found: " + scene.map_path);
      scene.kind = "real";
    } else {
      ctx.Fail("", "a scene needs synth: {...} or map: PATH");
    }
    scene.kind = Get<std::string>(s, "kind", ctx, scene.kind);
    if (!ValidName(scene.kind)) ctx.Fail("kind", "letters, digits, '-', '_', '.' only");
    scene.trials = trials;
    if (s["trials"]) ParseTrials(s["trials"], ctx.Sub("trials"), &scene.trials, false, &c);
    c.scenes.push_back(scene);
  }

  // query sets
  const Ctx qc = top.Sub("query_sets");
  if (!root["query_sets"] || !root["query_sets"].IsSequence() || root["query_sets"].size() == 0)
    qc.Fail("", "required: a non-empty list of query sets");
  std::set<std::string> q_names;
  for (size_t i = 0; i < root["query_sets"].size(); ++i) {
    AblationQuerySet q = ParseQuerySet(root["query_sets"][i], qc.Index(i));
    if (!q_names.insert(q.name).second) qc.Index(i).Fail("name", "duplicate query set name");
    c.query_sets.push_back(q);
  }
  return c;
}

AblationConfig ReadAblationConfig(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "", "cannot open the ablation definition");
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseAblationConfig(ss.str(), path);
}

}  // namespace amloc
