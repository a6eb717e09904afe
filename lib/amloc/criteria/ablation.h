// The batch ablation (issue 5): every criterion and the localization trials
// over many scenes and query poses, with the tables that say which criterion
// predicts a loss of localization, and at what cost.
//
// Definition (YAML, docs/criteria.md has the full schema):
//   name, seed, scenes[], query_sets[], criteria[], trials{}, fisher{},
//   assumed_recognition (model JSON path, optional).
// A scene is a seeded synthetic room (`synth:` with SynthOptions fields; the
// generator's truth is the trial truth and the noisy map is what the criteria
// see) or a map on disk (`map:` path, any format ReadMap detects; the map is
// its own truth), with a `kind` label (default: the synth texture, "sparse" /
// "rich", or "real") that groups the Table I statistics, and optional
// per-scene `trials:` overrides (e.g. thresholds in a non-metric map's units).
// Query set types:
//   around_keyframes  `count` poses: keyframe (round robin over ids) perturbed
//                     by N(0, translation_sigma^2) per axis and a rotation of
//                     N(0, rotation_sigma_deg^2) per axis (left, world);
//   candidate_grid    the paper's grid around a keyframe in the gravity frame
//                     (map up): offsets -range..range in `xyz_step` along
//                     world-up-aligned axes, yaw -range..range in `yaw_step`;
//   rotation_sweep    from a keyframe, rotate about a camera axis
//                     (yaw/pitch/roll) from -max_deg to max_deg in step_deg;
//   table1            the paper's Table I protocol: from central views (the
//                     middle keyframe, or all), rotate in 8 directions (left,
//                     left-up, up, right-up, right, right-down, down,
//                     left-down: axis cos(phi) (-y_cam) + sin(phi) x_cam,
//                     phi = k 45 deg) in steps of step_deg until the trial
//                     success rate drops below loss_success_rate (at most
//                     max_deg); the first failing step is the point of loss.
//
// Work units are (scene, query set) pairs, unit k = k-th scene x query set in
// definition order; `--shard i/N` runs the units with k % N == i. Each unit
// writes DIR/units/<scene>__<query_set>.csv atomically; a unit whose file
// exists is skipped (resume). Merge reads every unit file of one or more
// directories and writes rows.csv, summary.json and summary.md.
// Determinism: trial seeds are MixSeed(seed, FNV-1a(scene, query set), pose
// index); query poses are drawn from seeds derived the same way; so criteria
// values and trial outcomes are identical for a seed whatever the sharding,
// thread count or order (only the timing columns vary).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/criteria/evaluator.h"
#include "amloc/criteria/trials.h"
#include "amloc/map/synthetic.h"

namespace amloc {

struct AblationScene {
  std::string name;
  std::string kind;                   // Table I group
  std::optional<SynthOptions> synth;  // synthetic room, or
  std::string map_path;               // a map on disk (its own truth)
  TrialOptions trials;                // effective trial settings (overrides applied)
};

struct AblationQuerySet {
  enum class Type { kAroundKeyframes, kCandidateGrid, kRotationSweep, kTable1 };
  std::string name;
  Type type = Type::kAroundKeyframes;
  // around_keyframes
  int count = 0;
  double translation_sigma = 0.3;  // map units
  double rotation_sigma_deg = 10.0;
  // candidate_grid / rotation_sweep / table1: the anchor keyframe
  // ("first", "middle", "last" or an id; table1 also takes "all").
  std::string keyframe = "middle";
  double xyz_step = 0.3, xyz_range = 1.2;  // candidate_grid (map units)
  double yaw_step = 0.2, yaw_range = 0.6;  // candidate_grid (rad)
  std::string axis = "yaw";                // rotation_sweep: yaw | pitch | roll
  double step_deg = 2.0;                   // rotation_sweep, table1
  double max_deg = 60.0;                   // rotation_sweep, table1
  int directions = 8;                      // table1 (1..8, in the order above)
  double loss_success_rate = 0.5;          // table1
};

struct AblationConfig {
  std::string path;  // the YAML file (errors name it)
  std::string name;
  uint64_t seed = 1;
  std::vector<AblationScene> scenes;
  std::vector<AblationQuerySet> query_sets;
  std::vector<std::string> criteria;  // subset of AllCriterionNames()
  CriteriaOptions criteria_options;   // fisher, assumed recognition, groups
  RecognitionModel true_recognition;  // the trials' model
  std::string true_recognition_source;
};

// Parses and validates a definition; throws InputError(path, "<key path>",
// key, ...) for unknown keys, wrong types, missing files, empty query sets,
// duplicate names. Relative paths are relative to the YAML file's folder.
AblationConfig ReadAblationConfig(const std::string& path);
AblationConfig ParseAblationConfig(const std::string& yaml_text, const std::string& path);

struct AblationRunOptions {
  std::string out_dir;
  int shard_index = 0;  // i of --shard i/N
  int shard_count = 1;  // N
  int threads = 0;      // <= 0: all cores
  bool progress = true;
};

struct AblationRunSummary {
  int units_total = 0;     // in this shard
  int units_skipped = 0;   // found finished in out_dir
  int units_run = 0;
  size_t rows_written = 0;
  double seconds = 0.0;
};

// Runs this shard's unfinished units (see above).
AblationRunSummary RunAblation(const AblationConfig& config, const AblationRunOptions& options);

// The unit file names of a definition, in unit order.
std::vector<std::string> AblationUnitNames(const AblationConfig& config);

struct AblationMergeSummary {
  size_t rows = 0;
  size_t units = 0;
  std::string rows_csv, summary_json, summary_md;
};

// Merges unit files from `dirs` (duplicates by unit name are read once) and
// writes rows.csv, summary.json and summary.md into `out_dir`. Throws
// InputError if no unit file is found or a file is malformed.
AblationMergeSummary MergeAblation(const std::vector<std::string>& dirs,
                                   const std::string& out_dir);

}  // namespace amloc
