#include "core/appearance/projective_colour.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "core/appearance/depth_raster.hpp"
#include "core/appearance/diffusion_contraction.hpp"
#include "core/common/error.hpp"
#include "core/render/toon_renderer.hpp"
#include "sim/performer/performer.hpp"
#include "tests/render/test_meshes.hpp"

namespace ta = toonstage::appearance;
namespace tr = toonstage::render;
using toonstage::surface::TriMesh;

namespace {

constexpr int kW = 640, kH = 480;

// k cameras on a ring around the performer at chest height, plus one from above.
std::vector<ta::Camera> ring_cameras(int k, double radius = 3.2) {
  std::vector<ta::Camera> cams;
  for (int l = 0; l < k; ++l) {
    const double a = 2 * M_PI * l / k + 0.3;
    cams.push_back(ta::Camera::look_at(
        "cam" + std::to_string(l), kW, kH, 45.0,
        {radius * std::sin(a), 1.3 + 0.4 * (l % 2), radius * std::cos(a)}, {0, 0.95, 0}));
  }
  return cams;
}

struct Capture {
  std::vector<cv::Mat> images, depths, masks;
  std::vector<ta::CameraObservation> views(const std::vector<ta::Camera>& cams) const {
    std::vector<ta::CameraObservation> v;
    for (std::size_t l = 0; l < cams.size(); ++l)
      v.push_back({&cams[l], images[l], depths[l], masks[l]});
    return v;
  }
};

Capture capture(tr::ToonRenderer& r, const TriMesh& mesh, const std::vector<ta::Camera>& cams) {
  Capture c;
  for (const auto& cam : cams) {
    cv::Mat mask;
    c.images.push_back(r.render_colour(mesh, cam, {}, {}, &mask));
    c.masks.push_back(mask);
    c.depths.push_back(r.render_depth(mesh, cam));
  }
  return c;
}

const toonstage::sim::Performer& performer() {
  static const auto p = [] {
    toonstage::sim::PerformerOptions o;
    o.target_vertices = 3000;
    return toonstage::sim::make_performer(o);
  }();
  return p;
}

TriMesh concat(const TriMesh& a, const TriMesh& b) {
  TriMesh m;
  m.V.resize(a.V.rows() + b.V.rows(), 3);
  m.V << a.V, b.V;
  m.N.resize(m.V.rows(), 3);
  m.N << a.N, b.N;
  m.C.resize(m.V.rows(), 3);
  m.C << a.C, b.C;
  m.F.resize(a.F.rows() + b.F.rows(), 3);
  m.F << a.F, (b.F.array() + static_cast<int>(a.V.rows())).matrix();
  return m;
}

}  // namespace

TEST(ProjectiveColour, RecoversThePerformersColourPattern) {
  const auto& perf = performer();
  const TriMesh& mesh = perf.mesh;
  ASSERT_EQ(mesh.N.rows(), mesh.V.rows());
  const auto cams = ring_cameras(5);
  tr::ToonRenderer r(kW, kH);
  const Capture cap = capture(r, mesh, cams);
  ta::ProjectiveColour acc(mesh.vertex_count());
  const auto views = cap.views(cams);
  const auto stats = acc.add_frame(mesh.V, mesh.N, views);
  EXPECT_EQ(stats.cameras_used, 5);
  EXPECT_GT(stats.occluded_views, 0);  // arms and legs hide parts of the body

  const Eigen::MatrixXf rho = acc.colours();
  std::vector<double> err;
  int seen = 0;
  for (int i = 0; i < mesh.vertex_count(); ++i) {
    if (acc.frame_counts()(i) == 0) continue;
    ++seen;
    err.push_back((rho.row(i) - mesh.C.row(i)).cwiseAbs().maxCoeff());
  }
  std::sort(err.begin(), err.end());
  const double median = err[err.size() / 2], p95 = err[err.size() * 95 / 100];
  // Stated accuracy (5 cameras at 640x480, 3k-vertex template, max channel error in linear
  // RGB): 90 % of the vertices are seen, the median error is under 0.02 and 95 % are under
  // 0.12. The tail sits on the pattern's stripe borders, which are about one triangle wide at
  // this mesh density, so a pixel there blends two stripe colours.
  EXPECT_GT(seen, 0.9 * mesh.vertex_count());
  EXPECT_LT(median, 0.02);
  EXPECT_LT(p95, 0.12);
  // Every body part's mean colour is recovered within 0.03.
  for (int part = 0; part < toonstage::sim::kBodyPartCount; ++part) {
    Eigen::RowVector3d got = Eigen::RowVector3d::Zero(), want = got;
    int n = 0;
    for (int i = 0; i < mesh.vertex_count(); ++i)
      if (static_cast<int>(perf.vertex_part[i]) == part && acc.frame_counts()(i) > 0) {
        got += rho.row(i).cast<double>();
        want += mesh.C.row(i).cast<double>();
        ++n;
      }
    ASSERT_GT(n, 0);
    EXPECT_LT(((got - want) / n).cwiseAbs().maxCoeff(), 0.03)
        << toonstage::sim::body_part_name(static_cast<toonstage::sim::BodyPart>(part));
  }
  RecordProperty("median_error", std::to_string(median));
  RecordProperty("p95_error", std::to_string(p95));
}

