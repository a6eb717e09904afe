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
#include <cstdint>
#include <string>
#include <string_view>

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

// --- Native snapshot (native_io.cc; layout in docs/snapshot-format.md).
// The stream writer needs a seekable stream (file, stringstream): the header
// checksum is patched after the payload. The stream reader reads `in` to its
// end; `source` names it in error messages.
void WriteNativeMap(const Map& map, std::ostream& out);
Map ReadNativeMap(std::istream& in, const std::string& source);
void WriteNativeMap(const Map& map, const std::string& path);  // atomic
Map ReadNativeMap(const std::string& path);
// The native snapshot's payload checksum (docs/snapshot-format.md); exposed
// for tests and the fuzz harness, which re-seal mutated payloads.
uint64_t NativeChecksum(const char* data, size_t size);

// --- COLMAP (colmap_io.cc). Keyframe ids are COLMAP image ids, cameras keep
// their ids, point ids are POINT3D_IDs. Directory writers are atomic.
Map ReadColmapText(const std::string& dir);
void WriteColmapText(const Map& map, const std::string& dir);
Map ReadColmapBinary(const std::string& dir);
void WriteColmapBinary(const Map& map, const std::string& dir);
// In-memory forms of the above (the file functions call these; tests and the
// fuzz harnesses use them directly). `dir` names the model in error messages
// ("<dir>/images.txt: line 7: field 'QW': ...") and in metadata.source.
Map ParseColmapText(std::string_view cameras_txt, std::string_view images_txt,
                    std::string_view points3D_txt, const std::string& dir);
void FormatColmapText(const Map& map, std::string* cameras_txt, std::string* images_txt,
                      std::string* points3D_txt);
Map ParseColmapBinary(const std::string& cameras_bin, const std::string& images_bin,
                      const std::string& points3D_bin, const std::string& dir);
void FormatColmapBinary(const Map& map, std::string* cameras_bin, std::string* images_bin,
                        std::string* points3D_bin);

// --- BAL (bal_io.cc).
Map ReadBal(std::istream& in, const std::string& source);
Map ReadBal(const std::string& path);

}  // namespace amloc
