#include "amloc/criteria/ablation.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include "amloc/core/atomic_file.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/progress.h"
#include "amloc/core/rng.h"
#include "amloc/core/timer.h"
#include "amloc/criteria/stats.h"
#include "amloc/map/map_io.h"

namespace amloc {
namespace {

namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

uint64_t Fnv1a(const std::string& s) {
  uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  return h;
}

std::string TypeName(AblationQuerySet::Type t) {
  switch (t) {
    case AblationQuerySet::Type::kAroundKeyframes: return "around_keyframes";
    case AblationQuerySet::Type::kCandidateGrid: return "candidate_grid";
    case AblationQuerySet::Type::kRotationSweep: return "rotation_sweep";
    case AblationQuerySet::Type::kTable1: return "table1";
  }
  return "";
}

const char* kDirectionNames[8] = {"left",  "left-up",    "up",   "right-up",
                                  "right", "right-down", "down", "left-down"};

std::string FormatDouble(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.10g", v);
  return buf;
}

Eigen::Quaterniond ExpRotation(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a == 0) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(a, w / a));
}

// --- Scenes -----------------------------------------------------------------

struct LoadedScene {
  Map map;    // what the criteria see
  Map truth;  // the trial truth
};

LoadedScene LoadScene(const AblationScene& s) {
  LoadedScene out;
  if (s.synth) {
    SynthScene room = SynthesizeRoom(*s.synth);
    out.map = std::move(room.map);
    out.truth = std::move(room.truth);
  } else {
    out.map = ReadMap(s.map_path);
    out.truth = out.map;
  }
  if (out.map.points().empty())
    throw InputError(s.synth ? "scene " + s.name : s.map_path, "", "points", "no map points");
  if (out.map.keyframes().empty())
    throw InputError(s.synth ? "scene " + s.name : s.map_path, "", "keyframes", "no keyframes");
  return out;
}

std::vector<keyframe_t> AnchorKeyframes(const Map& map, const std::string& spec,
                                        const std::string& where) {
  std::vector<keyframe_t> ids;
  for (const auto& [id, kf] : map.keyframes()) ids.push_back(id);
  if (spec == "all") return ids;
  if (spec == "first") return {ids.front()};
  if (spec == "last") return {ids.back()};
  if (spec == "middle") return {ids[ids.size() / 2]};
  const keyframe_t id = static_cast<keyframe_t>(std::stoul(spec));
  if (!map.HasKeyframe(id))
    throw InputError(where, "", "keyframe", "no keyframe " + spec + " in the scene");
  return {id};
}

// --- Query poses --------------------------------------------------------------

struct QueryPose {
  Rigid3d world_from_cam;
  int64_t central = -1;    // table1: central keyframe id
  int direction = -1;      // table1: 0..7, -1 for the central view / others
  double step_deg = 0.0;   // table1 / sweep: angle from the anchor
};

