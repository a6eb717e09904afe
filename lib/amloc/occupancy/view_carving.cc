#include "amloc/occupancy/view_carving.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

namespace amloc {

std::string ViewCarvingParams::Check() const {
  std::ostringstream s;
  if (!(max_edge_px > 0.0)) s << "max_edge_px must be > 0; ";
  if (!(max_depth_ratio >= 1.0)) s << "max_depth_ratio must be >= 1; ";
  if (!(margin >= 0.0)) s << "margin must be >= 0; ";
  if (std::isnan(max_range)) s << "max_range must not be NaN; ";
  if (!(buffer_px >= 1)) s << "buffer_px must be >= 1; ";
  if (!(max_depth > 0.0)) s << "max_depth must be > 0; ";
  return s.str();
}

namespace {

uint64_t PixelKey(float x, float y) {
  uint32_t a, b;
  std::memcpy(&a, &x, 4);
  std::memcpy(&b, &y, 4);
  return (uint64_t(a) << 32) | b;
}

// Barycentric inside test (inclusive, with a tolerance for shared edges).
bool InTriangle(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                const Eigen::Vector2d& c) {
  const auto cross = [](const Eigen::Vector2d& u, const Eigen::Vector2d& v) {
    return u.x() * v.y() - u.y() * v.x();
  };
  const double area = cross(b - a, c - a);
  if (std::abs(area) < 1e-12) return false;
  const double s = cross(b - p, c - p) / area;
  const double t = cross(c - p, a - p) / area;
  const double u = 1.0 - s - t;
  constexpr double kEps = 1e-9;
  return s >= -kEps && t >= -kEps && u >= -kEps;
}

}  // namespace

ViewCarvingResult ViewCarvingCells(const Camera& camera, const Rigid3d& cam_from_world,
                                   const std::vector<ViewVertex>& vertices,
                                   const ViewCarvingParams& params, double resolution,
                                   const std::vector<Eigen::Vector3d>* blockers) {
  ViewCarvingResult result;
  if (vertices.size() < 3 || camera.width <= 0 || camera.height <= 0) return result;

  // Camera-frame points. Only observations with finite values near the
  // image take part (a corrupt feature must not reach Subdiv2D, which needs
  // a rectangle holding every vertex).
  std::vector<Eigen::Vector3d> in_cam(vertices.size());
  std::vector<char> usable(vertices.size(), 0);
  const double W = camera.width, H = camera.height;
  double x0 = 0.0, y0 = 0.0, x1 = W, y1 = H;
  for (size_t i = 0; i < vertices.size(); ++i) {
    const Eigen::Vector2d& xy = vertices[i].xy;
    if (!xy.allFinite() || !vertices[i].world.allFinite() || xy.x() < -W || xy.x() > 2 * W ||
        xy.y() < -H || xy.y() > 2 * H)
      continue;
    usable[i] = 1;
    in_cam[i] = cam_from_world * vertices[i].world;
    x0 = std::min(x0, xy.x());
    y0 = std::min(y0, xy.y());
    x1 = std::max(x1, xy.x());
    y1 = std::max(y1, xy.y());
  }
  cv::Subdiv2D subdiv(cv::Rect(int(std::floor(x0)) - 2, int(std::floor(y0)) - 2,
                               int(std::ceil(x1 - x0)) + 5, int(std::ceil(y1 - y0)) + 5));
  std::unordered_map<uint64_t, size_t> index_of;
  for (size_t i = 0; i < vertices.size(); ++i) {
    if (!usable[i]) continue;
    const cv::Point2f p(float(vertices[i].xy.x()), float(vertices[i].xy.y()));
    if (!index_of.emplace(PixelKey(p.x, p.y), i).second) continue;  // same pixel
    subdiv.insert(p);
  }
  std::vector<cv::Vec6f> tris;
  subdiv.getTriangleList(tris);

  struct Kept {
    std::array<size_t, 3> v;
    Eigen::Vector3d normal;  // of the plane through the camera-frame points
    double offset;           // normal . X
    double zmin, zmax;
  };
  std::vector<Kept> kept;
  const double max_edge2 = params.max_edge_px * params.max_edge_px;
  for (const cv::Vec6f& t : tris) {
    std::array<size_t, 3> v;
    bool ok = true;
    for (int k = 0; k < 3 && ok; ++k) {
      const auto it = index_of.find(PixelKey(t[2 * k], t[2 * k + 1]));
      if (it == index_of.end()) ok = false;  // a vertex of Subdiv2D's outer triangle
      else v[k] = it->second;
    }
    if (!ok) continue;
    ++result.triangles;
    if (!vertices[v[0]].is_new && !vertices[v[1]].is_new && !vertices[v[2]].is_new) continue;
    for (int k = 0; k < 3 && ok; ++k) {
      if ((vertices[v[k]].xy - vertices[v[(k + 1) % 3]].xy).squaredNorm() > max_edge2) ok = false;
    }
    if (!ok) continue;
    double zmin = std::numeric_limits<double>::infinity(), zmax = 0.0;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& X = in_cam[v[k]];
      if (!(X.z() > 0.0) || !X.allFinite() || X.z() > params.max_depth) ok = false;
      if (params.max_range > 0.0 && X.norm() > params.max_range) ok = false;
      zmin = std::min(zmin, X.z());
      zmax = std::max(zmax, X.z());
    }
    if (!ok || zmax > params.max_depth_ratio * zmin) continue;
    const Eigen::Vector3d n = (in_cam[v[1]] - in_cam[v[0]]).cross(in_cam[v[2]] - in_cam[v[0]]);
    if (!(n.norm() > 1e-12)) continue;
    kept.push_back({v, n, n.dot(in_cam[v[0]]), zmin, zmax});
  }
  result.triangles_kept = kept.size();
  if (kept.empty()) return result;

