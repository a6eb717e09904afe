// Format names, detection and dispatch (see map_io.h).
#include "amloc/map/map_io.h"

#include <cctype>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "amloc/core/error.h"
#include "amloc/core/parse.h"

namespace amloc {

namespace fs = std::filesystem;

std::string MapFormatName(MapFormat format) {
  switch (format) {
    case MapFormat::kNative: return "native";
    case MapFormat::kColmapText: return "colmap-text";
    case MapFormat::kColmapBinary: return "colmap-bin";
    case MapFormat::kBal: return "bal";
  }
  return "unknown";
}

std::optional<MapFormat> MapFormatFromName(const std::string& name) {
  for (MapFormat f : {MapFormat::kNative, MapFormat::kColmapText, MapFormat::kColmapBinary,
                      MapFormat::kBal}) {
    if (MapFormatName(f) == name) return f;
  }
  return std::nullopt;
}

namespace {

bool HasAll(const fs::path& dir, const char* ext) {
  std::error_code ec;
  for (const char* name : {"cameras", "images", "points3D"}) {
    if (!fs::is_regular_file(dir / (std::string(name) + ext), ec)) return false;
  }
  return true;
}

// Whether `line` consists of exactly three unsigned integers.
bool IsBalHeader(const std::string& line) {
  const auto fields = SplitWhitespace(line);
  if (fields.size() != 3) return false;
  for (std::string_view f : fields) {
    if (f.empty() || f.size() > 19) return false;
    for (char c : f) {
      if (!std::isdigit(static_cast<unsigned char>(c))) return false;
    }
  }
  return true;
}

}  // namespace

MapFormat DetectMapFormat(const std::string& path) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) throw InputError(path, "", "", "no such file or directory");
  if (fs::is_directory(st)) {
    // COLMAP's own reader prefers the binary model when both are present.
    if (HasAll(path, ".bin")) return MapFormat::kColmapBinary;
    if (HasAll(path, ".txt")) return MapFormat::kColmapText;
    throw InputError(path, "", "", "directory is not a COLMAP model (needs cameras, images "
                                   "and points3D as .txt or .bin)");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "", "cannot open file");
  char magic[8] = {};
  in.read(magic, 8);
  const std::streamsize got = in.gcount();
  if (got == 0) throw InputError(path, "", "", "empty file");
  if (got == 8 && std::memcmp(magic, "AMLOCMAP", 8) == 0) return MapFormat::kNative;
  in.clear();
  in.seekg(0);
  std::string line;
  // The first non-empty line (bounded read: a binary file has no newline).
  while (true) {
    line.clear();
    char c;
    while (in.get(c) && c != '\n' && line.size() < 256) line.push_back(c);
    if (!Trim(line).empty() || !in) break;
  }
  if (IsBalHeader(line)) return MapFormat::kBal;
  throw InputError(path, "", "", "unknown map format (expected a native snapshot, a COLMAP "
                                 "model folder or a BAL problem)");
}

Map ReadMap(const std::string& path, MapFormat* detected) {
  const MapFormat format = DetectMapFormat(path);
  if (detected) *detected = format;
  switch (format) {
    case MapFormat::kNative: return ReadNativeMap(path);
    case MapFormat::kColmapText: return ReadColmapText(path);
    case MapFormat::kColmapBinary: return ReadColmapBinary(path);
    case MapFormat::kBal: return ReadBal(path);
  }
  throw InputError(path, "", "", "unknown map format");
}

MapFormat OutputMapFormat(const std::string& path,
                          const std::optional<std::string>& format_name) {
  if (format_name) {
    const auto f = MapFormatFromName(*format_name);
    if (!f) {
      throw InputError("--format", "", "", "unknown map format '" + *format_name +
                                               "' (native, colmap-text or colmap-bin)");
    }
    if (*f == MapFormat::kBal) {
      throw InputError("--format", "", "", "bal is an input format only");
    }
    return *f;
  }
  std::string p = path;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  const std::string ext = fs::path(p).extension().string();
  if (ext == kNativeExtension) return MapFormat::kNative;
  if (ext.empty()) return MapFormat::kColmapText;
  throw InputError(path, "", "", "cannot choose an output format from extension '" + ext +
                                     "': use " + kNativeExtension +
                                     " (native), a path without extension (COLMAP text "
                                     "folder) or --format");
}

void WriteMap(const Map& map, const std::string& path, MapFormat format) {
  std::string p = path;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  switch (format) {
    case MapFormat::kNative: WriteNativeMap(map, p); return;
    case MapFormat::kColmapText: WriteColmapText(map, p); return;
    case MapFormat::kColmapBinary: WriteColmapBinary(map, p); return;
    case MapFormat::kBal: break;
  }
  throw InputError(path, "", "", "cannot write format " + MapFormatName(format));
}

}  // namespace amloc
