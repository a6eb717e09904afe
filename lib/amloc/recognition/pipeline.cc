#include "amloc/recognition/pipeline.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/LU>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/recognition/cv_bridge.h"
#include "amloc/recognition/homography.h"

namespace amloc::recognition {

std::string PipelineName(PipelineKind kind) {
  switch (kind) {
    case PipelineKind::kPtam: return "ptam";
    case PipelineKind::kOrb: return "orb";
    case PipelineKind::kSift: return "sift";
  }
  return "unknown";
}

std::optional<PipelineKind> PipelineFromName(const std::string& name) {
  if (name == "ptam") return PipelineKind::kPtam;
  if (name == "orb") return PipelineKind::kOrb;
  if (name == "sift") return PipelineKind::kSift;
  return std::nullopt;
}

void PipelineOptions::Check() const {
  auto bad = [](const char* field, const char* why) {
    throw InputError("pipeline options", "", field, why);
  };
  if (ptam_fast_threshold < 1 || ptam_fast_threshold > 254) bad("ptam_fast_threshold", "must be in [1, 254]");
  if (ptam_max_features_per_level < 1) bad("ptam_max_features_per_level", "must be >= 1");
  if (!(ptam_ncc_threshold > -1 && ptam_ncc_threshold <= 1)) bad("ptam_ncc_threshold", "must be in (-1, 1]");
  if (max_features < 1) bad("max_features", "must be >= 1");
  if (orb_fast_threshold < 1) bad("orb_fast_threshold", "must be >= 1");
  if (orb_max_hamming < 0 || orb_max_hamming > 256) bad("orb_max_hamming", "must be in [0, 256]");
  if (!(sift_max_distance > 0)) bad("sift_max_distance", "must be > 0");
  if (!(tolerance > 0)) bad("tolerance", "must be > 0");
  if (!(search_radius >= tolerance)) bad("search_radius", "must be >= tolerance");
  if (!(border >= 0)) bad("border", "must be >= 0");
}

// ---------------------------------------------------------------- NCC

namespace {

inline bool Bilinear(const GrayImage& image, double x, double y, float* value) {
  if (!(x >= 0 && y >= 0 && x <= image.width - 1 && y <= image.height - 1)) return false;
  const int x0 = std::min(static_cast<int>(x), image.width - 2);
  const int y0 = std::min(static_cast<int>(y), image.height - 2);
  const double fx = x - x0, fy = y - y0;
  const double v = (1 - fy) * ((1 - fx) * image.at(x0, y0) + fx * image.at(x0 + 1, y0)) +
                   fy * ((1 - fx) * image.at(x0, y0 + 1) + fx * image.at(x0 + 1, y0 + 1));
  *value = static_cast<float>(v);
  return true;
}

}  // namespace

bool SamplePatch(const GrayImage& image, const Eigen::Vector2d& centre,
                 const Eigen::Matrix2d& warp, Patch8* patch) {
  for (int j = 0; j < 8; ++j) {
    for (int i = 0; i < 8; ++i) {
      const Eigen::Vector2d p = centre + warp * Eigen::Vector2d(i - 3.5, j - 3.5);
      if (!Bilinear(image, p.x(), p.y(), &(*patch)[j * 8 + i])) return false;
    }
  }
  return true;
}

double Ncc(const Patch8& a, const Patch8& b) {
  double ma = 0, mb = 0;
  for (int k = 0; k < 64; ++k) {
    ma += a[k];
    mb += b[k];
  }
  ma /= 64;
  mb /= 64;
  double sab = 0, saa = 0, sbb = 0;
  for (int k = 0; k < 64; ++k) {
    const double da = a[k] - ma, db = b[k] - mb;
    sab += da * db;
    saa += da * da;
    sbb += db * db;
  }
  if (saa < 1e-9 || sbb < 1e-9) return -1.0;
  return sab / std::sqrt(saa * sbb);
}

std::optional<PatchMatch> NccSearch(const GrayImage& image, const Patch8& templ,
                                    const Eigen::Vector2d& centre, double radius,
                                    const std::vector<Eigen::Vector2i>* candidates) {
  std::optional<PatchMatch> best;
  auto consider = [&](const Eigen::Vector2i& px) {
    if ((px.cast<double>() - centre).norm() > radius) return;
    Patch8 patch;
    if (!SamplePatch(image, px.cast<double>(), Eigen::Matrix2d::Identity(), &patch)) return;
    const double score = Ncc(templ, patch);
    if (!best || score > best->ncc) best = PatchMatch{px, score};
  };
  if (candidates) {
    for (const auto& c : *candidates) consider(c);
  } else {
    const int r = static_cast<int>(std::ceil(radius));
    const int cx = static_cast<int>(std::lround(centre.x()));
    const int cy = static_cast<int>(std::lround(centre.y()));
    for (int y = cy - r - 1; y <= cy + r + 1; ++y) {
      for (int x = cx - r - 1; x <= cx + r + 1; ++x) consider({x, y});
    }
  }
  return best;
}

// ---------------------------------------------------------------- pipelines

namespace {

bool InsideWithBorder(const Eigen::Vector2d& p, int width, int height, double border) {
  return p.x() >= border - 0.5 && p.y() >= border - 0.5 && p.x() <= width - 0.5 - border &&
         p.y() <= height - 0.5 - border;
}

std::vector<cv::Mat> Pyramid(const GrayImage& image) {
  std::vector<cv::Mat> pyr{internal::AsMat(image).clone()};
  for (int l = 1; l < kNumLevels; ++l) {
    cv::Mat down;
    cv::pyrDown(pyr.back(), down);
    pyr.push_back(down);
  }
  return pyr;
}

std::vector<cv::KeyPoint> Fast(const cv::Mat& image, int threshold, int max_keep) {
  std::vector<cv::KeyPoint> kps;
  cv::FAST(image, kps, threshold, true);
  // Keep corners whose 8x8 patch (and a margin for mild warps) fits.
  const float m = 6.0f;
  kps.erase(std::remove_if(kps.begin(), kps.end(),
                           [&](const cv::KeyPoint& k) {
                             return k.pt.x < m || k.pt.y < m || k.pt.x > image.cols - 1 - m ||
                                    k.pt.y > image.rows - 1 - m;
                           }),
            kps.end());
  if (max_keep > 0) cv::KeyPointsFilter::retainBest(kps, max_keep);
  // retainBest may keep more than max_keep on ties; make it exact and ordered.
  std::stable_sort(kps.begin(), kps.end(), [](const cv::KeyPoint& a, const cv::KeyPoint& b) {
    if (a.response != b.response) return a.response > b.response;
    if (a.pt.y != b.pt.y) return a.pt.y < b.pt.y;
    return a.pt.x < b.pt.x;
  });
  if (max_keep > 0 && static_cast<int>(kps.size()) > max_keep) kps.resize(max_keep);
  return kps;
}

class PtamPipeline final : public RecognitionPipeline {
 public:
  explicit PtamPipeline(const PipelineOptions& o) : options_(o) {}
  PipelineKind kind() const override { return PipelineKind::kPtam; }

