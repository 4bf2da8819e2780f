// The toon renderer's outline searched around the candidate mesh edges against the same test run
// at every pixel: the bands may only leave out lines the candidate edges cannot carry (surface
// parts intersecting without a shared edge), never draw a pixel the full search does not.
#include <gtest/gtest.h>

#include <cstdio>

#include "core/render/toon_renderer.hpp"
#include "core/surface/mesh_io.hpp"
#include "sim/performer/performer.hpp"
#include "tests/render/test_meshes.hpp"
#include "tests/support/test_data.hpp"

namespace tr = toonstage::render;
namespace ta = toonstage::appearance;

namespace {

const cv::Vec3b kOutline(255, 0, 255);  // BGR magenta: no toon level has it

struct Comparison {
  int full = 0;         // outline pixels of the every-pixel search
  int missed = 0;       // ... the bands did not draw
  int extra = 0;        // band outline pixels the every-pixel search did not draw
  int other_diffs = 0;  // non-outline pixels that differ
};

Comparison compare(tr::ToonRenderer& r, const toonstage::surface::TriMesh& mesh,
                   const ta::Camera& cam, double width) {
  tr::ToonParams p;
  p.beta = 0.3;
  p.outline_width_px = width;
  p.outline_rgb = {kOutline[2], kOutline[1], kOutline[0]};
  p.outline_search = tr::OutlineSearch::kEveryPixel;
  const cv::Mat full = r.render_toon(mesh, cam, p);
  p.outline_search = tr::OutlineSearch::kMeshEdges;
  const cv::Mat bands = r.render_toon(mesh, cam, p);
  Comparison c;
  for (int y = 0; y < full.rows; ++y)
    for (int x = 0; x < full.cols; ++x) {
      const bool f = full.at<cv::Vec3b>(y, x) == kOutline,
                 b = bands.at<cv::Vec3b>(y, x) == kOutline;
      c.full += f;
      c.missed += f && !b;
      c.extra += b && !f;
      c.other_diffs += !f && !b && full.at<cv::Vec3b>(y, x) != bands.at<cv::Vec3b>(y, x);
    }
  std::printf("%s width %.0f: %d outline pixels, %d missed, %d extra, %d others differ\n",
              cam.name.c_str(), width, c.full, c.missed, c.extra, c.other_diffs);
  return c;
}

std::vector<ta::Camera> views(int w, int h, const Eigen::Vector3d& centre, double dist) {
  std::vector<ta::Camera> cams;
  for (int k = 0; k < 5; ++k) {
    const double a = 2 * M_PI * k / 5 + 0.3;
    std::string name = "view";
    name += std::to_string(k);  // (not "view" + ...: GCC 12's -Wrestrict false positive)
    cams.push_back(
        ta::Camera::look_at(name, w, h, 35.0,
                            {centre.x() + dist * std::sin(a), centre.y() + 0.4 * (k % 3 - 1),
                             centre.z() + dist * std::cos(a)},
                            {centre.x(), centre.y(), centre.z()}));
  }
  return cams;
}

}  // namespace

TEST(OutlineSearch, SphereBandsEqualTheEveryPixelSearch) {
  tr::ToonRenderer r(320, 240);
  const auto mesh = toonstage::test::uv_sphere(0.5, {0, 1, 0});
  for (const auto& cam : views(320, 240, {0, 1, 0}, 2.5))
    for (const double width : {2.0, 3.0, 6.0, 12.0}) {
      const auto c = compare(r, mesh, cam, width);
      EXPECT_GT(c.full, 100) << cam.name;
      EXPECT_EQ(c.missed, 0) << cam.name << " width " << width;
      EXPECT_EQ(c.extra, 0) << cam.name << " width " << width;
      EXPECT_EQ(c.other_diffs, 0) << cam.name << " width " << width;
    }
}

TEST(OutlineSearch, PerformerBandsMissAtMostIntersectionLines) {
  tr::ToonRenderer r(640, 480);
  const auto performer = toonstage::sim::make_performer();
  for (const auto& cam : views(640, 480, {0, 0.95, 0}, 3.2)) {
    const auto c = compare(r, performer.mesh, cam, 3.0);
    EXPECT_GT(c.full, 1000) << cam.name;
    EXPECT_EQ(c.extra, 0) << cam.name;
    EXPECT_EQ(c.other_diffs, 0) << cam.name;
    EXPECT_LE(c.missed, 0.02 * c.full) << cam.name << ": " << c.missed << " of " << c.full;
  }
}

// An unseen real mesh: open boundaries, separate shells, a different tessellation.
TEST(OutlineSearch, MakeHumanBandsMissAtMostIntersectionLines) {
  const auto file = toonstage::test::shared_data_file("mesh/makehuman_base.obj");
  if (!file) GTEST_SKIP() << toonstage::test::skip_reason();
  const auto mesh = toonstage::surface::read_mesh(*file);
  const auto b = toonstage::surface::bounds(mesh.V);
  const Eigen::Vector3d centre = 0.5 * (b.row(0) + b.row(1)).transpose();
  const double size = (b.row(1) - b.row(0)).norm();
  tr::ToonRenderer r(640, 480);
  for (const auto& cam : views(640, 480, centre, 1.6 * size)) {
    const auto c = compare(r, mesh, cam, 3.0);
    EXPECT_GT(c.full, 1000) << cam.name;
    EXPECT_EQ(c.extra, 0) << cam.name;
    EXPECT_EQ(c.other_diffs, 0) << cam.name;
    EXPECT_LE(c.missed, 0.02 * c.full) << cam.name << ": " << c.missed << " of " << c.full;
  }
}