  const int B = params.buffer_px;
  const int nu = (camera.width + B - 1) / B, nv = (camera.height + B - 1) / B;
  const int cu = nu + 1, cv_ = nv + 1;
  const auto plane_depth = [&](const Kept& k, const Eigen::Vector2d& px, double* z) {
    const Eigen::Vector2d nc = camera.CamFromImg(px);
    const double nd = k.normal.dot(Eigen::Vector3d(nc.x(), nc.y(), 1.0));
    if (std::abs(nd) < 1e-12) return false;
    *z = k.offset / nd;
    if (!(*z > 0.0) || !std::isfinite(*z)) return false;
    // On the triangle's plane z lies between the vertices' depths; a
    // distortion model bends rays slightly, so clamp.
    *z = std::clamp(*z, k.zmin, k.zmax);
    return true;
  };

  // Occlusion check: the kept triangles per block they overlap (bounding
  // boxes), then each blocker against the triangles of its block.
  if (blockers != nullptr && !blockers->empty()) {
    std::vector<std::vector<uint32_t>> in_block(size_t(nu) * nv);
    for (size_t t = 0; t < kept.size(); ++t) {
      const Eigen::Vector2d& a = vertices[kept[t].v[0]].xy;
      const Eigen::Vector2d& b = vertices[kept[t].v[1]].xy;
      const Eigen::Vector2d& c = vertices[kept[t].v[2]].xy;
      const int i0 = std::max(0, int(std::floor(std::min({a.x(), b.x(), c.x()}) / B)));
      const int i1 = std::min(nu - 1, int(std::floor(std::max({a.x(), b.x(), c.x()}) / B)));
      const int j0 = std::max(0, int(std::floor(std::min({a.y(), b.y(), c.y()}) / B)));
      const int j1 = std::min(nv - 1, int(std::floor(std::max({a.y(), b.y(), c.y()}) / B)));
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) in_block[size_t(j) * nu + i].push_back(uint32_t(t));
    }
    std::vector<char> occluded(kept.size(), 0);
    for (const Eigen::Vector3d& X : *blockers) {
      const Eigen::Vector3d Xc = cam_from_world * X;
      if (!(Xc.z() > 1e-6) || !Xc.allFinite()) continue;
      const Eigen::Vector2d px = camera.ImgFromCam(Eigen::Vector2d(Xc.x() / Xc.z(), Xc.y() / Xc.z()));
      if (!(px.x() >= 0.0 && px.y() >= 0.0 && px.x() < camera.width && px.y() < camera.height))
        continue;
      for (const uint32_t t : in_block[size_t(int(px.y()) / B) * nu + int(px.x()) / B]) {
        if (occluded[t] || Xc.z() >= kept[t].zmax - params.margin) continue;
        const Kept& k = kept[t];
        if (!InTriangle(px, vertices[k.v[0]].xy, vertices[k.v[1]].xy, vertices[k.v[2]].xy))
          continue;
        double z;
        if (plane_depth(k, px, &z) && Xc.z() < z - params.margin) occluded[t] = 1;
      }
    }
    std::vector<Kept> open;
    for (size_t t = 0; t < kept.size(); ++t) {
      if (occluded[t]) ++result.triangles_occluded;
      else open.push_back(kept[t]);
    }
    kept.swap(open);
    if (kept.empty()) return result;
  }

  // Free depth at the block corners (u, v) = (i B, j B).
  const double kNone = -std::numeric_limits<double>::infinity();
  std::vector<double> corner(size_t(cu) * cv_, kNone);
  for (const Kept& k : kept) {
    const Eigen::Vector2d& a = vertices[k.v[0]].xy;
    const Eigen::Vector2d& b = vertices[k.v[1]].xy;
    const Eigen::Vector2d& c = vertices[k.v[2]].xy;
    const int i0 = std::max(0, int(std::ceil(std::min({a.x(), b.x(), c.x()}) / B)));
    const int i1 = std::min(cu - 1, int(std::floor(std::max({a.x(), b.x(), c.x()}) / B)));
    const int j0 = std::max(0, int(std::ceil(std::min({a.y(), b.y(), c.y()}) / B)));
    const int j1 = std::min(cv_ - 1, int(std::floor(std::max({a.y(), b.y(), c.y()}) / B)));
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const Eigen::Vector2d p(double(i * B), double(j * B));
        if (!InTriangle(p, a, b, c)) continue;
        double z;
        if (!plane_depth(k, p, &z)) continue;
        double& f = corner[size_t(j) * cu + i];
        f = std::max(f, z - params.margin);
      }
    }
  }
  // Blocks: covered if all four corners are, free depth the least of them.
  std::vector<double> block(size_t(nu) * nv, kNone);
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      const double m = std::min({corner[size_t(j) * cu + i], corner[size_t(j) * cu + i + 1],
                                 corner[size_t(j + 1) * cu + i], corner[size_t(j + 1) * cu + i + 1]});
      if (m > 0.0) block[size_t(j) * nu + i] = m;
    }
  }

  // Cells: within the bounding box of the camera centre and the kept
  // triangles' points (the free space lies in their cones before the planes).
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  Eigen::Vector3d lo = world_from_cam.translation, hi = lo;
  for (const Kept& k : kept) {
    for (size_t v : k.v) {
      lo = lo.cwiseMin(vertices[v].world);
      hi = hi.cwiseMax(vertices[v].world);
    }
  }
  const double factor = 1.0 / resolution;
  Eigen::Vector3i clo, chi;
  for (int a = 0; a < 3; ++a) {
    clo[a] = int(std::floor(lo[a] * factor));
    chi[a] = int(std::floor(hi[a] * factor));
  }
  const Eigen::Vector3i n = chi - clo + Eigen::Vector3i::Ones();  // cells per axis
  const Eigen::Vector3i nc = n + Eigen::Vector3i::Ones();          // corners per axis
  // A guard against a huge box (max_depth raised, fine cells): such a view is
  // skipped (8M corners = 128 MB; 20 m deep views at 0.1 m need at most 6M).
  if (int64_t(nc.x()) * nc.y() * nc.z() > int64_t(8'000'000)) return result;
  struct Corner {
    float u, v, z;
    bool ok;
  };
  std::vector<Corner> corners(size_t(nc.x()) * nc.y() * nc.z());
  const Eigen::Matrix3d R = cam_from_world.rotation.toRotationMatrix();
  const Eigen::Vector3d& tr = cam_from_world.translation;
  for (int i = 0; i < nc.x(); ++i) {
    for (int j = 0; j < nc.y(); ++j) {
      for (int k = 0; k < nc.z(); ++k) {
        const Eigen::Vector3d X((clo.x() + i) * resolution, (clo.y() + j) * resolution,
                                (clo.z() + k) * resolution);
        const Eigen::Vector3d Xc = R * X + tr;
        Corner& c = corners[(size_t(i) * nc.y() + j) * nc.z() + k];
        c.ok = Xc.z() > 1e-6;
        if (!c.ok) continue;
        const Eigen::Vector2d px = camera.ImgFromCam(Eigen::Vector2d(Xc.x() / Xc.z(), Xc.y() / Xc.z()));
        c.u = float(px.x());
        c.v = float(px.y());
        c.z = float(Xc.z());
        c.ok = px.allFinite();
      }
    }
  }
  for (int i = 0; i < n.x(); ++i) {
    for (int j = 0; j < n.y(); ++j) {
      for (int k = 0; k < n.z(); ++k) {
        double umin = 1e300, umax = -1e300, vmin = 1e300, vmax = -1e300, zmax = 0.0;
        bool ok = true;
        for (int c = 0; c < 8; ++c) {
          const Corner& q =
              corners[(size_t(i + (c >> 2)) * nc.y() + j + ((c >> 1) & 1)) * nc.z() + k + (c & 1)];
          if (!q.ok) {
            ok = false;
            break;
          }
          umin = std::min(umin, double(q.u));
          umax = std::max(umax, double(q.u));
          vmin = std::min(vmin, double(q.v));
          vmax = std::max(vmax, double(q.v));
          zmax = std::max(zmax, double(q.z));
        }
        if (!ok || umin < 0.0 || vmin < 0.0) continue;
        const int bi0 = int(umin / B), bi1 = int(umax / B);
        const int bj0 = int(vmin / B), bj1 = int(vmax / B);
        if (bi1 >= nu || bj1 >= nv) continue;
        // Float rounding of the corners: ask for a sliver more depth.
        const double need = zmax * (1.0 + 1e-6);
        for (int bj = bj0; bj <= bj1 && ok; ++bj)
          for (int bi = bi0; bi <= bi1 && ok; ++bi)
            if (!(block[size_t(bj) * nu + bi] >= need)) ok = false;
        if (ok) result.cells.emplace_back(clo.x() + i, clo.y() + j, clo.z() + k);
      }
    }
  }
  return result;
}

}  // namespace amloc
