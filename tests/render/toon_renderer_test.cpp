#include "core/render/toon_renderer.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include <set>
#include <thread>

#include "core/common/error.hpp"
#include "tests/render/test_meshes.hpp"

namespace tr = toonstage::render;
namespace ta = toonstage::appearance;
using toonstage::test::uv_sphere;

namespace {

constexpr int kW = 160, kH = 120;

ta::Camera front_camera(int w = kW, int h = kH) {
  return ta::Camera::look_at("front", w, h, 40.0, {0.3, 1.2, 3.0}, {0, 1, 0});
}

std::set<std::array<int, 3>> bgr_levels(const tr::ToonMap& map) {
  std::set<std::array<int, 3>> s;
  for (const auto& c : map.levels) s.insert({c[2], c[1], c[0]});
  return s;
}

tr::ToonParams no_outline() {
  tr::ToonParams p;
  p.outline_width_px = 0;
  return p;
}

int linear_to_srgb8(float c) {
  const double s = c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1 / 2.4) - 0.055;
  return static_cast<int>(std::lround(255 * s));
}

}  // namespace

TEST(ToonRenderer, ReportsItsGlRenderer) {
  tr::ToonRenderer r(kW, kH);
  EXPECT_FALSE(r.gl_renderer().empty());
  EXPECT_EQ(r.width(), kW);
  EXPECT_EQ(r.height(), kH);
}

TEST(ToonRenderer, BetaZeroGivesExactlyTheToonLevels) {
  tr::ToonRenderer r(kW, kH);
  const auto mesh = uv_sphere(0.5, {0, 1, 0});
  cv::Mat mask;
  const cv::Mat img = r.render_toon(mesh, front_camera(), no_outline(), {}, &mask);
  ASSERT_EQ(img.type(), CV_8UC3);
  const auto levels = bgr_levels(r.params().toon_map);
  std::set<std::array<int, 3>> seen;
  int covered = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      if (!mask.at<uchar>(y, x)) continue;
      ++covered;
      const cv::Vec3b c = img.at<cv::Vec3b>(y, x);
      const std::array<int, 3> v{c[0], c[1], c[2]};
      ASSERT_TRUE(levels.count(v)) << "pixel " << x << "," << y << " is not a toon level";
      seen.insert(v);
    }
  EXPECT_GT(covered, 2000);
  EXPECT_GE(seen.size(), 4u);  // the sphere spans most of the n·l range
}

TEST(ToonRenderer, BetaOneGivesTheVideoColour) {
  tr::ToonRenderer r(kW, kH);
  auto mesh = uv_sphere(0.5, {0, 1, 0});
  const Eigen::RowVector3f albedo(0.2f, 0.5f, 0.8f);
  for (int i = 0; i < mesh.vertex_count(); ++i) mesh.C.row(i) = albedo;
  auto p = no_outline();
  p.beta = 1.0;
  cv::Mat mask;
  const cv::Mat img = r.render_toon(mesh, front_camera(), p, {}, &mask);
  const cv::Vec3b expected(linear_to_srgb8(albedo[2]), linear_to_srgb8(albedo[1]),
                           linear_to_srgb8(albedo[0]));
  int covered = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      if (!mask.at<uchar>(y, x)) continue;
      ++covered;
      const cv::Vec3b c = img.at<cv::Vec3b>(y, x);
      for (int k = 0; k < 3; ++k) ASSERT_LE(std::abs(c[k] - expected[k]), 1) << x << "," << y;
    }
  EXPECT_GT(covered, 2000);
}

TEST(ToonRenderer, BlendIsLinearInBeta) {
  tr::ToonRenderer r(kW, kH);
  const auto mesh = uv_sphere(0.5, {0, 1, 0});
  auto p = no_outline();
  p.beta = 0.0;
  cv::Mat a = r.render_toon(mesh, front_camera(), p);
  p.beta = 1.0;
  cv::Mat b = r.render_toon(mesh, front_camera(), p);
  p.beta = 0.25;
  cv::Mat m;
  cv::Mat c = r.render_toon(mesh, front_camera(), p, {}, &m);
  cv::Mat expected;
  cv::addWeighted(a, 0.75, b, 0.25, 0.0, expected);
  int worst = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x)
      if (m.at<uchar>(y, x))
        for (int k = 0; k < 3; ++k)
          worst =
              std::max(worst, std::abs(c.at<cv::Vec3b>(y, x)[k] - expected.at<cv::Vec3b>(y, x)[k]));
  EXPECT_LE(worst, 2.0);
}

