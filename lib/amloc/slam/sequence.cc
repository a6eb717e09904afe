#include "amloc/slam/sequence.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <yaml-cpp/yaml.h>

#include "amloc/core/atomic_file.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/core/parse.h"
#include "amloc/map/pose_io.h"

namespace amloc::slam {

namespace fs = std::filesystem;

std::string SequenceFormatName(SequenceFormat format) {
  switch (format) {
    case SequenceFormat::kEuroc: return "euroc";
    case SequenceFormat::kKitti: return "kitti";
    case SequenceFormat::kTum: return "tum";
    case SequenceFormat::kFolder: return "folder";
    case SequenceFormat::kVideo: return "video";
  }
  return "unknown";
}

std::string SequenceOptions::Check() const {
  if (!(fps > 0) || !std::isfinite(fps)) return "fps must be a positive number";
  return "";
}

timestamp_t SecondsToNs(double seconds) {
  return static_cast<timestamp_t>(std::llround(seconds * 1e9));
}
double NsToSeconds(timestamp_t ns) { return static_cast<double>(ns) * 1e-9; }

namespace {

std::vector<std::string> ReadLines(const std::string& path, const std::string& what) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "", "cannot open " + what);
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) lines.push_back(line);
  return lines;
}

bool IsImageFile(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".pgm" ||
         ext == ".bmp" || ext == ".tif" || ext == ".tiff" || ext == ".ppm";
}

// Shifts cx, cy by +0.5 (OpenCV/dataset pixel convention -> amloc's).
void ShiftPrincipalPoint(Camera* camera) {
  const bool single = camera->model == CameraModelId::kSimplePinhole ||
                      camera->model == CameraModelId::kSimpleRadial ||
                      camera->model == CameraModelId::kRadial;
  const size_t cx = single ? 1 : 2;
  camera->params[cx] += 0.5;
  camera->params[cx + 1] += 0.5;
}

void CheckCamera(const Camera& camera, const std::string& source) {
  std::string field;
  const std::string why = camera.Check(&field);
  if (!why.empty()) throw InputError(source, "", field, why);
}

std::vector<double> YamlNumbers(const YAML::Node& node, const std::string& path,
                                const std::string& field) {
  if (!node || !node.IsSequence()) {
    throw InputError(path, "", field, "missing or not a list of numbers");
  }
  std::vector<double> v;
  for (size_t i = 0; i < node.size(); ++i) {
    try {
      v.push_back(node[i].as<double>());
    } catch (const YAML::Exception&) {
      throw InputError(path, "element " + std::to_string(i), field, "not a number");
    }
    if (!std::isfinite(v.back())) {
      throw InputError(path, "element " + std::to_string(i), field, "not finite");
    }
  }
  return v;
}

