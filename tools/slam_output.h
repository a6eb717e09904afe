// The outputs every command that runs the SLAM front end writes at the end
// (`amloc slam`, `amloc rosbag slam`); defined in cli_util.cc.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "amloc/map/map.h"
#include "amloc/slam/quality_trace.h"
#include "amloc/slam/slam_system.h"

namespace amloc::cli {

// The start every command that runs the SLAM front end shares: creates
// out_dir, resolves and validates the output map path and format (before
// the long run), sets OpenCV's threads, and fills the SlamOptions the
// commands' common options name (threads >= 2: mapping thread).
struct SlamRunSetup {
  std::string map_path;
  std::optional<std::string> map_format;
  slam::SlamOptions options;
};
SlamRunSetup PrepareSlamRun(const std::string& out_dir, const std::string& map_path,
                            const std::string& map_format, int num_features,
                            double init_baseline, int threads, int snapshot_every,
                            uint64_t seed);

// If the run initialised: stamps `source` into the map's metadata, refreshes
// its reprojection errors, saves it (SaveMap rule, `map_format`), writes the
// tracked poses as a TUM trajectory DIR/trajectory.txt whose header starts
// with `label`, and sets j["map"], j["trajectory"] to the paths. Otherwise
// sets both to null and logs a warning naming `input`.
void WriteSlamOutputs(Map& map, const std::vector<slam::FrameLog>& logs,
                      const slam::SlamSummary& summary, const std::string& out_dir,
                      const std::string& map_path,
                      const std::optional<std::string>& map_format, const std::string& source,
                      const std::string& label, const std::string& input, nlohmann::json* j);

// Writes the per-frame log (frames.csv, docs/slam.md) atomically to `path`:
// one row per FrameLog; with `quality` (one row per log), the quality columns
// of `amloc slam --log-quality` as well.
void WriteFramesCsv(const std::vector<slam::FrameLog>& logs,
                    const std::vector<slam::QualityTraceRow>* quality, const std::string& path);

}  // namespace amloc::cli
