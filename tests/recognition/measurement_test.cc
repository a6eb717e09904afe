#include "amloc/recognition/measurement.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "common/test_util.h"

namespace amloc::recognition {
namespace {

MeasurementRecord Record() {
  MeasurementRecord r;
  r.pipeline = "orb";
  r.protocol = "closer";
  r.texture = "procedural-1";
  r.seed = 2;
  r.view = 3;
  r.level = 1;
  r.nominal = 0.5;
  r.mean_s = 0.52;
  r.mean_alpha_deg = std::nan("");
  r.recognisable = 40;
  r.recognised = 10;
  return r;
}

TEST(MeasurementsCsv, RoundTrip) {
  std::vector<MeasurementRecord> in{Record(), Record()};
  in[1].protocol = "real";
  in[1].recognisable = 0;
  in[1].recognised = 0;
  in[1].mean_s = std::nan("");
  std::stringstream s;
  WriteMeasurementsCsv(in, s);
  const auto out = ReadMeasurementsCsv(s, "mem");
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].pipeline, "orb");
  EXPECT_EQ(out[0].texture, "procedural-1");
  EXPECT_EQ(out[0].seed, 2u);
  EXPECT_EQ(out[0].level, 1);
  EXPECT_DOUBLE_EQ(out[0].mean_s, 0.52);
  EXPECT_TRUE(std::isnan(out[0].mean_alpha_deg));
  EXPECT_DOUBLE_EQ(out[0].Ratio(), 0.25);
  EXPECT_TRUE(std::isnan(out[1].Ratio()));
  EXPECT_TRUE(std::isnan(out[1].mean_s));
}

void ExpectBad(const std::string& text, const std::string& field) {
  std::istringstream in(text);
  try {
    ReadMeasurementsCsv(in, "m.csv");
    FAIL() << "no throw for field " << field;
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), field);
    EXPECT_EQ(e.source(), "m.csv");
  }
}

TEST(MeasurementsCsv, RejectsBadInput) {
  const std::string header =
      "pipeline,protocol,texture,seed,view,level,nominal,mean_s,mean_alpha_deg,recognisable,"
      "recognised,ratio\n";
  ExpectBad("a,b,c\n", "header");
  ExpectBad("", "header");
  ExpectBad(header + "orb,closer,t,1,0,0,1,1,0,10,5\n", "columns");
  ExpectBad(header + "surf,closer,t,1,0,0,1,1,0,10,5,0.5\n", "pipeline");
  ExpectBad(header + "orb,sideways,t,1,0,0,1,1,0,10,5,0.5\n", "protocol");
  ExpectBad(header + "orb,closer,t,1,0,7,1,1,0,10,5,0.5\n", "level");
  ExpectBad(header + "orb,closer,t,1,0,0,x,1,0,10,5,0.5\n", "nominal");
  ExpectBad(header + "orb,closer,t,1,0,0,1,1,0,10,11,1.1\n", "recognised");
}

TEST(ReadGrayImage, UnreadableImagesAreInputErrors) {
  EXPECT_THROW(ReadGrayImage("/nonexistent/img1.png"), InputError);
  amloc::testing::TempDir dir;
  std::ofstream(dir.File("fake.png")) << "this is not a PNG";
  try {
    ReadGrayImage(dir.File("fake.png"));
    FAIL() << "no throw";
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), dir.File("fake.png"));
  }
}

TEST(ProceduralTexture, SeededAndTextured) {
  const GrayImage a = ProceduralTexture(256, 128, 4);
  const GrayImage b = ProceduralTexture(256, 128, 4);
  const GrayImage c = ProceduralTexture(256, 128, 5);
  EXPECT_EQ(a.data, b.data);
  EXPECT_NE(a.data, c.data);
  // Contrast-stretched to the full range.
  EXPECT_EQ(*std::min_element(a.data.begin(), a.data.end()), 0);
  EXPECT_EQ(*std::max_element(a.data.begin(), a.data.end()), 255);
}

PlanarProtocolOptions SmallProtocol() {
  PlanarProtocolOptions o;
  o.arc_min_deg = -70;
  o.arc_max_deg = 70;
  o.arc_step_deg = 70;  // -70, 0, 70
  o.closer_min_scale = 0.25;
  o.away_max_scale = 4;
  o.scale_steps_per_octave = 1;  // 1, 0.5, 0.25 and 1, 2, 4
  return o;
}