TEST(ProjectiveColour, HiddenVertexGetsNoColourFromThatCamera) {
  const auto& perf = performer();
  // A pure red ball between camera 0 and the performer's torso.
  const auto cams = ring_cameras(4);
  const cv::Vec3d c0 = cams[0].centre();
  const Eigen::Vector3d target(0, 1.1, 0);
  const Eigen::Vector3d ball = target + 0.45 * (Eigen::Vector3d(c0[0], c0[1], c0[2]) - target);
  auto occluder = toonstage::test::uv_sphere(0.25, ball, 16, 32, false);
  occluder.C = Eigen::MatrixXf::Zero(occluder.vertex_count(), 3);
  occluder.C.col(0).setOnes();
  const TriMesh scene = concat(perf.mesh, occluder);

  tr::ToonRenderer r(kW, kH);
  const Capture cap = capture(r, scene, cams);
  const int nv = perf.mesh.vertex_count();
  // Colour only the performer (the ball is in the frames and depth maps, not in V).
  Eigen::MatrixXf w, col;
  const auto views = cap.views(cams);
  ta::project_colours(perf.mesh.V, perf.mesh.N, views, {}, w, col);

  int hidden = 0;
  std::vector<int> hidden_ids;
  for (int i = 0; i < nv; ++i) {
    const Eigen::Vector3d v = perf.mesh.V.row(i);
    const Eigen::Vector3d d = Eigen::Vector3d(c0[0], c0[1], c0[2]) - v;
    // Independent ray test: does the segment vertex -> camera 0 pass through the ball?
    const double t = std::clamp((ball - v).dot(d) / d.squaredNorm(), 0.0, 1.0);
    const bool behind_ball = (v + t * d - ball).norm() < 0.25 - 1e-3;
    const bool facing = perf.mesh.N.row(i).dot(d.normalized()) > 0.2;
    if (behind_ball && facing) {
      ++hidden;
      EXPECT_EQ(w(i, 0), 0.0f) << "vertex " << i << " is hidden from cam0 by the ball";
      hidden_ids.push_back(i);
    }
  }
  EXPECT_GT(hidden, 30);
  // ... so their colour is exactly what the other cameras alone give.
  auto without0 = views;
  without0[0].image = cv::Mat();
  Eigen::MatrixXf w1, col1;
  ta::project_colours(perf.mesh.V, perf.mesh.N, without0, {}, w1, col1);
  for (int i : hidden_ids) EXPECT_LT((col.row(i) - col1.row(i)).cwiseAbs().maxCoeff(), 1e-6f);
  // Rows are normalised.
  for (int i = 0; i < nv; ++i) {
    const float s = w.row(i).sum();
    EXPECT_TRUE(s == 0.0f || std::abs(s - 1.0f) < 1e-5f);
  }
}

