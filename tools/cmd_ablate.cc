// `amloc ablate`: the batch ablation of the criteria against localization
// trials (docs/criteria.md), and `amloc ablate merge` for sharded runs.
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "amloc/core/parse.h"
#include "amloc/criteria/ablation.h"
#include "cli_util.h"
#include "command.h"

namespace amloc::cli {
namespace {

struct AblateCliOptions {
  std::string config;
  std::string out;
  std::string shard;
  int threads = 0;
  bool no_merge = false;
  bool check = false;
  bool json = false;
  std::vector<std::string> merge_dirs;
  std::string merge_out;
};

void ParseShard(const std::string& text, int* index, int* count) {
  const auto slash = text.find('/');
  if (slash == std::string::npos)
    throw InputError("--shard", "", "shard", "expected i/N (e.g. 0/4), got '" + text + "'");
  const ParseContext ctx{"--shard", ""};
  const int64_t i = ParseInt(text.substr(0, slash), ctx, "i");
  const int64_t n = ParseInt(text.substr(slash + 1), ctx, "N");
  if (n < 1 || i < 0 || i >= n)
    throw InputError("--shard", "", "shard", "need 0 <= i < N, got '" + text + "'");
  *index = static_cast<int>(i);
  *count = static_cast<int>(n);
}

nlohmann::json MergeJson(const AblationMergeSummary& m) {
  return {{"rows", m.rows},
          {"units", m.units},
          {"rows_csv", m.rows_csv},
          {"summary_json", m.summary_json},
          {"summary_md", m.summary_md}};
}

void RunAblate(const AblateCliOptions& o) {
  if (o.config.empty())
    throw InputError("amloc ablate", "", "CONFIG", "give a definition YAML (or use 'merge')");
  const AblationConfig config = ReadAblationConfig(o.config);
  size_t units = config.scenes.size() * config.query_sets.size();
  if (o.check) {
    nlohmann::json j = {{"config", o.config}, {"name", config.name}, {"valid", true},
                        {"scenes", config.scenes.size()},
                        {"query_sets", config.query_sets.size()}, {"units", units},
                        {"criteria", config.criteria}};
    if (o.json) {
      PrintJson(j);
    } else {
      std::printf("%s: valid, %zu scenes x %zu query sets = %zu units\n", o.config.c_str(),
                  config.scenes.size(), config.query_sets.size(), units);
    }
    return;
  }
  if (o.out.empty()) throw InputError("-o", "", "out", "give the output folder with -o DIR");
  AblationRunOptions ro;
  ro.out_dir = o.out;
  ro.threads = o.threads;
  if (!o.shard.empty()) ParseShard(o.shard, &ro.shard_index, &ro.shard_count);
  const AblationRunSummary s = RunAblation(config, ro);
  nlohmann::json j = {{"config", o.config},
                      {"name", config.name},
                      {"out", o.out},
                      {"shard", std::to_string(ro.shard_index) + "/" +
                                    std::to_string(ro.shard_count)},
                      {"units_total", s.units_total},
                      {"units_skipped", s.units_skipped},
                      {"units_run", s.units_run},
                      {"rows_written", s.rows_written},
                      {"seconds", s.seconds}};
  WriteJsonFile(o.out + "/run-shard-" + std::to_string(ro.shard_index) + "-of-" +
                    std::to_string(ro.shard_count) + ".json",
                j);
  // A whole (unsharded) run merges itself; shards wait for `ablate merge`.
  if (ro.shard_count == 1 && !o.no_merge) {
    j["merge"] = MergeJson(MergeAblation({o.out}, o.out));
  }
  if (o.json) {
    PrintJson(j);
  } else {
    std::printf("%s: %d units (%d already done, %d run), %zu rows, %.1f s -> %s\n",
                config.name.c_str(), s.units_total, s.units_skipped, s.units_run,
                s.rows_written, s.seconds, o.out.c_str());
  }
}

void RunMerge(const AblateCliOptions& o) {
  if (o.merge_dirs.empty()) throw InputError("amloc ablate merge", "", "DIR", "give run folders");
  const std::string out = o.merge_out.empty() ? o.merge_dirs.front() : o.merge_out;
  const AblationMergeSummary m = MergeAblation(o.merge_dirs, out);
  if (o.json) {
    PrintJson(MergeJson(m));
  } else {
    std::printf("merged %zu units, %zu rows -> %s, %s, %s\n", m.units, m.rows,
                m.rows_csv.c_str(), m.summary_json.c_str(), m.summary_md.c_str());
  }
}

void Setup(CLI::App& app) {
  auto* sub = app.add_subcommand(
      "ablate",
      "Batch ablation: the paper's measure vs D/E/T-optimal criteria against localization "
      "trials");
  auto o = std::make_shared<AblateCliOptions>();
  sub->add_option("config", o->config, "Ablation definition (YAML, experiments/ablation/)");
  sub->add_option("-o,--out", o->out, "Output folder (units/, rows.csv, summary.json/.md)");
  sub->add_option("--shard", o->shard, "Run only shard i of N (units k with k % N == i)");
  sub->add_option("--threads", o->threads, "Worker threads (default: all cores)");
  sub->add_flag("--no-merge", o->no_merge, "Do not write rows.csv / summaries after the run");
  sub->add_flag("--check", o->check, "Validate the definition and exit");
  sub->add_flag("--json", o->json, "Print one JSON document");
  sub->require_subcommand(0, 1);
  auto* merge = sub->add_subcommand("merge", "Merge the unit files of shard folders");
  merge->add_option("dirs", o->merge_dirs, "Run folders (each with units/)")->required();
  merge->add_option("-o,--out", o->merge_out, "Where to write the merged tables (default: "
                                               "the first folder)");
  merge->add_flag("--json", o->json, "Print one JSON document");
  sub->footer(
      "Examples:\n"
      "  amloc ablate experiments/ablation/reference.yaml -o out/ablation\n"
      "  amloc ablate experiments/ablation/reference.yaml --check\n"
      "  # sharded (e.g. a Slurm array, task id i of 4):\n"
      "  amloc ablate def.yaml -o out/shard$i --shard $i/4 --threads 2\n"
      "  amloc ablate merge out/shard0 out/shard1 out/shard2 out/shard3 -o out/all\n"
      "  /usr/bin/python3 experiments/ablation/plot.py out/ablation\n"
      "An interrupted run resumes: finished units (DIR/units/*.csv) are skipped.");
  merge->callback([o] { RunMerge(*o); });
  sub->callback([o, merge] {
    if (merge->parsed()) return;
    RunAblate(*o);
  });
}

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(ablate, 41, amloc::cli::Setup);