// Camera from a YAML file (amloc keys or EuRoC sensor.yaml keys).
Camera CameraFromYaml(const std::string& path, std::optional<cv::Size> image_size,
                      std::optional<Rigid3d>* body_from_cam) {
  // OpenCV-style YAML starts with "%YAML:1.0", which yaml-cpp rejects.
  std::string text;
  for (const auto& line : ReadLines(path, "camera file")) {
    if (!line.empty() && line[0] == '%') continue;
    text += line + "\n";
  }
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(path, "line " + std::to_string(e.mark.line + 1), "",
                     "YAML syntax error: " + e.msg);
  }
  if (!root.IsMap()) throw InputError(path, "", "", "camera file is not a YAML mapping");
  Camera camera;
  camera.id = 1;
  auto get_int = [&](const char* key) {
    try {
      return root[key].as<int>();
    } catch (const YAML::Exception&) {
      throw InputError(path, "", key, "missing or not an integer");
    }
  };
  if (root["params"]) {
    std::string model_name;
    try {
      model_name = root["model"].as<std::string>();
    } catch (const YAML::Exception&) {
      throw InputError(path, "", "model", "missing (e.g. PINHOLE, OPENCV)");
    }
    const auto model = CameraModelFromName(model_name);
    if (!model) throw InputError(path, "", "model", "unknown camera model '" + model_name + "'");
    camera.model = *model;
    camera.params = YamlNumbers(root["params"], path, "params");
    camera.width = get_int("width");
    camera.height = get_int("height");
    // amloc camera files are in amloc's pixel convention already.
    CheckCamera(camera, path);
    return camera;
  }
  if (!root["intrinsics"]) {
    throw InputError(path, "", "intrinsics",
                     "camera file has no intrinsics (need `intrinsics: [fu, fv, cu, cv]` "
                     "or `model` + `params`)");
  }
  const auto k = YamlNumbers(root["intrinsics"], path, "intrinsics");
  if (k.size() != 4) {
    throw InputError(path, "", "intrinsics",
                     "expected 4 numbers [fu, fv, cu, cv], got " + std::to_string(k.size()));
  }
  if (root["resolution"]) {
    const auto r = YamlNumbers(root["resolution"], path, "resolution");
    if (r.size() != 2) throw InputError(path, "", "resolution", "expected [width, height]");
    camera.width = static_cast<int>(r[0]);
    camera.height = static_cast<int>(r[1]);
  } else if (image_size) {
    camera.width = image_size->width;
    camera.height = image_size->height;
  } else {
    throw InputError(path, "", "resolution", "missing [width, height]");
  }
  std::vector<double> dist;
  if (root["distortion_coefficients"]) {
    dist = YamlNumbers(root["distortion_coefficients"], path, "distortion_coefficients");
    std::string model = "radial-tangential";
    if (root["distortion_model"]) model = root["distortion_model"].as<std::string>();
    if (model != "radial-tangential" && model != "radtan" && model != "plumb_bob") {
      throw InputError(path, "", "distortion_model",
                       "unsupported '" + model + "' (only radial-tangential)");
    }
    if (dist.size() == 5 && dist[4] == 0.0) dist.resize(4);
    if (dist.size() != 4) {
      throw InputError(path, "", "distortion_coefficients",
                       "expected [k1, k2, p1, p2], got " + std::to_string(dist.size()) +
                           " numbers");
    }
  }
  if (dist.empty() || std::all_of(dist.begin(), dist.end(), [](double d) { return d == 0; })) {
    camera.model = CameraModelId::kPinhole;
    camera.params = k;
  } else {
    camera.model = CameraModelId::kOpenCV;
    camera.params = {k[0], k[1], k[2], k[3], dist[0], dist[1], dist[2], dist[3]};
  }
  ShiftPrincipalPoint(&camera);
  CheckCamera(camera, path);
  if (body_from_cam && root["T_BS"]) {
    const auto d = YamlNumbers(root["T_BS"]["data"], path, "T_BS.data");
    if (d.size() != 16) throw InputError(path, "", "T_BS.data", "expected 16 numbers");
    Eigen::Matrix<double, 3, 4> m;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) m(r, c) = d[4 * r + c];
    *body_from_cam = Rigid3d::FromMatrix(m);
  }
  return camera;
}

