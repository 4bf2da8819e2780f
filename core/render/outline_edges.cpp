#include "core/render/outline_edges.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace toonstage::render {

OutlineEdges::OutlineEdges(const Eigen::MatrixXi& F) : F_(F) {
  // (min vertex, max vertex, face) per half-edge, sorted so that the faces of an edge are
  // neighbours.
  struct HalfEdge {
    int a, b, f;
  };
  std::vector<HalfEdge> half;
  half.reserve(static_cast<std::size_t>(F.rows()) * 3);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int u = F(f, k), v = F(f, (k + 1) % 3);
      if (u == v) continue;  // a collapsed edge draws nothing
      half.push_back({std::min(u, v), std::max(u, v), static_cast<int>(f)});
    }
  std::sort(half.begin(), half.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return x.a != y.a ? x.a < y.a : (x.b != y.b ? x.b < y.b : x.f < y.f);
  });
  for (std::size_t i = 0; i < half.size();) {
    std::size_t j = i + 1;
    while (j < half.size() && half[j].a == half[i].a && half[j].b == half[i].b) ++j;
    const std::size_t n = j - i;
    edges_.push_back({half[i].a, half[i].b, half[i].f, n >= 2 ? half[i + 1].f : -1, n <= 2});
    i = j;
  }
}

const std::vector<std::array<int, 2>>& OutlineEdges::candidates(const Eigen::MatrixXd& V,
                                                                const Eigen::MatrixXd& uv,
                                                                double crease_angle_deg) {
  const Eigen::Index nf = F_.rows();
  facing_.resize(static_cast<std::size_t>(nf));
  normals_.resize(static_cast<std::size_t>(nf));
  for (Eigen::Index f = 0; f < nf; ++f) {
    const int i = F_(f, 0), j = F_(f, 1), k = F_(f, 2);
    const double area2 = (uv(j, 0) - uv(i, 0)) * (uv(k, 1) - uv(i, 1)) -
                         (uv(j, 1) - uv(i, 1)) * (uv(k, 0) - uv(i, 0));
    // Below a hundredth of a pixel the float rasteriser may see either orientation.
    facing_[f] = area2 > 1e-2 ? 1 : (area2 < -1e-2 ? -1 : 0);
    const Eigen::Vector3d e1 = V.row(j) - V.row(i), e2 = V.row(k) - V.row(i);
    normals_[f] = e1.cross(e2);
    const double len = normals_[f].norm();
    if (len > 0) normals_[f] /= len;
  }
  const double cos_crease =
      std::cos(std::max(0.0, crease_angle_deg - kCreaseMarginDeg) * M_PI / 180.0);
  candidates_.clear();
  for (const Edge& e : edges_) {
    bool candidate = e.f1 < 0 || !e.manifold;
    if (!candidate) {
      const int s0 = facing_[e.f0], s1 = facing_[e.f1];
      candidate = s0 != s1 || s0 == 0;
      // Back faces count too: with no culling the inside of an open mesh is drawn.
      if (!candidate) candidate = normals_[e.f0].dot(normals_[e.f1]) < cos_crease;
    }
    if (candidate) candidates_.push_back({e.a, e.b});
  }
  return candidates_;
}

std::vector<PixelRect> band_rectangles(const std::vector<std::array<int, 2>>& edges,
                                       const Eigen::MatrixXd& uv, double half_width, int width,
                                       int height, int tile) {
  std::vector<PixelRect> rects;
  if (width < 1 || height < 1 || tile < 1) return rects;
  const int gw = (width + tile - 1) / tile, gh = (height + tile - 1) / tile;
  std::vector<unsigned char> cell(static_cast<std::size_t>(gw) * gh, 0);
  // Cell (cx, cy) holds the pixel centres in [cx*tile - 0.5, (cx+1)*tile - 0.5) (x, likewise y);
  // a point within half_width of the segment lies in a cell whose centre is within half_width
  // plus half the cell's diagonal of it.
  const double reach = half_width + tile * 0.70711;
  const double reach2 = reach * reach;
  for (const auto& e : edges) {
    const Eigen::Vector2d a = uv.row(e[0]), b = uv.row(e[1]);
    if (!a.allFinite() || !b.allFinite()) continue;
    const Eigen::Vector2d d = b - a;
    const double dd = d.squaredNorm();
    auto cell_of = [&](double v, int n) {
      return std::clamp(static_cast<int>(std::floor((v + 0.5) / tile)), 0, n - 1);
    };
    const int x0 = cell_of(std::min(a.x(), b.x()) - half_width, gw);
    const int x1 = cell_of(std::max(a.x(), b.x()) + half_width, gw);
    const int y0 = cell_of(std::min(a.y(), b.y()) - half_width, gh);
    const int y1 = cell_of(std::max(a.y(), b.y()) + half_width, gh);
    for (int cy = y0; cy <= y1; ++cy)
      for (int cx = x0; cx <= x1; ++cx) {
        const Eigen::Vector2d c((cx + 0.5) * tile - 0.5, (cy + 0.5) * tile - 0.5);
        const double t = dd > 0 ? std::clamp((c - a).dot(d) / dd, 0.0, 1.0) : 0.0;
        if ((a + t * d - c).squaredNorm() <= reach2)
          cell[static_cast<std::size_t>(cy) * gw + cx] = 1;
      }
  }
  for (int cy = 0; cy < gh; ++cy)
    for (int cx = 0; cx < gw;) {
      if (!cell[static_cast<std::size_t>(cy) * gw + cx]) {
        ++cx;
        continue;
      }
      int end = cx;
      while (end < gw && cell[static_cast<std::size_t>(cy) * gw + end]) ++end;
      rects.push_back(
          {cx * tile, cy * tile, std::min(width, end * tile), std::min(height, (cy + 1) * tile)});
      cx = end;
    }
  return rects;
}

}  // namespace toonstage::render
