#include "amloc/viz/figure.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "amloc/core/atomic_file.h"
#include "amloc/core/error.h"

namespace amloc::viz {
namespace {

cv::Scalar Bgr(const Rgb& c) { return cv::Scalar(c[2], c[1], c[0]); }

const Rgb kPointGrey = {90, 90, 90};
const Rgb kKeyframeBlue = {31, 79, 255};
const Rgb kTrajectoryOrange = {255, 128, 0};
const Rgb kPlanMagenta = {208, 0, 208};
const Rgb kGoalCyan = {0, 160, 160};
const Rgb kCellGrey = {215, 215, 215};
const Rgb kBlack = {0, 0, 0};

struct Projector {
  Eigen::Vector3d a, b;
  double a_min = 0, b_max = 0, scale = 1;
  int margin = 0;
  cv::Point2d Pixel(const Eigen::Vector3d& p) const {
    // Pixel centres are at integer coordinates in OpenCV's drawing.
    return {margin + (p.dot(a) - a_min) * scale, margin + (b_max - p.dot(b)) * scale};
  }
  cv::Point Round(const Eigen::Vector3d& p) const {
    const cv::Point2d q = Pixel(p);
    return {static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y))};
  }
};

// Drawing with 3 fractional bits for sub-pixel accuracy.
constexpr int kShift = 3;
cv::Point Fixed(const cv::Point2d& p) {
  return {static_cast<int>(std::lround(p.x * (1 << kShift))),
          static_cast<int>(std::lround(p.y * (1 << kShift)))};
}

void Line(cv::Mat* img, const Projector& pr, const Eigen::Vector3d& p, const Eigen::Vector3d& q,
          const Rgb& c, int thickness = 1) {
  cv::line(*img, Fixed(pr.Pixel(p)), Fixed(pr.Pixel(q)), Bgr(c), thickness, cv::LINE_AA, kShift);
}

double ScoreOf(const ScoredPose& p, const std::string& name) {
  const auto it = p.scores.find(name);
  return it == p.scores.end() ? std::numeric_limits<double>::quiet_NaN() : it->second;
}

void DrawPose(cv::Mat* img, const Projector& pr, const ScoredPose& p, const VizScene& s,
              double radius) {
  const double v = ScoreOf(p, s.score);
  const Rgb fill = std::isfinite(v) ? ScoreColour(s.colour_map, v, s.score_min, s.score_max)
                                    : Rgb{160, 160, 160};
  const cv::Point2d c = pr.Pixel(p.world_from_cam.translation);
  // Heading tick from the disc's rim outwards (the disc centre keeps its colour).
  const Eigen::Vector3d dir = p.world_from_cam.rotation * Eigen::Vector3d::UnitZ();
  Eigen::Vector2d d(dir.dot(pr.a), -dir.dot(pr.b));
  if (d.norm() > 1e-9) {
    d.normalize();
    const cv::Point2d r0(c.x + d.x() * radius, c.y + d.y() * radius);
    const cv::Point2d r1(c.x + d.x() * radius * 2.6, c.y + d.y() * radius * 2.6);
    cv::line(*img, Fixed(r0), Fixed(r1), Bgr(kBlack), 2, cv::LINE_AA, kShift);
  }
  const int rr = static_cast<int>(std::lround(radius * (1 << kShift)));
  cv::circle(*img, Fixed(c), rr, Bgr(fill), cv::FILLED, cv::LINE_AA, kShift);
  cv::circle(*img, Fixed(c), rr, Bgr(kBlack), 1, cv::LINE_AA, kShift);
}

void Ring(cv::Mat* img, const Projector& pr, const Eigen::Vector3d& p, double radius,
          const Rgb& c) {
  cv::circle(*img, Fixed(pr.Pixel(p)), static_cast<int>(std::lround(radius * (1 << kShift))),
             Bgr(c), 3, cv::LINE_AA, kShift);
}

std::string Format(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.3g", v);
  return buf;
}

}  // namespace

std::string FigureOptions::Check() const {
  if (width_px < 64 || width_px > 20000) return "width_px must be in [64, 20000]";
  if (margin_px < 0 || bar_px < 0) return "margin_px and bar_px must be >= 0";
  if (width_px - 2 * margin_px - bar_px < 16) return "no room left for the map";
  if (bounds && !((*bounds)[1] > (*bounds)[0] && (*bounds)[3] > (*bounds)[2])) {
    return "bounds must be a_min < a_max, b_min < b_max";
  }
  if (!(point_radius_px > 0) || !(pose_radius_px > 0)) return "radii must be > 0";
  return "";
}

std::pair<Eigen::Vector3d, Eigen::Vector3d> TopViewAxes(const Eigen::Vector3d& up_in) {
  const Eigen::Vector3d up = up_in.normalized();
  Eigen::Vector3d a = Eigen::Vector3d::UnitX();
  if (std::abs(a.dot(up)) > 0.99) a = Eigen::Vector3d::UnitY();
  a = (a - a.dot(up) * up).normalized();
  return {a, up.cross(a)};
}

