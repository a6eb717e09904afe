// `amloc recognition measure|fit|render` end to end.
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/test_util.h"

namespace amloc::testing {
namespace {

TEST(RecognitionCli, MeasureThenFitWritesAModelTheSchemaDescribes) {
  TempDir dir;
  const std::string csv = dir.File("m.csv");
  const auto m = RunAmloc("recognition measure --pipelines ptam --arc-step 40 --arc-max 80 "
                          "--steps-per-octave 1 --closer-min 0.125 --json -o " + csv);
  ASSERT_EQ(m.exit_code, 0) << m.err;
  const auto summary = nlohmann::json::parse(m.out);
  // Arc -80..80 step 40 (5 views), closer 1..0.125 (4), away 1..4 (3): 12 views x 4 levels.
  EXPECT_EQ(summary["records"], 48);
  const std::string text = ReadFile(csv);
  EXPECT_EQ(text.rfind("pipeline,protocol,texture,seed,view,level,", 0), 0u);

  const std::string model = dir.File("model.json");
  const auto f = RunAmloc("recognition fit " + csv + " --min-recognisable 1 --json -o " + model);
  ASSERT_EQ(f.exit_code, 0) << f.err;
  const auto report = nlohmann::json::parse(f.out);
  EXPECT_EQ(report["pipeline"], "ptam");
  const auto j = nlohmann::json::parse(ReadFile(model));
  EXPECT_EQ(j["format"], "amloc-recognition-model");
  EXPECT_EQ(j["version"], 1);
  ASSERT_EQ(j["s0"].size(), 4u);
  for (int k = 1; k < 4; ++k) EXPECT_GT(j["s0"][k].get<double>(), j["s0"][k - 1].get<double>());
  EXPECT_TRUE(j["angle_model"] == "cos" || j["angle_model"] == "cos_power");
  EXPECT_TRUE(j.contains("fit"));
}

TEST(RecognitionCli, RenderWritesAPng) {
  TempDir dir;
  const auto r = RunAmloc("recognition render --angle 45 -o " + dir.File("v.png"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string png = ReadFile(dir.File("v.png"));
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
}

TEST(RecognitionCli, BadInputIsOneLineAndExitTwo) {
  TempDir dir;
  std::ofstream(dir.File("not_an_image.png")) << "hello";
  auto r = RunAmloc("recognition measure --texture " + dir.File("not_an_image.png") + " -o " +
                    dir.File("m.csv"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("cannot decode image"), std::string::npos) << r.err;

  std::ofstream(dir.File("bad.csv")) << "a,b\n1,2\n";
  r = RunAmloc("recognition fit " + dir.File("bad.csv") + " -o " + dir.File("model.json"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("header"), std::string::npos) << r.err;

  r = RunAmloc("recognition measure --pipelines ptam,surf -o " + dir.File("m.csv"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("surf"), std::string::npos) << r.err;

  // Reference view 1 cm from the target: it never enters the view properly.
  r = RunAmloc("recognition measure --pipelines ptam --distance 0.01 -o " + dir.File("m.csv"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("never enters"), std::string::npos) << r.err;

  std::ofstream(dir.File("H1to2p")) << "1 0 0 0 1\n";
  std::ofstream(dir.File("img1.png")) << "x";
  r = RunAmloc("recognition measure --real " + dir.path() + " -o " + dir.File("m.csv"));
  EXPECT_EQ(r.exit_code, 2);
}

}  // namespace
}  // namespace amloc::testing
