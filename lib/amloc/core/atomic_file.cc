#include "amloc/core/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <system_error>

#include "amloc/core/error.h"

namespace amloc {
namespace {

std::string TempName(const std::string& path) {
  static std::atomic<int> counter{0};
  return path + ".tmp." + std::to_string(getpid()) + "." + std::to_string(counter++);
}

}  // namespace

AtomicFileWriter::AtomicFileWriter(const std::string& path)
    : path_(path), temp_path_(TempName(path)) {
  stream_.open(temp_path_, std::ios::binary | std::ios::trunc);
  if (!stream_) {
    throw InputError(path_, "", "", "cannot create file for writing");
  }
}

AtomicFileWriter::~AtomicFileWriter() {
  if (!committed_) {
    stream_.close();
    std::remove(temp_path_.c_str());
  }
}

void AtomicFileWriter::Commit() {
  stream_.flush();
  const bool ok = static_cast<bool>(stream_);
  stream_.close();
  if (!ok || stream_.fail()) {
    std::remove(temp_path_.c_str());
    committed_ = true;
    throw InputError(path_, "", "", "write failed");
  }
  if (std::rename(temp_path_.c_str(), path_.c_str()) != 0) {
    std::remove(temp_path_.c_str());
    committed_ = true;
    throw InputError(path_, "", "", "cannot rename temporary file into place");
  }
  committed_ = true;
}

void WriteFileAtomically(const std::string& path, const std::string& contents) {
  AtomicFileWriter writer(path);
  writer.stream().write(contents.data(), static_cast<std::streamsize>(contents.size()));
  writer.Commit();
}

AtomicDirWriter::AtomicDirWriter(const std::string& dir)
    : dir_(dir), temp_dir_(dir + ".tmp." + std::to_string(getpid())) {
  std::error_code ec;
  std::filesystem::remove_all(temp_dir_, ec);
  if (!std::filesystem::create_directories(temp_dir_, ec) || ec) {
    throw InputError(dir_, "", "", "cannot create directory: " + ec.message());
  }
}

AtomicDirWriter::~AtomicDirWriter() {
  if (!committed_) {
    std::error_code ec;
    std::filesystem::remove_all(temp_dir_, ec);
  }
}

void AtomicDirWriter::Commit() {
  namespace fs = std::filesystem;
  std::error_code ec;
  committed_ = true;
  if (fs::exists(dir_, ec)) {
    if (!fs::is_directory(dir_, ec)) {
      fs::remove_all(temp_dir_, ec);
      throw InputError(dir_, "", "", "exists and is not a directory");
    }
    fs::remove_all(dir_, ec);
  }
  fs::rename(temp_dir_, dir_, ec);
  if (ec) {
    fs::remove_all(temp_dir_, ec);
    throw InputError(dir_, "", "", "cannot move directory into place");
  }
}

}  // namespace amloc
