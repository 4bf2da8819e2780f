// The `toonstage render` and `toonstage calibrate` commands end to end on generated inputs.
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

#include "core/appearance/camera.hpp"
#include "core/surface/mesh_io.hpp"
#include "tests/appearance/synthetic_board.hpp"
#include "tests/render/test_meshes.hpp"
#include "tests/support/test_data.hpp"

namespace ta = toonstage::appearance;

namespace {
int run(const std::string& args) {
  const std::string cmd = std::string(TOONSTAGE_CLI) + " " + args + " > /dev/null 2>&1";
  return std::system(cmd.c_str());
}
// The command's exit code; its stdout and stderr in `*output`.
int run_capture(const std::string& args, const std::filesystem::path& log, std::string* output) {
  const std::string cmd = std::string(TOONSTAGE_CLI) + " " + args + " > " + log.string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  std::ifstream in(log);
  output->assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  return rc;
}
}  // namespace

// --mode colour has no toon shading: the toon flags are refused by name, not silently dropped
// (it used to print "beta 0.90" for a frame that had no beta in it).
TEST(CliRender, ColourModeRefusesTheToonFlags) {
  toonstage::test::TempDir dir;
  toonstage::surface::write_ply(dir.path() / "ball.ply",
                                toonstage::test::uv_sphere(0.5, {0, 1, 0}, 16, 32));
  const std::string base = "render " + (dir.path() / "ball.ply").string() +
                           " --mode colour --width 160 --height 120 -o " +
                           (dir.path() / "c.png").string();
  std::string out;
  for (const std::string flag :
       {"--beta 0.9", "--outline 2", "--light 0,1,0", "--toon-map x.yaml"}) {
    EXPECT_NE(run_capture(base + " " + flag, dir.path() / "log", &out), 0) << flag;
    EXPECT_NE(out.find(flag.substr(0, flag.find(' ')) + " applies to toon shading only"),
              std::string::npos)
        << out;
  }
  ASSERT_EQ(run_capture(base, dir.path() / "log", &out), 0) << out;
  EXPECT_EQ(out.find("beta"), std::string::npos) << out;
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "c.png"));
}

// A folder of frames renders into a folder; "-o seq.png" used to create a directory of that name.
TEST(CliRender, AFolderOfFramesNeedsAFolderOutput) {
  toonstage::test::TempDir dir;
  std::filesystem::create_directories(dir.path() / "seq");
  const auto ball = toonstage::test::uv_sphere(0.5, {0, 1, 0}, 8, 16);
  toonstage::surface::write_ply(dir.path() / "seq" / "frame_000000.ply", ball);
  toonstage::surface::write_ply(dir.path() / "seq" / "frame_000001.ply", ball);
  std::string out;
  const std::string base =
      "render " + (dir.path() / "seq").string() + " --width 64 --height 64 -o ";
  EXPECT_NE(run_capture(base + (dir.path() / "seq.png").string(), dir.path() / "log", &out), 0);
  EXPECT_NE(out.find("names a file"), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "seq.png"));
  ASSERT_EQ(run_capture(base + (dir.path() / "frames").string(), dir.path() / "log", &out), 0)
      << out;
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "frames" / "frame_000001.png"));
}

TEST(CliRender, WritesAToonFrameOfAMesh) {
  toonstage::test::TempDir dir;
  const auto mesh = toonstage::test::uv_sphere(0.5, {0, 1, 0}, 16, 32);
  toonstage::surface::write_ply(dir.path() / "ball.ply", mesh);
  const auto out = dir.path() / "ball.png";
  ASSERT_EQ(run("render " + (dir.path() / "ball.ply").string() +
                " --beta 0.5 --width 160 --height 120 -o " + out.string()),
            0);
  const cv::Mat img = cv::imread(out.string());
  ASSERT_EQ(img.cols, 160);
  ASSERT_EQ(img.rows, 120);
  EXPECT_NE(img.at<cv::Vec3b>(60, 80), cv::Vec3b(255, 255, 255));  // the ball is in the middle
  EXPECT_EQ(img.at<cv::Vec3b>(1, 1), cv::Vec3b(255, 255, 255));
  // A missing mesh is an error exit, not a crash.
  EXPECT_NE(run("render " + (dir.path() / "none.ply").string() + " -o " + out.string()), 0);
}

TEST(CliCalibrate, WritesTheCameraYamlFromBoardImages) {
  toonstage::test::TempDir dir;
  ta::BoardSpec board;
  board.squares_x = 9;
  board.squares_y = 7;
  board.square = 0.03;
  const cv::Matx33d K(620.0, 0, 322.0, 0, 615.0, 236.0, 0, 0, 1);
  const auto views = toonstage::test::synthetic_views(board, K, {640, 480});
  std::filesystem::create_directories(dir.path() / "caps");
  for (std::size_t i = 0; i < views.size(); ++i)
    cv::imwrite((dir.path() / "caps" / ("view" + std::to_string(i) + ".png")).string(), views[i]);
  const auto yaml = dir.path() / "stage-cam.yaml";
  ASSERT_EQ(run("calibrate " + (dir.path() / "caps").string() +
                " --squares-x 9 --squares-y 7 --square 0.03 --fix-k3 -o " + yaml.string()),
            0);
  const auto cam = ta::load_camera(yaml);
  EXPECT_EQ(cam.name, "stage-cam");
  EXPECT_NEAR(cam.K(0, 0), 620.0, 6.2);
  cv::FileStorage fs(yaml.string(), cv::FileStorage::READ);
  EXPECT_LT(static_cast<double>(fs["avg_reprojection_error"]), 0.5);
}