// Camera from a text calib file: "fx fy cx cy [k1 k2 p1 p2 [k3]]" or a KITTI
// calib.txt with a "P0:" line.
Camera CameraFromText(const std::string& path, std::optional<cv::Size> image_size) {
  const auto lines = ReadLines(path, "camera file");
  Camera camera;
  camera.id = 1;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string_view t = Trim(lines[i]);
    if (t.empty() || t[0] == '#') continue;
    const ParseContext ctx{path, "line " + std::to_string(i + 1)};
    auto f = SplitWhitespace(t);
    if (f[0].back() == ':') {
      if (f[0] != "P0:") continue;
      if (f.size() != 13) throw InputError(path, ctx.record, "P0", "expected 12 numbers");
      std::vector<double> p;
      for (size_t j = 1; j < 13; ++j) p.push_back(ParseDouble(f[j], ctx, "P0"));
      camera.model = CameraModelId::kPinhole;
      camera.params = {p[0], p[5], p[2], p[6]};
    } else {
      static const char* kNames[9] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
      if (f.size() != 4 && f.size() != 8 && f.size() != 9) {
        throw InputError(path, ctx.record, "intrinsics",
                         "expected fx fy cx cy [k1 k2 p1 p2 [k3]], got " +
                             std::to_string(f.size()) + " numbers");
      }
      std::vector<double> v;
      for (size_t j = 0; j < f.size(); ++j) v.push_back(ParseDouble(f[j], ctx, kNames[j]));
      if (v.size() == 9 && v[8] != 0.0) {
        throw InputError(path, ctx.record, "k3",
                         "k3 != 0 is not supported (the OPENCV model has k1 k2 p1 p2)");
      }
      if (v.size() == 4 || (v[4] == 0 && v[5] == 0 && v[6] == 0 && v[7] == 0)) {
        camera.model = CameraModelId::kPinhole;
        camera.params = {v[0], v[1], v[2], v[3]};
      } else {
        camera.model = CameraModelId::kOpenCV;
        camera.params.assign(v.begin(), v.begin() + 8);
      }
    }
    break;
  }
  if (camera.params.empty()) {
    throw InputError(path, "", "intrinsics", "camera file has no intrinsics");
  }
  if (!image_size) throw InputError(path, "", "resolution", "image size unknown");
  camera.width = image_size->width;
  camera.height = image_size->height;
  ShiftPrincipalPoint(&camera);
  CheckCamera(camera, path);
  return camera;
}

std::optional<cv::Size> ProbeImageSize(const std::vector<FrameRef>& frames) {
  for (const auto& f : frames) {
    const cv::Mat img = cv::imread(f.path, cv::IMREAD_GRAYSCALE);
    if (!img.empty()) return img.size();
  }
  return std::nullopt;
}

Camera ReadCameraAny(const std::string& path, std::optional<cv::Size> image_size,
                     std::optional<Rigid3d>* body_from_cam) {
  if (!fs::exists(path)) throw InputError(path, "", "", "camera file not found");
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  if (ext == ".yaml" || ext == ".yml") return CameraFromYaml(path, image_size, body_from_cam);
  return CameraFromText(path, image_size);
}

void CheckIncreasing(const std::vector<FrameRef>& frames, const std::string& path,
                     const std::vector<size_t>& lines) {
  for (size_t i = 1; i < frames.size(); ++i) {
    if (frames[i].timestamp_ns <= frames[i - 1].timestamp_ns) {
      throw InputError(path, "line " + std::to_string(lines[i]), "timestamp",
                       "timestamps out of order (" + std::to_string(frames[i].timestamp_ns) +
                           " ns after " + std::to_string(frames[i - 1].timestamp_ns) + " ns)");
    }
  }
}

void RequireFrames(const Sequence& s, const std::string& list) {
  if (s.frames.empty()) throw InputError(list, "", "", "the sequence lists no frames");
}

Sequence OpenEuroc(const fs::path& cam_dir, const std::string& input,
                   const SequenceOptions& options) {
  Sequence s;
  s.format = SequenceFormat::kEuroc;
  s.source = input;
  const std::string csv = (cam_dir / "data.csv").string();
  const auto lines = ReadLines(csv, "EuRoC data.csv");
  std::vector<size_t> line_nos;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string_view t = Trim(lines[i]);
    if (t.empty() || t[0] == '#') continue;
    const ParseContext ctx{csv, "line " + std::to_string(i + 1)};
    const auto f = SplitDelimited(t, ',');
    if (f.size() < 2) throw InputError(csv, ctx.record, "filename", "expected timestamp,filename");
    FrameRef ref;
    ref.index = static_cast<int64_t>(s.frames.size());
    ref.timestamp_ns = ParseInt(f[0], ctx, "timestamp");
    ref.path = (cam_dir / "data" / std::string(f[1])).string();
    s.frames.push_back(ref);
    line_nos.push_back(i + 1);
  }
  RequireFrames(s, csv);
  CheckIncreasing(s.frames, csv, line_nos);
  s.camera_source = options.camera_file.empty() ? (cam_dir / "sensor.yaml").string()
                                                : options.camera_file;
  s.camera = ReadCameraAny(s.camera_source, ProbeImageSize(s.frames), &s.body_from_cam);
  return s;
}