TEST(ProjectiveColour, StreamingMeanIgnoresUnsynchronisedFrames) {
  const auto mesh = toonstage::test::uv_sphere(0.5, {0, 1, 0}, 16, 32);
  const auto cams = ring_cameras(4);
  tr::ToonRenderer r(kW, kH);
  Capture cap = capture(r, mesh, cams);
  ta::ProjectiveColour acc(mesh.vertex_count());
  acc.add_frame(mesh.V, mesh.N, cap.views(cams));
  const Eigen::MatrixXf first = acc.colours();
  const Eigen::VectorXi counts = acc.frame_counts();

  // A frame with no synchronised camera changes nothing.
  Capture none = cap;
  for (auto& im : none.images) im.release();
  const auto s = acc.add_frame(mesh.V, mesh.N, none.views(cams));
  EXPECT_EQ(s.cameras_used, 0);
  EXPECT_EQ(acc.frames_added(), 1);
  EXPECT_EQ(acc.frame_counts(), counts);

  // The same surface moved and seen again: the mean is unchanged (colour is a surface property).
  TriMesh moved = mesh;
  moved.V.col(0).array() += 0.2;
  Capture cap2 = capture(r, moved, cams);
  cap2.images[1].release();  // camera 1 missed this instant
  acc.add_frame(moved.V, moved.N, cap2.views(cams));
  EXPECT_EQ(acc.frames_added(), 2);
  EXPECT_GE(acc.frame_counts().maxCoeff(), 2);
  const Eigen::MatrixXf second = acc.colours();
  double worst = 0;
  for (int i = 0; i < mesh.vertex_count(); ++i)
    if (counts(i) > 0)
      worst = std::max<double>(worst, (second.row(i) - first.row(i)).cwiseAbs().maxCoeff());
  EXPECT_LT(worst, 0.05);
  acc.reset();
  EXPECT_EQ(acc.frame_counts().sum(), 0);
}

TEST(ProjectiveColour, RejectsInconsistentInput) {
  const auto mesh = toonstage::test::uv_sphere(0.5, {0, 1, 0}, 8, 8);
  const auto cams = ring_cameras(1);
  ta::ProjectiveColour acc(mesh.vertex_count());
  std::vector<ta::CameraObservation> v{{&cams[0], cv::Mat(10, 10, CV_8UC3), cv::Mat(), cv::Mat()}};
  EXPECT_THROW(acc.add_frame(mesh.V, mesh.N, v), toonstage::Error);  // wrong frame size
  v[0].image = cv::Mat(kH, kW, CV_8UC3, cv::Scalar::all(0));
  EXPECT_THROW(acc.add_frame(mesh.V, mesh.N, v), toonstage::Error);  // no depth map
  EXPECT_THROW(acc.add_frame(mesh.V.topRows(3), mesh.N.topRows(3), v), toonstage::Error);
  ta::ProjectiveColourParams p;
  p.min_facing = 1.5;
  EXPECT_THROW(ta::ProjectiveColour(3, p), toonstage::Error);
}

TEST(DiffusionContraction, PreservesConstantsAndDampsNoise) {
  const auto mesh = toonstage::test::uv_sphere(1.0, {0, 0, 0}, 24, 48);
  const ta::DiffusionContraction dc(mesh.F, mesh.vertex_count());
  const int n = mesh.vertex_count();
  Eigen::MatrixXf flat = Eigen::MatrixXf::Constant(n, 3, 0.4f);
  EXPECT_LT((dc.apply(flat, {}) - flat).cwiseAbs().maxCoeff(), 1e-6f);

  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.0f, 0.08f);
  Eigen::MatrixXf noisy = mesh.C;
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) noisy(i, c) = std::clamp(noisy(i, c) + noise(rng), 0.0f, 1.0f);
  ta::DiffusionContractionParams p;
  p.mu = 1.0;  // the normalised operator's strongest step (diffusion_contraction_test: all damp)
  p.iterations = 6;
  const Eigen::MatrixXf out = dc.apply(noisy, p);
  const double before = (noisy - mesh.C).norm(), after = (out - mesh.C).norm();
  EXPECT_LT(after, 0.5 * before);               // closer to the clean pattern
  EXPECT_NEAR(out.mean(), noisy.mean(), 0.01);  // global intensity kept
  p.mu = 0;
  EXPECT_LT((dc.apply(noisy, p) - noisy).cwiseAbs().maxCoeff(), 1e-6f);
}

