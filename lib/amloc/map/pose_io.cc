#include "amloc/map/pose_io.h"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>

#include "amloc/core/atomic_file.h"
#include "amloc/core/error.h"
#include "amloc/core/parse.h"

namespace amloc {

Eigen::Quaterniond CheckedQuaternion(double w, double x, double y, double z,
                                     const std::string& source, const std::string& record,
                                     double tolerance) {
  const double norm = std::sqrt(w * w + x * x + y * y + z * z);
  if (!(norm > 0)) {
    throw InputError(source, record, "qw,qx,qy,qz", "zero quaternion");
  }
  if (std::abs(norm - 1.0) > tolerance) {
    std::ostringstream s;
    s << "quaternion is not unit length (norm " << std::setprecision(10) << norm
      << ", tolerance " << tolerance << ")";
    throw InputError(source, record, "qw,qx,qy,qz", s.str());
  }
  // A quaternion already unit to rounding (e.g. one this library wrote) is
  // kept bit for bit: dividing by its computed norm could change its last
  // bits, so a pose file would not survive write -> read -> write (found by
  // fuzz/fuzz_poses.cc).
  if (std::abs(norm - 1.0) <= 4 * std::numeric_limits<double>::epsilon())
    return Eigen::Quaterniond(w, x, y, z);
  return Eigen::Quaterniond(w / norm, x / norm, y / norm, z / norm);
}

namespace {

const char* kFieldNames[7] = {"tx", "ty", "tz", "qw", "qx", "qy", "qz"};

Rigid3d PoseFromFields(const std::vector<std::string_view>& f, size_t offset,
                       const ParseContext& ctx) {
  double v[7];
  for (int i = 0; i < 7; ++i) v[i] = ParseDouble(f[offset + i], ctx, kFieldNames[i]);
  Rigid3d world_from_cam;
  world_from_cam.translation = Eigen::Vector3d(v[0], v[1], v[2]);
  world_from_cam.rotation = CheckedQuaternion(v[3], v[4], v[5], v[6], ctx.source, ctx.record);
  return world_from_cam;
}

}  // namespace

Rigid3d ParsePoseString(const std::string& text, const std::string& source) {
  const auto fields = SplitDelimited(text, ',');
  if (fields.size() != 7) {
    throw InputError(source, "", "pose",
                     "expected 7 comma-separated numbers tx,ty,tz,qw,qx,qy,qz, got " +
                         std::to_string(fields.size()));
  }
  return PoseFromFields(fields, 0, ParseContext{source, ""});
}

std::string FormatPoseString(const Rigid3d& p) {
  std::ostringstream s;
  s << std::setprecision(17) << p.translation.x() << "," << p.translation.y() << ","
    << p.translation.z() << "," << p.rotation.w() << "," << p.rotation.x() << ","
    << p.rotation.y() << "," << p.rotation.z();
  return s.str();
}

std::vector<PoseRecord> ReadPosesCsv(std::istream& in, const std::string& source) {
  std::vector<PoseRecord> poses;
  std::string line;
  size_t line_no = 0;
  bool header_seen = false;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string_view t = Trim(line);
    if (t.empty() || t[0] == '#') continue;
    const auto fields = SplitDelimited(t, ',');
    const std::string rec = "line " + std::to_string(line_no);
    if (!header_seen) {
      header_seen = true;
      const char* expected[8] = {"id", "tx", "ty", "tz", "qw", "qx", "qy", "qz"};
      bool ok = fields.size() == 8;
      for (size_t i = 0; ok && i < 8; ++i) ok = fields[i] == expected[i];
      if (!ok) {
        throw InputError(source, rec, "header", "expected the header id,tx,ty,tz,qw,qx,qy,qz");
      }
      continue;
    }
    if (fields.size() != 8) {
      throw InputError(source, rec, "", "expected 8 fields, got " + std::to_string(fields.size()));
    }
    const ParseContext ctx{source, rec};
    PoseRecord r;
    r.id = ParseInt(fields[0], ctx, "id");
    r.world_from_cam = PoseFromFields(fields, 1, ctx);
    poses.push_back(r);
  }
  if (!header_seen) throw InputError(source, "", "", "empty pose file");
  if (poses.empty()) throw InputError(source, "", "", "pose file has no poses");
  return poses;
}

std::vector<PoseRecord> ReadPosesCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "", "cannot open file");
  return ReadPosesCsv(in, path);
}

void WritePosesCsv(std::ostream& out, const std::vector<PoseRecord>& poses) {
  out << "id,tx,ty,tz,qw,qx,qy,qz\n";
  for (const PoseRecord& r : poses) {
    out << r.id << "," << FormatPoseString(r.world_from_cam) << "\n";
  }
}

void WritePosesCsv(const std::string& path, const std::vector<PoseRecord>& poses) {
  AtomicFileWriter w(path);
  WritePosesCsv(w.stream(), poses);
  w.Commit();
}

}  // namespace amloc