Sequence OpenKitti(const fs::path& dir, const std::string& input,
                   const SequenceOptions& options) {
  Sequence s;
  s.format = SequenceFormat::kKitti;
  s.source = input;
  const std::string times = (dir / "times.txt").string();
  const auto lines = ReadLines(times, "KITTI times.txt");
  std::vector<size_t> line_nos;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string_view t = Trim(lines[i]);
    if (t.empty() || t[0] == '#') continue;
    FrameRef ref;
    ref.index = static_cast<int64_t>(s.frames.size());
    ref.timestamp_ns =
        SecondsToNs(ParseDouble(t, ParseContext{times, "line " + std::to_string(i + 1)}, "time"));
    std::ostringstream name;
    name << std::setw(6) << std::setfill('0') << ref.index << ".png";
    ref.path = (dir / "image_0" / name.str()).string();
    s.frames.push_back(ref);
    line_nos.push_back(i + 1);
  }
  RequireFrames(s, times);
  CheckIncreasing(s.frames, times, line_nos);
  s.camera_source =
      options.camera_file.empty() ? (dir / "calib.txt").string() : options.camera_file;
  s.camera = ReadCameraAny(s.camera_source, ProbeImageSize(s.frames), nullptr);
  return s;
}

Sequence OpenTumList(const fs::path& list, const std::string& input,
                     const SequenceOptions& options) {
  Sequence s;
  s.format = SequenceFormat::kTum;
  s.source = input;
  const fs::path dir = list.parent_path();
  const std::string path = list.string();
  const auto lines = ReadLines(path, "image list");
  std::vector<size_t> line_nos;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string_view t = Trim(lines[i]);
    if (t.empty() || t[0] == '#') continue;
    const ParseContext ctx{path, "line " + std::to_string(i + 1)};
    const auto f = SplitWhitespace(t);
    if (f.size() < 2) throw InputError(path, ctx.record, "filename", "expected 'timestamp filename'");
    FrameRef ref;
    ref.index = static_cast<int64_t>(s.frames.size());
    ref.timestamp_ns = SecondsToNs(ParseDouble(f[0], ctx, "timestamp"));
    ref.path = (dir / std::string(f[1])).string();
    s.frames.push_back(ref);
    line_nos.push_back(i + 1);
  }
  RequireFrames(s, path);
  CheckIncreasing(s.frames, path, line_nos);
  std::string camera_file = options.camera_file;
  if (camera_file.empty()) {
    for (const char* c : {"camera.yaml", "calib.txt", "sensor.yaml"}) {
      if (fs::exists(dir / c)) {
        camera_file = (dir / c).string();
        break;
      }
    }
  }
  if (camera_file.empty()) {
    throw InputError(path, "", "camera",
                     "no camera: give --camera FILE (or put calib.txt / camera.yaml beside it)");
  }
  s.camera_source = camera_file;
  s.camera = ReadCameraAny(camera_file, ProbeImageSize(s.frames), nullptr);
  return s;
}

Sequence OpenFolder(const fs::path& dir, const std::string& input,
                    const SequenceOptions& options) {
  Sequence s;
  s.format = SequenceFormat::kFolder;
  s.source = input;
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file() && IsImageFile(e.path())) files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    throw InputError(input, "", "", "no images (.png/.jpg/...) and no known sequence layout "
                                    "(mav0/cam0/data.csv, times.txt+image_0/, rgb.txt)");
  }
  for (size_t i = 0; i < files.size(); ++i) {
    FrameRef ref;
    ref.index = static_cast<int64_t>(i);
    ref.timestamp_ns = SecondsToNs(static_cast<double>(i) / options.fps);
    ref.path = files[i];
    s.frames.push_back(ref);
  }
  if (options.camera_file.empty()) {
    throw InputError(input, "", "camera", "an image folder needs --camera FILE");
  }
  s.camera_source = options.camera_file;
  s.camera = ReadCameraAny(options.camera_file, ProbeImageSize(s.frames), nullptr);
  return s;
}

}  // namespace