  void SetReference(const GrayImage& source) override {
    features_.clear();
    level_pixel_.clear();
    source_pyramid_.clear();
    for (const cv::Mat& level : Pyramid(source)) source_pyramid_.push_back(internal::FromMat(level));
    for (int l = 0; l < kNumLevels; ++l) {
      const cv::Mat mat = internal::AsMat(source_pyramid_[l]);
      for (const auto& k : Fast(mat, options_.ptam_fast_threshold,
                                options_.ptam_max_features_per_level)) {
        const Eigen::Vector2d xl(k.pt.x, k.pt.y);
        features_.push_back({xl * std::ldexp(1.0, l), l});
        level_pixel_.push_back(xl);
      }
    }
  }

  std::vector<FeatureOutcome> Match(const GrayImage& query, const Eigen::Matrix3d& H,
                                    const std::vector<bool>* keep) const override {
    std::vector<GrayImage> pyr;
    std::vector<std::vector<Eigen::Vector2i>> corners(kNumLevels);
    for (const cv::Mat& level : Pyramid(query)) pyr.push_back(internal::FromMat(level));
    for (int l = 0; l < kNumLevels; ++l) {
      for (const auto& k : Fast(internal::AsMat(pyr[l]), options_.ptam_fast_threshold, 0)) {
        corners[l].emplace_back(static_cast<int>(std::lround(k.pt.x)),
                                static_cast<int>(std::lround(k.pt.y)));
      }
    }
    std::vector<FeatureOutcome> out(features_.size());
    for (size_t i = 0; i < features_.size(); ++i) {
      if (keep && !(*keep)[i]) continue;
      FeatureOutcome& o = out[i];
      bool ok = false;
      o.predicted = ApplyHomography(H, features_[i].pixel, &ok);
      if (!ok || !InsideWithBorder(o.predicted, query.width, query.height, options_.border)) continue;
      o.recognisable = true;
      const int l = features_[i].level;
      const Eigen::Matrix2d A = HomographyJacobian(H, features_[i].pixel);
      const double det = std::abs(A.determinant());
      if (!(det > 0) || !std::isfinite(det)) continue;
      const int L = std::clamp(static_cast<int>(std::lround(l + 0.5 * std::log2(det))), 0,
                               kNumLevels - 1);
      const Eigen::Matrix2d M = A * std::ldexp(1.0, l - L);
      Patch8 templ;
      if (!SamplePatch(source_pyramid_[l], level_pixel_[i], M.inverse(), &templ)) continue;
      const double scale = std::ldexp(1.0, L);
      const Eigen::Vector2d pred_level = o.predicted / scale;
      std::vector<Eigen::Vector2i> near;
      for (const auto& c : corners[L]) {
        if ((c.cast<double>() - pred_level).norm() <= options_.search_radius) near.push_back(c);
      }
      const auto best = NccSearch(pyr[L], templ, pred_level, options_.search_radius, &near);
      if (!best || best->ncc < options_.ptam_ncc_threshold) continue;
      o.matched = true;
      o.score = best->ncc;
      o.found = best->pixel.cast<double>() * scale;
      o.recognised = (best->pixel.cast<double>() - pred_level).norm() <= options_.tolerance;
    }
    return out;
  }

