// Atomic file output: write to "<path>.tmp.<pid>.<n>" next to the target,
// then rename over the target on Commit(). If the writer is destroyed without
// Commit() (an exception, a crash), the temporary is removed and the target is
// untouched: a crash never leaves half a file behind.
#pragma once

#include <fstream>
#include <string>

namespace amloc {

class AtomicFileWriter {
 public:
  // Opens the temporary file (binary mode). Throws InputError naming `path`
  // when it can't be created.
  explicit AtomicFileWriter(const std::string& path);
  ~AtomicFileWriter();
  AtomicFileWriter(const AtomicFileWriter&) = delete;
  AtomicFileWriter& operator=(const AtomicFileWriter&) = delete;

  std::ofstream& stream() { return stream_; }
  // Flushes, closes and renames. Throws InputError on any I/O failure.
  void Commit();
  const std::string& path() const { return path_; }
  const std::string& temp_path() const { return temp_path_; }

 private:
  std::string path_;
  std::string temp_path_;
  std::ofstream stream_;
  bool committed_ = false;
};

// Writes a whole string atomically.
void WriteFileAtomically(const std::string& path, const std::string& contents);

// Atomic directory output: builds "<dir>.tmp.<pid>" and renames it over `dir`
// (replacing an existing directory) on Commit().
class AtomicDirWriter {
 public:
  explicit AtomicDirWriter(const std::string& dir);
  ~AtomicDirWriter();
  AtomicDirWriter(const AtomicDirWriter&) = delete;
  AtomicDirWriter& operator=(const AtomicDirWriter&) = delete;
  // The temporary directory to write into.
  const std::string& temp_dir() const { return temp_dir_; }
  void Commit();

 private:
  std::string dir_;
  std::string temp_dir_;
  bool committed_ = false;
};

}  // namespace amloc