Camera ReadCameraFile(const std::string& path, std::optional<cv::Size> image_size) {
  return ReadCameraAny(path, image_size, nullptr);
}

Sequence OpenSequence(const std::string& input, const SequenceOptions& options) {
  const std::string why = options.Check();
  if (!why.empty()) throw InputError("--fps", "", "fps", why);
  const fs::path p(input);
  if (!fs::exists(p)) throw InputError(input, "", "", "input not found");
  if (fs::is_directory(p)) {
    if (fs::exists(p / "mav0" / "cam0" / "data.csv")) return OpenEuroc(p / "mav0" / "cam0", input, options);
    if (fs::exists(p / "cam0" / "data.csv")) return OpenEuroc(p / "cam0", input, options);
    if (fs::exists(p / "data.csv") && fs::is_directory(p / "data")) return OpenEuroc(p, input, options);
    if (fs::exists(p / "times.txt") && fs::is_directory(p / "image_0")) return OpenKitti(p, input, options);
    if (fs::exists(p / "rgb.txt")) return OpenTumList(p / "rgb.txt", input, options);
    if (fs::exists(p / "images.txt")) return OpenTumList(p / "images.txt", input, options);
    return OpenFolder(p, input, options);
  }
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  if (ext == ".txt") return OpenTumList(p, input, options);
  // Anything else: a video file.
  Sequence s;
  s.format = SequenceFormat::kVideo;
  s.source = input;
  s.video_path = input;
  cv::VideoCapture cap(input);
  if (!cap.isOpened()) throw InputError(input, "", "", "not a sequence folder and not a video OpenCV can open");
  const cv::Size size(static_cast<int>(cap.get(cv::CAP_PROP_FRAME_WIDTH)),
                      static_cast<int>(cap.get(cv::CAP_PROP_FRAME_HEIGHT)));
  if (options.camera_file.empty()) throw InputError(input, "", "camera", "a video needs --camera FILE");
  s.camera_source = options.camera_file;
  s.camera = ReadCameraAny(options.camera_file, size, nullptr);
  return s;
}

// ---------------------------------------------------------------------------
struct FrameReader::Impl {
  const Sequence* sequence = nullptr;
  size_t next = 0;
  cv::VideoCapture cap;
  double fps = 30.0;
};

FrameReader::FrameReader(const Sequence& sequence) : impl_(std::make_unique<Impl>()) {
  impl_->sequence = &sequence;
  if (sequence.format == SequenceFormat::kVideo) {
    impl_->cap.open(sequence.video_path);
    if (!impl_->cap.isOpened()) throw InputError(sequence.video_path, "", "", "cannot open video");
    const double fps = impl_->cap.get(cv::CAP_PROP_FPS);
    if (fps > 0 && std::isfinite(fps)) impl_->fps = fps;
  }
}

FrameReader::~FrameReader() = default;

