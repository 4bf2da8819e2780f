// Live vs review cartoon filter on the real clips of ../shared/data: per clip, the RMS joint (or
// marker) position difference between live and review output, relative to the review mode's own
// exaggeration (RMS of review − original), and the delay each mode adds. Prints a Markdown table
// (docs/performance.md, "Filter modes").
// Run: build-*/tests/bench/skeletal/toonstage_filter_modes [DATA_DIR]   (default ../shared/data)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "core/filter/cartoon_filter.hpp"
#include "core/filter/motion_filter.hpp"
#include "core/motion/bvh.hpp"
#include "core/motion/c3d.hpp"

using namespace toonstage;
namespace fs = std::filesystem;

namespace {

struct Row {
  std::string clip;
  double rate;
  double exaggeration;  // RMS(review − original)
  double error;         // RMS(live − review)
};

double rms(const std::vector<Eigen::MatrixX3d>& a, const std::vector<Eigen::MatrixX3d>& b,
           int skip) {
  double s = 0.0;
  std::size_t n = 0;
  for (std::size_t t = static_cast<std::size_t>(skip);
       t + static_cast<std::size_t>(skip) < a.size(); ++t) {
    s += (a[t] - b[t]).rowwise().squaredNorm().sum();
    n += static_cast<std::size_t>(a[t].rows());
  }
  return n ? std::sqrt(s / static_cast<double>(n)) : 0.0;
}

std::vector<Eigen::MatrixX3d> fk(const motion::MotionClip& c) {
  std::vector<Eigen::MatrixX3d> out;
  for (int t = 0; t < c.frame_count(); ++t)
    out.push_back(motion::joint_positions(c.skeleton, c.frame(t)));
  return out;
}

Row bvh_row(const fs::path& f, const filter::CartoonFilterParams& review,
            const filter::CartoonFilterParams& live) {
  const motion::MotionClip clip = motion::read_bvh(f);
  const auto o = fk(clip);
  const auto r = fk(filter::filter_motion(clip, review));
  const auto l = fk(filter::filter_motion(clip, live));
  // Skip the review kernel's radius at both ends: the clip boundaries are not live behaviour.
  const int skip = filter::kernel_radius(review, clip.rate());
  return {f.filename().string(), clip.rate(), rms(r, o, skip), rms(l, r, skip)};
}

Row c3d_row(const fs::path& f, const filter::CartoonFilterParams& review,
            const filter::CartoonFilterParams& live) {
  const motion::C3dFile c = motion::read_c3d(f);
  // Markers valid in every frame (gaps are a solver question, not a filter one).
  std::vector<int> keep;
  for (int m = 0; m < c.point_count(); ++m) {
    if (c.valid.col(m).minCoeff() > 0) keep.push_back(m);
  }
  Eigen::MatrixXd traj(c.frame_count(), 3 * static_cast<int>(keep.size()));
  for (int t = 0; t < c.frame_count(); ++t) {
    for (std::size_t k = 0; k < keep.size(); ++k) {
      traj.block<1, 3>(t, 3 * static_cast<int>(k)) = c.point(t, keep[k]).transpose();
    }
  }
  const Eigen::MatrixXd rv = filter::cartoon_filter(traj, c.rate, review);
  const Eigen::MatrixXd lv = filter::cartoon_filter(traj, c.rate, live);
  auto split = [&](const Eigen::MatrixXd& m) {
    std::vector<Eigen::MatrixX3d> out;
    for (int t = 0; t < m.rows(); ++t) {
      Eigen::MatrixX3d p(static_cast<int>(keep.size()), 3);
      for (std::size_t k = 0; k < keep.size(); ++k)
        p.row(static_cast<int>(k)) = m.block<1, 3>(t, 3 * static_cast<int>(k));
      out.push_back(p);
    }
    return out;
  };
  const int skip = filter::kernel_radius(review, c.rate);
  const auto o = split(traj), r = split(rv), l = split(lv);
  return {f.filename().string() + " (" + std::to_string(keep.size()) + " markers)", c.rate,
          rms(r, o, skip), rms(l, r, skip)};
}

}  // namespace

int main(int argc, char** argv) {
  const fs::path data = argc > 1 ? fs::path(argv[1]) : fs::path("../shared/data");
  if (!fs::exists(data)) {
    std::fprintf(stderr, "no data folder at %s\n", data.c_str());
    return 2;
  }
  filter::CartoonFilterParams review;
  review.sigma_s = 0.05;
  review.amplitude = 1.0;
  struct Variant {
    const char* name;
    int degree;
    double fit_sigmas;  // fit window, in σ
  };
  const Variant variants[] = {{"line, 1σ (default)", 1, 1.0},
                              {"parabola, 1σ", 2, 1.0},
                              {"parabola, 1.5σ", 2, 1.5},
                              {"parabola, 2σ", 2, 2.0}};
  std::printf("sigma %.3f s, A %.2f, support ±%.0f sigma; live lookahead 2 frames\n\n",
              review.sigma_s, review.amplitude, review.support_sigmas);
  std::printf("| clip | rate Hz | review delay ms | live delay ms | exaggeration (RMS) |");
  for (const auto& v : variants) std::printf(" live error / exaggeration, %s |", v.name);
  std::printf("\n|---|---|---|---|---|");
  for (std::size_t i = 0; i < std::size(variants); ++i) std::printf("---|");
  std::printf("\n");
  std::vector<fs::path> files;
  for (const char* sub : {"bvh", "c3d", "c3d-org"}) {
    if (!fs::exists(data / sub)) continue;
    for (const auto& e : fs::directory_iterator(data / sub)) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    const std::string ext = f.extension().string();
    std::vector<Row> rows;
    for (const auto& v : variants) {
      filter::CartoonFilterParams live = review;
      live.mode = filter::FilterMode::kLive;
      live.live_fit_degree = v.degree;
      if (ext == ".bvh") {
        const motion::MotionClip probe = motion::read_bvh(f);
        live.live_fit_frames = std::max(
            3, static_cast<int>(std::lround(v.fit_sigmas * review.sigma_s * probe.rate())));
        if (probe.frame_count() < 4 * filter::kernel_radius(review, probe.rate())) break;
        rows.push_back(bvh_row(f, review, live));
      } else if (ext == ".c3d") {
        const double rate = motion::read_c3d(f, {.read_points = false}).rate;
        live.live_fit_frames =
            std::max(3, static_cast<int>(std::lround(v.fit_sigmas * review.sigma_s * rate)));
        rows.push_back(c3d_row(f, review, live));
      }
    }
    if (rows.empty()) continue;
    const Row& r0 = rows.front();
    const double review_ms = 1000.0 * filter::lookahead_frames(review, r0.rate) / r0.rate;
    const double live_ms = 1000.0 * 2.0 / r0.rate;
    std::printf("| %s | %.4g | %.1f | %.1f | %.4g |", r0.clip.c_str(), r0.rate, review_ms, live_ms,
                r0.exaggeration);
    for (const auto& r : rows)
      std::printf(" %.3f |", r.exaggeration > 0 ? r.error / r.exaggeration : 0.0);
    std::printf("\n");
  }
  return 0;
}
