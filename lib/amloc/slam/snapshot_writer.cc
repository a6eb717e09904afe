#include "amloc/slam/snapshot_writer.h"

#include <exception>

#include "amloc/core/logging.h"
#include "amloc/map/map_io.h"

namespace amloc::slam {

SnapshotWriter::SnapshotWriter() : thread_([this] { Loop(); }) {}

SnapshotWriter::~SnapshotWriter() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void SnapshotWriter::Submit(std::string path, Map map) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    queue_.emplace_back(std::move(path), std::move(map));
  }
  cv_.notify_all();
}

void SnapshotWriter::Flush() {
  std::unique_lock<std::mutex> lock(mutex_);
  idle_cv_.wait(lock, [this] { return queue_.empty() && !busy_; });
}

std::vector<std::string> SnapshotWriter::written() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return written_;
}

std::vector<std::string> SnapshotWriter::failures() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return failures_;
}

void SnapshotWriter::Loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    cv_.wait(lock, [this] { return stop_ || !queue_.empty(); });
    if (queue_.empty()) {
      if (stop_) return;
      continue;
    }
    auto job = std::move(queue_.front());
    queue_.pop_front();
    busy_ = true;
    lock.unlock();
    std::string failure;
    try {
      WriteNativeMap(job.second, job.first);
    } catch (const std::exception& e) {
      failure = job.first + ": " + e.what();
      LOG(WARNING) << "snapshot not written: " << failure;
    }
    lock.lock();
    busy_ = false;
    if (failure.empty()) {
      written_.push_back(job.first);
    } else {
      failures_.push_back(failure);
    }
    idle_cv_.notify_all();
  }
}

}  // namespace amloc::slam
