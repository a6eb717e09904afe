#include "amloc/slam/two_view.h"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include "amloc/core/check.h"
#include "amloc/geometry/triangulation.h"
#include "amloc/slam/bundle.h"

namespace amloc::slam {

std::string TwoViewOptions::Check() const {
  if (!(ransac_px > 0)) return "ransac_px must be > 0";
  if (!(homography_ratio > 0 && homography_ratio < 1)) return "homography_ratio must be in (0, 1)";
  if (!(min_parallax_deg >= 0) || !(min_point_parallax_deg >= 0)) return "parallax must be >= 0";
  if (min_matches < 8 || min_triangulated < 8) return "min_matches/min_triangulated must be >= 8";
  if (!(prior_max_deg > 0)) return "prior_max_deg must be > 0";
  if (motion_prior && (!motion_prior->translation.allFinite() ||
                       !motion_prior->rotation.coeffs().allFinite()))
    return "motion_prior must be finite";
  return "";
}

namespace {

constexpr double kDeg = M_PI / 180.0;

struct Hypothesis {
  Rigid3d cam2_from_cam1;
  std::vector<Eigen::Vector3d> points;
  std::vector<int> point_match;
  std::vector<double> parallax;  // deg, of every point in front with small error
  int good = 0;
};

// Triangulates the inlier matches under a relative pose.
Hypothesis Triangulate(const FrameFeatures& f1, const FrameFeatures& f2,
                       const std::vector<std::pair<int, int>>& matches,
                       const std::vector<char>& inlier, const Rigid3d& cam2_from_cam1,
                       const TwoViewOptions& o) {
  Hypothesis h;
  h.cam2_from_cam1 = cam2_from_cam1;
  const std::vector<Rigid3d> cams = {Rigid3d(), cam2_from_cam1};
  const Eigen::Vector3d c1 = Eigen::Vector3d::Zero();
  const Eigen::Vector3d c2 = cam2_from_cam1.CentreOfCamFromWorld();
  const double th2 = 5.99;
  for (size_t i = 0; i < matches.size(); ++i) {
    if (!inlier[i]) continue;
    const auto [a, b] = matches[i];
    const auto X = TriangulatePoint(cams, {f1.normalized[a], f2.normalized[b]});
    if (!X) continue;
    const Eigen::Vector3d X2 = cam2_from_cam1 * *X;
    if (X->z() <= 0 || X2.z() <= 0) continue;
    const double s1 = f1.level_sigma[f1.levels[a]], s2 = f2.level_sigma[f2.levels[b]];
    const Eigen::Vector2d e1 = f1.ToPixel(X->hnormalized()) - f1.undistorted[a];
    const Eigen::Vector2d e2 = f2.ToPixel(X2.hnormalized()) - f2.undistorted[b];
    if (e1.squaredNorm() > th2 * s1 * s1 || e2.squaredNorm() > th2 * s2 * s2) continue;
    const double angle = TriangulationAngle(c1, c2, *X) / kDeg;
    h.parallax.push_back(angle);
    if (angle < o.min_point_parallax_deg) continue;
    h.points.push_back(*X);
    h.point_match.push_back(static_cast<int>(i));
  }
  h.good = static_cast<int>(h.points.size());
  return h;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

Rigid3d FromRt(const cv::Mat& R, const cv::Mat& t) {
  Eigen::Matrix3d r;
  Eigen::Vector3d tv;
  cv::cv2eigen(R, r);
  cv::cv2eigen(t, tv);
  const double n = tv.norm();
  if (n > 0) tv /= n;
  return Rigid3d(Eigen::Quaterniond(r).normalized(), tv);
}

// Rotation angle between two relative poses plus the angle between their
// translation directions (deg); the rotation alone if either translation is
// zero.
double PriorDisagreementDeg(const Rigid3d& a, const Rigid3d& prior) {
  double d = a.rotation.angularDistance(prior.rotation);
  const double na = a.translation.norm(), np = prior.translation.norm();
  if (na > 1e-12 && np > 1e-12)
    d += std::acos(std::clamp(a.translation.dot(prior.translation) / (na * np), -1.0, 1.0));
  return d / kDeg;
}

}  // namespace

TwoViewResult InitializeTwoView(const FrameFeatures& f1, const FrameFeatures& f2,
                                const std::vector<std::pair<int, int>>& matches,
                                const TwoViewOptions& o) {
  THROW_CHECK_MSG(o.Check().empty(), o.Check());
  TwoViewResult r;
  if (static_cast<int>(matches.size()) < o.min_matches) {
    r.failure = "too few matches";
    return r;
  }
  std::vector<cv::Point2d> p1, p2;
  for (const auto& [a, b] : matches) {
    p1.emplace_back(f1.normalized[a].x(), f1.normalized[a].y());
    p2.emplace_back(f2.normalized[b].x(), f2.normalized[b].y());
  }
  const double f = 0.5 * (f1.fx + f1.fy);
  const double th = o.ransac_px / f;
  cv::Mat mask_e, mask_h;
  cv::theRNG().state = o.seed;
  const cv::Mat E = cv::findEssentialMat(p1, p2, 1.0, cv::Point2d(0, 0), cv::RANSAC, 0.999, th,
                                         mask_e);
  cv::theRNG().state = o.seed + 1;
  const cv::Mat H = cv::findHomography(p1, p2, cv::RANSAC, th, mask_h, 2000, 0.999);
  if (E.empty() || E.rows != 3 || H.empty()) {
    r.failure = "model estimation failed";
    return r;
  }
  Eigen::Matrix3d e, hm;
  cv::cv2eigen(E.rowRange(0, 3), e);
  cv::cv2eigen(H, hm);
  const Eigen::Matrix3d hinv = hm.inverse();

  // ORB-SLAM scores (pixel units: normalised distances times f).
  const double gamma = 5.99, t_e = 3.84, t_h = 5.99;
  double s_e = 0, s_h = 0;
  for (size_t i = 0; i < matches.size(); ++i) {
    const auto [a, b] = matches[i];
    const double sig1 = f1.level_sigma[f1.levels[a]], sig2 = f2.level_sigma[f2.levels[b]];
    const Eigen::Vector3d x1 = f1.normalized[a].homogeneous(), x2 = f2.normalized[b].homogeneous();
    // Epipolar: line in image 2 is E x1, in image 1 is E^T x2.
    const Eigen::Vector3d l2 = e * x1, l1 = e.transpose() * x2;
    const double num = x2.dot(l2);
    const double d2_2 = f * f * num * num / l2.head<2>().squaredNorm() / (sig2 * sig2);
    const double d2_1 = f * f * num * num / l1.head<2>().squaredNorm() / (sig1 * sig1);
    if (d2_2 < t_e) s_e += gamma - d2_2;
    if (d2_1 < t_e) s_e += gamma - d2_1;
    const Eigen::Vector2d x2h = (hm * x1).hnormalized(), x1h = (hinv * x2).hnormalized();
    const double h2 = f * f * (x2h - f2.normalized[b]).squaredNorm() / (sig2 * sig2);
    const double h1 = f * f * (x1h - f1.normalized[a]).squaredNorm() / (sig1 * sig1);
    if (h2 < t_h) s_h += gamma - h2;
    if (h1 < t_h) s_h += gamma - h1;
  }
  r.homography_ratio = (s_e + s_h) > 0 ? s_h / (s_e + s_h) : 1.0;
  r.used_homography = r.homography_ratio > o.homography_ratio;

  // The candidate poses: E's (recoverPose) and H's up to four
  // decompositions, each triangulated on its model's RANSAC inliers.
  std::vector<char> in_e(matches.size()), in_h(matches.size());
  for (size_t i = 0; i < matches.size(); ++i) {
    in_e[i] = mask_e.at<uchar>(static_cast<int>(i)) != 0;
    in_h[i] = mask_h.at<uchar>(static_cast<int>(i)) != 0;
  }
  auto e_hypothesis = [&] {
    cv::Mat R, t, mask_pose = mask_e.clone();
    cv::recoverPose(E.rowRange(0, 3), p1, p2, R, t, 1.0, cv::Point2d(0, 0), mask_pose);
    return Triangulate(f1, f2, matches, in_e, FromRt(R, t), o);
  };
  auto h_hypotheses = [&] {
    std::vector<cv::Mat> Rs, ts, ns;
    cv::decomposeHomographyMat(H, cv::Mat::eye(3, 3, CV_64F), Rs, ts, ns);
    std::vector<Hypothesis> hs;
    for (size_t k = 0; k < Rs.size(); ++k)
      hs.push_back(Triangulate(f1, f2, matches, in_h, FromRt(Rs[k], ts[k]), o));
    return hs;
  };
  // Candidates are ranked by their points in front with small errors
  // (before the angle filter).
  auto score = [](const Hypothesis& h) { return static_cast<double>(h.parallax.size()); };

  Hypothesis best;
  std::vector<char> inlier;
  if (o.motion_prior) {
    // Among the candidates of both models explaining at least 75 % as many
    // points as the best, the nearest to the prior.
    std::vector<std::pair<Hypothesis, bool>> cands;  // (hypothesis, homography)
    cands.emplace_back(e_hypothesis(), false);
    for (auto& h : h_hypotheses()) cands.emplace_back(std::move(h), true);
    double most = 0;
    for (const auto& c : cands) most = std::max(most, score(c.first));
    int pick = -1;
    double nearest = 0;
    for (size_t k = 0; k < cands.size(); ++k) {
      if (most == 0 || !(score(cands[k].first) >= 0.75 * most)) continue;
      const double d = PriorDisagreementDeg(cands[k].first.cam2_from_cam1, *o.motion_prior);
      if (pick < 0 || d < nearest) {
        pick = static_cast<int>(k);
        nearest = d;
      }
    }
    if (pick < 0) {
      r.failure = "too few triangulated points";
      return r;
    }
    best = std::move(cands[pick].first);
    r.used_homography = cands[pick].second;
    inlier = r.used_homography ? in_h : in_e;
  } else if (!r.used_homography) {
    best = e_hypothesis();
    inlier = in_e;
  } else {
    inlier = in_h;
    double second = 0;
    for (auto& h : h_hypotheses()) {
      if (score(h) > score(best)) {
        second = score(best);
        best = std::move(h);
      } else if (score(h) > second) {
        second = score(h);
      }
    }
    if (!best.parallax.empty() && second > 0.75 * score(best)) {
      r.median_parallax_deg = Median(best.parallax);
      r.num_inliers = static_cast<int>(std::count(inlier.begin(), inlier.end(), 1));
      r.failure = r.median_parallax_deg < o.min_parallax_deg ? "no parallax"
                                                             : "ambiguous homography decomposition";
      return r;
    }
  }
  r.num_inliers = static_cast<int>(std::count(inlier.begin(), inlier.end(), 1));
  r.median_parallax_deg = Median(best.parallax);
  // Minimal-sample models are a few tenths of a degree off: refine the
  // relative pose by a two-view BA over the triangulated inliers (frame 1
  // fixed), rescale to |t| = 1 and triangulate again.
  if (r.median_parallax_deg >= o.min_parallax_deg && best.good >= 8) {
    BundleProblem bp;
    bp.focal = f;
    bp.cams_from_world = {Rigid3d(), best.cam2_from_cam1};
    bp.camera_fixed = {1, 0};
    for (size_t k = 0; k < best.points.size(); ++k) {
      const auto [a, b] = matches[best.point_match[k]];
      bp.points.push_back(best.points[k]);
      const int pi = static_cast<int>(k);
      bp.observations.push_back({0, pi, f1.normalized[a], f1.level_sigma[f1.levels[a]]});
      bp.observations.push_back({1, pi, f2.normalized[b], f2.level_sigma[f2.levels[b]]});
    }
    BundleOptions bo;
    bo.max_iterations = 20;
    const BundleSummary bs = SolveBundle(&bp, bo);
    const double n = bp.cams_from_world[1].translation.norm();
    if (bs.usable && n > 0) {
      Rigid3d refined = bp.cams_from_world[1];
      refined.translation /= n;
      best = Triangulate(f1, f2, matches, inlier, refined, o);
      r.median_parallax_deg = Median(best.parallax);
    }
  }
  if (r.median_parallax_deg < o.min_parallax_deg) {
    r.failure = "no parallax";
    return r;
  }
  if (o.motion_prior &&
      PriorDisagreementDeg(best.cam2_from_cam1, *o.motion_prior) > o.prior_max_deg) {
    r.failure = "disagrees with the motion prior";
    return r;
  }
  if (best.good < o.min_triangulated) {
    r.failure = "too few triangulated points";
    return r;
  }
  r.success = true;
  r.cam2_from_cam1 = best.cam2_from_cam1;
  r.points = std::move(best.points);
  r.point_match = std::move(best.point_match);
  return r;
}

}  // namespace amloc::slam