std::vector<QueryPose> StaticQueries(const AblationQuerySet& q, const Map& map, uint64_t seed,
                                     const std::string& where) {
  std::vector<QueryPose> out;
  std::vector<keyframe_t> ids;
  for (const auto& [id, kf] : map.keyframes()) ids.push_back(id);
  switch (q.type) {
    case AblationQuerySet::Type::kAroundKeyframes: {
      Rng rng(seed);
      for (int i = 0; i < q.count; ++i) {
        const Rigid3d kf = map.keyframe(ids[size_t(i) % ids.size()]).cam_from_world.Inverse();
        QueryPose p;
        p.world_from_cam = kf;
        p.world_from_cam.translation += rng.NormalVector3(q.translation_sigma);
        p.world_from_cam.rotation =
            (ExpRotation(rng.NormalVector3(q.rotation_sigma_deg * M_PI / 180.0)) * kf.rotation)
                .normalized();
        out.push_back(p);
      }
      break;
    }
    case AblationQuerySet::Type::kCandidateGrid: {
      const keyframe_t id = AnchorKeyframes(map, q.keyframe, where).front();
      const Rigid3d kf = map.keyframe(id).cam_from_world.Inverse();
      const Eigen::Vector3d up = map.metadata().up.normalized();
      Eigen::Vector3d e1 = up.unitOrthogonal();
      const Eigen::Vector3d e2 = up.cross(e1);
      const int np = static_cast<int>(std::floor(q.xyz_range / q.xyz_step + 1e-9));
      const int ny = static_cast<int>(std::floor(q.yaw_range / q.yaw_step + 1e-9));
      for (int ix = -np; ix <= np; ++ix)
        for (int iy = -np; iy <= np; ++iy)
          for (int iz = -np; iz <= np; ++iz)
            for (int iw = -ny; iw <= ny; ++iw) {
              QueryPose p;
              p.world_from_cam.translation =
                  kf.translation + q.xyz_step * (ix * e1 + iy * e2 + iz * up);
              p.world_from_cam.rotation =
                  (Eigen::Quaterniond(Eigen::AngleAxisd(iw * q.yaw_step, up)) * kf.rotation)
                      .normalized();
              out.push_back(p);
            }
      break;
    }
    case AblationQuerySet::Type::kRotationSweep: {
      const keyframe_t id = AnchorKeyframes(map, q.keyframe, where).front();
      const Rigid3d kf = map.keyframe(id).cam_from_world.Inverse();
      // Camera axes: yaw about y (down), pitch about x (right), roll about z.
      const Eigen::Vector3d axis = q.axis == "yaw"     ? Eigen::Vector3d(0, -1, 0)
                                   : q.axis == "pitch" ? Eigen::Vector3d(1, 0, 0)
                                                       : Eigen::Vector3d(0, 0, 1);
      const int n = static_cast<int>(std::floor(q.max_deg / q.step_deg + 1e-9));
      for (int i = -n; i <= n; ++i) {
        QueryPose p;
        p.step_deg = i * q.step_deg;
        p.world_from_cam = kf;
        p.world_from_cam.rotation =
            (kf.rotation * ExpRotation(axis * (p.step_deg * M_PI / 180.0))).normalized();
        out.push_back(p);
      }
      break;
    }
    case AblationQuerySet::Type::kTable1:
      break;
  }
  return out;
}

// --- Rows ------------------------------------------------------------------

std::vector<std::string> RowHeader() {
  std::vector<std::string> h = {"scene", "kind",  "query_set", "type", "pose_index", "central",
                                "direction", "step_deg", "loss", "tx", "ty", "tz", "qw", "qx",
                                "qy", "qz", "visible_points", "fisher_status"};
  for (const auto& c : AllCriterionNames()) h.push_back(c);
  for (const auto& c : std::vector<std::string>{"trial_success_rate", "trial_mean_inliers",
                                                "trial_median_position_error",
                                                "trial_median_rotation_error_deg"})
    h.push_back(c);
  for (const auto& g : CriterionTimingGroups()) h.push_back("time_" + g + "_us");
  h.push_back("time_trials_us");
  return h;
}

std::string JoinCsv(const std::vector<std::string>& v) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? "," : "") + v[i];
  return s;
}

struct EvaluatedPose {
  QueryPose query;
  bool loss = false;
  CriteriaValues values;
  TrialSummary trial;
  double trial_us = 0.0;
};

std::string RowLine(const AblationScene& scene, const AblationQuerySet& q, size_t index,
                    const EvaluatedPose& e, const std::vector<std::string>& criteria) {
  std::vector<std::string> f = {scene.name, scene.kind, q.name, TypeName(q.type),
                                std::to_string(index), std::to_string(e.query.central),
                                e.query.direction >= 0 ? kDirectionNames[e.query.direction] : "-",
                                FormatDouble(e.query.step_deg), e.loss ? "1" : "0"};
  const Rigid3d& p = e.query.world_from_cam;
  for (double v : {p.translation.x(), p.translation.y(), p.translation.z(), p.rotation.w(),
                   p.rotation.x(), p.rotation.y(), p.rotation.z()})
    f.push_back(FormatDouble(v));
  f.push_back(std::to_string(e.values.visible_points));
  f.push_back(FisherStatusName(e.values.fisher_status));
  const auto& names = AllCriterionNames();
  for (size_t i = 0; i < names.size(); ++i) {
    const bool wanted = std::find(criteria.begin(), criteria.end(), names[i]) != criteria.end();
    f.push_back(FormatDouble(wanted ? e.values.values[i] : kNaN));
  }
  f.push_back(FormatDouble(e.trial.success_rate));
  f.push_back(FormatDouble(e.trial.mean_inliers));
  f.push_back(FormatDouble(e.trial.median_position_error));
  f.push_back(FormatDouble(e.trial.median_rotation_error_deg));
  for (double t : e.values.time_us) f.push_back(FormatDouble(t));
  f.push_back(FormatDouble(e.trial_us));
  return JoinCsv(f);
}

