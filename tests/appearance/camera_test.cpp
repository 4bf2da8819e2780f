#include "core/appearance/camera.hpp"

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include <fstream>
#include <random>

#include "core/common/error.hpp"
#include "tests/support/test_data.hpp"

namespace ta = toonstage::appearance;

namespace {

ta::Camera stage_camera(int ncoeffs) {
  ta::Camera c = ta::Camera::look_at("cam0", 640, 480, 55.0, {2.5, 1.6, 3.0}, {0, 1, 0});
  c.K(0, 2) = 331.5;  // off-centre principal point, fx != fy
  c.K(1, 1) *= 1.01;
  const double all[14] = {-0.21, 0.09,  0.0012,  -0.0007, -0.02,  0.01, -0.004,
                          0.002, 0.001, -0.0005, 0.0008,  0.0003, 0.01, -0.02};  // last two: tilt
  if (ncoeffs > 0) c.dist = cv::Mat(1, ncoeffs, CV_64F, const_cast<double*>(all)).clone();
  return c;
}

std::vector<cv::Point3d> random_points(int n) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.8, 0.8);
  std::vector<cv::Point3d> pts;
  for (int i = 0; i < n; ++i) pts.emplace_back(u(rng), 1.0 + u(rng), u(rng));
  return pts;
}

}  // namespace

class CameraProjection : public ::testing::TestWithParam<int> {};

TEST_P(CameraProjection, MatchesCvProjectPoints) {
  const ta::Camera c = stage_camera(GetParam());
  const auto pts = random_points(200);
  std::vector<cv::Point2d> expected;
  cv::Vec3d rvec;
  cv::Rodrigues(c.R, rvec);
  cv::projectPoints(pts, rvec, c.t, c.K, c.dist, expected);

  Eigen::MatrixXd V(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) V.row(i) << pts[i].x, pts[i].y, pts[i].z;
  Eigen::MatrixXd uv;
  Eigen::VectorXd depth;
  c.project(V, uv, &depth);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const cv::Point2d p = c.project({pts[i].x, pts[i].y, pts[i].z});
    EXPECT_NEAR(p.x, expected[i].x, 1e-6);
    EXPECT_NEAR(p.y, expected[i].y, 1e-6);
    EXPECT_NEAR(uv(i, 0), expected[i].x, 1e-6);
    EXPECT_NEAR(uv(i, 1), expected[i].y, 1e-6);
    EXPECT_GT(depth(i), 0.0);
  }
}

INSTANTIATE_TEST_SUITE_P(DistortionModels, CameraProjection, ::testing::Values(0, 4, 5, 8, 12, 14));

TEST(Camera, LookAtPutsTargetAtPrincipalPointAndUpIsUp) {
  const auto c = ta::Camera::look_at("c", 640, 480, 60.0, {0, 1, 5}, {0, 1, 0});
  const cv::Point2d p = c.project({0, 1, 0});
  EXPECT_NEAR(p.x, 319.5, 1e-9);
  EXPECT_NEAR(p.y, 239.5, 1e-9);
  EXPECT_LT(c.project({0, 1.5, 0}).y, p.y);  // world up is image up (smaller v)
  EXPECT_GT(c.project({0.5, 1, 0}).x, p.x);  // world +x is image right seen from +z
  EXPECT_NEAR(cv::norm(c.centre() - cv::Vec3d(0, 1, 5)), 0.0, 1e-12);
  EXPECT_NO_THROW(c.validate());
}

TEST(Camera, SaveLoadRoundTrip) {
  toonstage::test::TempDir dir;
  const auto c = stage_camera(8);
  save_camera(c, dir.path() / "cam.yaml", {{"avg_reprojection_error", 0.25}});
  const auto d = ta::load_camera(dir.path() / "cam.yaml");
  EXPECT_EQ(d.name, "cam0");
  EXPECT_EQ(d.width, 640);
  EXPECT_EQ(d.height, 480);
  EXPECT_LT(cv::norm(d.K - c.K), 1e-12);
  EXPECT_LT(cv::norm(d.R - c.R), 1e-12);
  EXPECT_LT(cv::norm(d.t - c.t), 1e-12);
  EXPECT_LT(cv::norm(d.dist, c.dist), 1e-12);
}

TEST(Camera, LoadsOpenCvCalibrationSampleLayout) {
  // What OpenCV's samples/cpp/calibration.cpp writes, with a Rodrigues extrinsic added.
  toonstage::test::TempDir dir;
  const auto f = dir.path() / "calib.yml";
  std::ofstream(f) << "%YAML:1.0\n---\n"
                      "image_width: 1280\nimage_height: 720\n"
                      "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
                      "   data: [ 900., 0., 640., 0., 905., 360., 0., 0., 1. ]\n"
                      "distortion_coefficients: !!opencv-matrix\n   rows: 5\n   cols: 1\n"
                      "   dt: d\n   data: [ -0.1, 0.02, 0., 0., 0. ]\n"
                      "avg_reprojection_error: 0.31\n"
                      "rvec: [0.0, 3.14159265358979, 0.0]\n"
                      "tvec: [0.0, -1.0, 4.0]\n";
  const auto c = ta::load_camera(f);
  EXPECT_EQ(c.width, 1280);
  EXPECT_DOUBLE_EQ(c.K(1, 1), 905.0);
  EXPECT_EQ(c.dist.total(), 5u);
  EXPECT_NEAR(c.R(0, 0), -1.0, 1e-9);
  EXPECT_NEAR(c.centre()[2], 4.0, 1e-9);  // rotated 180 deg about y: centre at z = +4
}

TEST(Camera, BadFilesNameFileAndLine) {
  toonstage::test::TempDir dir;
  const auto f = dir.path() / "bad.yaml";
  std::ofstream(f) << "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n"
                      "camera_matrix: [1, 2, 3, 4]\n";
  try {
    ta::load_camera(f);
    FAIL() << "expected a ParseError";
  } catch (const toonstage::ParseError& e) {
    EXPECT_EQ(e.line().value_or(0), 5u) << e.what();
    EXPECT_NE(std::string(e.what()).find("bad.yaml"), std::string::npos);
  }
  const auto g = dir.path() / "garbage.yaml";
  std::ofstream(g) << "%YAML:1.0\n---\ncamera_matrix: [ [ [\n";
  EXPECT_THROW(ta::load_camera(g), toonstage::ParseError);
  EXPECT_THROW(ta::load_camera(dir.path() / "missing.yaml"), toonstage::ParseError);
  const auto h = dir.path() / "nosize.yaml";
  std::ofstream(h) << "%YAML:1.0\n---\ncamera_matrix: [900, 0, 320, 0, 900, 240, 0, 0, 1]\n";
  EXPECT_THROW(ta::load_camera(h), toonstage::ParseError);
  const auto k = dir.path() / "baddist.yaml";
  std::ofstream(k) << "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n"
                      "camera_matrix: [900, 0, 320, 0, 900, 240, 0, 0, 1]\n"
                      "distortion_coefficients: [0.1, 0.2, 0.3]\n";
  EXPECT_THROW(ta::load_camera(k), toonstage::ParseError);
}