TEST(MeasurePlanar, ViewsLevelsAndGeometry) {
  const Texture tex = MakeProceduralTexture(1);
  const auto records = MeasurePlanar(tex, 1, PipelineKind::kPtam, PipelineOptions{}, SmallProtocol());
  ASSERT_EQ(records.size(), (3u + 3u + 3u) * 4u);
  for (const auto& r : records) {
    EXPECT_EQ(r.pipeline, "ptam");
    EXPECT_LE(r.recognised, r.recognisable);
    if (r.recognisable == 0) continue;
    if (r.protocol == "closer" || r.protocol == "away") {
      // On the axis, s = ||X - c_q|| / ||X - c_s|| is close to the distance
      // ratio (exactly it at the centre, off-centre points a little above
      // when closer, below when away).
      EXPECT_NEAR(r.mean_s, r.nominal, 0.12 * r.nominal) << r.protocol << " " << r.nominal;
    }
    if (r.protocol == "arc") {
      // The arc angle is the viewing-angle change of the target centre.
      EXPECT_NEAR(r.mean_alpha_deg, std::abs(r.nominal), 6.0);
      EXPECT_NEAR(r.mean_s, 1.0, 0.05);
    }
  }
  // Level 0 from the reference pose itself (new noise only): most features
  // come back; at 70 degrees clearly fewer.
  auto ratio = [&](const std::string& protocol, double nominal, int level) {
    for (const auto& r : records)
      if (r.protocol == protocol && std::abs(r.nominal - nominal) < 1e-9 && r.level == level) return r.Ratio();
    return std::nan("");
  };
  EXPECT_GT(ratio("arc", 0, 0), 0.8);
  EXPECT_LT(ratio("arc", 70, 0), ratio("arc", 0, 0) - 0.2);
  // Level 0 features 4x smaller (s = 4) are mostly lost, level 2 ones not.
  EXPECT_LT(ratio("away", 4, 0), 0.3);
  EXPECT_GT(ratio("away", 4, 2), ratio("away", 4, 0));
}

TEST(MeasurePlanar, TargetOutsideTheReferenceViewIsAnInputError) {
  PlanarProtocolOptions o = SmallProtocol();
  o.source_distance = 0.01;  // only the centre 1% of the target in the image
  const Texture tex = MakeProceduralTexture(1);
  EXPECT_THROW(MeasurePlanar(tex, 1, PipelineKind::kPtam, PipelineOptions{}, o), InputError);
  // A flat texture of the background's grey: in view, but no feature on it.
  Texture flat{"flat", GrayImage(256, 128, 128)};
  PlanarProtocolOptions p = SmallProtocol();
  p.render.noise_sigma = 0;
  EXPECT_THROW(MeasurePlanar(flat, 1, PipelineKind::kPtam, PipelineOptions{}, p), InputError);
}

TEST(MeasureRealSequence, MissingFolderOrHomography) {
  EXPECT_THROW(MeasureRealSequence("/nonexistent/graf", PipelineKind::kPtam, PipelineOptions{}),
               InputError);
  amloc::testing::TempDir dir;
  WriteGrayImagePng(ProceduralTexture(128, 96, 1), dir.File("img1.png"));
  WriteGrayImagePng(ProceduralTexture(128, 96, 1), dir.File("img2.png"));
  // img2 without H1to2p.
  EXPECT_THROW(MeasureRealSequence(dir.path(), PipelineKind::kPtam, PipelineOptions{}), InputError);
  std::ofstream(dir.File("H1to2p")) << "1 0 0\n0 1 0\n";  // 6 numbers
  EXPECT_THROW(MeasureRealSequence(dir.path(), PipelineKind::kPtam, PipelineOptions{}), InputError);
  std::ofstream(dir.File("H1to2p")) << "1 0 0\n0 1 0\n0 0 1\n";
  const auto records = MeasureRealSequence(dir.path(), PipelineKind::kPtam, PipelineOptions{});
  ASSERT_EQ(records.size(), 4u);
  EXPECT_EQ(records[0].protocol, "real");
  EXPECT_NEAR(records[0].mean_s, 1.0, 1e-12);  // identity H
}

TEST(MeasureRealSequence, OxfordGrafDegradesWithViewpoint) {
  AMLOC_REQUIRE_DATASET(graf, "oxford-affine/graf");
  const auto records = MeasureRealSequence(graf, PipelineKind::kPtam, PipelineOptions{});
  ASSERT_EQ(records.size(), 5u * 4u);
  // Level 0: img2 (20 deg) vs img6 (60 deg).
  const auto& first = records[0];
  const auto& last = records[16];
  ASSERT_EQ(first.nominal, 2);
  ASSERT_EQ(last.nominal, 6);
  EXPECT_EQ(first.mean_alpha_deg, 20);
  EXPECT_EQ(last.mean_alpha_deg, 60);
  EXPECT_GT(first.recognisable, 50);
  EXPECT_GT(first.Ratio(), last.Ratio() + 0.1);
}

TEST(MeasureRealSequence, OxfordBoatScaleFromTheHomography) {
  AMLOC_REQUIRE_DATASET(boat, "oxford-affine/boat");
  const auto records = MeasureRealSequence(boat, PipelineKind::kOrb, PipelineOptions{});
  ASSERT_EQ(records.size(), 5u * 4u);
  // H1toNp of boat shrinks the scene more and more (img1 is the most zoomed
  // in): magnification sqrt|det J| < 1, so s = 1 / magnification > 1 and
  // increasing (H1to6p: |det| ~ 0.13 near the centre, s ~ 2.8).
  double previous = 1.0;
  for (int n = 0; n < 5; ++n) {
    const auto& r = records[n * 4];
    ASSERT_GT(r.recognisable, 0);
    EXPECT_GT(r.mean_s, previous);
    previous = r.mean_s;
  }
  EXPECT_GT(previous, 2.0);
}

}  // namespace
}  // namespace amloc::recognition
