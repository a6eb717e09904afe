#include "common/test_util.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace amloc::testing {

std::optional<std::string> DatasetsDir() {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("AMLOC_DATASETS")) {
    if (fs::is_directory(env)) return std::string(env);
    return std::nullopt;
  }
  const fs::path p = fs::path(AMLOC_SOURCE_DIR) / ".." / "shared" / "datasets";
  if (fs::is_directory(p)) return fs::canonical(p).string();
  return std::nullopt;
}

std::optional<std::string> DatasetPath(const std::string& relative) {
  const auto dir = DatasetsDir();
  if (!dir) return std::nullopt;
  const std::string p = *dir + "/" + relative;
  if (!std::filesystem::exists(p)) return std::nullopt;
  return p;
}

TempDir::TempDir() {
  std::string tmpl = (std::filesystem::temp_directory_path() / "amloc-test-XXXXXX").string();
  if (mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
  path_ = tmpl;
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

CommandResult RunAmloc(const std::string& args) {
  TempDir tmp;
  const std::string out = tmp.File("out"), err = tmp.File("err");
  const std::string cmd = std::string("AMLOC_NO_PROGRESS=1 '") + AMLOC_BINARY + "' " + args +
                          " </dev/null >'" + out + "' 2>'" + err + "'";
  const int status = std::system(cmd.c_str());
  CommandResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = ReadFile(out);
  r.err = ReadFile(err);
  return r;
}

}  // namespace amloc::testing
