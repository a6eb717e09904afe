// libFuzzer harness: the pose CSV reader (map/pose_io.h), which reads the
// goal files of `amloc fly --goals` and `amloc plan`, and the pose strings of
// `--pose` and the flight's command file ("goal tx,ty,tz,qw,qx,qy,qz").
//
// The input is split at the first line "@@@" into a CSV file and a pose
// string. Any exception other than amloc::InputError, any sanitizer report,
// a parsed pose that is not finite or whose rotation is not unit, and a file
// that does not survive write -> read -> write identically are failures.
#include <cmath>
#include <cstdint>
#include <sstream>
#include <string>

#include "amloc/core/error.h"
#include "amloc/map/pose_io.h"
#include "fuzz_common.h"

namespace {

void CheckPose(const amloc::Rigid3d& p) {
  FUZZ_ASSERT(p.translation.allFinite() && p.rotation.coeffs().allFinite(), "pose not finite");
  FUZZ_ASSERT(std::abs(p.rotation.norm() - 1.0) < 1e-9, "rotation not unit");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string parts[2];
  SplitParts(std::string(reinterpret_cast<const char*>(data), size), 2, parts);
  try {
    std::istringstream in(parts[0]);
    const auto poses = amloc::ReadPosesCsv(in, "fuzz.csv");
    for (const auto& r : poses) CheckPose(r.world_from_cam);
    std::ostringstream out1;
    amloc::WritePosesCsv(out1, poses);
    std::istringstream in2(out1.str());
    const auto again = amloc::ReadPosesCsv(in2, "fuzz-again.csv");
    std::ostringstream out2;
    amloc::WritePosesCsv(out2, again);
    FUZZ_ASSERT(out1.str() == out2.str(), "pose CSV write/read/write is not identical");
  } catch (const amloc::InputError&) {
  }
  try {
    const amloc::Rigid3d p = amloc::ParsePoseString(parts[1], "--pose");
    CheckPose(p);
    const amloc::Rigid3d q = amloc::ParsePoseString(amloc::FormatPoseString(p), "--pose again");
    FUZZ_ASSERT(amloc::FormatPoseString(p) == amloc::FormatPoseString(q),
                "pose string format/parse/format is not identical");
  } catch (const amloc::InputError&) {
  }
  return 0;
}
