// `toonstage gallery` end to end on a short real clip (issue 17 item 1): every figure it lists is
// written and shows something, its numbers are in gallery.json, and the Fig. 2/3 picture shows
// the original pose apart from the stretched one exactly when the bone ratios say they differ.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <set>
#include <string>

#include "tests/support/test_data.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

int run(const std::string& args, const fs::path& log) {
  const std::string cmd = std::string(TOONSTAGE_CLI) + " " + args + " > " + log.string() + " 2>&1";
  return std::system(cmd.c_str());
}

std::string read(const fs::path& f) {
  std::ifstream in(f);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Share of pixels that are not the white background.
double drawn_share(const cv::Mat& img) {
  int drawn = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const auto& p = img.at<cv::Vec3b>(y, x);
      drawn += p[0] < 245 || p[1] < 245 || p[2] < 245;
    }
  return static_cast<double>(drawn) / img.total();
}

// Pixels of the translucent original (blue over white) that the solid stretched pose (red) does
// not cover.
int ghost_only_pixels(const cv::Mat& img) {
  int n = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const auto& p = img.at<cv::Vec3b>(y, x);  // BGR
      n += p[0] > p[2] + 25 && p[0] > p[1] + 10;
    }
  return n;
}

json load_gallery(const fs::path& dir) {
  return json::parse(read(dir / "gallery.json"));
}

TEST(GalleryCli, WritesEveryFigureOfAShortClipWithItsNumbers) {
  const auto clip = toonstage::test::shared_data_file("bvh/cmu_02_04_jump.bvh");
  if (!clip) GTEST_SKIP() << toonstage::test::skip_reason();
  toonstage::test::TempDir dir;
  const fs::path seq = dir.path() / "seq", out = dir.path() / "gallery";
  ASSERT_EQ(run("skin performer " + clip->string() + " --frames 50 --every 2 --start 120 " +
                    "--vertices 1500 -o " + seq.string(),
                dir.path() / "skin.log"),
            0)
      << read(dir.path() / "skin.log");
  ASSERT_EQ(run("gallery " + clip->string() + " --frames 240 --surface " + seq.string() +
                    " --width 320 --height 240 -o " + out.string(),
                dir.path() / "gallery.log"),
            0)
      << read(dir.path() / "gallery.log");
  const json g = load_gallery(out);
  const std::string index = read(out / "index.md");
  std::set<std::string> kinds;
  for (const auto& f : g["figures"]) {
    const std::string file = f["file"];
    kinds.insert(f["kind"].get<std::string>());
    const cv::Mat img = cv::imread((out / file).string(), cv::IMREAD_COLOR);
    ASSERT_FALSE(img.empty()) << file;
    EXPECT_GT(drawn_share(img), 0.03) << file << ": blank";
    cv::Scalar mean, sd;
    cv::meanStdDev(img, mean, sd);
    EXPECT_GT(sd[0] + sd[1] + sd[2], 30.0) << file << ": flat";
    EXPECT_NE(index.find("(" + file + ")"), std::string::npos) << file << " not in index.md";
    EXPECT_FALSE(f["caption"].empty()) << file;
  }
  EXPECT_EQ(kinds, (std::set<std::string>{"stretch", "filter", "cage", "toon"}));
  for (const auto& f : g["figures"]) {
    if (f["kind"] == "stretch") {
      EXPECT_EQ(f["frames"], 240);
      EXPECT_EQ(f["lookahead_frames"], 18);  // sigma 0.05 s at 120 Hz, support 3 sigma
      EXPECT_NEAR(f["sigma_s"].get<double>(), 0.05, 1e-12);
      EXPECT_LE(f["bone_ratio_min"].get<double>(), f["bone_ratio_max"].get<double>());
    }
    if (f["kind"] == "filter") {
      ASSERT_EQ(f["modes"].size(), 2u);
      EXPECT_EQ(f["modes"][1]["lookahead_frames"], 2);  // live
      // Review mode exaggerates the fastest move both ways.
      EXPECT_GT(f["modes"][0]["anticipation"].get<double>(), 0.0);
      EXPECT_GT(f["modes"][0]["follow_through"].get<double>(), 0.0);
    }
    if (f["kind"] == "cage") {
      EXPECT_GT(f["displacement_max"].get<double>(), 0.0);  // the filter moved the surface
    }
  }
}

