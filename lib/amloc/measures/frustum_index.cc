#include "amloc/measures/frustum_index.h"

#include <algorithm>
#include <cmath>

#include "amloc/core/check.h"
#include "amloc/core/error.h"

namespace amloc::internal {

void FrustumIndex::Build(const std::vector<Eigen::Vector3d>& points, int leaf_size) {
  THROW_CHECK_GE(leaf_size, 1);
  nodes_.clear();
  order_.resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) order_[i] = static_cast<uint32_t>(i);
  if (points.empty()) return;
  nodes_.reserve(2 * (points.size() / leaf_size + 1));
  // Explicit stack of node indices to split.
  nodes_.push_back(Node{});
  nodes_[0].begin = 0;
  nodes_[0].end = static_cast<uint32_t>(points.size());
  std::vector<int32_t> stack = {0};
  while (!stack.empty()) {
    const int32_t ni = stack.back();
    stack.pop_back();
    const uint32_t begin = nodes_[ni].begin, end = nodes_[ni].end;
    Eigen::Vector3d lo = points[order_[begin]], hi = lo;
    for (uint32_t k = begin + 1; k < end; ++k) {
      lo = lo.cwiseMin(points[order_[k]]);
      hi = hi.cwiseMax(points[order_[k]]);
    }
    nodes_[ni].centre = 0.5 * (lo + hi);
    nodes_[ni].half = 0.5 * (hi - lo);
    if (end - begin <= static_cast<uint32_t>(leaf_size)) continue;
    int axis;
    (hi - lo).maxCoeff(&axis);
    const uint32_t mid = begin + (end - begin) / 2;
    std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                     [&](uint32_t a, uint32_t b) {
                       const double pa = points[a][axis], pb = points[b][axis];
                       return pa < pb || (pa == pb && a < b);
                     });
    Node left, right;
    left.begin = begin;
    left.end = mid;
    right.begin = mid;
    right.end = end;
    const int32_t li = static_cast<int32_t>(nodes_.size());
    nodes_.push_back(left);
    nodes_.push_back(right);
    nodes_[ni].left = li;
    nodes_[ni].right = li + 1;
    stack.push_back(li + 1);
    stack.push_back(li);
  }
}

void FrustumIndex::Query(const Rigid3d& cam_from_world, const PinholeFrustumCamera& cam,
                         std::vector<std::pair<uint32_t, uint32_t>>* ranges) const {
  if (nodes_.empty()) return;
  const Eigen::Matrix3d R = cam_from_world.rotation.toRotationMatrix();
  const Eigen::Vector3d& t = cam_from_world.translation;
  // Half-spaces n_c . X_cam >= 0 in camera coordinates.
  const Eigen::Vector3d n_cam[4] = {
      {cam.fx, 0.0, cam.cx},
      {-cam.fx, 0.0, cam.width - cam.cx},
      {0.0, cam.fy, cam.cy},
      {0.0, -cam.fy, cam.height - cam.cy},
  };
  // In world coordinates: m . X + o >= 0 with m = R^T n_c, o = n_c . t.
  Eigen::Vector3d m[4], m_abs[4];
  double o[4];
  for (int p = 0; p < 4; ++p) {
    m[p] = R.transpose() * n_cam[p];
    m_abs[p] = m[p].cwiseAbs();
    o[p] = n_cam[p].dot(t);
  }
  struct Item {
    int32_t node;
    bool inside;
  };
  Item stack[128];
  int top = 0;
  stack[top++] = {0, false};
  auto emit = [&](uint32_t b, uint32_t e) {
    if (!ranges->empty() && ranges->back().second == b) {
      ranges->back().second = e;
    } else {
      ranges->emplace_back(b, e);
    }
  };
  while (top > 0) {
    const Item it = stack[--top];
    const Node& node = nodes_[it.node];
    bool inside = it.inside;
    if (!inside) {
      bool outside = false;
      bool all_in = true;
      for (int p = 0; p < 4; ++p) {
        const double c = m[p].dot(node.centre) + o[p];
        const double r = m_abs[p].dot(node.half);
        const double margin =
            1e-9 * (m_abs[p].dot(node.centre.cwiseAbs() + node.half) + std::abs(o[p]));
        if (c + r < -margin) {
          outside = true;
          break;
        }
        if (c - r < margin) all_in = false;
      }
      if (outside) continue;
      inside = all_in;
    }
    if (inside || node.left < 0) {
      emit(node.begin, node.end);
      continue;
    }
    THROW_CHECK_LT(top + 2, 128);
    // Right first so the left range is emitted first (ascending order).
    stack[top++] = {node.right, false};
    stack[top++] = {node.left, false};
  }
}

const Camera& SelectQueryCamera(const Map& map, camera_t camera_id,
                                const std::string& options_name) {
  if (map.cameras().empty()) throw InputError("map", "", "cameras", "the map has no cameras");
  const camera_t id = camera_id == kInvalidCameraId ? map.cameras().begin()->first : camera_id;
  if (!map.HasCamera(id)) {
    throw InputError(options_name, "", "camera_id",
                     "camera " + std::to_string(id) + " does not exist in the map");
  }
  return map.camera(id);
}

}  // namespace amloc::internal
