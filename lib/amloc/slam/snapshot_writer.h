// Background writer of native map snapshots: Submit() hands over a copy of
// the map and returns at once; a worker thread writes it atomically
// (WriteNativeMap: temp file + rename), so a crash or an early end never
// leaves a half-written snapshot, and every snapshot written so far stays
// valid. Snapshots are written in submission order.
#pragma once

#include <condition_variable>
#include <deque>
#include <mutex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "amloc/map/map.h"

namespace amloc::slam {

class SnapshotWriter {
 public:
  SnapshotWriter();
  // Waits for the queue to drain.
  ~SnapshotWriter();
  SnapshotWriter(const SnapshotWriter&) = delete;
  SnapshotWriter& operator=(const SnapshotWriter&) = delete;

  void Submit(std::string path, Map map);
  // Blocks until every submitted snapshot is written.
  void Flush();
  // Paths written so far, and failures ("path: message").
  std::vector<std::string> written() const;
  std::vector<std::string> failures() const;

 private:
  void Loop();
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::condition_variable idle_cv_;
  std::deque<std::pair<std::string, Map>> queue_;
  std::vector<std::string> written_, failures_;
  bool busy_ = false;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace amloc::slam
