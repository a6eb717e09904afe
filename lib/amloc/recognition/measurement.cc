#include "amloc/recognition/measurement.h"

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include <Eigen/LU>

#include "amloc/core/atomic_file.h"
#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/parse.h"
#include "amloc/recognition/homography.h"

namespace amloc::recognition {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

const char* kHeader =
    "pipeline,protocol,texture,seed,view,level,nominal,mean_s,mean_alpha_deg,recognisable,"
    "recognised,ratio";

std::string FormatDouble(double v) {
  if (!std::isfinite(v)) return "nan";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

double ParseMaybeNan(std::string_view text, const ParseContext& ctx, const std::string& field) {
  if (Trim(text) == "nan") return kNaN;
  return ParseDouble(text, ctx, field);
}

// SplitMix64 finaliser: decorrelated per-view seeds from (seed, series, view).
uint64_t MixSeed(uint64_t seed, uint64_t a, uint64_t b) {
  uint64_t z = seed * 0x9E3779B97F4A7C15ull + a * 0xBF58476D1CE4E5B9ull + b * 0x94D049BB133111EBull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

struct LevelAccumulator {
  int recognisable = 0, recognised = 0, alpha_count = 0;
  double sum_s = 0, sum_alpha = 0;
};

}  // namespace

double MeasurementRecord::Ratio() const {
  return recognisable > 0 ? static_cast<double>(recognised) / recognisable : kNaN;
}

void WriteMeasurementsCsv(const std::vector<MeasurementRecord>& records, std::ostream& out) {
  out << kHeader << "\n";
  for (const auto& r : records) {
    out << r.pipeline << "," << r.protocol << "," << r.texture << "," << r.seed << "," << r.view
        << "," << r.level << "," << FormatDouble(r.nominal) << "," << FormatDouble(r.mean_s) << ","
        << FormatDouble(r.mean_alpha_deg) << "," << r.recognisable << "," << r.recognised << ","
        << FormatDouble(r.Ratio()) << "\n";
  }
}

void WriteMeasurementsCsv(const std::vector<MeasurementRecord>& records, const std::string& path) {
  std::ostringstream s;
  WriteMeasurementsCsv(records, s);
  WriteFileAtomically(path, s.str());
}

std::vector<MeasurementRecord> ReadMeasurementsCsv(std::istream& in, const std::string& source) {
  std::vector<MeasurementRecord> records;
  std::string line;
  int line_no = 0;
  bool header_seen = false;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string_view trimmed = Trim(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    const std::string record = "line " + std::to_string(line_no);
    if (!header_seen) {
      if (trimmed != kHeader) {
        throw InputError(source, record, "header",
                         "not a recognition measurement CSV (expected header '" +
                             std::string(kHeader) + "')");
      }
      header_seen = true;
      continue;
    }
    const auto f = SplitDelimited(trimmed, ',');
    if (f.size() != 12) {
      throw InputError(source, record, "columns",
                       "expected 12 fields, got " + std::to_string(f.size()));
    }
    const ParseContext ctx{source, record};
    MeasurementRecord r;
    r.pipeline = std::string(f[0]);
    if (!PipelineFromName(r.pipeline)) {
      throw InputError(source, record, "pipeline", "unknown pipeline '" + r.pipeline + "'");
    }
    r.protocol = std::string(f[1]);
    if (r.protocol != "arc" && r.protocol != "closer" && r.protocol != "away" &&
        r.protocol != "real") {
      throw InputError(source, record, "protocol",
                       "unknown protocol '" + r.protocol + "' (arc, closer, away, real)");
    }
    r.texture = std::string(f[2]);
    r.seed = ParseUint(f[3], ctx, "seed");
    r.view = static_cast<int>(ParseInt(f[4], ctx, "view"));
    r.level = static_cast<int>(ParseInt(f[5], ctx, "level"));
    if (r.level < 0 || r.level >= kNumLevels) {
      throw InputError(source, record, "level", "must be in 0..3");
    }
    r.nominal = ParseDouble(f[6], ctx, "nominal");
    r.mean_s = ParseMaybeNan(f[7], ctx, "mean_s");
    r.mean_alpha_deg = ParseMaybeNan(f[8], ctx, "mean_alpha_deg");
    r.recognisable = static_cast<int>(ParseInt(f[9], ctx, "recognisable"));
    r.recognised = static_cast<int>(ParseInt(f[10], ctx, "recognised"));
    if (r.recognisable < 0 || r.recognised < 0 || r.recognised > r.recognisable) {
      throw InputError(source, record, "recognised",
                       "counts must satisfy 0 <= recognised <= recognisable");
    }
    ParseMaybeNan(f[11], ctx, "ratio");
    records.push_back(std::move(r));
  }
  if (!header_seen) throw InputError(source, "line 1", "header", "empty file");
  return records;
}

std::vector<MeasurementRecord> ReadMeasurementsCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "measurements", "cannot open file");
  return ReadMeasurementsCsv(in, path);
}

