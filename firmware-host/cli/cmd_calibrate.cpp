// toonstage calibrate: intrinsics of a stage camera from chessboard or ChArUco captures, written
// as OpenCV FileStorage YAML (what appearance::load_camera and the daemon's camera list read).
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "core/appearance/calibration.hpp"
#include "core/appearance/camera.hpp"
#include "core/common/error.hpp"
#include "firmware-host/cli/command.hpp"

namespace fs = std::filesystem;
namespace ta = toonstage::appearance;

namespace {

bool is_image(const fs::path& p) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e == ".png" || e == ".jpg" || e == ".jpeg" || e == ".bmp" || e == ".tif" || e == ".tiff" ||
         e == ".pgm" || e == ".ppm";
}

struct Options {
  std::vector<std::string> inputs;
  std::string board = "chessboard";
  int squares_x = 10, squares_y = 7;
  double square = 0.04, marker = 0.03;
  std::string dictionary = "DICT_5X5_100";
  std::string output;
  std::string name;
  std::string write_board;
  bool fix_k3 = false, zero_tangential = false, rational = false, fix_principal_point = false;
  int min_views = 4;
};

int run(const Options& o) {
  ta::BoardSpec board;
  if (o.board == "chessboard")
    board.kind = ta::BoardSpec::Kind::kChessboard;
  else if (o.board == "charuco")
    board.kind = ta::BoardSpec::Kind::kCharuco;
  else
    throw toonstage::Error("--board must be 'chessboard' or 'charuco'");
  board.squares_x = o.squares_x;
  board.squares_y = o.squares_y;
  board.square = o.square;
  board.marker = o.marker;
  board.dictionary = o.dictionary;
  ta::validate(board);

  if (!o.write_board.empty()) {
    const cv::Mat img = ta::draw_board(board, 120, 60);
    if (!cv::imwrite(o.write_board, img))
      throw toonstage::Error("cannot write board image " + o.write_board);
    std::printf("board image %s: %dx%d squares, print so one square is %.1f mm\n",
                o.write_board.c_str(), board.squares_x, board.squares_y, board.square * 1000);
    if (o.inputs.empty()) return 0;
  }
  if (o.inputs.empty()) throw toonstage::Error("give capture images or a folder of them");
  if (o.output.empty()) throw toonstage::Error("-o CAM.yaml is required");

  std::vector<fs::path> files;
  for (const auto& in : o.inputs) {
    const fs::path p(in);
    if (fs::is_directory(p)) {
      for (const auto& e : fs::directory_iterator(p))
        if (e.is_regular_file() && is_image(e.path())) files.push_back(e.path());
    } else if (fs::exists(p)) {
      files.push_back(p);
    } else {
      throw toonstage::Error("no such file or folder: " + in);
    }
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) throw toonstage::Error("no images found");
  std::vector<cv::Mat> images;
  for (const auto& f : files) {
    cv::Mat im = cv::imread(f.string(), cv::IMREAD_GRAYSCALE);
    if (im.empty()) std::fprintf(stderr, "warning: %s is not a readable image\n", f.c_str());
    images.push_back(im);
  }
  ta::CalibrationOptions opt;
  opt.fix_k3 = o.fix_k3;
  opt.zero_tangential = o.zero_tangential;
  opt.rational_model = o.rational;
  opt.fix_principal_point = o.fix_principal_point;
  opt.min_views = o.min_views;
  const std::string name = o.name.empty() ? fs::path(o.output).stem().string() : o.name;
  const auto r = ta::calibrate_camera(images, board, opt, name);

  for (std::size_t k = 0; k < r.used.size(); ++k)
    std::printf("  %-40s %.3f px\n", files[static_cast<std::size_t>(r.used[k])].filename().c_str(),
                r.view_rms[k]);
  for (int i : r.rejected)
    std::printf("  %-40s board not found\n", files[static_cast<std::size_t>(i)].filename().c_str());
  const auto& K = r.camera.K;
  std::printf("camera '%s' %dx%d: fx %.2f fy %.2f cx %.2f cy %.2f, %d distortion coefficients\n",
              name.c_str(), r.camera.width, r.camera.height, K(0, 0), K(1, 1), K(0, 2), K(1, 2),
              static_cast<int>(r.camera.dist.total()));
  std::printf("reprojection error (RMS): %.3f px over %zu of %zu images\n", r.rms, r.used.size(),
              files.size());
  ta::save_camera(
      r.camera, o.output,
      {{"avg_reprojection_error", r.rms}, {"views_used", static_cast<double>(r.used.size())}});
  std::printf("wrote %s\n", o.output.c_str());
  return 0;
}

toonstage::cli::CommandRegistrar reg(
    "calibrate", "Calibrate a camera from chessboard or ChArUco images, write OpenCV YAML",
    [](CLI::App& sub) -> toonstage::cli::Runner {
      auto o = std::make_shared<Options>();
      sub.add_option("IMAGES", o->inputs, "Capture images, or folders of them");
      sub.add_option("--board", o->board, "chessboard or charuco")
          ->capture_default_str()
          ->check(CLI::IsMember({"chessboard", "charuco"}));
      sub.add_option("--squares-x", o->squares_x, "Squares across the board")
          ->capture_default_str();
      sub.add_option("--squares-y", o->squares_y, "Squares down the board")->capture_default_str();
      sub.add_option("--square", o->square, "Square side, metres")->capture_default_str();
      sub.add_option("--marker", o->marker, "ChArUco marker side, metres")->capture_default_str();
      sub.add_option("--dictionary", o->dictionary, "ChArUco dictionary (OpenCV name)")
          ->capture_default_str();
      sub.add_option("-o,--output", o->output, "Camera YAML to write");
      sub.add_option("--name", o->name, "Camera name stored in the file (default: file stem)");
      sub.add_option("--write-board", o->write_board,
                     "Also (or only) write a printable board image (PNG)");
      sub.add_flag("--fix-k3", o->fix_k3, "Estimate k1, k2, p1, p2 only");
      sub.add_flag("--zero-tangential", o->zero_tangential, "Assume p1 = p2 = 0");
      sub.add_flag("--rational", o->rational, "Rational model (k4..k6)");
      sub.add_flag("--fix-principal-point", o->fix_principal_point,
                   "Keep the principal point at the image centre");
      sub.add_option("--min-views", o->min_views, "Fewest usable views accepted")
          ->capture_default_str();
      return [o] { return run(*o); };
    });

}  // namespace
