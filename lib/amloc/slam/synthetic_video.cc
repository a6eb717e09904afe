#include "amloc/slam/synthetic_video.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "amloc/core/atomic_file.h"
#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/rng.h"
#include "amloc/slam/sequence.h"

namespace amloc::slam {

std::string SyntheticVideoOptions::Check() const {
  if (!(room_size.minCoeff() > 0)) return "room_size must be positive";
  if (width < 32 || height < 32) return "image must be at least 32x32";
  if (!(focal > 0)) return "focal must be > 0";
  if (num_frames < 1) return "num_frames must be >= 1";
  if (!(fps > 0)) return "fps must be > 0";
  if (!(texture_cell_m > 0)) return "texture_cell_m must be > 0";
  if (!(noise_sigma >= 0)) return "noise_sigma must be >= 0";
  const Eigen::Vector3d half(room_size.x() / 2, room_size.y() / 2, room_size.z());
  for (int k : {0, num_frames - 1}) {
    const Eigen::Vector3d c = start + k * velocity;
    if (std::abs(c.x()) >= half.x() || std::abs(c.y()) >= half.y() || c.z() <= 0 || c.z() >= half.z()) {
      return "the trajectory leaves the room";
    }
  }
  return "";
}

namespace {

uint64_t SplitMix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

double Hash01(uint64_t seed, int face, int64_t i, int64_t j) {
  uint64_t h = SplitMix(seed ^ SplitMix(static_cast<uint64_t>(face) + 0x100));
  h = SplitMix(h ^ static_cast<uint64_t>(i));
  h = SplitMix(h ^ static_cast<uint64_t>(j) * 0x632be59bd9b4e019ULL);
  return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0);
}

double Texture(uint64_t seed, int face, double a, double b, double cell) {
  const double c2 = 2.7 * cell;
  const double v1 = Hash01(seed, face, static_cast<int64_t>(std::floor(a / cell)),
                           static_cast<int64_t>(std::floor(b / cell)));
  const double v2 = Hash01(seed + 77, face, static_cast<int64_t>(std::floor(a / c2)),
                           static_cast<int64_t>(std::floor(b / c2)));
  return 40.0 + 175.0 * (0.6 * v1 + 0.4 * v2);
}

}  // namespace

Rigid3d SyntheticCameraPose(const Eigen::Vector3d& centre, double yaw) {
  const Eigen::Vector3d dir(std::cos(yaw), std::sin(yaw), 0.0);
  return LookAt(centre, centre + dir, Eigen::Vector3d::UnitZ());
}

SyntheticVideo MakeSyntheticVideo(const SyntheticVideoOptions& o) {
  const std::string why = o.Check();
  THROW_CHECK_MSG(why.empty(), why);
  SyntheticVideo v;
  v.options = o;
  v.camera = Camera::Pinhole(1, o.width, o.height, o.focal, o.focal, o.width / 2.0, o.height / 2.0);
  for (int k = 0; k < o.num_frames; ++k) {
    v.cams_from_world.push_back(SyntheticCameraPose(o.start + k * o.velocity, o.yaw0 + k * o.yaw_rate));
    v.timestamps_ns.push_back(SecondsToNs(k / o.fps));
  }
  return v;
}

