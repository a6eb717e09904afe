#include "amloc/measures/recognition_model.h"

#include <cmath>
#include <fstream>

#include <gtest/gtest.h>

#include "amloc/core/error.h"
#include "common/test_util.h"

namespace amloc {
namespace {

TEST(RecognitionModel, DefaultsAreThePapers) {
  const RecognitionModel m;
  EXPECT_EQ(m.angle_model, RecognitionModel::AngleModel::kCos);
  const std::array<double, 4> expected = {0.1, 0.2, 1.5, 2.5};
  EXPECT_EQ(m.Breakpoints(0), expected);
  // S_l = S_0 * 2^l.
  const std::array<double, 4> level2 = {0.4, 0.8, 6.0, 10.0};
  EXPECT_EQ(m.Breakpoints(2), level2);
}

TEST(RecognitionModel, ScaleBreakpointsEq6) {
  const RecognitionModel m;
  // Level 0, S = [0.1, 0.2, 1.5, 2.5].
  EXPECT_EQ(m.PScale(0.0, 0), 0.0);
  EXPECT_EQ(m.PScale(0.1, 0), 0.0);
  EXPECT_NEAR(m.PScale(0.15, 0), 0.5, 1e-15);  // (0.15 - 0.1) / 0.1
  EXPECT_NEAR(m.PScale(0.125, 0), 0.25, 1e-15);
  EXPECT_EQ(m.PScale(0.2, 0), 1.0);
  EXPECT_EQ(m.PScale(1.0, 0), 1.0);
  EXPECT_EQ(m.PScale(1.5, 0), 1.0);
  EXPECT_NEAR(m.PScale(2.0, 0), 0.5, 1e-15);  // (2.5 - 2) / 1
  EXPECT_NEAR(m.PScale(2.25, 0), 0.25, 1e-15);
  EXPECT_EQ(m.PScale(2.5, 0), 0.0);
  EXPECT_EQ(m.PScale(7.0, 0), 0.0);
  // Level 1, S = [0.2, 0.4, 3, 5].
  EXPECT_EQ(m.PScale(0.15, 1), 0.0);
  EXPECT_NEAR(m.PScale(0.3, 1), 0.5, 1e-15);
  EXPECT_EQ(m.PScale(2.25, 1), 1.0);
  EXPECT_NEAR(m.PScale(4.5, 1), 0.25, 1e-15);
  // Level 3, S = [0.8, 1.6, 12, 20].
  EXPECT_NEAR(m.PScale(1.0, 3), 0.25, 1e-15);
  EXPECT_NEAR(m.PScale(18.0, 3), 0.25, 1e-15);
}

TEST(RecognitionModel, AngleModels) {
  RecognitionModel m;
  EXPECT_NEAR(m.PAlpha(M_PI / 3), 0.5, 1e-15);
  EXPECT_EQ(m.PAlpha(0.0), 1.0);
  EXPECT_EQ(m.PAlpha(2.0), 0.0);  // > pi/2
  EXPECT_EQ(m.PAlphaFromCos(-0.1), 0.0);
  m.angle_model = RecognitionModel::AngleModel::kCosPower;
  m.angle_exponent = 2.0;
  EXPECT_NEAR(m.PAlpha(M_PI / 3), 0.25, 1e-15);
  EXPECT_NEAR(m.PAlphaFromCos(0.5), 0.25, 1e-15);
}

TEST(RecognitionModel, ExplicitLevelsOverride) {
  RecognitionModel m;
  m.levels = {{0.1, 0.3, 1.0, 2.0}};
  EXPECT_NEAR(m.PScale(0.2, 0), 0.5, 1e-15);
  EXPECT_NEAR(m.PScale(1.5, 0), 0.5, 1e-15);
  // Level 1 falls back to s0 * 2.
  EXPECT_NEAR(m.PScale(0.3, 1), 0.5, 1e-15);
}

TEST(RecognitionModel, ParsesTheFileFormat) {
  const std::string text = R"({"format": "amloc-recognition-model", "version": 1,
    "angle_model": "cos_power", "angle_exponent": 1.5,
    "s0": [0.2, 0.3, 1.2, 2.0], "levels": [[0.2, 0.3, 1.2, 2.0], [0.5, 0.7, 2.0, 3.0]],
    "source": "fit on run 3", "fit": {"rmse": 0.1, "samples": [1, 2]}})";
  const RecognitionModel m = RecognitionModel::FromJsonString(text, "model.json");
  EXPECT_EQ(m.angle_model, RecognitionModel::AngleModel::kCosPower);
  EXPECT_EQ(m.angle_exponent, 1.5);
  EXPECT_EQ(m.s0[3], 2.0);
  ASSERT_EQ(m.levels.size(), 2u);
  EXPECT_EQ(m.levels[1][0], 0.5);
  EXPECT_EQ(m.source, "fit on run 3");
  EXPECT_NEAR(m.PScale(0.6, 1), 0.5, 1e-15);
  // Level 2 uses s0 * 4 = [0.8, 1.2, 4.8, 8].
  EXPECT_NEAR(m.PScale(1.0, 2), 0.5, 1e-15);