void PlanarProtocolOptions::Check() const {
  target.Check();
  camera.Check();
  render.Check();
  auto bad = [](const char* field, const char* why) {
    throw InputError("planar protocol", "", field, why);
  };
  if (!(source_distance > 0)) bad("source_distance", "must be > 0");
  if (!(arc_radius > 0)) bad("arc_radius", "must be > 0");
  if (!(arc_min_deg > -90 && arc_max_deg < 90 && arc_min_deg <= arc_max_deg)) {
    bad("arc_min_deg/arc_max_deg", "must satisfy -90 < min <= max < 90");
  }
  if (!(arc_step_deg > 0)) bad("arc_step_deg", "must be > 0");
  if (!(closer_min_scale > 0 && closer_min_scale <= 1)) bad("closer_min_scale", "must be in (0, 1]");
  if (!(away_max_scale >= 1)) bad("away_max_scale", "must be >= 1");
  if (scale_steps_per_octave < 1) bad("scale_steps_per_octave", "must be >= 1");
}

Texture MakeProceduralTexture(uint64_t seed) {
  return {"procedural-" + std::to_string(seed), ProceduralTexture(2048, 1024, seed)};
}

Texture LoadTexture(const std::string& path, const std::string& name, double aspect) {
  return {name, CropToAspect(ReadGrayImage(path), aspect)};
}

namespace {

std::vector<double> GeometricSeries(double from, double to, int per_octave) {
  std::vector<double> out;
  const double octaves = std::log2(to / from);
  const int n = static_cast<int>(std::floor(std::abs(octaves) * per_octave + 1e-9));
  const double sign = octaves >= 0 ? 1.0 : -1.0;
  for (int k = 0; k <= n; ++k) out.push_back(from * std::exp2(sign * k / per_octave));
  if (std::abs(out.back() - to) > 1e-9 * to) out.push_back(to);
  return out;
}

}  // namespace

