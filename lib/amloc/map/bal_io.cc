// BAL import. Temporary: replaced by the full implementation in the next commit.
#include "amloc/core/error.h"
#include "amloc/map/map_io.h"

namespace amloc {

Map ReadBal(std::istream&, const std::string& source) {
  throw InputError(source, "", "", "BAL import not implemented yet");
}
Map ReadBal(const std::string& path) {
  throw InputError(path, "", "", "BAL import not implemented yet");
}

}  // namespace amloc