std::optional<SequenceFrame> FrameReader::Next() {
  const Sequence& s = *impl_->sequence;
  const cv::Size want(s.camera.width, s.camera.height);
  if (s.format == SequenceFormat::kVideo) {
    cv::Mat frame;
    while (true) {
      if (!impl_->cap.read(frame) || frame.empty()) return std::nullopt;
      const int64_t index = static_cast<int64_t>(impl_->next++);
      if (frame.size() != want) {
        ++num_skipped_;
        skipped_names_.push_back("frame_" + std::to_string(index));
        LOG(WARNING) << s.video_path << ": frame " << index << " has size " << frame.cols
                     << "x" << frame.rows << ", camera is " << want.width << "x"
                     << want.height << ": skipped";
        continue;
      }
      SequenceFrame out;
      out.index = index;
      out.timestamp_ns = SecondsToNs(static_cast<double>(index) / impl_->fps);
      out.name = "frame_" + std::to_string(index);
      if (frame.channels() == 3) {
        cv::cvtColor(frame, out.gray, cv::COLOR_BGR2GRAY);
      } else if (frame.channels() == 4) {
        cv::cvtColor(frame, out.gray, cv::COLOR_BGRA2GRAY);
      } else {
        out.gray = frame;
      }
      if (out.gray.depth() != CV_8U) out.gray.convertTo(out.gray, CV_8U);
      return out;
    }
  }
  while (impl_->next < s.frames.size()) {
    const FrameRef& ref = s.frames[impl_->next++];
    cv::Mat img;
    if (fs::exists(ref.path)) img = cv::imread(ref.path, cv::IMREAD_GRAYSCALE);
    std::string why;
    if (!fs::exists(ref.path)) {
      why = "missing";
    } else if (img.empty()) {
      why = "unreadable";
    } else if (img.size() != want) {
      why = "size " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
            " differs from the camera's " + std::to_string(want.width) + "x" +
            std::to_string(want.height);
    }
    if (!why.empty()) {
      ++num_skipped_;
      skipped_names_.push_back(fs::path(ref.path).filename().string());
      LOG(WARNING) << ref.path << ": frame " << ref.index << " " << why << ": skipped";
      continue;
    }
    SequenceFrame out;
    out.index = ref.index;
    out.timestamp_ns = ref.timestamp_ns;
    out.name = fs::path(ref.path).filename().string();
    out.gray = img;
    return out;
  }
  return std::nullopt;
}

// ---------------------------------------------------------------------------
std::vector<TimedPose> ReadTumTrajectory(const std::string& path, bool* metric_scale) {
  const auto lines = ReadLines(path, "trajectory");
  std::vector<TimedPose> poses;
  if (metric_scale) *metric_scale = false;
  static const char* kNames[8] = {"timestamp", "tx", "ty", "tz", "qx", "qy", "qz", "qw"};
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string_view t = Trim(lines[i]);
    if (t.empty()) continue;
    if (t[0] == '#') {
      if (metric_scale && t.find("metric_scale: true") != std::string_view::npos) {
        *metric_scale = true;
      }
      continue;
    }
    const std::string rec = "line " + std::to_string(i + 1);
    const ParseContext ctx{path, rec};
    auto f = SplitWhitespace(t);
    if (f.size() == 1) f = SplitDelimited(t, ',');
    if (f.size() != 8) {
      throw InputError(path, rec, "", "expected 8 fields 'timestamp tx ty tz qx qy qz qw', got " +
                                          std::to_string(f.size()));
    }
    double v[8];
    for (int k = 0; k < 8; ++k) v[k] = ParseDouble(f[k], ctx, kNames[k]);
    TimedPose p;
    p.timestamp_ns = SecondsToNs(v[0]);
    p.world_from_cam.translation = Eigen::Vector3d(v[1], v[2], v[3]);
    p.world_from_cam.rotation = CheckedQuaternion(v[7], v[4], v[5], v[6], path, rec, 1e-3);
    if (!poses.empty() && p.timestamp_ns <= poses.back().timestamp_ns) {
      throw InputError(path, rec, "timestamp", "timestamps out of order");
    }
    poses.push_back(p);
  }
  return poses;
}

std::string TrajectoryFormatName(TrajectoryFormat format) {
  switch (format) {
    case TrajectoryFormat::kTum: return "tum";
    case TrajectoryFormat::kKitti: return "kitti";
    case TrajectoryFormat::kPoseCsv: return "pose-csv";
  }
  return "unknown";
}

