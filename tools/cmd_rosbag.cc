// `amloc rosbag info|slam|export`: ROS 1 bags (optional at build time; see
// docs/ros.md). Without Debian's ROS 1 packages the command exists and says
// that it was built without ROS 1 support.
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "amloc/core/error.h"
#include "cli_util.h"
#include "slam_output.h"
#include "command.h"

#ifdef AMLOC_HAVE_ROSIO
#include "amloc/core/logging.h"
#include "amloc/core/progress.h"
#include "amloc/core/timer.h"
#include "amloc/rosio/bag_io.h"
#include "amloc/rosio/export.h"
#include "amloc/slam/sequence.h"
#include "amloc/slam/slam_system.h"
#include "amloc/viz/scene.h"
#endif

namespace amloc::cli {
namespace {

#ifdef AMLOC_HAVE_ROSIO
namespace fs = std::filesystem;

// --- info --------------------------------------------------------------------
struct InfoOptions {
  std::string bag;
  bool json = false;
};

void RunInfo(const InfoOptions& o) {
  const rosio::BagInfo info = rosio::ReadBagInfo(o.bag);
  if (o.json) {
    nlohmann::json j;
    j["bag"] = info.path;
    j["messages"] = info.messages;
    j["start_s"] = info.start_s;
    j["end_s"] = info.end_s;
    j["duration_s"] = info.end_s - info.start_s;
    j["topics"] = nlohmann::json::array();
    for (const auto& t : info.topics) {
      j["topics"].push_back({{"topic", t.topic},
                             {"type", t.type},
                             {"messages", t.messages},
                             {"start_s", t.start_s},
                             {"end_s", t.end_s}});
    }
    PrintJson(j);
    return;
  }
  std::printf("bag        %s\n", info.path.c_str());
  std::printf("messages   %zu\n", info.messages);
  std::printf("time       %.6f .. %.6f s (%.3f s)\n", info.start_s, info.end_s,
              info.end_s - info.start_s);
  std::printf("topics:\n");
  for (const auto& t : info.topics) {
    std::printf("  %-40s %-32s %8zu msgs\n", t.topic.c_str(), t.type.c_str(), t.messages);
  }
}

// --- slam --------------------------------------------------------------------
struct SlamOptionsCli {
  std::string bag, topic, camera_file, camera_info_topic, out_dir, map_path, map_format;
  double init_baseline = 0.0;
  int snapshot_every = 10;
  int64_t max_frames = 0;
  int threads = 2;
  int num_features = 1500;
  uint64_t seed = 1;
  bool json = false;
};

void RunSlam(const SlamOptionsCli& o) {
  Timer wall;
  if (o.threads < 1) throw InputError("--threads", "", "threads", "must be >= 1");
  if (o.max_frames < 0) throw InputError("--max-frames", "", "N", "must be >= 0");
  if (o.snapshot_every < 0) throw InputError("--snapshot-every", "", "N", "must be >= 0");
  if (o.num_features < 50) throw InputError("--features", "", "N", "must be >= 50");
  rosio::BagImageReader reader(o.bag, o.topic);
  // The camera: --camera, else the CameraInfo topic beside the image topic.
  std::string info_topic = o.camera_info_topic;
  if (info_topic.empty()) {
    info_topic = fs::path(o.topic).parent_path().string() + "/camera_info";
  }
  Camera camera;
  std::string camera_source;
  auto first = reader.Next();
  if (!first) throw InputError(o.bag, "topic " + o.topic, "", "no image messages");
  if (!o.camera_file.empty()) {
    camera = slam::ReadCameraFile(o.camera_file, cv::Size(first->gray.cols, first->gray.rows));
    camera_source = o.camera_file;
  } else if (auto c = rosio::ReadCameraInfo(o.bag, info_topic)) {
    camera = *c;
    camera_source = o.bag + ":" + info_topic;
  } else {
    throw InputError(o.bag, "", "camera",
                     "no --camera file and no sensor_msgs/CameraInfo on " + info_topic);
  }
  if (camera.width != first->gray.cols || camera.height != first->gray.rows) {
    throw InputError(camera_source, "", "width/height",
                     "camera is " + std::to_string(camera.width) + "x" +
                         std::to_string(camera.height) + ", images are " +
                         std::to_string(first->gray.cols) + "x" + std::to_string(first->gray.rows));
  }
  SlamRunSetup setup = PrepareSlamRun(o.out_dir, o.map_path, o.map_format, o.num_features,
                                      o.init_baseline, o.threads, o.snapshot_every, o.seed);
  const std::string& map_path = setup.map_path;
  const std::optional<std::string>& map_format = setup.map_format;
  slam::SlamOptions& opt = setup.options;
  std::vector<slam::FrameLog> logs;
  slam::SlamSummary summary;
  Map map;
  int64_t skipped = 0;
  {
    slam::SlamSystem system(camera, opt);
    const size_t total = o.max_frames > 0 ? std::min<size_t>(o.max_frames, reader.size())
                                          : reader.size();
    ProgressBar progress("rosbag slam", total);
    timestamp_t last_t = std::numeric_limits<timestamp_t>::min();
    for (auto frame = std::move(first); frame; frame = reader.Next()) {
      if (o.max_frames > 0 && static_cast<int64_t>(logs.size()) >= o.max_frames) break;
      if (frame->gray.cols != camera.width || frame->gray.rows != camera.height ||
          frame->timestamp_ns <= last_t) {
        LOG(WARNING) << o.bag << ": " << o.topic << " message " << frame->index
                     << ": skipped (size differs from the camera or time not increasing)";
        ++skipped;
        continue;
      }
      last_t = frame->timestamp_ns;
      logs.push_back(system.ProcessFrame(frame->gray, frame->timestamp_ns, frame->index,
                                         "msg_" + std::to_string(frame->index)));
      progress.Advance();
    }
    progress.Finish();
    system.Finish();
    summary = system.Summary();
    map = system.MapCopy();
  }
  if (logs.empty()) throw InputError(o.bag, "topic " + o.topic, "", "no usable image");

  nlohmann::json j;
  j["bag"] = o.bag;
  j["topic"] = o.topic;
  j["encoding"] = reader.compressed() ? "compressed" : "raw";
  j["camera"] = {{"model", CameraModelName(camera.model)},
                 {"width", camera.width},
                 {"height", camera.height},
                 {"params", camera.params},
                 {"source", camera_source}};
  j["messages"] = reader.size();
  j["frames_processed"] = logs.size();
  j["frames_skipped"] = skipped;
  j["status"] = summary.status;
  j["initialised"] = summary.initialised;
  j["metric_scale"] = summary.metric_scale;
  j["frames_good"] = summary.frames_good;
  j["frames_poor"] = summary.frames_poor;
  j["frames_lost"] = summary.frames_lost;
  j["frames_not_initialised"] = summary.frames_not_initialised;
  j["tracked_share"] = static_cast<double>(summary.frames_good + summary.frames_poor) /
                       static_cast<double>(logs.size());
  j["keyframes"] = summary.keyframes;
  j["points"] = summary.points;
  j["relocalisations"] = summary.relocalisations;
  WriteSlamOutputs(map, logs, summary, o.out_dir, map_path, map_format,
                   "amloc rosbag slam " + o.bag + " " + o.topic, "amloc rosbag slam", o.bag, &j);
  const std::string frames_csv = (fs::path(o.out_dir) / "frames.csv").string();
  WriteFramesCsv(logs, nullptr, frames_csv);
  j["frames_csv"] = frames_csv;
  j["wall_s"] = wall.ElapsedSeconds();
  WriteJsonFile((fs::path(o.out_dir) / "summary.json").string(), j);
  if (o.json) {
    PrintJson(j);
  } else {
    std::printf("%s %s: %s\n", o.bag.c_str(), o.topic.c_str(), summary.status.c_str());
    std::printf("frames %zu (skipped %lld): good %lld, poor %lld, lost %lld, not initialised %lld\n",
                logs.size(), static_cast<long long>(skipped),
                static_cast<long long>(summary.frames_good),
                static_cast<long long>(summary.frames_poor),
                static_cast<long long>(summary.frames_lost),
                static_cast<long long>(summary.frames_not_initialised));
    std::printf("keyframes %lld, points %lld; outputs in %s\n",
                static_cast<long long>(summary.keyframes), static_cast<long long>(summary.points),
                o.out_dir.c_str());
  }
}

// --- export ------------------------------------------------------------------
struct ExportOptions {
  std::string map, trajectory, poses, plan, start, goal, out;
  std::string frame_id = "map";
  std::string prefix = "/amloc";
  double stamp_s = 0.0;
  bool json = false;
};

void RunExport(const ExportOptions& o) {
  const Map map = LoadMap(o.map);
  rosio::RosExportData d;
  d.map = &map;
  if (!o.trajectory.empty()) {
    for (const auto& r : slam::ReadTrajectoryFile(o.trajectory)) {
      rosio::RosTrajectoryPose p;
      if (r.has_timestamp) p.timestamp_ns = r.timestamp_ns;
      p.world_from_cam = r.world_from_cam;
      d.trajectory.push_back(p);
    }
  }
  if (!o.poses.empty()) {
    for (const auto& r : ReadPosesCsv(o.poses)) d.candidates.push_back(r.world_from_cam);
  }
  if (!o.plan.empty()) {
    const viz::PlanView plan = viz::ReadPlanJson(o.plan);
    d.plan_next = plan.next_world_from_cam;
    d.plan_start = plan.start;
    d.plan_goal = plan.goal;
    for (const auto& c : plan.top) d.plan_top.push_back(c.world_from_cam);
  }
  if (!o.start.empty()) {
    if (o.plan.empty()) throw InputError("--start", "", "", "needs --plan");
    d.plan_start = ParsePoseString(o.start, "--start");
  }
  if (!o.goal.empty()) d.plan_goal = ParsePoseString(o.goal, "--goal");
  rosio::RosExportOptions eo;
  eo.frame_id = o.frame_id;
  eo.prefix = o.prefix;
  if (o.stamp_s != 0.0) {
    if (!(o.stamp_s > 0)) throw InputError("--stamp", "", "", "must be > 0 seconds");
    eo.stamp_ns = slam::SecondsToNs(o.stamp_s);
  }
  const auto counts = rosio::ExportToBag(o.out, d, eo);
  if (o.json) {
    nlohmann::json j;
    j["bag"] = o.out;
    j["frame_id"] = o.frame_id;
    j["topics"] = counts;
    j["points"] = map.points().size();
    j["keyframes"] = map.keyframes().size();
    PrintJson(j);
    return;
  }
  std::printf("%s -> %s (frame '%s'):\n", o.map.c_str(), o.out.c_str(), o.frame_id.c_str());
  for (const auto& [t, n] : counts) std::printf("  %-28s %zu msgs\n", t.c_str(), n);
}

// --- write ---------------------------------------------------------------------
struct WriteOptions {
  std::string input, camera_file, out;
  std::string topic = "/cam0/image_raw";
  std::string compressed;  // "", "png" or "jpeg"
  double fps = 30.0;
  int64_t max_frames = 0;
  bool json = false;
};

void RunWrite(const WriteOptions& o) {
  if (!o.compressed.empty() && o.compressed != "png" && o.compressed != "jpeg") {
    throw InputError("--compressed", "", "", "expected png or jpeg");
  }
  if (o.max_frames < 0) throw InputError("--max-frames", "", "N", "must be >= 0");
  slam::SequenceOptions so;
  so.camera_file = o.camera_file;
  so.fps = o.fps;
  const slam::Sequence seq = slam::OpenSequence(o.input, so);
  slam::FrameReader reader(seq);
  const std::string info_topic = fs::path(o.topic).parent_path().string() + "/camera_info";
  rosio::BagWriter bag(o.out);
  const bool has_info = seq.camera.model == CameraModelId::kPinhole ||
                        seq.camera.model == CameraModelId::kSimplePinhole ||
                        seq.camera.model == CameraModelId::kOpenCV;
  // ROS time 0 is invalid in a bag: sequences starting at t = 0 (image folders,
  // videos) are shifted by 1 s.
  timestamp_t shift = 0;
  size_t written = 0;
  ProgressBar progress("rosbag write", seq.frames.size());
  while (o.max_frames == 0 || static_cast<int64_t>(written) < o.max_frames) {
    auto f = reader.Next();
    if (!f) break;
    if (written == 0 && f->timestamp_ns < 1) shift = 1000000000;
    const timestamp_t t = f->timestamp_ns + shift;
    if (written == 0 && has_info) bag.WriteCameraInfo(info_topic, t, "camera", seq.camera);
    if (o.compressed.empty()) {
      bag.WriteImage(o.topic, t, "camera", f->gray);
    } else {
      bag.WriteCompressedImage(o.topic + "/compressed", t, "camera", f->gray, o.compressed);
    }
    ++written;
    progress.Advance();
  }
  progress.Finish();
  if (written == 0) throw InputError(o.input, "", "", "no readable frame");
  bag.Close();
  const std::string image_topic = o.compressed.empty() ? o.topic : o.topic + "/compressed";
  if (o.json) {
    nlohmann::json j;
    j["bag"] = o.out;
    j["input"] = o.input;
    j["topic"] = image_topic;
    j["camera_info"] = has_info ? nlohmann::json(info_topic) : nlohmann::json(nullptr);
    j["frames"] = written;
    j["time_shift_s"] = static_cast<double>(shift) * 1e-9;
    PrintJson(j);
    return;
  }
  std::printf("%s -> %s: %zu frames on %s%s%s\n", o.input.c_str(), o.out.c_str(), written,
              image_topic.c_str(), has_info ? ", camera on " : "",
              has_info ? info_topic.c_str() : "");
  if (shift) std::printf("times shifted by +1 s (ROS bags cannot hold time 0)\n");
}

void Setup(CLI::App& app) {
  auto* sub = app.add_subcommand("rosbag", "ROS 1 bags: list topics, run SLAM on images, "
                                           "write images, export a map / trajectory / plan");
  sub->require_subcommand(1);
  sub->footer("See docs/ros.md (message types, frames: ROS z-up vs the map's up).");

  auto* info = sub->add_subcommand("info", "Topics, message types and counts of a bag");
  auto io = std::make_shared<InfoOptions>();
  info->add_option("BAG", io->bag, "ROS 1 bag")->required();
  info->add_flag("--json", io->json, "Print one JSON document on stdout");
  info->callback([io] { RunInfo(*io); });

  auto* slam = sub->add_subcommand(
      "slam", "Monocular SLAM on a sensor_msgs/Image or CompressedImage topic");
  slam->footer(
      "Writes what `amloc slam` writes: OUTDIR/map.amap, snapshots/, trajectory.txt (TUM,\n"
      "world_from_cam), frames.csv (per-frame log), summary.json. The camera comes from --camera (amloc slam's camera\n"
      "files) or a sensor_msgs/CameraInfo topic (default: <topic's namespace>/camera_info).\n"
      "Examples:\n"
      "  amloc rosbag slam cam.bag --topic /cam0/image_raw --camera cam.yaml -o out/bag\n"
      "  amloc rosbag slam drone.bag --topic /camera/image_raw/compressed -o out/drone");
  auto so = std::make_shared<SlamOptionsCli>();
  slam->add_option("BAG", so->bag, "ROS 1 bag")->required();
  slam->add_option("--topic", so->topic, "Image topic")->required();
  slam->add_option("--camera", so->camera_file, "Camera file (see amloc slam --help)");
  slam->add_option("--camera-info", so->camera_info_topic,
                   "sensor_msgs/CameraInfo topic (default: beside --topic)");
  slam->add_option("-o,--out", so->out_dir, "Output directory")->required();
  slam->add_option("--init-baseline", so->init_baseline,
                   "Distance between the first two keyframes (m); 0 = arbitrary scale");
  slam->add_option("--snapshot-every", so->snapshot_every, "Snapshot every N keyframes (0 = none)")
      ->capture_default_str();
  slam->add_option("--max-frames", so->max_frames, "Stop after N frames (0 = all)");
  slam->add_option("--threads", so->threads, "1 = deterministic, mapping inline; >= 2 = mapping thread")
      ->capture_default_str();
  slam->add_option("--map", so->map_path, "Final map path (default OUTDIR/map.amap)");
  slam->add_option("--format", so->map_format, "native, colmap-text, colmap-bin");
  slam->add_option("--features", so->num_features, "ORB features per frame")->capture_default_str();
  slam->add_option("--seed", so->seed, "Seed for every RANSAC")->capture_default_str();
  slam->add_flag("--json", so->json, "Print the summary as JSON on stdout");
  slam->callback([so] { RunSlam(*so); });

  auto* wr = sub->add_subcommand(
      "write", "Write the images of any `amloc slam` input (EuRoC, KITTI, TUM, folder, video) "
               "to a bag");
  wr->footer(
      "Grey images (mono8, or CompressedImage with --compressed) on TOPIC and the camera\n"
      "as sensor_msgs/CameraInfo on <TOPIC's namespace>/camera_info (PINHOLE / OPENCV).\n"
      "Examples:\n"
      "  amloc rosbag write ../shared/datasets/euroc-v1-01-micro -o euroc.bag\n"
      "  amloc rosbag write video.mp4 --camera cam.yaml --compressed jpeg -o video.bag");
  auto wo = std::make_shared<WriteOptions>();
  wr->add_option("INPUT", wo->input, "Sequence folder or video (see amloc slam --help)")
      ->required();
  wr->add_option("-o,--out", wo->out, "Output bag")->required();
  wr->add_option("--topic", wo->topic, "Image topic")->capture_default_str();
  wr->add_option("--compressed", wo->compressed,
                 "Write sensor_msgs/CompressedImage (png or jpeg) on TOPIC/compressed");
  wr->add_option("--camera", wo->camera_file, "Camera file (folders and videos)");
  wr->add_option("--fps", wo->fps, "Frame rate of folders and videos without times")
      ->capture_default_str();
  wr->add_option("--max-frames", wo->max_frames, "Stop after N frames (0 = all)");
  wr->add_flag("--json", wo->json, "Print one JSON document on stdout");
  wr->callback([wo] { RunWrite(*wo); });

  auto* ex = sub->add_subcommand("export", "Write a map, trajectory and plan to a bag for rviz");
  ex->footer(
      "Topics: /amloc/map/points (PointCloud2 x,y,z,rgb), /amloc/map/keyframes (PoseArray),\n"
      "/amloc/trajectory (Path) and /amloc/camera_pose (PoseStamped per pose), /amloc/poses,\n"
      "/amloc/plan/{next,top,path,goal}. Frame 'map' = the map's world rotated so that its up\n"
      "direction is +z; camera poses are REP 103 body frames (x = viewing direction).\n"
      "Examples:\n"
      "  amloc rosbag export room.amap --plan plan.json --start P -o room.bag\n"
      "  amloc rosbag export out/kitti/map.amap --trajectory out/kitti/trajectory.txt -o k.bag");
  auto eo = std::make_shared<ExportOptions>();
  ex->add_option("MAP", eo->map, "Native snapshot, COLMAP model folder or BAL file")->required();
  ex->add_option("--trajectory", eo->trajectory, "TUM, KITTI or pose CSV trajectory");
  ex->add_option("--poses", eo->poses, "Candidate poses CSV (id,tx,ty,tz,qw,qx,qy,qz)");
  ex->add_option("--plan", eo->plan, "`amloc plan --json` output");
  ex->add_option("--start", eo->start, "Start of the planned path (world_from_cam)");
  ex->add_option("--goal", eo->goal, "Goal pose (world_from_cam)");
  ex->add_option("--frame-id", eo->frame_id, "Fixed frame of every message")->capture_default_str();
  ex->add_option("--prefix", eo->prefix, "Topic prefix")->capture_default_str();
  ex->add_option("--stamp", eo->stamp_s,
                 "Time of the static messages (s; default: first trajectory time, else 1)");
  ex->add_option("-o,--out", eo->out, "Output bag")->required();
  ex->add_flag("--json", eo->json, "Print one JSON document on stdout");
  ex->callback([eo] { RunExport(*eo); });
}

#else  // !AMLOC_HAVE_ROSIO

void Setup(CLI::App& app) {
  auto* sub = app.add_subcommand("rosbag", "ROS 1 bags (this build has no ROS 1 support)");
  sub->allow_extras();
  sub->footer("Rebuild after installing librosbag-storage-dev libsensor-msgs-dev "
              "libnav-msgs-dev libgeometry-msgs-dev libstd-msgs-dev (docs/ros.md).");
  sub->callback([] {
    throw InputError("amloc rosbag", "", "",
                     "built without ROS 1 support (install librosbag-storage-dev "
                     "libsensor-msgs-dev libnav-msgs-dev libgeometry-msgs-dev libstd-msgs-dev "
                     "and rebuild)");
  });
}

#endif

}  // namespace
}  // namespace amloc::cli

AMLOC_REGISTER_COMMAND(rosbag, 85, amloc::cli::Setup);
