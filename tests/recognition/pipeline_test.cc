#include "amloc/recognition/pipeline.h"

#include <gtest/gtest.h>

#include "amloc/recognition/image.h"

namespace amloc::recognition {
namespace {

Patch8 Ramp(float scale, float offset) {
  Patch8 p;
  for (int k = 0; k < 64; ++k) p[k] = offset + scale * static_cast<float>((k * 37) % 64);
  return p;
}

TEST(Ncc, AffineInvarianceAndSign) {
  const Patch8 a = Ramp(1, 0);
  EXPECT_NEAR(Ncc(a, a), 1.0, 1e-12);
  EXPECT_NEAR(Ncc(a, Ramp(2.5f, 40)), 1.0, 1e-6);   // gain and offset
  EXPECT_NEAR(Ncc(a, Ramp(-1, 200)), -1.0, 1e-6);   // inverted
  Patch8 flat;
  flat.fill(10);
  EXPECT_EQ(Ncc(a, flat), -1.0);
}

// The image shifted by (dx, dy): q(x, y) = t(x - dx, y - dy).
GrayImage Shift(const GrayImage& t, int dx, int dy) {
  GrayImage q(t.width, t.height, 0);
  for (int y = 0; y < t.height; ++y)
    for (int x = 0; x < t.width; ++x) {
      const int sx = x - dx, sy = y - dy;
      if (sx >= 0 && sy >= 0 && sx < t.width && sy < t.height) q.at(x, y) = t.at(sx, sy);
    }
  return q;
}

TEST(NccSearch, FindsASyntheticShift) {
  const GrayImage t = ProceduralTexture(200, 120, 3);
  const GrayImage q = Shift(t, 3, -2);
  Patch8 templ;
  ASSERT_TRUE(SamplePatch(t, {100, 60}, Eigen::Matrix2d::Identity(), &templ));
  const auto m = NccSearch(q, templ, {100, 60}, 6.0);
  ASSERT_TRUE(m.has_value());
  EXPECT_EQ(m->pixel, Eigen::Vector2i(103, 58));
  EXPECT_GT(m->ncc, 0.999);
  // Out of the search radius: not found at the true place.
  const auto far = NccSearch(q, templ, {90, 60}, 4.0);
  ASSERT_TRUE(far.has_value());
  EXPECT_NE(far->pixel, Eigen::Vector2i(103, 58));
}

TEST(SamplePatch, WarpScalesTheSamplingGrid) {
  GrayImage img(40, 40, 0);
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 40; ++x) img.at(x, y) = static_cast<uint8_t>(x * 5);
  Patch8 p;
  // Warp 2I: samples at centre + 2 (i - 3.5): x = 20 + 2 i - 7, value 5 x.
  ASSERT_TRUE(SamplePatch(img, {20, 20}, 2 * Eigen::Matrix2d::Identity(), &p));
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(p[i], 5.0 * (13 + 2 * i), 1e-4);
  EXPECT_FALSE(SamplePatch(img, {2, 20}, Eigen::Matrix2d::Identity(), &p));
}

class PipelineShift : public ::testing::TestWithParam<PipelineKind> {};

// A pure translation: with the right H most features are recognised (not all:
// the shift is not a multiple of 2^l, so coarse levels see a new sampling
// phase, and the shifted-in border is black);
// with H off by 6 px (beyond the 2 px tolerance at level 0) level-0 features
// are not, even though the right patch is still inside the search radius.
TEST_P(PipelineShift, RecognisesUnderTheRightGeometryOnly) {
  const GrayImage t = ProceduralTexture(480, 320, 11);
  const GrayImage q = Shift(t, 5, 3);
  PipelineOptions opts;
  auto pipeline = RecognitionPipeline::Create(GetParam(), opts);
  pipeline->SetReference(t);
  ASSERT_GT(pipeline->reference_features().size(), 50u);
  Eigen::Matrix3d H = Eigen::Matrix3d::Identity();
  H(0, 2) = 5;
  H(1, 2) = 3;
  int recognisable = 0, recognised = 0;
  for (const auto& o : pipeline->Match(q, H)) {
    recognisable += o.recognisable;
    recognised += o.recognised;
  }
  ASSERT_GT(recognisable, 50);
  EXPECT_GT(static_cast<double>(recognised) / recognisable, 0.75);

  Eigen::Matrix3d wrong = H;
  wrong(0, 2) += 6;
  const auto outcomes = pipeline->Match(q, wrong);
  int level0 = 0, level0_ok = 0;
  for (size_t i = 0; i < outcomes.size(); ++i) {
    if (pipeline->reference_features()[i].level != 0 || !outcomes[i].recognisable) continue;
    ++level0;
    level0_ok += outcomes[i].recognised;
  }
  ASSERT_GT(level0, 20);
  EXPECT_LT(static_cast<double>(level0_ok) / level0, 0.1);
}

INSTANTIATE_TEST_SUITE_P(All, PipelineShift,
                         ::testing::Values(PipelineKind::kPtam, PipelineKind::kOrb,
                                           PipelineKind::kSift),
                         [](const auto& info) { return PipelineName(info.param); });

TEST(PipelineNames, RoundTrip) {
  for (auto k : {PipelineKind::kPtam, PipelineKind::kOrb, PipelineKind::kSift}) {
    EXPECT_EQ(PipelineFromName(PipelineName(k)), k);
  }
  EXPECT_FALSE(PipelineFromName("surf").has_value());
}

}  // namespace
}  // namespace amloc::recognition
