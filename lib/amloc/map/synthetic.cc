#include "amloc/map/synthetic.h"

#include <cmath>
#include <sstream>

#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/rng.h"

namespace amloc {

std::string SynthOptions::Check() const {
  std::ostringstream s;
  if (!(room_size.minCoeff() > 0)) s << "room size must be positive; ";
  if (num_keyframes < 2) s << "need at least 2 keyframes; ";
  if (!(height > 0 && height < room_size.z())) s << "height must lie inside the room; ";
  if (std::abs(baseline) / 2 >= std::min(room_size.x(), room_size.y()) / 2)
    s << "baseline does not fit in the room; ";
  if (image_width <= 0 || image_height <= 0) s << "image size must be positive; ";
  if (!(focal > 0)) s << "focal must be positive; ";
  if (num_landmarks < 0) s << "num_landmarks must be >= 0; ";
  if (!(detection_probability > 0 && detection_probability <= 1))
    s << "detection_probability must be in (0, 1]; ";
  if (pixel_noise < 0 || point_noise < 0 || pose_noise_translation < 0 ||
      pose_noise_rotation < 0)
    s << "noise must be >= 0; ";
  return s.str();
}

namespace {

Eigen::Quaterniond WorldFromCamYaw(double yaw) {
  // Camera axes in world for yaw = 0 (looking along +x, z up):
  //   cam z (forward) = world +x, cam x (right) = world -y, cam y (down) = world -z.
  Eigen::Matrix3d base;
  base.col(0) = -Eigen::Vector3d::UnitY();
  base.col(1) = -Eigen::Vector3d::UnitZ();
  base.col(2) = Eigen::Vector3d::UnitX();
  const Eigen::Matrix3d yaw_rot = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).matrix();
  return Eigen::Quaterniond(yaw_rot * base).normalized();
}

struct Wall {
  Eigen::Vector3d origin, u, v;  // point = origin + a u + b v, a, b in [0, 1]
  double Area() const { return u.cross(v).norm(); }
};

std::vector<Wall> RoomWalls(const SynthOptions& o) {
  const double hx = o.room_size.x() / 2, hy = o.room_size.y() / 2, h = o.room_size.z();
  std::vector<Wall> walls = {
      {{hx, -hy, 0}, {0, 2 * hy, 0}, {0, 0, h}},    // +x wall
      {{-hx, -hy, 0}, {0, 2 * hy, 0}, {0, 0, h}},   // -x wall
      {{-hx, hy, 0}, {2 * hx, 0, 0}, {0, 0, h}},    // +y wall
      {{-hx, -hy, 0}, {2 * hx, 0, 0}, {0, 0, h}},   // -y wall
  };
  if (o.floor_and_ceiling) {
    walls.push_back({{-hx, -hy, 0}, {2 * hx, 0, 0}, {0, 2 * hy, 0}});  // floor
    walls.push_back({{-hx, -hy, h}, {2 * hx, 0, 0}, {0, 2 * hy, 0}});  // ceiling
  }
  return walls;
}

Eigen::Quaterniond SmallRotation(Rng& rng, double sigma) {
  const Eigen::Vector3d w = rng.NormalVector3(sigma);
  const double a = w.norm();
  if (a == 0) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(a, w / a));
}

}  // namespace

std::vector<Rigid3d> SynthKeyframePoses(const SynthOptions& o) {
  std::vector<Rigid3d> poses;
  const int n = o.num_keyframes;
  for (int i = 0; i < n; ++i) {
    const double t = n > 1 ? double(i) / (n - 1) : 0.5;
    Eigen::Vector3d centre;
    double yaw;
    if (o.full_turn) {
      const double phi = 2 * M_PI * double(i) / n;
      centre = Eigen::Vector3d(0.5 * o.baseline * std::cos(phi), 0.5 * o.baseline * std::sin(phi),
                               o.height);
      yaw = o.yaw_offset + phi;
    } else {
      centre = Eigen::Vector3d(0.0, o.baseline * (t - 0.5), o.height);
      yaw = o.yaw_offset + o.yaw_span * (t - 0.5);
    }
    poses.emplace_back(WorldFromCamYaw(yaw), centre);
  }
  return poses;
}