TEST(DiffusionContraction, FillsUnseenVerticesFromNeighbours) {
  const auto mesh = toonstage::test::uv_sphere(1.0, {0, 0, 0}, 12, 24);
  const int n = mesh.vertex_count();
  const ta::DiffusionContraction dc(mesh.F, n);
  Eigen::MatrixXf rho = Eigen::MatrixXf::Constant(n, 3, 0.7f);
  Eigen::VectorXi seen = Eigen::VectorXi::Ones(n);
  for (int i = 0; i < n; i += 3) {
    rho.row(i).setZero();  // garbage where unseen
    seen(i) = 0;
  }
  ta::DiffusionContractionParams p;
  p.iterations = 0;
  const Eigen::MatrixXf out = dc.apply(rho, p, &seen);
  EXPECT_LT((out.array() - 0.7f).abs().maxCoeff(), 1e-6f);
  p.mu = 2;
  EXPECT_THROW(dc.apply(rho, p), toonstage::Error);
  EXPECT_THROW(ta::DiffusionContraction(mesh.F, 3), toonstage::Error);
}

// The live path's first frames: one camera has seen a small patch, the rest of a dense mesh is
// unknown. The fill visits every vertex once per ring (it once re-queued a vertex from every
// filled neighbour, and the frontier grew geometrically: minutes for this mesh).
TEST(DiffusionContraction, FillsALargeUnseenRegionFromOneVertex) {
  const auto mesh = toonstage::test::uv_sphere(1.0, {0, 0, 0}, 120, 240);
  const int n = mesh.vertex_count();
  const ta::DiffusionContraction dc(mesh.F, n);
  Eigen::MatrixXf rho = Eigen::MatrixXf::Zero(n, 3);
  Eigen::VectorXi seen = Eigen::VectorXi::Zero(n);
  rho.row(n / 2) << 0.2f, 0.4f, 0.6f;
  seen(n / 2) = 1;
  ta::DiffusionContractionParams p;
  p.iterations = 2;
  const Eigen::MatrixXf out = dc.apply(rho, p, &seen);
  const Eigen::RowVector3f want(0.2f, 0.4f, 0.6f);
  EXPECT_LT((out.rowwise() - want).cwiseAbs().maxCoeff(), 1e-5f);
}

TEST(DepthRaster, AgreesWithTheGlDepthMap) {
  const auto& perf = performer();
  const auto cams = ring_cameras(2);
  tr::ToonRenderer r(kW / 2, kH / 2);
  for (auto cam : cams) {
    cam.dist = (cv::Mat_<double>(1, 5) << -0.15, 0.05, 0.0, 0.0, 0.0);
    const cv::Mat gl = r.render_depth(perf.mesh, cam);
    const cv::Mat cpu = ta::rasterise_depth(perf.mesh.V, perf.mesh.F, cam, kW / 2, kH / 2);
    int both = 0, agree = 0, coverage_differs = 0;
    for (int y = 0; y < gl.rows; ++y)
      for (int x = 0; x < gl.cols; ++x) {
        const float a = gl.at<float>(y, x), b = cpu.at<float>(y, x);
        if (std::isinf(a) != std::isinf(b)) {
          ++coverage_differs;
        } else if (!std::isinf(a)) {
          ++both;
          agree += std::abs(a - b) < 0.005f * a;
        }
      }
    EXPECT_GT(both, 3000);
    EXPECT_GT(agree, 0.99 * both);             // interior: same depth
    EXPECT_LT(coverage_differs, 0.03 * both);  // silhouette pixels may differ
  }
}