std::vector<MeasurementRecord> MeasurePlanar(const Texture& texture, uint64_t seed,
                                             PipelineKind pipeline_kind,
                                             const PipelineOptions& pipeline_options,
                                             const PlanarProtocolOptions& options) {
  options.Check();
  pipeline_options.Check();
  if (texture.image.empty()) throw InputError(texture.name, "", "texture", "empty image");
  const Rigid3d source_pose = AxisView(options.source_distance);
  const double fraction = TargetVisibleFraction(options.target, options.camera, source_pose);
  if (fraction < 0.05) {
    throw InputError("planar protocol", "reference view", "source_distance",
                     "the target never enters the reference view (" +
                         FormatDouble(100 * fraction) + "% of it inside the image)");
  }
  const auto pipeline = RecognitionPipeline::Create(pipeline_kind, pipeline_options);
  const GrayImage source = RenderTarget(texture.image, options.target, options.camera,
                                        source_pose, options.render, MixSeed(seed, 0, 0));
  pipeline->SetReference(source);
  const auto& features = pipeline->reference_features();
  const Eigen::Matrix3d H_source = ImageFromTargetPlane(options.camera, source_pose);
  const Eigen::Matrix3d target_from_source = H_source.inverse();
  const Eigen::Vector3d c_source = source_pose.CentreOfCamFromWorld();
  std::vector<Eigen::Vector3d> points(features.size());
  std::vector<bool> keep(features.size(), false);
  int kept = 0;
  for (size_t i = 0; i < features.size(); ++i) {
    const Eigen::Vector2d xy = ApplyHomography(target_from_source, features[i].pixel);
    points[i] = Eigen::Vector3d(xy.x(), xy.y(), 0);
    keep[i] = std::abs(xy.x()) <= options.target.width_m / 2 &&
              std::abs(xy.y()) <= options.target.height_m / 2;
    kept += keep[i];
  }
  if (kept == 0) {
    throw InputError(texture.name, "reference view", "texture",
                     "no " + PipelineName(pipeline_kind) + " feature on the target (flat texture?)");
  }

  struct View {
    std::string protocol;
    int index;
    double nominal;
    Rigid3d cam_from_target;
  };
  std::vector<View> views;
  if (options.run_arc) {
    int k = 0;
    for (double a = options.arc_min_deg; a <= options.arc_max_deg + 1e-9; a += options.arc_step_deg) {
      views.push_back({"arc", k++, a, ArcView(a * kPi / 180.0, options.arc_radius)});
    }
  }
  if (options.run_closer) {
    int k = 0;
    for (double s : GeometricSeries(1.0, options.closer_min_scale, options.scale_steps_per_octave)) {
      views.push_back({"closer", k++, s, AxisView(s * options.source_distance)});
    }
  }
  if (options.run_away) {
    int k = 0;
    for (double s : GeometricSeries(1.0, options.away_max_scale, options.scale_steps_per_octave)) {
      views.push_back({"away", k++, s, AxisView(s * options.source_distance)});
    }
  }

  std::vector<MeasurementRecord> records;
  for (size_t v = 0; v < views.size(); ++v) {
    const View& view = views[v];
    const GrayImage query = RenderTarget(texture.image, options.target, options.camera,
                                         view.cam_from_target, options.render,
                                         MixSeed(seed, 1, v + 1));
    const Eigen::Matrix3d H_query = ImageFromTargetPlane(options.camera, view.cam_from_target);
    const auto outcomes = pipeline->Match(query, H_query * target_from_source, &keep);
    const Eigen::Vector3d c_query = view.cam_from_target.CentreOfCamFromWorld();
    std::array<LevelAccumulator, kNumLevels> acc;
    for (size_t i = 0; i < features.size(); ++i) {
      // A feature behind the query camera's image plane is not visible.
      if (!outcomes[i].recognisable || (view.cam_from_target * points[i]).z() <= 0) continue;
      LevelAccumulator& a = acc[features[i].level];
      const Eigen::Vector3d to_s = c_source - points[i], to_q = c_query - points[i];
      ++a.recognisable;
      a.recognised += outcomes[i].recognised;
      a.sum_s += to_q.norm() / to_s.norm();
      // alpha (Eq. 5): between the rays to the source and the query camera,
      // i.e. the patch normal taken as the source-keyframe ray (PTAM's).
      const double cosine = std::clamp(to_s.dot(to_q) / (to_s.norm() * to_q.norm()), -1.0, 1.0);
      a.sum_alpha += std::acos(cosine) * 180.0 / kPi;
      ++a.alpha_count;
    }
    for (int l = 0; l < kNumLevels; ++l) {
      MeasurementRecord r;
      r.pipeline = PipelineName(pipeline_kind);
      r.protocol = view.protocol;
      r.texture = texture.name;
      r.seed = seed;
      r.view = view.index;
      r.level = l;
      r.nominal = view.nominal;
      r.recognisable = acc[l].recognisable;
      r.recognised = acc[l].recognised;
      r.mean_s = acc[l].recognisable > 0 ? acc[l].sum_s / acc[l].recognisable : kNaN;
      r.mean_alpha_deg = acc[l].alpha_count > 0 ? acc[l].sum_alpha / acc[l].alpha_count : kNaN;
      records.push_back(r);
    }
  }
  VLOG(1) << "planar " << texture.name << " seed " << seed << " " << PipelineName(pipeline_kind)
          << ": " << kept << " reference features, " << views.size() << " views";
  return records;
}