  // Round trip.
  const RecognitionModel back = RecognitionModel::FromJsonString(m.ToJson(), "roundtrip");
  EXPECT_EQ(back.angle_model, m.angle_model);
  EXPECT_EQ(back.angle_exponent, m.angle_exponent);
  EXPECT_EQ(back.s0, m.s0);
  EXPECT_EQ(back.levels, m.levels);
  EXPECT_EQ(back.source, m.source);
}

TEST(RecognitionModel, MinimalFileTakesDefaults) {
  const RecognitionModel m = RecognitionModel::FromJsonString(
      R"({"format": "amloc-recognition-model", "version": 1})", "m");
  EXPECT_EQ(m.angle_model, RecognitionModel::AngleModel::kCos);
  EXPECT_EQ(m.s0, (std::array<double, 4>{0.1, 0.2, 1.5, 2.5}));
  EXPECT_TRUE(m.levels.empty());
}

void ExpectFieldError(const std::string& text, const std::string& field) {
  try {
    RecognitionModel::FromJsonString(text, "bad.json");
    ADD_FAILURE() << "no error for " << text;
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), field) << e.what();
    EXPECT_EQ(e.source(), "bad.json");
  }
}

TEST(RecognitionModel, RejectsBadFiles) {
  const std::string head = R"({"format": "amloc-recognition-model", "version": 1, )";
  ExpectFieldError(head + R"("angle_modle": "cos"})", "angle_modle");
  ExpectFieldError(R"({"version": 1})", "format");
  ExpectFieldError(R"({"format": "other", "version": 1})", "format");
  ExpectFieldError(R"({"format": "amloc-recognition-model", "version": 2})", "version");
  ExpectFieldError(head + R"("angle_model": "gauss"})", "angle_model");
  ExpectFieldError(head + R"("angle_model": 3})", "angle_model");
  ExpectFieldError(head + R"("angle_exponent": -1})", "angle_exponent");
  ExpectFieldError(head + R"("angle_exponent": "2"})", "angle_exponent");
  ExpectFieldError(head + R"("s0": [0.1, 0.2, 1.5]})", "s0");
  ExpectFieldError(head + R"("s0": [0.1, 0.3, 0.2, 2.5]})", "s0");
  ExpectFieldError(head + R"("s0": [0.0, 0.3, 1.2, 2.5]})", "s0");
  ExpectFieldError(head + R"("s0": [0.1, "a", 1.2, 2.5]})", "s0");
  ExpectFieldError(head + R"("levels": [[0.1, 0.2, 1.5, 2.5], [1, 2, 3]]})", "levels[1]");
  ExpectFieldError(head + R"("levels": 4})", "levels");
  ExpectFieldError(head + R"("source": 4})", "source");
  EXPECT_THROW(RecognitionModel::FromJsonString("{not json", "x"), InputError);
  EXPECT_THROW(RecognitionModel::FromJsonFile("/nonexistent/model.json"), InputError);
}

TEST(RecognitionModel, ReadsAFile) {
  testing::TempDir dir;
  const std::string path = dir.File("m.json");
  {
    std::ofstream out(path);
    out << R"({"format": "amloc-recognition-model", "version": 1, "s0": [0.2, 0.4, 1.0, 3.0]})";
  }
  const RecognitionModel m = RecognitionModel::FromJsonFile(path);
  EXPECT_NEAR(m.PScale(2.0, 0), 0.5, 1e-15);
}

}  // namespace
}  // namespace amloc
