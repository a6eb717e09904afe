// Shared test helpers: dataset lookup, temporary directories, CLI runs,
// Eigen matchers.
#pragma once

#include <optional>
#include <string>

#include <Eigen/Core>
#include <gtest/gtest.h>

namespace amloc::testing {

// The shared real-data folder: $AMLOC_DATASETS, else ../shared/datasets
// beside the repository. nullopt if absent.
std::optional<std::string> DatasetsDir();
// Path of `relative` inside the datasets folder, or nullopt if missing.
std::optional<std::string> DatasetPath(const std::string& relative);

// A fresh empty directory under the system temp dir, removed by the
// destructor.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::string& path() const { return path_; }
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

struct CommandResult {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};
// Runs the amloc binary with `args` (a shell-quoted string), capturing output.
CommandResult RunAmloc(const std::string& args);

std::string ReadFile(const std::string& path);

}  // namespace amloc::testing

// Skips the current test with a visible message if the dataset is absent.
#define AMLOC_REQUIRE_DATASET(var, relative)                                    \
  const auto var##_opt = ::amloc::testing::DatasetPath(relative);               \
  if (!var##_opt) {                                                             \
    GTEST_SKIP() << "dataset '" << relative                                    \
                 << "' not found (set AMLOC_DATASETS or place ../shared/datasets)"; \
  }                                                                             \
  const std::string var = *var##_opt

#define EXPECT_MATRIX_NEAR(a, b, tol)                                     \
  do {                                                                    \
    const auto amloc_ma_ = (a).eval();                                    \
    const auto amloc_mb_ = (b).eval();                                    \
    ASSERT_EQ(amloc_ma_.rows(), amloc_mb_.rows());                        \
    ASSERT_EQ(amloc_ma_.cols(), amloc_mb_.cols());                        \
    EXPECT_LE((amloc_ma_ - amloc_mb_).cwiseAbs().maxCoeff(), (tol))       \
        << "expected\n" << amloc_mb_ << "\ngot\n" << amloc_ma_;           \
  } while (0)