TEST(DepthRaster, FeedsVisibilityLikeTheRenderer) {
  const auto& perf = performer();
  const auto cams = ring_cameras(4);
  tr::ToonRenderer r(kW, kH);
  Capture cap = capture(r, perf.mesh, cams);
  Eigen::MatrixXf w_gl, c_gl, w_cpu, c_cpu;
  ta::project_colours(perf.mesh.V, perf.mesh.N, cap.views(cams), {}, w_gl, c_gl);
  for (std::size_t l = 0; l < cams.size(); ++l)
    cap.depths[l] = ta::rasterise_depth(perf.mesh.V, perf.mesh.F, cams[l], kW / 2, kH / 2);
  ta::project_colours(perf.mesh.V, perf.mesh.N, cap.views(cams), {}, w_cpu, c_cpu);
  const Eigen::ArrayXXf seen_gl = (w_gl.array() > 0).cast<float>();
  const Eigen::ArrayXXf seen_cpu = (w_cpu.array() > 0).cast<float>();
  const double differ = (seen_gl - seen_cpu).abs().sum() / seen_gl.sum();
  EXPECT_LT(differ, 0.03);  // a half-resolution CPU map decides visibility like the GL one
  EXPECT_THROW(ta::rasterise_depth(perf.mesh.V, perf.mesh.F.array() + 1000000, cams[0], 10, 10),
               toonstage::Error);
}

TEST(DepthRaster, ParallelMapsEqualTheSerialOnes) {
  const auto& perf = performer();
  auto cams = ring_cameras(4);
  cams[3].width = kW / 2;  // cameras of different sizes keep their own
  cams[3].height = kH / 2;
  const auto maps = ta::rasterise_depths(perf.mesh.V, perf.mesh.F, cams, 0.5);
  ASSERT_EQ(maps.size(), cams.size());
  for (std::size_t l = 0; l < cams.size(); ++l) {
    const cv::Mat serial = ta::rasterise_depth(perf.mesh.V, perf.mesh.F, cams[l], cams[l].width / 2,
                                               cams[l].height / 2);
    ASSERT_EQ(maps[l].size(), serial.size()) << cams[l].name;
    EXPECT_EQ(cv::norm(maps[l] != serial, cv::NORM_L1), 0.0) << cams[l].name;
  }
  // An error in one camera's map is rethrown once all are done.
  EXPECT_THROW(ta::rasterise_depths(perf.mesh.V, perf.mesh.F.array() + 1000000, cams, 0.5),
               toonstage::Error);
  EXPECT_THROW(ta::rasterise_depths(perf.mesh.V, perf.mesh.F, cams, 0.0), toonstage::Error);
}

// Back-face culling of a closed mesh (the daemon's visibility maps) changes no visibility: the
// maps agree with the two-sided ones but for rounding at the odd contour pixel, for either
// winding, and an open mesh is never culled.
TEST(DepthRaster, CullingBackFacesOfAClosedMeshKeepsTheMap) {
  auto perf = performer();
  ASSERT_EQ(toonstage::surface::closure(perf.mesh.V, perf.mesh.F),
            toonstage::surface::Closure::kOutward);
  const auto cams = ring_cameras(4);
  for (int winding = 0; winding < 2; ++winding) {
    if (winding == 1) perf.mesh.F.col(1).swap(perf.mesh.F.col(2));
    const auto closure = toonstage::surface::closure(perf.mesh.V, perf.mesh.F);
    EXPECT_EQ(closure, winding == 0 ? toonstage::surface::Closure::kOutward
                                    : toonstage::surface::Closure::kInward);
    for (const auto& cam : cams) {
      const cv::Mat two_sided = ta::rasterise_depth(perf.mesh.V, perf.mesh.F, cam, 320, 240);
      const cv::Mat culled =
          ta::rasterise_depth(perf.mesh.V, perf.mesh.F, cam, 320, 240, 0.01, closure);
      int differ = 0, covered = 0;
      for (int y = 0; y < 240; ++y)
        for (int x = 0; x < 320; ++x) {
          const float a = two_sided.at<float>(y, x), b = culled.at<float>(y, x);
          covered += std::isfinite(a);
          if (a == b) continue;
          ++differ;
          EXPECT_LT(std::abs(a - b), 0.01f) << cam.name << " " << x << "," << y;
        }
      EXPECT_GT(covered, 2000) << cam.name;
      EXPECT_LE(differ, covered / 500) << cam.name;
    }
  }
  // A mesh with a face missing is open: nothing is culled.
  const Eigen::MatrixXi open = perf.mesh.F.topRows(perf.mesh.F.rows() - 1);
  EXPECT_EQ(toonstage::surface::closure(perf.mesh.V, open), toonstage::surface::Closure::kOpen);
}
