// Helpers shared by the CLI commands (thin glue; no algorithms here).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "amloc/map/map.h"
#include "amloc/map/map_io.h"
#include "amloc/map/pose_io.h"
#include "amloc/occupancy/occupancy_map.h"

namespace amloc::cli {

// Prints one JSON document on stdout (indented, trailing newline).
void PrintJson(const nlohmann::json& j);
// Writes JSON atomically to a file.
void WriteJsonFile(const std::string& path, const nlohmann::json& j);

// Reads a map in any format, logging what was detected.
Map LoadMap(const std::string& path, MapFormat* detected = nullptr);
// Writes a map, choosing the format as `amloc map convert` does: an explicit
// --format wins, else the native extension writes a snapshot and a path
// without an extension writes a COLMAP text folder.
void SaveMap(const Map& map, const std::string& path,
             const std::optional<std::string>& format_name);

// Poses from exactly one of --pose (id 0) or --poses FILE (CSV). Throws
// InputError if neither or both are given.
std::vector<PoseRecord> PosesFromOptions(const std::string& pose_text,
                                         const std::string& poses_file);

// [tx, ty, tz, qw, qx, qy, qz] of a world_from_cam pose.
nlohmann::json PoseToJson(const Rigid3d& world_from_cam);

// Adds the standard `--pose` / `--poses` options to a subcommand.
void AddPoseOptions(CLI::App* sub, std::string* pose_text, std::string* poses_file);

// `--view-carving` and its parameters (docs/planning.md, "View carving"),
// shared by `amloc fly` and `amloc octomap`.
struct ViewCarvingCli {
  bool on = false;
  double max_edge = ViewCarvingParams().max_edge_px;
  double depth_ratio = ViewCarvingParams().max_depth_ratio;
  double margin = ViewCarvingParams().margin;
};
void AddViewCarvingOptions(CLI::App* sub, ViewCarvingCli* o);
// Checks the values (an InputError naming the option) and that a changed
// parameter comes with --view-carving, then sets them in `oo`.
void ApplyViewCarvingOptions(const ViewCarvingCli& o, OccupancyOptions* oo);

// A named set of a subcommand's options (`amloc fly --preset NAME`): each
// entry an option's long name and its value ("" for a flag).
struct PresetEntry {
  std::string option;
  std::string value;
};
// Gives every option an entry names that the command line left unset (and
// none of whose excluded options it set) the entry's value, as if it had been
// typed there, and runs its callback (its checks included). Returns the
// entries the command line overrode (their option names). Call it from the
// subcommand's callback, before the values are read. An entry naming no
// option of `sub` is a programming error (std::logic_error).
std::vector<std::string> ApplyPreset(CLI::App* sub, const std::vector<PresetEntry>& entries);
// What a parsed subcommand was given, as one command line in declaration
// order ("amloc fly --world stairs --seed 2 ..."; a preset's options
// included once ApplyPreset has run; values with characters a shell would
// read are single-quoted). For reports: how to run it again.
std::string CommandLineOf(const CLI::App& sub);
// The entries as a command line: "--a --b 2 ...".
std::string PresetCommandLine(const std::vector<PresetEntry>& entries);

}  // namespace amloc::cli
