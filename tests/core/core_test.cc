#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include <gtest/gtest.h>

#include "amloc/core/atomic_file.h"
#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/parse.h"
#include "amloc/core/rng.h"
#include "common/test_util.h"

namespace amloc {
namespace {

TEST(InputError, FormatsSourceRecordFieldMessage) {
  const InputError e("maps/a.amap", "line 12", "qw", "zero quaternion");
  EXPECT_STREQ(e.what(), "maps/a.amap: line 12: field 'qw': zero quaternion");
  EXPECT_EQ(e.source(), "maps/a.amap");
  EXPECT_EQ(e.record(), "line 12");
  EXPECT_EQ(e.field(), "qw");
  EXPECT_EQ(InputError("", "", "", "bare").what(), std::string("bare"));
  EXPECT_EQ(std::string(e.WithSource("b.txt").what()), "b.txt: line 12: field 'qw': zero quaternion");
}

TEST(ThrowCheck, ThrowsInternalErrorWithValues) {
  EXPECT_NO_THROW(THROW_CHECK_EQ(2, 2));
  try {
    THROW_CHECK_LT(5, 3);
    FAIL() << "no throw";
  } catch (const InternalError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("5 < 3"), std::string::npos) << what;
    EXPECT_NE(what.find("(5 vs. 3)"), std::string::npos) << what;
  }
  EXPECT_THROW(THROW_CHECK(false), InternalError);
  EXPECT_THROW(THROW_CHECK_MSG(1 == 2, "why"), InternalError);
}

TEST(Parse, DoublesStrict) {
  const ParseContext ctx{"f.txt", "line 3"};
  EXPECT_DOUBLE_EQ(ParseDouble("1.25", ctx, "x"), 1.25);
  EXPECT_DOUBLE_EQ(ParseDouble("  -2e3 ", ctx, "x"), -2000.0);
  EXPECT_THROW(ParseDouble("1.25x", ctx, "x"), InputError);
  EXPECT_THROW(ParseDouble("", ctx, "x"), InputError);
  EXPECT_THROW(ParseDouble("nan", ctx, "x"), InputError);
  EXPECT_THROW(ParseDouble("inf", ctx, "x"), InputError);
  EXPECT_THROW(ParseDouble("1e400", ctx, "x"), InputError);
  // Subnormal underflow is still a finite number.
  EXPECT_NO_THROW(ParseDouble("1e-310", ctx, "x"));
  try {
    ParseDouble("abc", ctx, "tx");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "f.txt: line 3: field 'tx': expected a number, got 'abc'");
  }
}

TEST(Parse, IntegersStrict) {
  const ParseContext ctx{"f", "r"};
  EXPECT_EQ(ParseInt("-17", ctx, "id"), -17);
  EXPECT_EQ(ParseUint("42", ctx, "id"), 42u);
  EXPECT_THROW(ParseInt("1.5", ctx, "id"), InputError);
  EXPECT_THROW(ParseUint("-1", ctx, "id"), InputError);
  EXPECT_THROW(ParseInt("99999999999999999999", ctx, "id"), InputError);
}

TEST(Parse, Splitting) {
  const auto w = SplitWhitespace("  a\tbb  c \r");
  ASSERT_EQ(w.size(), 3u);
  EXPECT_EQ(w[0], "a");
  EXPECT_EQ(w[1], "bb");
  EXPECT_EQ(w[2], "c");
  const auto d = SplitDelimited("1, 2,,3 ", ',');
  ASSERT_EQ(d.size(), 4u);
  EXPECT_EQ(d[1], "2");
  EXPECT_EQ(d[2], "");
  EXPECT_EQ(d[3], "3");
}

TEST(Rng, SameSeedSameSequence) {
  Rng a(7), b(7), c(8);
  bool any_diff = false;
  for (int i = 0; i < 100; ++i) {
    const double x = a.Uniform();
    EXPECT_EQ(x, b.Uniform());
    any_diff |= x != c.Uniform();
    EXPECT_GE(x, 0.0);
    EXPECT_LT(x, 1.0);
  }
  EXPECT_TRUE(any_diff);
}

TEST(AtomicFileWriter, CommitPublishesAbortLeavesNothing) {
  testing::TempDir dir;
  const std::string path = dir.File("out.txt");
  {
    AtomicFileWriter w(path);
    w.stream() << "hello";
    EXPECT_FALSE(std::filesystem::exists(path));
    EXPECT_TRUE(std::filesystem::exists(w.temp_path()));
    w.Commit();
  }
  EXPECT_EQ(testing::ReadFile(path), "hello");
  std::string temp;
  {
    AtomicFileWriter w(path);
    temp = w.temp_path();
    w.stream() << "partial";
    // destroyed without Commit: as if an exception unwound the writer.
  }
  EXPECT_EQ(testing::ReadFile(path), "hello");
  EXPECT_FALSE(std::filesystem::exists(temp));
  size_t n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    (void)e;
    ++n;
  }
  EXPECT_EQ(n, 1u);
}

TEST(AtomicFileWriter, UncreatableFileIsInputError) {
  EXPECT_THROW(AtomicFileWriter("/nonexistent-dir-amloc/x.txt"), InputError);
}

TEST(AtomicDirWriter, ReplacesDirectoryOnCommitOnly) {
  testing::TempDir dir;
  const std::string target = dir.File("model");
  std::filesystem::create_directory(target);
  std::ofstream(target + "/old.txt") << "old";
  {
    AtomicDirWriter w(target);
    std::ofstream(w.temp_dir() + "/new.txt") << "new";
    // no commit
  }
  EXPECT_TRUE(std::filesystem::exists(target + "/old.txt"));
  {
    AtomicDirWriter w(target);
    std::ofstream(w.temp_dir() + "/new.txt") << "new";
    w.Commit();
  }
  EXPECT_FALSE(std::filesystem::exists(target + "/old.txt"));
  EXPECT_EQ(testing::ReadFile(target + "/new.txt"), "new");
}

}  // namespace
}  // namespace amloc