std::string UnitName(const AblationScene& s, const AblationQuerySet& q) {
  return s.name + "__" + q.name;
}

// Evaluates one pose: every criterion and the trials.
EvaluatedPose EvaluatePose(const CriteriaEvaluator& ev, const TrialScene& trial_scene,
                           const TrialOptions& trial_options, const QueryPose& q,
                           const std::optional<Rigid3d>& prior, uint64_t seed) {
  EvaluatedPose e;
  e.query = q;
  e.values = ev.Evaluate(q.world_from_cam);
  TrialOptions t = trial_options;
  t.seed = seed;
  Timer timer;
  e.trial = trial_scene.RunTrials(q.world_from_cam, prior, t);
  e.trial_us = 1e6 * timer.ElapsedSeconds() / std::max(1, t.repetitions);
  return e;
}

}  // namespace

std::vector<std::string> AblationUnitNames(const AblationConfig& config) {
  std::vector<std::string> out;
  for (const auto& s : config.scenes)
    for (const auto& q : config.query_sets) out.push_back(UnitName(s, q));
  return out;
}

AblationRunSummary RunAblation(const AblationConfig& config, const AblationRunOptions& options) {
  if (options.shard_count < 1 || options.shard_index < 0 ||
      options.shard_index >= options.shard_count)
    throw InputError("--shard", "", "shard", "expected i/N with 0 <= i < N");
  Timer total;
  AblationRunSummary summary;
  const fs::path units_dir = fs::path(options.out_dir) / "units";
  fs::create_directories(units_dir);

  struct Unit {
    size_t scene, query;
    std::string name;
  };
  std::vector<Unit> todo;
  size_t k = 0;
  for (size_t s = 0; s < config.scenes.size(); ++s)
    for (size_t q = 0; q < config.query_sets.size(); ++q, ++k) {
      if (int(k % size_t(options.shard_count)) != options.shard_index) continue;
      ++summary.units_total;
      const std::string name = UnitName(config.scenes[s], config.query_sets[q]);
      if (fs::exists(units_dir / (name + ".csv"))) {
        ++summary.units_skipped;
        LOG(INFO) << "unit " << name << " already finished, skipped";
        continue;
      }
      todo.push_back({s, q, name});
    }

  // Load every scene this shard needs and resolve its anchors before any work.
  std::map<size_t, std::unique_ptr<LoadedScene>> scenes;
  for (const Unit& u : todo) {
    if (!scenes.count(u.scene))
      scenes[u.scene] = std::make_unique<LoadedScene>(LoadScene(config.scenes[u.scene]));
    const AblationQuerySet& q = config.query_sets[u.query];
    if (q.type != AblationQuerySet::Type::kAroundKeyframes)
      AnchorKeyframes(scenes[u.scene]->map, q.keyframe,
                      config.path + ": query_sets " + q.name + " on scene " +
                          config.scenes[u.scene].name);
  }
  std::map<size_t, std::unique_ptr<CriteriaEvaluator>> evaluators;
  std::map<size_t, std::unique_ptr<TrialScene>> trial_scenes;
  for (auto& [s, ls] : scenes) {
    evaluators[s] = std::make_unique<CriteriaEvaluator>(ls->map, config.criteria_options);
    trial_scenes[s] = std::make_unique<TrialScene>(ls->truth, ls->map, config.true_recognition);
  }

  std::unique_ptr<tbb::global_control> limit;
  if (options.threads > 0)
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                  size_t(options.threads));

  // Work estimate for the progress bar: one tick per evaluated pose.
  struct Prepared {
    Unit unit;
    std::vector<QueryPose> poses;          // static sets
    std::vector<std::pair<keyframe_t, int>> sweeps;  // table1 (central, direction)
    std::vector<keyframe_t> centrals;
    int max_steps = 0;
    uint64_t seed = 0;
  };
  std::vector<Prepared> prepared;
  size_t total_ticks = 0;
  for (const Unit& u : todo) {
    Prepared p;
    p.unit = u;
    const AblationQuerySet& q = config.query_sets[u.query];
    const AblationScene& sc = config.scenes[u.scene];
    p.seed = MixSeed(config.seed, Fnv1a(u.name));
    const Map& map = scenes[u.scene]->map;
    if (q.type == AblationQuerySet::Type::kTable1) {
      p.centrals = AnchorKeyframes(map, q.keyframe, sc.name);
      for (keyframe_t c : p.centrals)
        for (int d = 0; d < q.directions; ++d) p.sweeps.emplace_back(c, d);
      p.max_steps = static_cast<int>(std::floor(q.max_deg / q.step_deg + 1e-9));
      total_ticks += p.centrals.size() + p.sweeps.size() * size_t(p.max_steps);
    } else {
      p.poses = StaticQueries(q, map, MixSeed(p.seed, 0xabcdefULL), sc.name);
      if (p.poses.empty())
        throw InputError(config.path, "query_sets " + q.name, "", "empty query set");
      total_ticks += p.poses.size();
    }
    prepared.push_back(std::move(p));
  }

  ProgressBar progress("ablation " + config.name, total_ticks);
  std::atomic<size_t> rows_written{0};
  tbb::parallel_for(size_t(0), prepared.size(), [&](size_t ui) {
    const Prepared& p = prepared[ui];
    const AblationScene& sc = config.scenes[p.unit.scene];
    const AblationQuerySet& q = config.query_sets[p.unit.query];
    const CriteriaEvaluator& ev = *evaluators[p.unit.scene];
    const TrialScene& ts = *trial_scenes[p.unit.scene];
    const Map& map = scenes[p.unit.scene]->map;
    std::vector<EvaluatedPose> results;
    if (q.type != AblationQuerySet::Type::kTable1) {
      results.resize(p.poses.size());
      tbb::parallel_for(size_t(0), p.poses.size(), [&](size_t i) {
        results[i] = EvaluatePose(ev, ts, sc.trials, p.poses[i], std::nullopt,
                                  MixSeed(p.seed, i));
        progress.Advance();
      });
    } else {
      // Central views first (index order), then each sweep's steps.
      std::vector<EvaluatedPose> central(p.centrals.size());
      tbb::parallel_for(size_t(0), p.centrals.size(), [&](size_t i) {
        QueryPose qp;
        qp.world_from_cam = map.keyframe(p.centrals[i]).cam_from_world.Inverse();
        qp.central = p.centrals[i];
        central[i] = EvaluatePose(ev, ts, sc.trials, qp, std::nullopt,
                                  MixSeed(p.seed, 1000000ULL * p.centrals[i]));
        progress.Advance();
      });
      std::vector<std::vector<EvaluatedPose>> sweeps(p.sweeps.size());
      tbb::parallel_for(size_t(0), p.sweeps.size(), [&](size_t si) {
        const auto [cid, d] = p.sweeps[si];
        const Rigid3d start = map.keyframe(cid).cam_from_world.Inverse();
        const double phi = d * M_PI / 4;
        const Eigen::Vector3d axis =
            std::cos(phi) * Eigen::Vector3d(0, -1, 0) + std::sin(phi) * Eigen::Vector3d(1, 0, 0);
        Rigid3d previous = start;
        int step = 1;
        for (; step <= p.max_steps; ++step) {
          QueryPose qp;
          qp.central = cid;
          qp.direction = d;
          qp.step_deg = step * q.step_deg;
          qp.world_from_cam = start;
          qp.world_from_cam.rotation =
              (start.rotation * ExpRotation(axis * (qp.step_deg * M_PI / 180.0))).normalized();
          EvaluatedPose e =
              EvaluatePose(ev, ts, sc.trials, qp, previous,
                           MixSeed(p.seed, 1000000ULL * cid + 1000ULL * (d + 1) + step));
          progress.Advance();
          previous = qp.world_from_cam;
          e.loss = e.trial.success_rate < q.loss_success_rate;
          sweeps[si].push_back(e);
          if (e.loss) break;
        }
        if (step < p.max_steps) progress.Advance(size_t(p.max_steps - step));
      });
      for (auto& c : central) results.push_back(std::move(c));
      for (auto& s : sweeps)
        for (auto& e : s) results.push_back(std::move(e));
    }
    std::ostringstream csv;
    csv << JoinCsv(RowHeader()) << "\n";
    for (size_t i = 0; i < results.size(); ++i)
      csv << RowLine(sc, q, i, results[i], config.criteria) << "\n";
    WriteFileAtomically((units_dir / (p.unit.name + ".csv")).string(), csv.str());
    rows_written += results.size();
    LOG(INFO) << "unit " << p.unit.name << ": " << results.size() << " rows";
  });
  progress.Finish();
  summary.units_run = static_cast<int>(prepared.size());
  summary.rows_written = rows_written;
  summary.seconds = total.ElapsedSeconds();
  return summary;
}