TEST(ToonRenderer, OutlinePixelsLieOnTheSilhouette) {
  tr::ToonRenderer r(kW, kH);
  const auto mesh = uv_sphere(0.5, {0, 1, 0});
  const auto cam = front_camera();
  // The silhouette from the photo-real matte.
  cv::Mat matte;
  r.render_colour(mesh, cam, {}, {}, &matte);
  cv::Mat edge;
  cv::morphologyEx(matte, edge, cv::MORPH_GRADIENT, cv::Mat::ones(3, 3, CV_8U));
  cv::Mat not_edge = edge == 0, dist;
  cv::distanceTransform(not_edge, dist, cv::DIST_L2, 5);

  tr::ToonParams p;
  const auto light_map =
      std::array<std::array<int, 3>, 3>{{{60, 90, 200}, {120, 160, 230}, {200, 220, 255}}};
  p.toon_map = tr::make_toon_map(light_map, "no-black");
  p.outline_width_px = 4.0;
  const cv::Mat img = r.render_toon(mesh, cam, p);
  int outline = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      if (img.at<cv::Vec3b>(y, x) != cv::Vec3b(0, 0, 0)) continue;
      ++outline;
      ASSERT_LE(dist.at<float>(y, x), 0.5 * p.outline_width_px + 1.5)
          << "outline pixel " << x << "," << y << " is off the silhouette";
    }
  // ... and the silhouette is drawn all round.
  int edge_px = 0, edge_drawn = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x)
      if (edge.at<uchar>(y, x) && matte.at<uchar>(y, x)) {
        ++edge_px;
        edge_drawn += img.at<cv::Vec3b>(y, x) == cv::Vec3b(0, 0, 0);
      }
  EXPECT_GT(outline, 0);
  EXPECT_EQ(edge_drawn, edge_px);
}

TEST(ToonRenderer, DepthMapAgreesWithCameraProjection) {
  tr::ToonRenderer r(kW, kH);
  const auto mesh = uv_sphere(0.5, {0, 1, 0});
  for (int with_distortion = 0; with_distortion < 2; ++with_distortion) {
    auto cam = front_camera(2 * kW, 2 * kH);  // camera size differs from the renderer's
    if (with_distortion) cam.dist = (cv::Mat_<double>(1, 5) << -0.25, 0.08, 0.001, -0.001, 0.0);
    const cv::Mat depth = r.render_depth(mesh, cam);
    ASSERT_EQ(depth.type(), CV_32FC1);
    Eigen::MatrixXd uv;
    Eigen::VectorXd z;
    cam.project(mesh.V, uv, &z);
    const cv::Vec3d c = cam.centre();
    int checked = 0;
    for (int i = 0; i < mesh.vertex_count(); ++i) {
      const cv::Vec3d n(mesh.N(i, 0), mesh.N(i, 1), mesh.N(i, 2));
      const cv::Vec3d v(mesh.V(i, 0), mesh.V(i, 1), mesh.V(i, 2));
      cv::Vec3d e = c - v;
      if (n.dot(e / cv::norm(e)) < 0.3) continue;  // clearly facing the camera
      const int x = static_cast<int>(std::lround((uv(i, 0) + 0.5) / 2 - 0.5));
      const int y = static_cast<int>(std::lround((uv(i, 1) + 0.5) / 2 - 0.5));
      ASSERT_TRUE(x >= 0 && y >= 0 && x < kW && y < kH);
      EXPECT_NEAR(depth.at<float>(y, x), z(i), 0.02 * z(i)) << "vertex " << i;
      ++checked;
    }
    EXPECT_GT(checked, 300);
    EXPECT_TRUE(std::isinf(depth.at<float>(0, 0)));
  }
}

TEST(ToonRenderer, CompositesOverTheBackgroundFrame) {
  tr::ToonRenderer r(kW, kH);
  const auto mesh = uv_sphere(0.3, {0, 1, 0});
  cv::Mat bg(2 * kH, 2 * kW, CV_8UC3, cv::Scalar(10, 200, 30));  // any size: stretched
  cv::Mat mask;
  const cv::Mat img = r.render_toon(mesh, front_camera(), bg, &mask);
  EXPECT_EQ(img.at<cv::Vec3b>(2, 2), cv::Vec3b(10, 200, 30));
  EXPECT_GT(cv::countNonZero(mask), 500);
  const cv::Mat colour = r.render_colour(mesh, front_camera(), {}, bg, &mask);
  EXPECT_EQ(colour.at<cv::Vec3b>(kH - 2, kW - 2), cv::Vec3b(10, 200, 30));
}

TEST(ToonRenderer, SeveralRenderersOnSeveralThreads) {
  const auto mesh = uv_sphere(0.5, {0, 1, 0});
  cv::Mat reference;
  {
    tr::ToonRenderer r(kW, kH);
    reference = r.render_toon(mesh, front_camera());
  }
  cv::Mat results[2];
  std::thread threads[2];
  for (int i = 0; i < 2; ++i)
    threads[i] = std::thread([&, i] {
      tr::ToonRenderer r(kW, kH);
      for (int k = 0; k < 3; ++k) results[i] = r.render_toon(mesh, front_camera());
    });
  for (auto& t : threads) t.join();
  for (const auto& m : results) EXPECT_EQ(cv::norm(m, reference, cv::NORM_INF), 0.0);
}