RgbImage RenderTopView(const VizScene& s, const FigureOptions& o) {
  const std::string problem = o.Check();
  if (!problem.empty()) throw InputError("render-figure", "", "", problem);
  Projector pr;
  std::tie(pr.a, pr.b) = TopViewAxes(s.up);
  pr.margin = o.margin_px;
  std::array<double, 4> bounds;
  if (o.bounds) {
    bounds = *o.bounds;
  } else {
    double amin = std::numeric_limits<double>::infinity(), amax = -amin, bmin = amin, bmax = -amin;
    auto add = [&](const Eigen::Vector3d& p) {
      amin = std::min(amin, p.dot(pr.a));
      amax = std::max(amax, p.dot(pr.a));
      bmin = std::min(bmin, p.dot(pr.b));
      bmax = std::max(bmax, p.dot(pr.b));
    };
    for (const auto& p : s.points) add(p);
    for (const auto& k : s.keyframes) {
      for (const auto& c : k.frustum) add(c);
    }
    for (const auto& p : s.poses) add(p.world_from_cam.translation);
    for (const auto& p : s.trajectory) add(p);
    if (s.plan) {
      add(s.plan->next_world_from_cam.translation);
      for (const auto& p : s.plan->top) add(p.world_from_cam.translation);
      if (s.plan->start) add(s.plan->start->translation);
      if (s.plan->goal) add(s.plan->goal->translation);
    }
    if (!(amin <= amax)) {
      throw InputError("render-figure", "", "", "nothing to draw (no points, keyframes, poses)");
    }
    const double pad = 0.05 * std::max({amax - amin, bmax - bmin, 1e-3});
    bounds = {amin - pad, amax + pad, bmin - pad, bmax + pad};
  }
  pr.a_min = bounds[0];
  pr.b_max = bounds[3];
  pr.scale = (o.width_px - 2.0 * o.margin_px - o.bar_px) / (bounds[1] - bounds[0]);
  const int height = 2 * o.margin_px + static_cast<int>(std::ceil((bounds[3] - bounds[2]) * pr.scale));
  if (height > 20000) throw InputError("render-figure", "", "", "the figure would be too tall");
  cv::Mat img(height, o.width_px, CV_8UC3, cv::Scalar(255, 255, 255));

  // Occupied cells.
  if (!s.occupied_cells.empty()) {
    for (const auto& c : s.occupied_cells) {
      const double half = 0.5 * c.size * pr.scale;
      const cv::Point2d q = pr.Pixel(c.centre);
      cv::rectangle(img, Fixed({q.x - half, q.y - half}), Fixed({q.x + half, q.y + half}),
                    Bgr(kCellGrey), cv::FILLED, cv::LINE_8, kShift);
    }
  }
  // Points.
  const int pr_fixed = std::max(1, static_cast<int>(std::lround(o.point_radius_px * (1 << kShift))));
  for (size_t i = 0; i < s.points.size(); ++i) {
    const Rgb c = o.point_colours ? s.point_colours[i] : kPointGrey;
    cv::circle(img, Fixed(pr.Pixel(s.points[i])), pr_fixed, Bgr(c), cv::FILLED, cv::LINE_AA,
               kShift);
  }
  // Trajectory.
  for (size_t i = 1; i < s.trajectory.size(); ++i) {
    Line(&img, pr, s.trajectory[i - 1], s.trajectory[i], kTrajectoryOrange, 2);
  }
  // Keyframe frustums.
  for (const auto& k : s.keyframes) {
    for (int c = 1; c <= 4; ++c) {
      Line(&img, pr, k.frustum[0], k.frustum[c], kKeyframeBlue);
      Line(&img, pr, k.frustum[c], k.frustum[c % 4 + 1], kKeyframeBlue);
    }
  }
  // Candidate poses, lowest score first.
  auto draw_sorted = [&](const std::vector<ScoredPose>& poses, double radius) {
    std::vector<size_t> order(poses.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](size_t x, size_t y) {
      const double vx = ScoreOf(poses[x], s.score), vy = ScoreOf(poses[y], s.score);
      const double kx = std::isfinite(vx) ? vx : -std::numeric_limits<double>::infinity();
      const double ky = std::isfinite(vy) ? vy : -std::numeric_limits<double>::infinity();
      return kx < ky;
    });
    for (size_t i : order) DrawPose(&img, pr, poses[i], s, radius);
  };
  draw_sorted(s.poses, o.pose_radius_px);
  if (s.plan) {
    draw_sorted(s.plan->top, 0.7 * o.pose_radius_px);
    if (s.plan->start) {
      Line(&img, pr, s.plan->start->translation, s.plan->next_world_from_cam.translation,
           kPlanMagenta, 2);
      Ring(&img, pr, s.plan->start->translation, o.pose_radius_px * 1.2, kBlack);
    }
    Ring(&img, pr, s.plan->next_world_from_cam.translation, o.pose_radius_px * 1.6, kPlanMagenta);
    // Its viewing direction, a magenta tick from the ring outwards.
    const Eigen::Vector3d dir = s.plan->next_world_from_cam.rotation * Eigen::Vector3d::UnitZ();
    Eigen::Vector2d d(dir.dot(pr.a), -dir.dot(pr.b));
    if (d.norm() > 1e-9) {
      d.normalize();
      const cv::Point2d c = pr.Pixel(s.plan->next_world_from_cam.translation);
      const double r0 = o.pose_radius_px * 1.6, r1 = o.pose_radius_px * 3.4;
      cv::line(img, Fixed({c.x + d.x() * r0, c.y + d.y() * r0}),
               Fixed({c.x + d.x() * r1, c.y + d.y() * r1}), Bgr(kPlanMagenta), 3, cv::LINE_AA,
               kShift);
    }
    if (s.plan->goal) Ring(&img, pr, s.plan->goal->translation, o.pose_radius_px * 1.6, kGoalCyan);
  }
  // Colour bar: vertical, low at the bottom, on a cleared strip (content outside
  // the bounds does not run into it).
  if (o.bar_px > 0) {
    cv::rectangle(img, {o.width_px - o.bar_px, 0}, {o.width_px - 1, height - 1},
                  cv::Scalar(255, 255, 255), cv::FILLED, cv::LINE_8);
  }
  const bool has_scores = !s.score.empty() && (!s.poses.empty() || (s.plan && !s.plan->top.empty()));
  if (o.bar_px > 0 && has_scores) {
    const int x0 = o.width_px - o.bar_px + 10, x1 = x0 + 18;
    const int y0 = o.margin_px + 20, y1 = std::max(y0 + 40, height - o.margin_px - 20);
    for (int y = y0; y <= y1; ++y) {
      const double t = static_cast<double>(y1 - y) / (y1 - y0);
      cv::line(img, {x0, y}, {x1, y}, Bgr(MapColour(s.colour_map, t)), 1, cv::LINE_8);
    }
    cv::rectangle(img, {x0, y0}, {x1, y1}, Bgr(kBlack), 1, cv::LINE_8);
    const double fs = 0.45;
    cv::putText(img, Format(s.score_max), {x1 + 4, y0 + 5}, cv::FONT_HERSHEY_SIMPLEX, fs,
                Bgr(kBlack), 1, cv::LINE_AA);
    cv::putText(img, Format(s.score_min), {x1 + 4, y1 + 5}, cv::FONT_HERSHEY_SIMPLEX, fs,
                Bgr(kBlack), 1, cv::LINE_AA);
    cv::putText(img, s.score, {x0 - 4, y0 - 8}, cv::FONT_HERSHEY_SIMPLEX, fs, Bgr(kBlack), 1,
                cv::LINE_AA);
  }
  if (!o.title.empty()) {
    cv::putText(img, o.title, {o.margin_px, std::max(14, o.margin_px - 10)},
                cv::FONT_HERSHEY_SIMPLEX, 0.5, Bgr(kBlack), 1, cv::LINE_AA);
  }
  RgbImage out;
  out.width = img.cols;
  out.height = img.rows;
  out.rgb.resize(3 * static_cast<size_t>(img.cols) * img.rows);
  for (int r = 0; r < img.rows; ++r) {
    const cv::Vec3b* row = img.ptr<cv::Vec3b>(r);
    for (int c = 0; c < img.cols; ++c) {
      const size_t i = 3 * (static_cast<size_t>(r) * img.cols + c);
      out.rgb[i] = row[c][2];
      out.rgb[i + 1] = row[c][1];
      out.rgb[i + 2] = row[c][0];
    }
  }
  return out;
}