// --- Merge ------------------------------------------------------------------

namespace {

struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  int Col(const std::string& name) const {
    for (size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return int(i);
    return -1;
  }
};

std::vector<std::string> SplitComma(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

double ToDouble(const std::string& s, const std::string& file, size_t line,
                const std::string& field) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size())
    throw InputError(file, "line " + std::to_string(line), field, "not a number: '" + s + "'");
  return v;
}

nlohmann::json J(double v) {
  if (std::isfinite(v)) return v;
  return nullptr;
}

std::string Md(double v, int prec = 3) {
  if (std::isnan(v)) return "–";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.*g", prec, v);
  return buf;
}

// Value at loss as a fraction of the same criterion at the central view,
// oriented so that 1 = "as good as the central view" and smaller = worse:
// v / v_c for quality, likelihood, e_opt*; exp((d - d_c) / 6) for d_opt*
// (ratio of the geometric-mean eigenvalues); t_c / t for t_opt*.
double Fraction(const std::string& c, double v, double vc) {
  if (!std::isfinite(vc)) return kNaN;
  if (c.rfind("d_opt", 0) == 0) {
    if (v == -std::numeric_limits<double>::infinity()) return 0.0;
    return std::exp((v - vc) / 6.0);
  }
  if (c.rfind("t_opt", 0) == 0) {
    if (std::isinf(v)) return 0.0;
    return v > 0 ? vc / v : kNaN;
  }
  return vc != 0 ? v / vc : kNaN;
}

}  // namespace

