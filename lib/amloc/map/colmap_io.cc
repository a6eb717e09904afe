// COLMAP sparse model import/export (text and binary). Temporary: replaced by
// the full implementation in the next commit.
#include "amloc/core/error.h"
#include "amloc/map/map_io.h"

namespace amloc {

Map ReadColmapText(const std::string& dir) {
  throw InputError(dir, "", "", "COLMAP text import not implemented yet");
}
void WriteColmapText(const Map&, const std::string& dir) {
  throw InputError(dir, "", "", "COLMAP text export not implemented yet");
}
Map ReadColmapBinary(const std::string& dir) {
  throw InputError(dir, "", "", "COLMAP binary import not implemented yet");
}
void WriteColmapBinary(const Map&, const std::string& dir) {
  throw InputError(dir, "", "", "COLMAP binary export not implemented yet");
}

}  // namespace amloc