void WritePng(const std::string& path, const RgbImage& image) {
  cv::Mat bgr(image.height, image.width, CV_8UC3);
  for (int r = 0; r < image.height; ++r) {
    for (int c = 0; c < image.width; ++c) {
      const Rgb p = image.At(c, r);
      bgr.at<cv::Vec3b>(r, c) = cv::Vec3b(p[2], p[1], p[0]);
    }
  }
  std::vector<uchar> buf;
  if (!cv::imencode(".png", bgr, buf)) throw InputError(path, "", "", "PNG encoding failed");
  WriteFileAtomically(path, std::string(buf.begin(), buf.end()));
}

RgbImage ReadImage(const std::string& path) {
  const cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  if (bgr.empty()) throw InputError(path, "", "", "cannot read image");
  RgbImage out;
  out.width = bgr.cols;
  out.height = bgr.rows;
  out.rgb.resize(3 * static_cast<size_t>(bgr.cols) * bgr.rows);
  for (int r = 0; r < bgr.rows; ++r) {
    for (int c = 0; c < bgr.cols; ++c) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(r, c);
      const size_t i = 3 * (static_cast<size_t>(r) * bgr.cols + c);
      out.rgb[i] = p[2];
      out.rgb[i + 1] = p[1];
      out.rgb[i + 2] = p[0];
    }
  }
  return out;
}

}  // namespace amloc::viz