cv::Mat RenderSyntheticFrame(const SyntheticVideoOptions& o, const Camera& camera,
                             const Rigid3d& cam_from_world, uint64_t noise_seed) {
  cv::Mat img(camera.height, camera.width, CV_8UC1);
  const Eigen::Matrix3d world_from_cam_rot = cam_from_world.rotation.inverse().toRotationMatrix();
  const Eigen::Vector3d origin = cam_from_world.CentreOfCamFromWorld();
  const Eigen::Vector3d lo(-o.room_size.x() / 2, -o.room_size.y() / 2, 0.0);
  const Eigen::Vector3d hi(o.room_size.x() / 2, o.room_size.y() / 2, o.room_size.z());
  const double fx = camera.FocalX(), fy = camera.FocalY();
  const double cx = camera.PrincipalX(), cy = camera.PrincipalY();
  Rng rng(noise_seed);
  for (int v = 0; v < camera.height; ++v) {
    uint8_t* row = img.ptr<uint8_t>(v);
    for (int u = 0; u < camera.width; ++u) {
      double sum = 0;
      for (int s = 0; s < 4; ++s) {
        const double px = u + 0.25 + 0.5 * (s & 1), py = v + 0.25 + 0.5 * (s >> 1);
        const Eigen::Vector3d d = world_from_cam_rot * Eigen::Vector3d((px - cx) / fx, (py - cy) / fy, 1.0);
        double best_t = std::numeric_limits<double>::infinity();
        int face = -1;
        for (int k = 0; k < 3; ++k) {
          if (d[k] > 1e-12) {
            const double t = (hi[k] - origin[k]) / d[k];
            if (t < best_t) {
              best_t = t;
              face = 2 * k + 1;
            }
          } else if (d[k] < -1e-12) {
            const double t = (lo[k] - origin[k]) / d[k];
            if (t < best_t) {
              best_t = t;
              face = 2 * k;
            }
          }
        }
        const Eigen::Vector3d hit = origin + best_t * d;
        const int axis = face / 2;
        const double a = hit[(axis + 1) % 3], b = hit[(axis + 2) % 3];
        sum += Texture(o.seed, face, a, b, o.texture_cell_m);
      }
      double g = sum / 4.0;
      if (o.noise_sigma > 0) g += rng.Normal(0, o.noise_sigma);
      row[u] = static_cast<uint8_t>(std::clamp(std::lround(g), 0L, 255L));
    }
  }
  return img;
}

void WriteSyntheticSequence(const SyntheticVideo& video, const std::string& dir) {
  namespace fs = std::filesystem;
  fs::create_directories(fs::path(dir) / "images");
  std::ostringstream list, gt;
  list << "# timestamp filename (amloc synthetic video)\n";
  gt << "# timestamp tx ty tz qx qy qz qw (world_from_cam, exact)\n";
  for (size_t k = 0; k < video.cams_from_world.size(); ++k) {
    char name[64];
    std::snprintf(name, sizeof(name), "images/frame_%04zu.png", k);
    const cv::Mat img = RenderSyntheticFrame(video.options, video.camera, video.cams_from_world[k],
                                             video.options.seed * 1000003ULL + k);
    if (!cv::imwrite((fs::path(dir) / name).string(), img)) {
      throw InputError((fs::path(dir) / name).string(), "", "", "cannot write image");
    }
    char line[512];
    const double t = NsToSeconds(video.timestamps_ns[k]);
    std::snprintf(line, sizeof(line), "%.9f %s\n", t, name);
    list << line;
    const Rigid3d w = video.cams_from_world[k].Inverse();
    std::snprintf(line, sizeof(line), "%.9f %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", t,
                  w.translation.x(), w.translation.y(), w.translation.z(), w.rotation.x(),
                  w.rotation.y(), w.rotation.z(), w.rotation.w());
    gt << line;
  }
  WriteFileAtomically((fs::path(dir) / "rgb.txt").string(), list.str());
  WriteFileAtomically((fs::path(dir) / "groundtruth.txt").string(), gt.str());
  std::ostringstream cam;
  cam.precision(17);
  cam << "# amloc camera file (amloc pixel convention: pixel centres at +0.5)\n"
      << "model: PINHOLE\nwidth: " << video.camera.width << "\nheight: " << video.camera.height
      << "\nparams: [" << video.camera.params[0] << ", " << video.camera.params[1] << ", "
      << video.camera.params[2] << ", " << video.camera.params[3] << "]\n";
  WriteFileAtomically((fs::path(dir) / "camera.yaml").string(), cam.str());
}

}  // namespace amloc::slam