TEST(ToonRenderer, CreatedOnOneThreadUsedOnAnother) {
  const auto mesh = uv_sphere(0.5, {0, 1, 0});
  tr::ToonRenderer r(kW, kH);
  const cv::Mat here = r.render_toon(mesh, front_camera());
  cv::Mat there;
  std::thread([&] { there = r.render_toon(mesh, front_camera()); }).join();
  EXPECT_EQ(cv::norm(here, there, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(r.render_toon(mesh, front_camera()), here, cv::NORM_INF), 0.0);
}

TEST(ToonRenderer, RejectsBadInput) {
  tr::ToonRenderer r(kW, kH);
  auto p = r.params();
  p.beta = 1.5;
  EXPECT_THROW(r.set_params(p), toonstage::Error);
  p.beta = 0.5;
  p.outline_width_px = 100;
  EXPECT_THROW(r.set_params(p), toonstage::Error);
  auto mesh = uv_sphere(0.5, {0, 1, 0}, 8, 8);
  mesh.F(0, 1) = mesh.vertex_count();  // out of range
  EXPECT_THROW(r.render_toon(mesh, front_camera()), toonstage::Error);
  mesh = uv_sphere(0.5, {0, 1, 0}, 8, 8);
  mesh.C.resize(3, 3);
  EXPECT_THROW(r.render_colour(mesh, front_camera()), toonstage::Error);
  EXPECT_THROW(tr::ToonRenderer(0, 10), toonstage::Error);
  // An empty mesh is just the background.
  const cv::Mat empty = r.render_toon(toonstage::surface::TriMesh{}, front_camera());
  EXPECT_EQ(empty.at<cv::Vec3b>(5, 5), cv::Vec3b(255, 255, 255));
}

TEST(ToonMap, LevelsIndexAndFile) {
  const auto m = tr::default_toon_map();
  EXPECT_EQ(m.levels.size(), 5u);
  EXPECT_EQ(m.levels.front(), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(tr::toon_level_index(m, -0.5), 0);
  EXPECT_EQ(tr::toon_level_index(m, 0.99), 4);
  EXPECT_EQ(tr::toon_level_index(m, 1.0), 4);
  EXPECT_EQ(tr::toon_level_index(m, 0.5), 2);
}

namespace {
// `mesh` plus one triangle beside it, out of the camera's view at the same depth: the same image,
// but no longer a closed mesh, so the renderer draws back faces too.
toonstage::surface::TriMesh opened(toonstage::surface::TriMesh mesh, const ta::Camera& cam) {
  const Eigen::Index n = mesh.V.rows();
  const cv::Vec3d side = cam.R.t() * cv::Vec3d(1, 0, 0);
  const Eigen::RowVector3d c = mesh.V.colwise().mean(), s(side[0], side[1], side[2]);
  mesh.V.conservativeResize(n + 3, 3);
  mesh.V.row(n) = c + 50 * s;
  mesh.V.row(n + 1) = c + 51 * s;
  mesh.V.row(n + 2) = c + 50 * s + Eigen::RowVector3d(0, 1, 0);
  if (mesh.N.rows() == n) {
    mesh.N.conservativeResize(n + 3, 3);
    for (int k = 0; k < 3; ++k) mesh.N.row(n + k) << 0, 0, 1;
  }
  if (mesh.C.rows() == n) {
    mesh.C.conservativeResize(n + 3, 3);
    mesh.C.bottomRows(3).setConstant(0.5f);
  }
  const Eigen::Index f = mesh.F.rows();
  mesh.F.conservativeResize(f + 1, 3);
  mesh.F.row(f) << static_cast<int>(n), static_cast<int>(n + 1), static_cast<int>(n + 2);
  return mesh;
}
}  // namespace

// Back faces of a closed mesh are culled (a cost saving on llvmpipe): the frames must be the same
// as with every face drawn, for either winding of the mesh.
TEST(ToonRenderer, CullingBackFacesOfAClosedMeshChangesNoPixel) {
  tr::ToonRenderer r(kW, kH);
  auto mesh = uv_sphere(0.5, {0, 1, 0});
  const auto cam = front_camera();
  for (int winding = 0; winding < 2; ++winding) {
    if (winding == 1) mesh.F.col(1).swap(mesh.F.col(2));  // inward-facing winding
    tr::ToonParams p;
    p.beta = 0.5;
    cv::Mat mask_closed, mask_open;
    const cv::Mat closed = r.render_toon(mesh, cam, p, {}, &mask_closed);
    const cv::Mat open = r.render_toon(opened(mesh, cam), cam, p, {}, &mask_open);
    EXPECT_GT(cv::countNonZero(mask_closed), 2000);
    EXPECT_EQ(cv::countNonZero(mask_closed != mask_open), 0) << "winding " << winding;
    cv::Mat diff;
    cv::absdiff(closed, open, diff);
    EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0) << "winding " << winding;
    const cv::Mat d_closed = r.render_depth(mesh, cam),
                  d_open = r.render_depth(opened(mesh, cam), cam);
    // The depth maps agree but for the odd pixel by the contour where a back face seen almost
    // edge-on wins the depth test by rounding when it is drawn (there, culling is the better).
    int differ = 0;
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        const float a = d_closed.at<float>(y, x), b = d_open.at<float>(y, x);
        if (a == b) continue;
        ++differ;
        EXPECT_LT(std::abs(a - b), 0.01f) << x << "," << y << " winding " << winding;
      }
    EXPECT_LE(differ, 3) << "winding " << winding;
  }
}