 private:
  PipelineOptions options_;
  std::vector<GrayImage> source_pyramid_;
  std::vector<Eigen::Vector2d> level_pixel_;
};

// Descriptor pipelines (ORB, SIFT): detect+describe in both images, then for
// each reference feature pick the best descriptor among query keypoints near
// the prediction.
class DescriptorPipeline final : public RecognitionPipeline {
 public:
  DescriptorPipeline(PipelineKind kind, const PipelineOptions& o) : kind_(kind), options_(o) {}
  PipelineKind kind() const override { return kind_; }

  void SetReference(const GrayImage& source) override {
    features_.clear();
    Detect(source, &keypoints_, &descriptors_);
    for (const auto& k : keypoints_) features_.push_back({{k.pt.x, k.pt.y}, LevelGroup(k)});
  }

  std::vector<FeatureOutcome> Match(const GrayImage& query, const Eigen::Matrix3d& H,
                                    const std::vector<bool>* keep) const override {
    std::vector<cv::KeyPoint> qk;
    cv::Mat qd;
    Detect(query, &qk, &qd);
    std::vector<double> qscale(qk.size());
    for (size_t j = 0; j < qk.size(); ++j) qscale[j] = std::max(1.0, Scale(qk[j]));
    const int norm = kind_ == PipelineKind::kOrb ? cv::NORM_HAMMING : cv::NORM_L2;
    const double max_dist = kind_ == PipelineKind::kOrb
                                ? static_cast<double>(options_.orb_max_hamming)
                                : options_.sift_max_distance;
    std::vector<FeatureOutcome> out(features_.size());
    for (size_t i = 0; i < features_.size(); ++i) {
      if (keep && !(*keep)[i]) continue;
      FeatureOutcome& o = out[i];
      bool ok = false;
      o.predicted = ApplyHomography(H, features_[i].pixel, &ok);
      if (!ok || !InsideWithBorder(o.predicted, query.width, query.height, options_.border)) continue;
      o.recognisable = true;
      double best = std::numeric_limits<double>::infinity();
      int best_j = -1;
      for (size_t j = 0; j < qk.size(); ++j) {
        const double d = std::hypot(qk[j].pt.x - o.predicted.x(), qk[j].pt.y - o.predicted.y());
        if (d > options_.search_radius * qscale[j]) continue;
        const double dist = cv::norm(descriptors_.row(static_cast<int>(i)), qd.row(static_cast<int>(j)), norm);
        if (dist < best) {
          best = dist;
          best_j = static_cast<int>(j);
        }
      }
      if (best_j < 0 || best > max_dist) continue;
      o.matched = true;
      o.score = best;
      o.found = Eigen::Vector2d(qk[best_j].pt.x, qk[best_j].pt.y);
      o.recognised = (o.found - o.predicted).norm() <= options_.tolerance * qscale[best_j];
    }
    return out;
  }

 private:
  void Detect(const GrayImage& image, std::vector<cv::KeyPoint>* kps, cv::Mat* desc) const {
    cv::Ptr<cv::Feature2D> det;
    if (kind_ == PipelineKind::kOrb) {
      det = cv::ORB::create(options_.max_features, static_cast<float>(std::sqrt(2.0)), 8, 31, 0, 2,
                            cv::ORB::HARRIS_SCORE, 31, options_.orb_fast_threshold);
    } else {
      det = cv::SIFT::create(options_.max_features);
    }
    det->detectAndCompute(internal::AsMat(image), cv::noArray(), *kps, *desc);
  }
  // Octave of a keypoint as OpenCV stores it (SIFT packs it in the low byte,
  // signed: -1 is the upsampled first octave).
  int Octave(const cv::KeyPoint& k) const {
    if (kind_ == PipelineKind::kOrb) return k.octave;
    int octave = k.octave & 255;
    return octave < 128 ? octave : octave - 256;
  }
  // Image scale of the keypoint's pyramid level relative to level 0.
  double Scale(const cv::KeyPoint& k) const {
    return kind_ == PipelineKind::kOrb ? std::pow(std::sqrt(2.0), Octave(k))
                                       : std::ldexp(1.0, Octave(k));
  }
  int LevelGroup(const cv::KeyPoint& k) const {
    const int g = kind_ == PipelineKind::kOrb ? Octave(k) / 2 : Octave(k) + 1;
    return std::clamp(g, 0, kNumLevels - 1);
  }

  PipelineKind kind_;
  PipelineOptions options_;
  std::vector<cv::KeyPoint> keypoints_;
  cv::Mat descriptors_;
};

}  // namespace

std::unique_ptr<RecognitionPipeline> RecognitionPipeline::Create(PipelineKind kind,
                                                                 const PipelineOptions& options) {
  options.Check();
  if (kind == PipelineKind::kPtam) return std::make_unique<PtamPipeline>(options);
  return std::make_unique<DescriptorPipeline>(kind, options);
}

}  // namespace amloc::recognition