std::vector<double> OxfordNominalAngles(const std::string& sequence_name) {
  if (sequence_name == "graf") return {20, 30, 40, 50, 60};
  return {};
}

namespace {

std::string FindImage(const std::string& dir, int n) {
  for (const char* ext : {".png", ".ppm", ".pgm", ".jpg"}) {
    const std::string p = dir + "/img" + std::to_string(n) + ext;
    if (std::filesystem::is_regular_file(p)) return p;
  }
  return {};
}

}  // namespace

std::vector<MeasurementRecord> MeasureRealSequence(const std::string& dir,
                                                   PipelineKind pipeline_kind,
                                                   const PipelineOptions& pipeline_options) {
  pipeline_options.Check();
  if (!std::filesystem::is_directory(dir)) {
    throw InputError(dir, "", "sequence", "not a directory");
  }
  const std::string img1 = FindImage(dir, 1);
  if (img1.empty()) throw InputError(dir, "", "img1", "no img1.png/.ppm/.pgm/.jpg in the folder");
  std::string name = std::filesystem::path(dir).filename().string();
  if (name.empty()) name = std::filesystem::path(dir).parent_path().filename().string();
  const std::vector<double> angles = OxfordNominalAngles(name);
  const GrayImage source = ReadGrayImage(img1);
  const auto pipeline = RecognitionPipeline::Create(pipeline_kind, pipeline_options);
  pipeline->SetReference(source);
  const auto& features = pipeline->reference_features();
  std::vector<MeasurementRecord> records;
  for (int n = 2;; ++n) {
    const std::string img = FindImage(dir, n);
    const std::string hfile = dir + "/H1to" + std::to_string(n) + "p";
    if (img.empty()) break;
    if (!std::filesystem::is_regular_file(hfile)) {
      throw InputError(hfile, "", "homography", "missing ground-truth homography for " + img);
    }
    const Eigen::Matrix3d H = ReadHomography(hfile);
    const GrayImage query = ReadGrayImage(img);
    const auto outcomes = pipeline->Match(query, H);
    std::array<LevelAccumulator, kNumLevels> acc;
    const double alpha = static_cast<size_t>(n - 2) < angles.size() ? angles[n - 2] : kNaN;
    for (size_t i = 0; i < features.size(); ++i) {
      if (!outcomes[i].recognisable) continue;
      LevelAccumulator& a = acc[features[i].level];
      ++a.recognisable;
      a.recognised += outcomes[i].recognised;
      a.sum_s += 1.0 / LocalMagnification(H, features[i].pixel);
      if (std::isfinite(alpha)) {
        a.sum_alpha += alpha;
        ++a.alpha_count;
      }
    }
    for (int l = 0; l < kNumLevels; ++l) {
      MeasurementRecord r;
      r.pipeline = PipelineName(pipeline_kind);
      r.protocol = "real";
      r.texture = name;
      r.seed = 0;
      r.view = n - 2;
      r.level = l;
      r.nominal = n;
      r.recognisable = acc[l].recognisable;
      r.recognised = acc[l].recognised;
      r.mean_s = acc[l].recognisable > 0 ? acc[l].sum_s / acc[l].recognisable : kNaN;
      r.mean_alpha_deg = acc[l].alpha_count > 0 ? acc[l].sum_alpha / acc[l].alpha_count : kNaN;
      records.push_back(r);
    }
  }
  if (records.empty()) {
    throw InputError(dir, "", "img2", "no query image (img2...) with its H1to2p homography");
  }
  return records;
}

}  // namespace amloc::recognition