AblationMergeSummary MergeAblation(const std::vector<std::string>& dirs,
                                   const std::string& out_dir) {
  const std::vector<std::string> header = RowHeader();
  Table table;
  table.header = header;
  std::set<std::string> seen;
  std::vector<std::pair<std::string, std::string>> files;  // unit name, path
  for (const std::string& d : dirs) {
    const fs::path units = fs::path(d) / "units";
    if (!fs::is_directory(units)) throw InputError(d, "", "units", "no units/ folder");
    for (const auto& entry : fs::directory_iterator(units)) {
      const std::string fname = entry.path().filename().string();
      if (entry.path().extension() != ".csv") continue;
      if (!seen.insert(fname).second) continue;
      files.emplace_back(fname, entry.path().string());
    }
  }
  if (files.empty()) throw InputError(dirs.empty() ? "merge" : dirs[0], "", "units", "no unit files");
  std::sort(files.begin(), files.end());
  for (const auto& [name, path] : files) {
    std::ifstream in(path);
    std::string line;
    if (!std::getline(in, line) || SplitComma(line) != header)
      throw InputError(path, "line 1", "header", "not an ablation unit file of this version");
    size_t ln = 1;
    while (std::getline(in, line)) {
      ++ln;
      if (line.empty()) continue;
      auto f = SplitComma(line);
      if (f.size() != header.size())
        throw InputError(path, "line " + std::to_string(ln), "", "wrong number of fields");
      table.rows.push_back(std::move(f));
    }
  }
  fs::create_directories(out_dir);

  // rows.csv
  std::ostringstream rows_csv;
  rows_csv << JoinCsv(header) << "\n";
  for (const auto& r : table.rows) rows_csv << JoinCsv(r) << "\n";
  AblationMergeSummary out;
  out.rows = table.rows.size();
  out.units = files.size();
  out.rows_csv = (fs::path(out_dir) / "rows.csv").string();
  out.summary_json = (fs::path(out_dir) / "summary.json").string();
  out.summary_md = (fs::path(out_dir) / "summary.md").string();
  WriteFileAtomically(out.rows_csv, rows_csv.str());

  auto num = [&](size_t r, const std::string& col) {
    return ToDouble(table.rows[r][size_t(table.Col(col))], "rows", r + 2, col);
  };
  const std::vector<std::string>& criteria = AllCriterionNames();
  std::vector<std::string> present;  // criteria with at least one value
  for (const auto& c : criteria) {
    for (size_t r = 0; r < table.rows.size(); ++r)
      if (!std::isnan(num(r, c))) {
        present.push_back(c);
        break;
      }
  }
  std::vector<double> success(table.rows.size());
  std::vector<int> label(table.rows.size());
  for (size_t r = 0; r < table.rows.size(); ++r) {
    success[r] = num(r, "trial_success_rate");
    label[r] = success[r] >= 0.5 ? 1 : 0;
  }

  nlohmann::json js;
  js["rows"] = table.rows.size();
  js["units"] = files.size();
  js["label"] = "trial_success_rate >= 0.5";
  js["positives"] = std::count(label.begin(), label.end(), 1);
  js["criteria"] = nlohmann::json::object();
  std::ostringstream md;
  md << "# Ablation summary\n\n" << table.rows.size() << " (scene, pose) rows from "
     << files.size() << " units; success label: trial success rate >= 0.5 ("
     << std::count(label.begin(), label.end(), 1) << " positive).\n\n";
  md << "## Predicting trial success\n\n"
     << "| criterion | ROC AUC | Spearman with success rate | cost per evaluation (us, mean) "
        "| median (us) |\n|---|---|---|---|---|\n";
  for (const auto& c : present) {
    std::vector<double> score(table.rows.size()), raw(table.rows.size());
    const bool higher = CriterionHigherIsBetter(c);
    for (size_t r = 0; r < table.rows.size(); ++r) {
      raw[r] = num(r, c);
      score[r] = higher ? raw[r] : -raw[r];
    }
    const double auc = RocAuc(score, label);
    const double rho = Spearman(raw, success);
    std::vector<double> times;
    const std::string tcol = "time_" + CriterionGroup(c) + "_us";
    for (size_t r = 0; r < table.rows.size(); ++r) {
      const double t = num(r, tcol);
      if (std::isfinite(t)) times.push_back(t);
    }
    const Description td = Describe(times);
    std::vector<double> sorted = times;
    std::sort(sorted.begin(), sorted.end());
    const double median = sorted.empty() ? kNaN : sorted[sorted.size() / 2];
    js["criteria"][c] = {{"roc_auc", J(auc)},
                         {"spearman_success_rate", J(rho)},
                         {"higher_is_better", higher},
                         {"time_group", CriterionGroup(c)},
                         {"time_us_mean", J(td.mean)},
                         {"time_us_median", J(median)}};
    md << "| " << c << " | " << Md(auc) << " | " << Md(rho) << " | " << Md(td.mean) << " | "
       << Md(median) << " |\n";
  }
  {
    std::vector<double> tt;
    for (size_t r = 0; r < table.rows.size(); ++r) tt.push_back(num(r, "time_trials_us"));
    js["trial_time_us_mean"] = J(Describe(tt).mean);
    md << "\nOne localization trial (PnP RANSAC + Ceres refinement) costs "
       << Md(Describe(tt).mean) << " us on average.\n";
  }

  // Table I: rows with loss = 1, by kind.
  const int c_scene = table.Col("scene"), c_qs = table.Col("query_set"),
            c_central = table.Col("central"), c_dir = table.Col("direction"),
            c_type = table.Col("type"), c_kind = table.Col("kind"), c_loss = table.Col("loss");
  std::map<std::string, size_t> central_row;  // scene|qs|central -> row
  std::map<std::string, std::set<std::string>> sweeps_by_kind;
  for (size_t r = 0; r < table.rows.size(); ++r) {
    const auto& row = table.rows[r];
    if (row[size_t(c_type)] != "table1") continue;
    const std::string key = row[size_t(c_scene)] + "|" + row[size_t(c_qs)] + "|" +
                            row[size_t(c_central)];
    if (row[size_t(c_dir)] == "-") central_row[key] = r;
  }
  // A sweep counts only if its central view localizes (success rate >= 0.5):
  // otherwise its "loss" at the first step is not a loss caused by rotating.
  auto central_ok = [&](const std::string& key) {
    const auto it = central_row.find(key);
    return it != central_row.end() && num(it->second, "trial_success_rate") >= 0.5;
  };
  std::map<std::string, std::set<std::string>> excluded_by_kind;
  for (size_t r = 0; r < table.rows.size(); ++r) {
    const auto& row = table.rows[r];
    if (row[size_t(c_type)] != "table1" || row[size_t(c_dir)] == "-") continue;
    const std::string key = row[size_t(c_scene)] + "|" + row[size_t(c_qs)] + "|" +
                            row[size_t(c_central)];
    (central_ok(key) ? sweeps_by_kind : excluded_by_kind)[row[size_t(c_kind)]].insert(
        key + "|" + row[size_t(c_dir)]);
  }
  js["table1"] = nlohmann::json::object();
  js["paper_table1_quality"] = {
      {"sparse", {{"mean", 0.112}, {"std", 0.061}, {"min", 0.036}, {"max", 0.183}}},
      {"rich", {{"mean", 0.049}, {"std", 0.054}, {"min", 0.002}, {"max", 0.177}}}};
  if (!sweeps_by_kind.empty()) {
    md << "\n## Table I protocol: criteria at the point of loss\n\n"
       << "Rotating from a central view in 8 directions until the trial fails. Value: the "
          "criterion at the first failing step (mean / std / min / max). Fraction: the same "
          "relative to the central view, oriented so that 1 = as good as the central view "
          "(v/v_c; exp((d-d_c)/6) for D-opt; t_c/t for T-opt).\n\n"
       << "Paper (quality at loss): sparse 0.112 / 0.061 / 0.036 / 0.183, rich 0.049 / "
          "0.054 / 0.002 / 0.177.\n";
  }
  for (const auto& [kind, sweeps] : sweeps_by_kind) {
    nlohmann::json jk;
    size_t losses = 0;
    std::map<std::string, std::vector<double>> at_loss, fractions;
    std::vector<double> loss_angle;
    for (size_t r = 0; r < table.rows.size(); ++r) {
      const auto& row = table.rows[r];
      if (row[size_t(c_type)] != "table1" || row[size_t(c_kind)] != kind ||
          row[size_t(c_loss)] != "1")
        continue;
      const std::string key = row[size_t(c_scene)] + "|" + row[size_t(c_qs)] + "|" +
                              row[size_t(c_central)];
      if (!central_ok(key)) continue;
      ++losses;
      loss_angle.push_back(num(r, "step_deg"));
      const auto it = central_row.find(key);
      for (const auto& c : present) {
        const double v = num(r, c);
        at_loss[c].push_back(v);
        if (it != central_row.end()) fractions[c].push_back(Fraction(c, v, num(it->second, c)));
      }
    }
    jk["sweeps"] = sweeps.size();
    jk["losses"] = losses;
    jk["excluded_sweeps_central_fails"] = excluded_by_kind[kind].size();
    const Description ad = Describe(loss_angle);
    jk["loss_angle_deg"] = {{"mean", J(ad.mean)}, {"std", J(ad.stddev)}, {"min", J(ad.min)},
                            {"max", J(ad.max)}};
    md << "\n### " << kind << " (" << losses << " losses in " << sweeps.size()
       << " sweeps, " << excluded_by_kind[kind].size()
       << " more excluded because their central view fails; loss angle " << Md(ad.mean)
       << " deg mean, " << Md(ad.min) << "–"
       << Md(ad.max) << ")\n\n"
       << "| criterion | mean | std | min | max | fraction mean | fraction std | fraction min "
          "| fraction max |\n|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& c : present) {
      const Description d = Describe(at_loss[c]);
      const Description f = Describe(fractions[c]);
      jk["criteria"][c] = {{"mean", J(d.mean)}, {"std", J(d.stddev)}, {"min", J(d.min)},
                           {"max", J(d.max)}, {"count", d.count},
                           {"fraction", {{"mean", J(f.mean)}, {"std", J(f.stddev)},
                                         {"min", J(f.min)}, {"max", J(f.max)},
                                         {"count", f.count}}}};
      md << "| " << c << " | " << Md(d.mean) << " | " << Md(d.stddev) << " | " << Md(d.min)
         << " | " << Md(d.max) << " | " << Md(f.mean) << " | " << Md(f.stddev) << " | "
         << Md(f.min) << " | " << Md(f.max) << " |\n";
    }
    js["table1"][kind] = jk;
  }
  WriteFileAtomically(out.summary_json, js.dump(2) + "\n");
  WriteFileAtomically(out.summary_md, md.str());
  return out;
}

}  // namespace amloc
