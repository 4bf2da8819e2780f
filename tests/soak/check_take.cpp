// soak_check_take TAKE_DIR...: re-reads every file of finished takes with the project's own
// readers and says whether each is valid. Used by scripts/soak.sh ("every take written during
// the soak re-reads as valid"). Exit status 0 only when every take is complete and readable:
//   take.bvh     parses strictly (Frames: matches the data lines) with at least one frame;
//   markers.c3d  parses with its points (when the take has markers);
//   toon.avi     opens and yields at least one frame (when the take has video);
//   take.json    parses, and its frame counts agree with the files;
//   no journal left behind (the take was finalised).
#include <nlohmann/json.hpp>
#include <opencv2/videoio.hpp>

#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/motion/bvh.hpp"
#include "core/motion/c3d.hpp"

namespace fs = std::filesystem;

namespace {

bool check_take(const fs::path& dir) {
  bool ok = true;
  auto fail = [&](const std::string& what) {
    std::printf("  INVALID %s: %s\n", dir.c_str(), what.c_str());
    ok = false;
  };
  if (fs::exists(dir / "journal.tsj")) fail("journal.tsj still there (take not finalised)");
  nlohmann::json meta;
  try {
    std::ifstream in(dir / "take.json");
    if (!in) throw std::runtime_error("missing");
    meta = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    fail(std::string("take.json: ") + e.what());
  }
  long bvh_frames = -1, c3d_frames = -1, video_frames = -1;
  try {
    const auto clip = toonstage::motion::read_bvh(dir / "take.bvh");
    bvh_frames = clip.frame_count();
    if (bvh_frames < 1) fail("take.bvh has no frames");
  } catch (const std::exception& e) {
    fail(std::string("take.bvh: ") + e.what());
  }
  if (fs::exists(dir / "markers.c3d")) {
    try {
      c3d_frames = toonstage::motion::read_c3d(dir / "markers.c3d").frame_count();
    } catch (const std::exception& e) {
      fail(std::string("markers.c3d: ") + e.what());
    }
  }
  if (fs::exists(dir / "toon.avi")) {
    cv::VideoCapture cap((dir / "toon.avi").string(), cv::CAP_OPENCV_MJPEG);
    if (!cap.isOpened()) cap.open((dir / "toon.avi").string());
    cv::Mat frame;
    video_frames = 0;
    while (cap.isOpened() && cap.read(frame)) ++video_frames;
    if (video_frames < 1) fail("toon.avi has no readable frame");
  }
  // take.json's counts, when it has them, must agree with what the files hold.
  auto agree = [&](const char* key, long have) {
    if (have < 0 || !meta.is_object()) return;
    const auto it = meta.find(key);
    if (it != meta.end() && it->is_number_integer() && it->get<long>() != have) {
      fail(std::string("take.json ") + key + "=" + std::to_string(it->get<long>()) +
           " but the file has " + std::to_string(have));
    }
  };
  agree("frames", bvh_frames);
  agree("marker_frames", c3d_frames);
  agree("toon_frames", video_frames);
  std::printf("  %s %s: bvh %ld frames, c3d %ld, video %ld\n", ok ? "valid" : "INVALID",
              dir.filename().c_str(), bvh_frames, c3d_frames, video_frames);
  return ok;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: soak_check_take TAKE_DIR...\n");
    return 2;
  }
  int bad = 0;
  for (int i = 1; i < argc; ++i) bad += check_take(argv[i]) ? 0 : 1;
  std::printf("takes: %d checked, %d valid\n", argc - 1, argc - 1 - bad);
  return bad == 0 ? 0 : 1;
}
