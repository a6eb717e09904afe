// Process CPU time for the BA back end's timing (Summary::iteration_cpu_times_s)
// and for the BA benchmark's baseline, which runs plain Ceres.
#pragma once

#include <ctime>
#include <vector>

#include <ceres/iteration_callback.h>

namespace amloc {

// CPU time of the whole process (s, all threads: CLOCK_PROCESS_CPUTIME_ID).
inline double ProcessCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// Appends ProcessCpuSeconds() - start to *times at the end of every Ceres
// iteration.
class CpuTimeCallback : public ceres::IterationCallback {
 public:
  CpuTimeCallback(double start, std::vector<double>* times) : start_(start), times_(times) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
    times_->push_back(ProcessCpuSeconds() - start_);
    return ceres::SOLVER_CONTINUE;
  }

 private:
  double start_;
  std::vector<double>* times_;
};

}  // namespace amloc
