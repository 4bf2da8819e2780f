// The outline's candidate edges and the cells that cover them (core/render/outline_edges.hpp).
#include "core/render/outline_edges.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <map>
#include <opencv2/core.hpp>
#include <random>
#include <set>

#include "core/appearance/camera.hpp"
#include "tests/render/test_meshes.hpp"

namespace tr = toonstage::render;
namespace ta = toonstage::appearance;
using toonstage::test::unit_cube;

namespace {

std::set<std::pair<int, int>> as_set(const std::vector<std::array<int, 2>>& edges) {
  std::set<std::pair<int, int>> s;
  for (const auto& e : edges) s.insert({std::min(e[0], e[1]), std::max(e[0], e[1])});
  return s;
}

Eigen::MatrixXd on_screen(const ta::Camera& cam, const Eigen::MatrixXd& V) {
  Eigen::MatrixXd uv;
  cam.project(V, uv);
  return uv;
}

}  // namespace

TEST(OutlineEdges, CubeGivesItsTwelveEdgesNotTheFaceDiagonals) {
  const auto m = unit_cube();
  tr::OutlineEdges edges(m.F);
  EXPECT_EQ(edges.edge_count(), 18u);
  const auto cam = ta::Camera::look_at("c", 640, 480, 40, {2.5, 2.0, 3.0}, {0.5, 0.5, 0.5});
  const auto c = as_set(edges.candidates(m.V, on_screen(cam, m.V), 55.0));
  EXPECT_EQ(c.size(), 12u);
  for (const auto& [a, b] : c) {
    const int differing = __builtin_popcount(static_cast<unsigned>(a ^ b));
    EXPECT_EQ(differing, 1) << "edge " << a << "-" << b << " is a face diagonal";
  }
  // Above the cube's 90 degree dihedral only the contour remains: six edges from this corner.
  EXPECT_EQ(edges.candidates(m.V, on_screen(cam, m.V), 120.0).size(), 6u);
}

TEST(OutlineEdges, SmoothSphereGivesExactlyItsContour) {
  const auto m = toonstage::test::uv_sphere(0.5, {0, 1, 0});
  const auto cam = ta::Camera::look_at("c", 640, 480, 40, {0.4, 1.3, 3.0}, {0, 1, 0});
  tr::OutlineEdges edges(m.F);
  const auto c = as_set(edges.candidates(m.V, on_screen(cam, m.V), 55.0));
  // The contour by brute force: faces whose normal turns from or towards the camera centre.
  const Eigen::Vector3d eye(cam.centre()[0], cam.centre()[1], cam.centre()[2]);
  std::map<std::pair<int, int>, std::vector<int>> faces_of;
  for (int f = 0; f < m.face_count(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = m.F(f, k), b = m.F(f, (k + 1) % 3);
      faces_of[{std::min(a, b), std::max(a, b)}].push_back(f);
    }
  auto front = [&](int f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), d = m.V.row(m.F(f, 2));
    return (b - a).cross(d - a).dot(eye - a) > 0;
  };
  std::set<std::pair<int, int>> contour;
  for (const auto& [e, fs] : faces_of)
    if (fs.size() == 2 && front(fs[0]) != front(fs[1])) contour.insert(e);
  EXPECT_GT(contour.size(), 60u);
  for (const auto& e : contour)
    EXPECT_TRUE(c.count(e)) << "contour edge " << e.first << "-" << e.second;
  // Anything more borders a face seen edge-on (under a hundredth of a pixel of area), whose
  // orientation the float rasteriser may see either way.
  const Eigen::MatrixXd uv = on_screen(cam, m.V);
  auto edge_on = [&](int f) {
    const Eigen::Vector2d a = uv.row(m.F(f, 0)), b = uv.row(m.F(f, 1)), d = uv.row(m.F(f, 2));
    const Eigen::Vector2d u = b - a, v = d - a;
    return std::abs(u.x() * v.y() - u.y() * v.x()) <= 1e-2;
  };
  int extra = 0;
  for (const auto& e : c) {
    if (contour.count(e)) continue;
    ++extra;
    const auto& fs = faces_of[e];
    EXPECT_TRUE(std::any_of(fs.begin(), fs.end(), edge_on))
        << "edge " << e.first << "-" << e.second << " is neither contour nor by an edge-on face";
  }
  EXPECT_LT(extra, static_cast<int>(contour.size()) / 4);
}

TEST(OutlineEdges, OpenAndNonManifoldEdgesAreAlwaysCandidates) {
  toonstage::surface::TriMesh m;
  m.V.resize(5, 3);
  m.V << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0.5, 0.5, 1;
  // A flat quad (4 boundary edges and an inner diagonal), and a fin on the diagonal that makes
  // it non-manifold.
  m.F.resize(3, 3);
  m.F << 0, 1, 2, 0, 2, 3, 0, 2, 4;
  const auto cam = ta::Camera::look_at("c", 640, 480, 40, {0.5, 0.3, 3.0}, {0.5, 0.5, 0});
  tr::OutlineEdges edges(m.F);
  const auto c = as_set(edges.candidates(m.V, on_screen(cam, m.V), 179.0));
  for (const auto& e : {std::pair{0, 1}, {1, 2}, {2, 3}, {0, 3}, {0, 2}})
    EXPECT_TRUE(c.count(e)) << e.first << "-" << e.second;
  // Without the fin the flat diagonal is no candidate.
  m.F.conservativeResize(2, 3);
  tr::OutlineEdges flat(m.F);
  EXPECT_FALSE(as_set(flat.candidates(m.V, on_screen(cam, m.V), 55.0)).count({0, 2}));
}

TEST(OutlineEdges, CellsHoldEveryPixelNearAnEdge) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> x(-20, 200), y(-20, 140), len(-30, 30);
  constexpr int kW = 180, kH = 120;
  for (const double half : {1.0, 2.5, 8.5}) {
    Eigen::MatrixXd uv(40, 2);
    std::vector<std::array<int, 2>> segs;
    for (int i = 0; i < 20; ++i) {
      uv.row(2 * i) << x(rng), y(rng);
      uv.row(2 * i + 1) = uv.row(2 * i) + Eigen::RowVector2d(len(rng), len(rng));
      segs.push_back({2 * i, 2 * i + 1});
    }
    const auto rects = tr::band_rectangles(segs, uv, half, kW, kH);
    cv::Mat covered = cv::Mat::zeros(kH, kW, CV_8U);
    for (const auto& r : rects) {
      ASSERT_TRUE(r.x0 >= 0 && r.y0 >= 0 && r.x1 <= kW && r.y1 <= kH && r.x0 < r.x1 && r.y0 < r.y1);
      for (int v = r.y0; v < r.y1; ++v)
        for (int u = r.x0; u < r.x1; ++u) {
          ASSERT_EQ(covered.at<uchar>(v, u), 0) << "rectangles overlap at " << u << "," << v;
          covered.at<uchar>(v, u) = 1;
        }
    }
    int near = 0;
    for (int v = 0; v < kH; ++v)
      for (int u = 0; u < kW; ++u) {
        const Eigen::Vector2d p(u, v);
        for (const auto& s : segs) {
          const Eigen::Vector2d a = uv.row(s[0]), b = uv.row(s[1]), d = b - a;
          const double t = std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
          if ((a + t * d - p).norm() <= half) {
            ++near;
            ASSERT_EQ(covered.at<uchar>(v, u), 1) << "pixel " << u << "," << v << " half " << half;
            break;
          }
        }
      }
    EXPECT_GT(near, 0);
    // Cells, not the whole frame.
    EXPECT_LT(cv::countNonZero(covered), kW * kH);
  }
}
