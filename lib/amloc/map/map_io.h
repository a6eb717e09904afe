// Reading and writing maps in every supported format, with detection.
//
//   kNative        one-file snapshot "*.amap" (docs/snapshot-format.md)
//   kColmapText    COLMAP sparse model folder: cameras.txt, images.txt,
//                  points3D.txt
//   kColmapBinary  COLMAP sparse model folder: cameras.bin, images.bin,
//                  points3D.bin (COLMAP's default)
//   kBal           Bundle Adjustment in the Large problem file (read only)
//
// Every reader validates what it reads (Map::Validate) and throws InputError
// naming the file, record and field on bad input. Every writer is atomic: the
// output appears complete or not at all.
#pragma once

#include <istream>
#include <optional>
#include <ostream>
#include <string>

#include "amloc/map/map.h"

namespace amloc {

enum class MapFormat { kNative, kColmapText, kColmapBinary, kBal };

// "native", "colmap-text", "colmap-bin", "bal".
std::string MapFormatName(MapFormat format);
std::optional<MapFormat> MapFormatFromName(const std::string& name);

// The native snapshot extension, ".amap".
inline constexpr const char* kNativeExtension = ".amap";

// Detects the format of an existing path from what it is: a directory with
// cameras.txt/images.txt/points3D.txt (text) or *.bin (binary); a file that
// starts with the native magic; a text file whose first line is a BAL header
// (three integers). Throws InputError otherwise.
MapFormat DetectMapFormat(const std::string& path);

// Reads a map in any supported format (detected). `detected`, if given,
// receives the format.
Map ReadMap(const std::string& path, MapFormat* detected = nullptr);

// The output format for `path`: an explicit `format_name` (as accepted by
// MapFormatFromName) wins; otherwise the native extension gives kNative and a
// path without an extension gives kColmapText. Throws InputError for anything
// else (and for kBal, which is read-only).
MapFormat OutputMapFormat(const std::string& path,
                          const std::optional<std::string>& format_name);

// Writes atomically in `format`.
void WriteMap(const Map& map, const std::string& path, MapFormat format);

// --- Native snapshot (native_io.cc).
void WriteNativeMap(const Map& map, std::ostream& out);
Map ReadNativeMap(std::istream& in, const std::string& source);
void WriteNativeMap(const Map& map, const std::string& path);  // atomic
Map ReadNativeMap(const std::string& path);

// --- COLMAP (colmap_io.cc). Keyframe ids are COLMAP image ids, cameras keep
// their ids, point ids are POINT3D_IDs. Directory writers are atomic.
Map ReadColmapText(const std::string& dir);
void WriteColmapText(const Map& map, const std::string& dir);
Map ReadColmapBinary(const std::string& dir);
void WriteColmapBinary(const Map& map, const std::string& dir);

// --- BAL (bal_io.cc).
Map ReadBal(std::istream& in, const std::string& source);
Map ReadBal(const std::string& path);

}  // namespace amloc