SynthScene SynthesizeRoom(const SynthOptions& o) {
  const std::string problems = o.Check();
  if (!problems.empty()) throw InputError("synth options", "", "", problems);

  Rng rng(o.seed);
  SynthScene scene;
  Map& truth = scene.truth;
  truth.AddCamera(Camera::Pinhole(1, o.image_width, o.image_height, o.focal, o.focal,
                                  o.image_width / 2.0, o.image_height / 2.0));
  std::ostringstream src;
  src << "synth seed=" << o.seed;
  truth.metadata().source = src.str();
  truth.metadata().metric_scale = true;
  truth.metadata().up = Eigen::Vector3d::UnitZ();

  const std::vector<Rigid3d> world_from_cams = SynthKeyframePoses(o);
  std::vector<Rigid3d> cams_from_world;
  for (size_t i = 0; i < world_from_cams.size(); ++i) {
    Keyframe kf;
    kf.id = static_cast<keyframe_t>(i + 1);
    kf.camera_id = 1;
    kf.cam_from_world = world_from_cams[i].Inverse();
    kf.timestamp_ns = static_cast<timestamp_t>(i) * 100'000'000;  // 10 Hz
    kf.name = "kf" + std::to_string(i + 1);
    cams_from_world.push_back(kf.cam_from_world);
    truth.AddKeyframe(std::move(kf));
  }

  // Sample landmarks on the walls, proportional to area.
  const std::vector<Wall> walls = RoomWalls(o);
  double total_area = 0;
  for (const Wall& w : walls) total_area += w.Area();
  const double density =
      o.texture == TextureDensity::kRich ? o.rich_density : o.sparse_density;
  const int64_t num_landmarks =
      o.num_landmarks > 0 ? o.num_landmarks : static_cast<int64_t>(std::llround(density * total_area));
  std::vector<double> cumulative;
  double acc = 0;
  for (const Wall& w : walls) cumulative.push_back(acc += w.Area() / total_area);

  const Camera& cam = truth.camera(1);
  struct Obs {
    keyframe_t kf;
    Eigen::Vector2d xy;
    uint8_t level;
  };
  std::vector<Obs> obs;
  point3D_t next_point_id = 1;
  for (int64_t l = 0; l < num_landmarks; ++l) {
    const double r = rng.Uniform();
    size_t wi = 0;
    while (wi + 1 < cumulative.size() && r > cumulative[wi]) ++wi;
    const Wall& w = walls[wi];
    const Eigen::Vector3d X = w.origin + rng.Uniform() * w.u + rng.Uniform() * w.v;
    const Eigen::Matrix<uint8_t, 3, 1> color =
        Eigen::Matrix<uint8_t, 3, 1>::Constant(static_cast<uint8_t>(rng.UniformInt(40, 230)));
    obs.clear();
    for (size_t k = 0; k < cams_from_world.size(); ++k) {
      const Eigen::Vector3d Xc = cams_from_world[k] * X;
      if (Xc.z() <= 0.05 || Xc.z() > o.max_depth) continue;
      const auto px = cam.Project(Xc);
      if (!px || !cam.InImage(*px)) continue;
      if (!rng.Bernoulli(o.detection_probability)) continue;
      const double lr = rng.Uniform();
      uint8_t level = 0;
      double lacc = 0;
      for (int li = 0; li < 4; ++li) {
        lacc += o.level_probabilities[li];
        if (lr < lacc) {
          level = static_cast<uint8_t>(li);
          break;
        }
        level = static_cast<uint8_t>(li);
      }
      Eigen::Vector2d xy = *px;
      if (o.pixel_noise > 0) xy += rng.NormalVector2(o.pixel_noise);
      obs.push_back({static_cast<keyframe_t>(k + 1), xy, level});
    }
    if (obs.empty()) continue;
    auto make_feature = [](const Obs& ob) {
      Feature f;
      f.xy = ob.xy;
      f.level = ob.level;
      f.scale = static_cast<float>(8.0 * std::pow(2.0, ob.level));
      return f;
    };
    if (obs.size() == 1) {
      truth.keyframe(obs[0].kf).features.push_back(make_feature(obs[0]));
      continue;
    }
    Point3D p;
    p.id = next_point_id++;
    p.xyz = X;
    p.color = color;
    const point3D_t pid = truth.AddPoint(p);
    for (const Obs& ob : obs) {
      Keyframe& kf = truth.keyframe(ob.kf);
      kf.features.push_back(make_feature(ob));
      truth.AddObservation(pid, {ob.kf, static_cast<feature_t>(kf.features.size() - 1)});
    }
  }
  truth.UpdateReprojectionErrors();

  // The estimated map: perturbed geometry.
  scene.map = truth;
  Map& map = scene.map;
  if (o.pose_noise_translation > 0 || o.pose_noise_rotation > 0) {
    for (auto& [id, kf] : map.mutable_keyframes()) {
      Rigid3d world_from_cam = kf.cam_from_world.Inverse();
      world_from_cam.translation += rng.NormalVector3(o.pose_noise_translation);
      world_from_cam.rotation =
          (SmallRotation(rng, o.pose_noise_rotation) * world_from_cam.rotation).normalized();
      kf.cam_from_world = world_from_cam.Inverse();
    }
  }
  if (o.point_noise > 0) {
    for (auto& [id, p] : map.mutable_points()) p.xyz += rng.NormalVector3(o.point_noise);
  }
  if (o.pose_noise_translation > 0 || o.pose_noise_rotation > 0 || o.point_noise > 0) {
    map.UpdateReprojectionErrors();
  }
  if (!o.pixel_noise_in_truth && o.pixel_noise > 0) {
    // Replace truth pixels by exact projections.
    for (auto& [id, kf] : truth.mutable_keyframes()) {
      for (Feature& f : kf.features) {
        if (!f.IsMapped()) continue;
        const auto px = cam.Project(kf.cam_from_world * truth.point(f.point3D_id).xyz);
        THROW_CHECK(px.has_value());
        f.xy = *px;
      }
    }
    truth.UpdateReprojectionErrors();
  }
  if (!o.keep_truth) scene.truth = Map();
  return scene;
}

}  // namespace amloc