TEST(GalleryCli, TheStretchedPoseDiffersFromTheOriginalWhereTheBoneRatioSaysSo) {
  const auto clip = toonstage::test::shared_data_file("bvh/cmu_02_04_jump.bvh");
  if (!clip) GTEST_SKIP() << toonstage::test::skip_reason();
  toonstage::test::TempDir dir;
  const std::string base =
      "gallery " + clip->string() + " --figures stretch --frames 240 --width 320 --height 240 ";
  // A = 0 and no elongation: the stylizer returns the captured pose, bone ratio 1 everywhere,
  // and the solid pose hides the translucent one entirely.
  const fs::path same = dir.path() / "same", stretched = dir.path() / "stretched";
  ASSERT_EQ(run(base + "--amplitude 0 --elongation-gain 0 -o " + same.string(), dir.path() / "a"),
            0)
      << read(dir.path() / "a");
  ASSERT_EQ(run(base + "--amplitude 1.5 -o " + stretched.string(), dir.path() / "b"), 0)
      << read(dir.path() / "b");
  const json g0 = load_gallery(same)["figures"][0], g1 = load_gallery(stretched)["figures"][0];
  const cv::Mat img0 = cv::imread((same / g0["file"].get<std::string>()).string());
  const cv::Mat img1 = cv::imread((stretched / g1["file"].get<std::string>()).string());
  ASSERT_FALSE(img0.empty());
  ASSERT_FALSE(img1.empty());
  for (const auto& i : g0["instants"]) {
    EXPECT_NEAR(i["bone_ratio_min"].get<double>(), 1.0, 1e-6);
    EXPECT_NEAR(i["bone_ratio_max"].get<double>(), 1.0, 1e-6);
  }
  EXPECT_LT(ghost_only_pixels(img0), 20) << "identical poses";
  std::printf("ghost-only pixels: A 0 %d, A 1.5 %d\n", ghost_only_pixels(img0),
              ghost_only_pixels(img1));
  double deviation = 0;
  for (const auto& i : g1["instants"])
    deviation = std::max(
        {deviation, i["bone_ratio_max"].get<double>() - 1, 1 - i["bone_ratio_min"].get<double>()});
  EXPECT_GT(deviation, 0.05);
  // Bones a few percent longer or shorter move the figure by pixels: the original shows beside it.
  EXPECT_GT(ghost_only_pixels(img1), 300);
}

// The C3D path: markers through the marker solve (the stretch command's driver) with the dance's
// own marker set, its X-up lab frame found and turned Y-up for the picture.
TEST(GalleryCli, TheC3dDanceGoesThroughTheMarkerSolve) {
  const auto clip = toonstage::test::shared_data_file("c3d-org/Dance.c3d");
  if (!clip) GTEST_SKIP() << toonstage::test::skip_reason();
  toonstage::test::TempDir dir;
  const fs::path set = toonstage::test::source_dir() / "config/marker-sets/dance-40.yaml";
  const fs::path out = dir.path() / "g";
  ASSERT_EQ(run("gallery " + clip->string() + " --marker-set " + set.string() +
                    " --figures stretch --frames 200 --width 320 --height 240 -o " + out.string(),
                dir.path() / "log"),
            0)
      << read(dir.path() / "log");
  const json f = load_gallery(out)["figures"][0];
  EXPECT_EQ(f["up_axis"], "+x");
  EXPECT_EQ(f["frames"], 200);
  EXPECT_EQ(f["lookahead_frames"], 10);  // 3 sigma at 65.05 Hz
  const cv::Mat img = cv::imread((out / f["file"].get<std::string>()).string());
  ASSERT_FALSE(img.empty());
  EXPECT_GT(drawn_share(img), 0.03);
  // Standing figures span the front view's height (its panel is the top 240 rows; below its label).
  cv::Mat ink;
  cv::inRange(img(cv::Rect(0, 30, img.cols, 210)), cv::Scalar(0, 0, 0), cv::Scalar(200, 200, 255),
              ink);
  const cv::Rect box = cv::boundingRect(ink);
  EXPECT_GT(box.height, 150) << "the figures lie down: wrong up axis";
}

}  // namespace
