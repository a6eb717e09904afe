// Test helpers shared by the flight-loop tests: reading a flight's outputs.
#pragma once

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace amloc::testing {

// Id -> (estimated, true) keyframe centres from a flight's keyframes.csv
// (id,x,y,z,true_x,true_y,true_z; empty true fields read as NaN).
inline std::map<int, std::pair<Eigen::Vector3d, Eigen::Vector3d>> ReadKeyframesCsv(
    const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::map<int, std::pair<Eigen::Vector3d, Eigen::Vector3d>> out;
  while (std::getline(in, line)) {
    std::stringstream s(line);
    std::string f;
    std::vector<double> v;
    while (std::getline(s, f, ',')) v.push_back(f.empty() ? std::nan("") : std::stod(f));
    if (v.size() < 7) continue;
    out[static_cast<int>(v[0])] = {Eigen::Vector3d(v[1], v[2], v[3]),
                                   Eigen::Vector3d(v[4], v[5], v[6])};
  }
  return out;
}

}  // namespace amloc::testing
