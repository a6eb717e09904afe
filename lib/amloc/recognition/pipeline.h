// Feature pipelines whose recognition probability is measured (paper Sec. V-A):
//
// * kPtam: PTAM-like. FAST corners (OpenCV FAST-9, non-maximum suppression)
//   on a 4-level image pyramid (cv::pyrDown, so level-l pixel x_l sits at
//   level-0 pixel 2^l x_l). Each reference feature keeps an 8x8 patch of its
//   own level. In a query image the patch is warped by the known geometry:
//   with A = dH/dx at the feature (level-0 px to level-0 px, homography.h),
//   the search level is L = clamp(round(l + log2(sqrt|det A|)), 0, 3) (the
//   level where the warped patch is closest to its native size, as PTAM's
//   "find best search level"), the template is sampled (bilinear) from the
//   source level-l image at x_l + M^-1 q for the 8x8 offsets q = (i - 3.5,
//   j - 3.5) with M = A 2^(l - L), and the query's FAST corners at level L
//   within `search_radius` level-L px of the prediction are scored by
//   zero-mean NCC; the best one is a match if NCC >= ptam_ncc_threshold.
// * kOrb: cv::ORB (scale factor sqrt(2), 8 levels: level group l = octave/2,
//   so group l spans image scales 2^l .. 2^(l+0.5)), descriptors matched by
//   Hamming distance among query keypoints near the prediction.
// * kSift: cv::SIFT (OpenCV's default, first octave upsampled), level group
//   l = clamp(octave + 1, 0, 3), descriptors matched by L2 distance.
//
// Recognition criterion (all pipelines): the feature is *recognisable* when
// its predicted position H x lies inside the query image at least `border`
// px from the edge, and *recognised* when the pipeline's best match near the
// prediction passes the pipeline's score threshold and lies within
// `tolerance` px of the prediction, measured at the matched feature's scale
// (level-L px for PTAM; tolerance * max(1, keypoint scale) level-0 px for ORB
// and SIFT). Candidates are searched within `search_radius` px at the same
// scale, so a wrong but similar-looking neighbour beats the right one and
// counts as not recognised.
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "amloc/recognition/image.h"

namespace amloc::recognition {

// Number of pyramid levels (level groups) the model distinguishes.
inline constexpr int kNumLevels = 4;

enum class PipelineKind { kPtam, kOrb, kSift };
std::string PipelineName(PipelineKind kind);  // "ptam", "orb", "sift"
std::optional<PipelineKind> PipelineFromName(const std::string& name);

struct PipelineOptions {
  // FAST threshold (grey levels) of the PTAM-like pipeline, reference and query.
  int ptam_fast_threshold = 15;
  // Strongest FAST corners kept per level in the reference image.
  int ptam_max_features_per_level = 300;
  // Minimum zero-mean NCC of the warped 8x8 template for a PTAM match.
  double ptam_ncc_threshold = 0.8;
  // Keypoints detected per image by ORB and SIFT.
  int max_features = 1500;
  // FAST threshold of cv::ORB.
  int orb_fast_threshold = 20;
  // Largest Hamming distance (of 256 bits) accepted for an ORB match.
  int orb_max_hamming = 64;
  // Largest L2 descriptor distance accepted for a SIFT match (OpenCV's SIFT
  // descriptors have norm ~512).
  double sift_max_distance = 250.0;
  // Search radius around the prediction, px at the candidate's scale.
  double search_radius = 6.0;
  // Recognised if the match is within this many px of the prediction, px at
  // the matched feature's scale.
  double tolerance = 2.0;
  // Recognisable only if the prediction is at least this far (level-0 px)
  // inside the query image.
  double border = 8.0;
  void Check() const;
};

// A feature of the reference (source) image.
struct ReferenceFeature {
  Eigen::Vector2d pixel;  // level-0 pixel position in the source image
  int level = 0;          // level group 0..kNumLevels-1
};

struct FeatureOutcome {
  bool recognisable = false;
  bool recognised = false;
  bool matched = false;       // a candidate passed the score threshold
  Eigen::Vector2d predicted = Eigen::Vector2d::Zero();  // H x, level-0 query px
  Eigen::Vector2d found = Eigen::Vector2d::Zero();      // the match, level-0 px
  double score = 0.0;         // NCC (ptam), Hamming (orb), L2 (sift)
};

class RecognitionPipeline {
 public:
  static std::unique_ptr<RecognitionPipeline> Create(PipelineKind kind,
                                                     const PipelineOptions& options);
  virtual ~RecognitionPipeline() = default;
  virtual PipelineKind kind() const = 0;
  // Extracts the reference features of the source image.
  virtual void SetReference(const GrayImage& source) = 0;
  const std::vector<ReferenceFeature>& reference_features() const { return features_; }
  // One outcome per reference feature for the query image, with the known
  // geometry `query_from_source` (a homography, level-0 px to level-0 px).
  // `keep` (optional, one flag per reference feature) skips features whose
  // flag is false (they come back not recognisable). Thread-safe (const).
  virtual std::vector<FeatureOutcome> Match(const GrayImage& query,
                                            const Eigen::Matrix3d& query_from_source,
                                            const std::vector<bool>* keep = nullptr) const = 0;

 protected:
  std::vector<ReferenceFeature> features_;
};

// ---- NCC patch matching (the PTAM-like pipeline's core, exposed for tests) ----

using Patch8 = std::array<float, 64>;

// Samples an 8x8 patch bilinearly at centre + warp * (i - 3.5, j - 3.5),
// i, j = 0..7 (row j, column i). False if any sample falls outside the image.
bool SamplePatch(const GrayImage& image, const Eigen::Vector2d& centre,
                 const Eigen::Matrix2d& warp, Patch8* patch);

// Zero-mean normalised cross-correlation in [-1, 1]:
//   sum (a - mean a)(b - mean b) / sqrt(sum (a - mean a)^2 sum (b - mean b)^2),
// -1 when either patch is flat.
double Ncc(const Patch8& a, const Patch8& b);

struct PatchMatch {
  Eigen::Vector2i pixel;
  double ncc = -1.0;
};
// Best NCC of `templ` against the unwarped patches centred at the integer
// pixels within `radius` of `centre` (all of them, or only `candidates` when
// given). nullopt if no patch fits in the image.
std::optional<PatchMatch> NccSearch(const GrayImage& image, const Patch8& templ,
                                    const Eigen::Vector2d& centre, double radius,
                                    const std::vector<Eigen::Vector2i>* candidates = nullptr);

}  // namespace amloc::recognition