std::vector<TrajectoryRecord> ReadTrajectoryFile(const std::string& path,
                                                 TrajectoryFormat* format, bool* metric_scale) {
  const auto lines = ReadLines(path, "trajectory");
  if (metric_scale) *metric_scale = false;
  std::optional<TrajectoryFormat> detected;
  for (size_t i = 0; i < lines.size() && !detected; ++i) {
    const std::string_view t = Trim(lines[i]);
    if (t.empty() || t[0] == '#') continue;
    const std::string rec = "line " + std::to_string(i + 1);
    if (t.substr(0, 3) == "id,") {
      detected = TrajectoryFormat::kPoseCsv;
      break;
    }
    auto f = SplitWhitespace(t);
    if (f.size() == 1) f = SplitDelimited(t, ',');
    if (f.size() == 12) {
      detected = TrajectoryFormat::kKitti;
    } else if (f.size() == 8) {
      detected = TrajectoryFormat::kTum;
    } else {
      throw InputError(path, rec, "",
                       "not a trajectory: expected a pose CSV header 'id,tx,ty,tz,qw,qx,qy,qz', "
                       "12 KITTI pose values or 8 TUM fields, got " +
                           std::to_string(f.size()) + " fields");
    }
  }
  if (!detected) throw InputError(path, "", "", "empty trajectory file");
  if (format) *format = *detected;
  std::vector<TrajectoryRecord> out;
  if (*detected == TrajectoryFormat::kTum) {
    const auto poses = ReadTumTrajectory(path, metric_scale);
    for (size_t k = 0; k < poses.size(); ++k) {
      out.push_back({static_cast<int64_t>(k), true, poses[k].timestamp_ns, poses[k].world_from_cam});
    }
  } else if (*detected == TrajectoryFormat::kPoseCsv) {
    for (const PoseRecord& r : ReadPosesCsv(path)) out.push_back({r.id, false, 0, r.world_from_cam});
  } else {
    int64_t index = 0;
    for (size_t i = 0; i < lines.size(); ++i) {
      const std::string_view t = Trim(lines[i]);
      if (t.empty() || t[0] == '#') continue;
      const std::string rec = "line " + std::to_string(i + 1);
      const ParseContext ctx{path, rec};
      const auto f = SplitWhitespace(t);
      if (f.size() != 12) {
        throw InputError(path, rec, "", "expected 12 KITTI pose values (3x4 [R | t]), got " +
                                            std::to_string(f.size()));
      }
      Eigen::Matrix<double, 3, 4> P;
      for (int k = 0; k < 12; ++k) {
        P(k / 4, k % 4) = ParseDouble(f[k], ctx, "P" + std::to_string(k / 4) + std::to_string(k % 4));
      }
      const Eigen::Matrix3d R = P.leftCols<3>();
      if (!((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <= 1e-4) ||
          !(R.determinant() > 0)) {
        throw InputError(path, rec, "R", "the 3x3 block is not a rotation (to 1e-4)");
      }
      TrajectoryRecord r;
      r.id = index++;
      r.world_from_cam.rotation = Eigen::Quaterniond(R).normalized();
      r.world_from_cam.translation = P.col(3);
      out.push_back(r);
    }
  }
  if (out.empty()) throw InputError(path, "", "", "no pose in the trajectory file");
  return out;
}

void WriteTumTrajectory(const std::string& path, const std::vector<TimedPose>& poses,
                        const std::vector<std::string>& header) {
  std::ostringstream s;
  for (const auto& h : header) s << "# " << h << "\n";
  s << std::setprecision(17);
  for (const auto& p : poses) {
    const auto& q = p.world_from_cam.rotation;
    const auto& t = p.world_from_cam.translation;
    s << std::fixed << std::setprecision(9) << NsToSeconds(p.timestamp_ns)
      << std::defaultfloat << std::setprecision(17) << " " << t.x() << " " << t.y() << " "
      << t.z() << " " << q.x() << " " << q.y() << " " << q.z() << " " << q.w() << "\n";
  }
  WriteFileAtomically(path, s.str());
}

}  // namespace amloc::slam
